"""The upright strategy on upright-legged animals that are not our dog/horse: a cow with an udder
and a tail between/behind its legs (and one grazing, its head on the ground), touching legs, a
cartoon animal with stubby legs (lengthened), y-up inputs; refusals stay one line, exit 2."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest
from typer.testing import CliRunner

from t2r.config import GeometryConfig
from t2r.geometry import creatures, manifold_ops as mo
from t2r.geometry.columns import find_columns
from t2r.geometry.normalise import normalise_mesh
from t2r.geometry.pipeline import build_robot
from t2r.geometry.repair import repair_mesh
from t2r.geometry.slicing import SplitRefused, min_leg_height, split_legs
from t2r.geometry.urdf import settle

CFG = GeometryConfig(max_faces=8000)
ANIMALS = {
    "cow": (creatures.cow, False),
    "grazing_cow_y_up": (lambda: creatures.y_up(creatures.cow(low_head=True)), True),
    "knock_kneed": (creatures.knock_kneed, False),
    "stubby_y_up": (lambda: creatures.y_up(creatures.stubby()), True),
}


def _normalised(mesh):
    repaired, _ = repair_mesh(mesh, CFG)
    return normalise_mesh(repaired, CFG)[0]


@pytest.fixture(scope="module")
def robots(tmp_path_factory) -> dict[str, dict]:
    root = tmp_path_factory.mktemp("upright")
    return {
        name: build_robot(make(), CFG, root / name, variants=0, source=name, do_orient=orient)
        for name, (make, orient) in ANIMALS.items()
    }


@pytest.mark.parametrize("name", sorted(ANIMALS))
def test_upright_animal_becomes_standing_robot(robots, name):
    rep = robots[name]
    assert rep["strategy"] == "upright", rep["strategy_attempts"]
    root = ET.parse(rep["urdf"]).getroot()
    joints = root.findall("joint")
    assert len(root.findall("link")) == 9 and len(joints) == 8
    assert all(j.get("type") == "revolute" for j in joints)
    if shutil.which("check_urdf"):
        res = subprocess.run(["check_urdf", rep["urdf"]], capture_output=True, text=True, timeout=30)
        assert res.returncode == 0, res.stdout + res.stderr
    by = {j["name"]: j["origin_m"] for j in rep["joints"]}
    for leg in ("FL", "FR", "RL", "RR"):  # legs at their corners, knees below shoulders
        sh, kn = by[f"{leg}_shoulder"], by[f"{leg}_knee"]
        assert (sh[0] > 0) == leg.startswith("F") and (sh[1] > 0) == leg.endswith("L")
        assert kn[2] < sh[2] - CFG.clearance_m
    res = settle(rep["urdf"], rep["normalise"]["ground_z_m"])
    assert res["finite"] and res["up_z"] > 0.9 and res["base_z_m"] > 0.5 * res["start_z_m"], res
    assert res["max_joint_rad"] < 0.2, res


def test_upright_animals_stand_in_plain_simulators(robots):
    """The URDFs as they are: plain MuJoCo and PyBullet under the paper's gains (issue 18)."""
    from t2r.sim import plain_stand as plain  # pybullet is in the test extra: no skip

    for name, rep in robots.items():
        for res in (plain.stand_in_mujoco(rep["urdf"]), plain.stand_in_pybullet(rep["urdf"])):
            assert res.stands, (name, res)


def test_parts_between_the_legs_stay_with_the_body(robots):
    """The udder, tail and a head on the ground are not legs; touching legs are separated."""
    cow = robots["cow"]
    assert any("cut off with the shoulder clearance" in w for w in cow["warnings"])
    grazing = robots["grazing_cow_y_up"]
    assert any("ground-reaching part(s) that are not legs" in w for w in grazing["warnings"])
    knock = robots["knock_kneed"]
    assert any(w.startswith("touching legs separated") for w in knock["warnings"])
    for rep in (cow, grazing, knock):
        assert rep["leg_stretch"] == {"factor": 1.0, "added_m": 0.0}


def test_stubby_legs_are_lengthened_to_the_minimum(robots):
    rep = robots["stubby_y_up"]
    st = rep["leg_stretch"]
    need = min_leg_height(CFG)
    assert st["leg_height_m"] == pytest.approx(0.05, abs=0.01) and st["min_leg_height_m"] == pytest.approx(need)
    assert st["factor"] == pytest.approx(need / st["leg_height_m"], rel=1e-3) and st["factor"] > 1.5
    assert st["added_m"] == pytest.approx(need - st["leg_height_m"], abs=2e-4)
    assert rep["normalise"]["ground_z_m"] == pytest.approx(st["ground_z_m"])
    shoulder_z = rep["planes"][0]["value_m"]
    assert shoulder_z - st["ground_z_m"] == pytest.approx(need, abs=1e-3)
    assert any(w.startswith("legs lengthened") for w in rep["warnings"])


def test_columns_reject_ground_parts_off_the_corners():
    cols = find_columns(mo.to_manifold(_normalised(creatures.cow(low_head=True))), CFG.slice_step_m)
    assert cols.rejected_ground_parts >= 1  # the grazing head
    assert {n: (c[0] > 0, c[1] > 0) for n, c in cols.centres.items()} == {
        "FL": (True, True), "FR": (True, False), "RL": (False, True), "RR": (False, False)
    }


def test_legs_too_short_even_to_lengthen_are_refused_in_one_line(tmp_path):
    flat = creatures.stubby(leg_height=0.012, leg_radius=0.03)
    with pytest.raises(SplitRefused, match=r"^slicing: could not separate four legs.*upright: ") as exc:
        split_legs(_normalised(flat), CFG)
    assert "\n" not in str(exc.value)
    from t2r.cli import app

    path = tmp_path / "flat.stl"
    flat.export(path)
    res = CliRunner().invoke(app, ["robot", str(path), "--out", str(tmp_path / "r"), "--variants", "0", "--no-pictures"])
    assert res.exit_code == 2, res.output
    lines = [ln for ln in res.output.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("error: slicing:") and "Traceback" not in res.output
