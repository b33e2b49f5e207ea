"""`t2r evolve` and `t2r bench evolve`: the JSON contract, a rerun that computes nothing, clear errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from t2r.cli import app
from t2r.evolution.bench import write_stub_bank

runner = CliRunner()
SIZES = ["--set", "evolution.initial_population=6", "--set", "evolution.top_k=4", "--set", "evolution.children=4"]


@pytest.fixture()
def robot_dir(tmp_path) -> Path:
    """A `t2r robot`-like output folder: the bank is its partbank/."""
    write_stub_bank(tmp_path / "robot" / "partbank", ("ant", "bug", "cat"))
    return tmp_path / "robot"


def last_json(result) -> dict:
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_evolve_synthetic_json_and_a_rerun_that_computes_nothing(tmp_path, robot_dir):
    out = tmp_path / "evo"
    args = ["evolve", "--bank", str(robot_dir), "--out", str(out), "--evaluator", "synthetic",
            "--preference", "energy", "--generations", "2", *SIZES, "--json"]
    first = runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    s = last_json(first)
    for key in ("generations", "evaluated", "evaluations_computed", "evaluations_cached", "best",
                "fitness_by_generation", "pareto", "out", "wall_s"):
        assert key in s, key
    assert set(s["best"]) >= {"genome", "hash", "fitness", "urdf", "policy"}
    assert s["generations"] == 2 and len(s["fitness_by_generation"]) == 3 and s["preference"] == "energy"
    assert s["evaluations_computed"] == s["evaluated"] > 0
    assert s["cache"] == str(robot_dir.resolve() / "partbank" / "evaluations")  # beside the bank by default
    for name in ("evaluations.csv", "fitness.png", "pareto.png", "summary.json", "generations/gen_002.json"):
        assert (out / name).exists(), name
    second = runner.invoke(app, args)
    assert second.exit_code == 0, second.output
    again = last_json(second)
    assert again["evaluations_computed"] == 0
    for key in ("best", "fitness_by_generation", "pareto", "evaluated", "generations"):
        assert again[key] == s[key], key
    # the table is printed on stderr under --json: one row per generation
    rows = [l for l in second.stderr.splitlines() if l.strip()[:1].isdigit()]
    assert len(rows) == 3 and "resumed" in rows[0]
    # another preference on the same folder is another run
    clash = runner.invoke(app, [*args[:7], "--preference", "velocity", *args[9:]])
    assert clash.exit_code == 2 and "other preference" in clash.stderr


def test_evolve_human_table(tmp_path, robot_dir):
    result = runner.invoke(app, ["evolve", "--bank", str(robot_dir / "partbank"), "--out", str(tmp_path / "o"),
                                 "--evaluator", "synthetic", "--generations", "1", *SIZES])
    assert result.exit_code == 0, result.output
    assert "best genome" in result.stdout and "best " in result.stdout.splitlines()[-1]


@pytest.mark.parametrize("extra, fragment", [
    (["--bank", "NOPE"], "folder not found"),
    (["--bank", "BANK", "--preference", "fastest"], "--preference 'fastest': unknown"),
    (["--bank", "BANK", "--evaluator", "oracle"], "--evaluator 'oracle': unknown"),
    ([], "no part bank given"),
])
def test_evolve_bad_input_is_one_line_exit_2(tmp_path, robot_dir, extra, fragment):
    extra = [str(tmp_path / "missing") if a == "NOPE" else str(robot_dir) if a == "BANK" else a for a in extra]
    result = runner.invoke(app, ["evolve", "--out", str(tmp_path / "o"), "--evaluator", "synthetic", *extra])
    assert result.exit_code == 2, result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and lines[0].startswith("error: ")


def test_bench_evolve_json_in_a_subprocess(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "t2r.cli", "bench", "evolve", "--cost", "sleep", "--cost-s", "0.02",
                           "--json"], capture_output=True, text=True, timeout=120, env={**os.environ}, check=False)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    assert r["runs"][0]["workers"] == 1 and r["runs"][1]["workers"] == 2
    assert r["evaluations_per_hour_per_core"] > 0 and r["speedup"] > 0 and r["same_result"]
    assert {"goal_met", "loadavg_before", "cost"} <= set(r)

