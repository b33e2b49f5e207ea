"""``t2r fabricate``: print pack of a robot built from a procedural creature — STLs in mm laid
flat, the bed check and splitting, filament grams against the mass model, BOM rows, servo IDs,
the assembly sheet, the CLI summary, bad input, and the Prefect task."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from t2r.cli import app
from t2r.config import FabricationConfig, GeometryConfig
from t2r.errors import InputError
from t2r.fabrication.filament import estimate
from t2r.fabrication.print_bed import bed_limits, layout, orient_part
from t2r.fabrication.print_pack import fabricate
from t2r.fabrication.robot_source import resolve_urdf
from t2r.geometry import creatures
from t2r.geometry.bom import load_bom, load_print_spec
from t2r.geometry.mass import printed_mass_kg
from t2r.geometry.pipeline import build_robot

from test_cli_basics import t2r

FAST = {"coacd_max_hulls": 1, "coacd_resolution": 100, "coacd_max_input_faces": 300, "visual_max_faces": 300,
        "remesh_resolution": 48}
GEO = GeometryConfig(**FAST)
LINKS = {"base_link"} | {f"{leg}_{k}" for leg in ("FL", "FR", "RL", "RR") for k in ("upper", "lower")}


@pytest.fixture(scope="module")
def robot_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("fab") / "robot"
    build_robot(creatures.sprawled(), GEO, out, variants=0, source="sprawl")
    return out


@pytest.fixture(scope="module")
def pack(robot_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("pack") / "print"
    return fabricate(robot_dir, out, GEO, FabricationConfig(), render=True)


def test_one_flat_stl_per_part_in_millimetres(pack, robot_dir):
    assert {p["link"] for p in pack["parts"]} == LINKS and all(p["pieces"] == 1 for p in pack["parts"])
    assert pack["fits_bed"] and all(p["fits_bed"] for p in pack["parts"])
    limits = bed_limits(FabricationConfig())
    for p in pack["parts"]:
        stl = trimesh.load(p["file"])
        robot_m = trimesh.load(robot_dir / "meshes" / "step0" / f"{p['link']}.stl")
        # millimetres: the same volume ×1e9, the same sorted extents ×1000 (up to the rotation)
        assert stl.volume == pytest.approx(robot_m.volume * 1e9, rel=0.02)
        assert np.sort(stl.extents) == pytest.approx(np.sort(robot_m.extents) * 1000, rel=0.25)
        assert stl.is_watertight and abs(stl.bounds[0, 2]) < 1e-6  # on the bed
        assert np.all(stl.extents <= limits + 1e-6)
        # laid on a flat face: the faces at z = 0 facing down cover the reported base area
        down = (stl.face_normals[:, 2] < -0.999) & (stl.triangles[:, :, 2].max(axis=1) < 0.3)
        assert stl.area_faces[down].sum() == pytest.approx(p["base_area_cm2"] * 100, rel=0.05)
        assert p["base_area_cm2"] > 5


def test_part_lies_on_its_largest_flat_face():
    slab = trimesh.creation.box((120.0, 60.0, 8.0))  # mm
    slab.apply_transform(trimesh.transformations.random_rotation_matrix(np.random.default_rng(3).random(3)))
    p = orient_part(slab, FabricationConfig())
    assert p.fits_bed and p.size_mm[2] == pytest.approx(8.0, abs=0.05)
    assert p.base_area_mm2 == pytest.approx(120 * 60, rel=1e-3)


def test_oversize_part_is_split_into_pieces_that_fit_or_flagged():
    fab = FabricationConfig()
    beam = trimesh.creation.box((700.0, 80.0, 40.0))  # longer than the bed's diagonal (410 mm)
    pieces = layout(beam, fab)
    assert len(pieces) >= 2 and all(p.fits_bed for p in pieces)
    assert sum(p.mesh.volume for p in pieces) == pytest.approx(beam.volume, rel=1e-6)
    assert all(p.mesh.is_watertight for p in pieces)
    flagged = layout(beam, fab.model_copy(update={"max_split_depth": 0}))
    assert len(flagged) == 1 and not flagged[0].fits_bed and "exceeds the bed" in flagged[0].reason


def test_small_bed_splits_the_base_link(robot_dir, tmp_path):
    fab = FabricationConfig(bed_mm=(200.0, 200.0, 200.0))
    s = fabricate(robot_dir, tmp_path / "small", GEO, fab, render=False)
    base = [p for p in s["parts"] if p["link"] == "base_link"]
    assert len(base) >= 2 and all(p["fits_bed"] for p in s["parts"])
    assert {p["file"].rsplit("/", 1)[-1] for p in base} == {f"base_link_part{i}of{len(base)}.stl"
                                                            for i in range(1, len(base) + 1)}
    assert any("split into" in w for w in s["warnings"])
    assert all(np.all(trimesh.load(p["file"]).extents <= bed_limits(fab) + 1e-6) for p in base)


def test_grams_are_shell_plus_infill_of_the_volume_like_the_mass_model():
    geo, spec, fab = GeometryConfig(), load_print_spec(), FabricationConfig()
    cube = trimesh.creation.box((100.0, 100.0, 100.0))
    cube.apply_translation([0, 0, 50])
    est = estimate(cube, geo, spec, fab)
    vol, shell = 1e6, 6e4 * spec.shell_thickness_m * 1000  # mm³
    expect = geo.pla_density_g_cm3 * 1e-3 * (shell + geo.infill * (vol - shell))
    assert est.grams == pytest.approx(expect, rel=1e-6)
    assert est.grams > vol * geo.pla_density_g_cm3 * 1e-3 * geo.infill  # shells add to the sparse fill
    cube_m = cube.copy()
    cube_m.apply_scale(1e-3)
    assert est.model_grams == pytest.approx(1000 * printed_mass_kg(cube_m, geo, spec), rel=1e-9)
    assert not est.heavier_than_model
    assert est.layers == 500 and est.print_time_s > 500 * fab.layer_overhead_s
    thin = trimesh.creation.box((100.0, 100.0, 1.0))  # thinner than two shells: prints solid
    assert estimate(thin, geo, spec, fab).grams == pytest.approx(1e4 * geo.pla_density_g_cm3 * 1e-3, rel=1e-6)


def test_bom_rows_quantities_masses_and_servo_ids(pack):
    items = load_bom()
    rows = list(csv.DictReader(open(pack["bom"])))
    by = {r["item"]: r for r in rows}
    assert set(items) <= set(by)
    assert int(by["servo_htd45h"]["quantity"]) == pack["servo_count"] == 8
    for key, it in items.items():
        assert int(by[key]["quantity"]) == it.quantity  # eight joints: the catalogue's quantities
        assert float(by[key]["total_mass_g"]) == pytest.approx(1000 * it.mass_kg * it.quantity, abs=0.01)
    printed = [r for r in rows if r["item"] not in items]
    assert len(printed) == len(pack["parts"])
    assert pack["total_mass_kg"] == pytest.approx(pack["bought_mass_kg"] + pack["filament_g"] / 1000, abs=1e-3)
    assert pack["total_mass_kg"] == pytest.approx(pack["urdf_mass_kg"], rel=0.05)  # same mass model
    ids = list(csv.DictReader(open(pack["servo_ids"])))
    assert [int(r["servo_id"]) for r in ids] == list(range(1, 9))
    assert ids[0]["joint"] == "FL_shoulder" and ids[0]["parent"] == "base_link" and ids[1]["joint"] == "FL_knee"
    md = open(pack["bom_md"]).read()
    assert "## Servo IDs" in md and "| 8 | RR_knee |" in md and "HTD-45H" in md


def test_assembly_sheet_is_a_real_picture(pack):
    import imageio.v3 as iio

    img = iio.imread(pack["assembly_sheet"])
    assert img.shape[0] >= 600 and img.shape[1] >= 1000
    assert float(np.std(img[..., :3])) > 10  # not blank


def test_run_and_evolve_folders_name_their_best_robot(robot_dir, tmp_path):
    urdf = robot_dir / "robot.urdf"
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "run.json").write_text(json.dumps({"best_robot": str(urdf)}))
    (tmp_path / "evo").mkdir()
    (tmp_path / "evo" / "summary.json").write_text(json.dumps({"best": {"urdf": str(urdf)}}))
    assert resolve_urdf(tmp_path / "run") == urdf and resolve_urdf(tmp_path / "evo") == urdf
    assert resolve_urdf(robot_dir) == urdf and resolve_urdf(urdf) == urdf
    (tmp_path / "stale").mkdir()
    (tmp_path / "stale" / "summary.json").write_text(json.dumps({"best": {"urdf": None}}))
    with pytest.raises(InputError, match="names no best robot"):
        resolve_urdf(tmp_path / "stale")


def test_cli_json_summary(robot_dir, tmp_path):
    proc = t2r("fabricate", str(robot_dir), "--out", str(tmp_path / "p"), "--no-sheet", "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    s = json.loads(proc.stdout)
    assert {"parts", "bom", "servo_count", "total_mass_kg", "filament_g", "print_time_h", "servo_ids"} <= set(s)
    assert {"file", "grams", "fits_bed", "print_time_h"} <= set(s["parts"][0])
    assert s["assembly_sheet"] is None and (tmp_path / "p" / "fabrication.json").is_file()
    assert math.isclose(sum(p["grams"] for p in s["parts"]), s["filament_g"], abs_tol=0.1)


def test_bad_input_one_line_exit_2(robot_dir, tmp_path):
    runner = CliRunner()
    (tmp_path / "empty").mkdir()
    cases = [
        [str(tmp_path / "nope"), "--out", str(tmp_path / "o1")],
        [str(tmp_path / "empty"), "--out", str(tmp_path / "o2")],
        [str(robot_dir), "--out", str(robot_dir)],  # would overwrite the robot
        [str(robot_dir / "report.json"), "--out", str(tmp_path / "o3")],
    ]
    for args in cases:
        r = runner.invoke(app, ["fabricate", *args])
        assert r.exit_code == 2, (args, r.output)
        assert "Traceback" not in r.output and r.output.count("error:") == 1
    assert (robot_dir / "robot.urdf").is_file()


def test_fabricate_task_cache_key_follows_the_robot_content(robot_dir, tmp_path):
    import shutil

    from tasks.fabrication import fabricate_task, robot_sha256

    kinds = {type(p).__name__ for p in fabricate_task.cache_policy.policies}
    assert kinds == {"Inputs", "TaskSource", "CodeVersion"}
    sha = robot_sha256(robot_dir / "robot.urdf")
    assert sha == robot_sha256(robot_dir / "robot.urdf") and len(sha) == 64
    copy = shutil.copytree(robot_dir, tmp_path / "copy")
    assert robot_sha256(copy / "robot.urdf") == sha  # content, not path
    trimesh.creation.box((0.01, 0.01, 0.01)).export(copy / "meshes" / "step0" / "FL_lower.stl")
    assert robot_sha256(copy / "robot.urdf") != sha


@pytest.mark.integration  # a Prefect API server (the shared session harness)
def test_fabricate_task_in_a_flow_runs_once_then_from_the_cache(prefect_harness, robot_dir, tmp_path):
    from prefect import flow

    from tasks.fabrication import fabricate_task, robot_sha256

    urdf = str(robot_dir / "robot.urdf")
    fab = FabricationConfig(render=False)

    @flow(name="fabricate-test")
    def pack_twice() -> list:
        sha = robot_sha256(urdf)
        first = fabricate_task(urdf, sha, GEO, fab, str(tmp_path / "t"), return_state=True)
        again = fabricate_task(urdf, sha, GEO, fab, str(tmp_path / "t"), return_state=True)
        return [first, again]

    first, again = pack_twice()
    assert first.is_completed() and first.name != "Cached"
    assert again.name == "Cached"
    s = again.result()
    assert s["urdf_sha256"] == robot_sha256(urdf) and s["code_version"] and len(s["parts"]) == len(LINKS)
    assert (tmp_path / "t" / "fabrication.json").is_file()
