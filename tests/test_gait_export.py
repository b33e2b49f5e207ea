"""Gait export: a policy played in simulation → a servo trajectory (CSV/JSON) that loads back exactly."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from t2r.errors import InputError
from t2r.fabrication.gait_export import UNITS_PER_RAD, GaitTrajectory, ServoMap, export_gait
from t2r.fabrication.servo_ids import servo_ids_by_name as servo_ids

sys.path.insert(0, str(Path(__file__).parent))
from box_robot import make_policy_run  # noqa: E402


@pytest.fixture(scope="module")
def policy_run(tmp_path_factory) -> Path:
    return make_policy_run(tmp_path_factory.mktemp("gaitrun"), seed=1)


def test_servo_units_mapping():
    assert UNITS_PER_RAD == pytest.approx(1000 / math.radians(240))
    m = ServoMap([1, -1], [0.0, 0.1])
    u = m.to_units(np.array([[0.0, 0.1], [1.2, 0.1 + 1.2], [9.0, -9.0]]))
    assert u.tolist() == [[500, 500], [786, 214], [1000, 1000]]  # centre, ±1.2 rad, clipped
    np.testing.assert_allclose(m.to_rad(m.to_units(np.array([0.5, -0.3]))), [0.5, -0.3], atol=0.5 / UNITS_PER_RAD)


def test_servo_ids_follow_the_urdf_joint_order(policy_run):
    """The print pack's rule (servo ID = 1 + the joint's index in the URDF), by joint name."""
    urdf = json.loads((policy_run.parent / "metrics.json").read_text())["robot"]
    assert servo_ids(["hip0", "knee0", "hip1"], urdf) == [1, 2, 3]  # the URDF lists hip0, knee0, hip1, …
    assert servo_ids(["robot/knee3", "hip0"], urdf) == [8, 1]  # any simulator order, prefixed names
    assert servo_ids(["hip0"], urdf, first=10) == [10]
    with pytest.raises(InputError, match="0–253"):
        servo_ids(["knee3"], urdf, first=250)
    with pytest.raises(InputError, match="not in the URDF"):
        servo_ids(["tail"], urdf)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_trajectory_round_trip(tmp_path, suffix):
    rng = np.random.default_rng(0)
    traj = GaitTrajectory(50.0, ["hip_fl", "knee_fl", "hip_fr"], rng.uniform(-1, 1, (40, 3)), [3, 1, 2],
                          [(-1.2, 1.2)] * 3, ServoMap([1, -1, 1], [0.0, 0.05, -0.1]), {"command": [0.1, 0, 0]})
    back = GaitTrajectory.load(traj.save(tmp_path / f"g{suffix}"))
    np.testing.assert_array_equal(back.positions_rad, traj.positions_rad)  # bit-exact radians
    assert back.servo_ids == [3, 1, 2] and back.joint_names == traj.joint_names and back.rate_hz == 50.0
    assert back.servo_map == traj.servo_map and back.meta == traj.meta
    np.testing.assert_array_equal(back.units(), traj.units())
    if suffix == ".csv":
        lines = (tmp_path / "g.csv").read_text().splitlines()
        assert lines[0].startswith("# {") and lines[1].split(",")[:3] == ["frame", "t_s", "hip_fl_rad"]
        assert lines[1].endswith("id3_pos,id1_pos,id2_pos") and lines[3].split(",")[1] == "0.0200"
        assert len(lines) == 2 + 40
    (tmp_path / "bad.csv").write_text("frame,t_s\n0,0\n")
    with pytest.raises(InputError, match="not a t2r gait trajectory"):
        GaitTrajectory.load(tmp_path / "bad.csv")
    with pytest.raises(InputError, match=r"\.csv or \.json"):
        traj.save(tmp_path / "g.txt")


def test_export_gait_records_servo_setpoints(policy_run, tmp_path):
    s = export_gait(policy_run, tmp_path / "gait.json", command="0.1,0,0", seconds=0.4)
    assert set(s) >= {"frames", "joints", "out"} and s["rate_hz"] == 50.0 and len(s["joints"]) == 8
    assert s["frames"] == 20 and not s["fell"]  # 0.4 s: the box robot does not fall
    traj = GaitTrajectory.load(s["out"])
    assert traj.frames == s["frames"] and traj.servo_ids == list(range(1, 9))
    assert traj.meta["command"] == [0.1, 0.0, 0.0]
    q = traj.positions_rad
    assert np.abs(q).max() <= 1.2 + 1e-9 and np.abs(np.diff(q, axis=0)).max() <= 5.4 * 0.02 + 1e-9
    assert np.ptp(q, axis=0).max() > 0.05  # the joints move
    data = json.loads(Path(s["out"]).read_text())
    assert data["positions_units"] == traj.units().tolist()


def test_cli_gait_json(policy_run, tmp_path):
    from typer.testing import CliRunner

    from t2r.cli import app

    out = tmp_path / "gait.csv"
    r = CliRunner().invoke(app, ["gait", str(policy_run), "--command", "0.1,0,0", "--seconds", "0.2", "--out", str(out),
                                 "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["frames"] == 10 and not s["fell"]
    assert Path(s["out"]) == out.resolve() and len(s["joints"]) == 8
    assert GaitTrajectory.load(out).frames == s["frames"]
    r = CliRunner().invoke(app, ["gait", str(policy_run), "--command", "fast", "--out", str(out)])
    assert r.exit_code == 2 and "three numbers" in r.stderr
