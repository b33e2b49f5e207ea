"""The text → mesh stage end to end: library API and the `t2r mesh` command."""

from __future__ import annotations

import hashlib
import json

import pytest
import trimesh

from t2r.config import load_config
from t2r.errors import InputError
from t2r.text2mesh.pipeline import build_prompt, generate_candidates
from t2r.text2mesh.types import mesh_sha256

from test_cli_basics import t2r


def test_structured_prompt_and_limits():
    cfg = load_config().text2mesh
    assert build_prompt("  frog ", cfg) == 'Quadrupedal walking robot resembling a "frog"'
    assert build_prompt("a small crab", cfg).endswith('"a small crab"')
    for bad in ("", "   ", "x" * (cfg.max_prompt_chars + 1), "w " * (cfg.max_prompt_words + 1), "frog\x00"):
        with pytest.raises(InputError):
            build_prompt(bad, cfg)


def test_library_api_writes_candidates_report_and_sheet(tmp_path):
    cfg = load_config(["smoke"]).text2mesh
    run = generate_candidates("frog", cfg, tmp_path / "out")
    assert len(run.candidates) == cfg.candidates == 2
    assert run.passing, [c.screening.reasons for c in run.candidates]
    report = json.loads((tmp_path / "out" / "report.json").read_text())
    assert report["prompt"] == 'Quadrupedal walking robot resembling a "frog"'
    assert report["config"]["procedural"]["resolution"] == 48
    for entry, cand in zip(report["candidates"], run.candidates):
        assert entry["provider"] == "procedural" and entry["seed"] == cand.candidate.seed
        assert entry["passed"] == cand.passed and isinstance(entry["reasons"], list)
        saved = trimesh.load(tmp_path / "out" / entry["path"], force="mesh")
        assert saved.is_watertight
        assert entry["sha256"] == mesh_sha256(cand.candidate.mesh)
        assert entry["screening"]["leg_count"] == 4
    assert (tmp_path / "out" / "contact_sheet.png").stat().st_size > 10_000
    # no temporary folders left beside the output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_same_seed_same_files(tmp_path):
    cfg = load_config(["smoke"], overrides=["text2mesh.candidates=1"]).text2mesh
    a = generate_candidates("bread", cfg, tmp_path / "a", render=False)
    b = generate_candidates("bread", cfg, tmp_path / "b", render=False)
    digest = lambda p: hashlib.sha256(p.read_bytes()).hexdigest()  # noqa: E731
    assert digest(a.candidates[0].path) == digest(b.candidates[0].path)


def test_cli_mesh_json_summary(tmp_path):
    out = tmp_path / "frog"
    proc = t2r("mesh", "frog", "--out", str(out), "-p", "smoke", "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert summary["candidates"] and all({"path", "passed", "reasons"} <= set(c) for c in summary["candidates"])
    assert any(c["passed"] for c in summary["candidates"])
    assert (out / "report.json").exists() and (out / "contact_sheet.png").exists()


def test_cli_file_provider_on_real_meshy_mesh(tmp_path, meshy_stls):
    out = tmp_path / "bug"
    proc = t2r("mesh", "--provider", "file", "--input", str(meshy_stls[0]), "--out", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout)
    assert [c["passed"] for c in summary["candidates"]] == [True]
    report = json.loads((out / "report.json").read_text())
    assert report["candidates"][0]["metadata"]["format"] in ("stl", ".stl", "STL")


def test_cli_corrupt_file_leaves_nothing(tmp_path):
    bad = tmp_path / "broken.stl"
    bad.write_bytes(b"\x00garbage" * 10)
    out = tmp_path / "o"
    proc = t2r("mesh", "--provider", "file", "--input", str(bad), "--out", str(out))
    assert proc.returncode == 2 and "broken.stl" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.stl"]


def test_t2r_robot_on_a_candidate_builds_the_pipelines_robot(tmp_path):
    """`t2r robot CANDIDATE` orients the mesh (its default) and the pipeline's robot stage does not (candidates are
    written oriented); orientation is idempotent, so both build the same robot, file for file."""
    from t2r.geometry.candidates import build_from_candidates

    cfg = load_config(["smoke"], overrides=["text2mesh.candidates=1", "geometry.variants=1"])
    run = generate_candidates("frog", cfg.text2mesh, tmp_path / "mesh", render=False)
    candidate = run.candidates[0].path
    build_from_candidates([candidate], cfg.geometry, tmp_path / "pipeline", render=False)
    proc = t2r("robot", str(candidate), "-o", str(tmp_path / "cli"), "-p", "smoke", "--variants", "1", "--no-pictures")
    assert proc.returncode == 0, proc.stderr
    files = lambda root: {p.relative_to(root): p.read_bytes() for p in sorted(root.rglob("*"))  # noqa: E731
                          if p.is_file() and p.suffix in (".urdf", ".stl", ".obj")}
    pipeline, cli = files(tmp_path / "pipeline"), files(tmp_path / "cli")
    assert any(p.suffix == ".urdf" for p in pipeline) and any(p.suffix != ".urdf" for p in pipeline)
    assert cli == pipeline
