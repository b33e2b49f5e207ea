"""BENCHMARKS.md is written from the benchmarks' own JSON outputs."""

from __future__ import annotations

import json

from t2r.util.bench_table import write_benchmarks_md


def test_rows_from_saved_bench_json(tmp_path):
    res = tmp_path / "bench"
    res.mkdir()
    servo = {"robot": "x/frog.urdf", "subject": "peer frog", "amplitude_ratio_2hz": 0.87,
             "amplitude_ratio": {"0.5": 0.97, "2": 0.87}, "rise_time_s": 0.145, "max_speed_rad_s": 4.45,
             "max_torque_nm": 3.8, "servo": {"kp": 21.1, "kd": 0.3, "armature": 0.01},
             "limits": {"speed_rad_s": 5.4, "effort_nm": 3.8}}
    (res / "servo.json").write_text(json.dumps(servo))
    learn = {"robot": "r.urdf", "action_source": "policy", "ppo": {"seed": 2}, "budget_wall_s": 500.0,
             "throughput": {"ratio": 0.6},
             "trained": {"distance_m": 6.9, "lateral_m": 1.5, "falls": 0, "reachable_vel_error_mps": 0.22,
                         "foot_slip_mps": 0.35},
             "baselines": {"zero_action": {"distance_m": 0.0}, "random_action": {"distance_m": 0.1},
                           "open_loop": {"distance_m": 6.97, "lateral_m": 1.2, "reachable_vel_error_mps": 0.17}}}
    (res / "learn.json").write_text(json.dumps(learn))
    library = {**learn, "gait_prior": {"blend": "library"},
               "baselines": {**learn["baselines"], "open_loop_search": {"distance_m": 9.0, "lateral_m": 0.8,
                                                                        "reachable_vel_error_mps": 0.19}}}
    (res / "learn_library.json").write_text(json.dumps(library))
    lattice = {**library, "gait_prior": {"blend": "library", "lattice": [[-0.3, 0.3], [-0.1, 0.1], [-0.5, 0.5]]}}
    (res / "learn_lattice.json").write_text(json.dumps(lattice))
    curriculum = {"robot": "x/frog.urdf", "frames": 1001472, "wall_s": 505.0,
                  "eval": {"distance_m": 7.31, "falls": 0},
                  "terrain": {"mean_level": 0.2, "by_type": {"smooth_slope": 1.3, "stairs_up": 0.0}, "eval_level": 3,
                              "eval": {"smooth_slope": {"distance_m": 3.28, "falls": 3},
                                       "stairs_up": {"distance_m": 0.37, "falls": 8}}}}
    (res / "curriculum.json").write_text(json.dumps(curriculum))
    (res / "other.json").write_text(json.dumps({"something": 1}))
    (res / "broken.json").write_text("{")
    out = tmp_path / "BENCHMARKS.md"
    summary = write_benchmarks_md(res, out, "test box")
    assert summary["rows"] == 5 and sorted(summary["skipped"]) == ["broken.json", "other.json"]
    text = out.read_text()
    assert "2 Hz 0.87" in text and "peer frog" in text and "test box" in text
    assert "r seed 2" in text and "6.90 m forward" in text and "open loop 6.97 m" in text
    assert "library lattice open loop 6.97 m" in text
    assert "library open loop 6.97 m" in text and "searched patterns alone 9.00 m" in text
    assert "mean level 0.20 at the end (smooth_slope 1.3, stairs_up 0.0)" in text and "stairs_up 0.4 m/8 falls" in text
