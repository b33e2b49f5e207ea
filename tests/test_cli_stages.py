"""CLI commands of the later stages: robot, train (robot / genome / --dmc), run, bench."""

from __future__ import annotations

import json

import pytest
import torch

from t2r.geometry.creatures import sprawled

from test_cli_basics import t2r

TINY_PPO = ["--set", "ppo.total_frames=1024", "--set", "sim.n_envs=8", "--set", "ppo.steps_per_env=16",
            "--set", "ppo.hidden=[32, 32]", "--set", "sim.episode_s=2.0"]


def last_json(proc) -> dict:
    """The summary of a ``--json`` run: stdout must be that one JSON document and nothing else
    (library log lines belong on stderr; torchrl writes INFO lines to stdout unless told not to)."""
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


@pytest.fixture(scope="module")
def robot_dir(tmp_path_factory):
    root = tmp_path_factory.mktemp("robot")
    mesh = root / "creature.stl"
    sprawled().export(mesh)
    proc = t2r("robot", str(mesh), "--out", str(root / "out"), "--variants", "3", "--no-pictures", "--json")
    summary = last_json(proc)
    assert {"urdf", "variants", "strategy", "volume_cm3", "total_mass_kg", "seconds"} <= set(summary)
    assert len(summary["variants"]) == 3 and abs(summary["volume_cm3"] - 6300) < 63
    return root / "out"


def test_robot_bad_mesh_exit_2(tmp_path):
    proc = t2r("robot", str(tmp_path / "nope.stl"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "nope.stl" in proc.stderr and "Traceback" not in proc.stderr


def test_train_robot_outputs(robot_dir, tmp_path):
    out = tmp_path / "train"
    summary = last_json(t2r("train", str(robot_dir), "--out", str(out), *TINY_PPO,
                            "--set", "ppo.keep_best=val_mean_return", "--json"))
    assert summary["frames"] >= 1024 and summary["frames_per_s"] > 0 and summary["wall_s"] > 0
    ev = summary["eval"]
    # the kept policy is reported on held-out test episodes, not on the validation episodes that chose it
    kept = summary["kept"]
    assert kept["held_out_test"] and kept["metric"] == "val_mean_return"
    assert {"mean_return", "distance_m", "lateral_m", "val_mean_return"} <= set(kept["validation"])
    assert ev["val_mean_return"] != kept["validation"]["val_mean_return"]
    for key in ("mean_return", "distance_m", "lateral_m", "vel_error_mps", "vel_tracking", "mean_joint_power_w",
                "cost_of_transport", "falls", "gait_hz", "contact_fraction", "speed_limit_frac"):
        assert key in ev, key
    assert len(ev["contact_fraction"]) == 4
    policy = torch.load(out / "policy.pt", weights_only=True)
    assert any("loc" in k or "mean" in k for k in policy["actor"]) or policy["actor"]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["curve"] and (out / "reward_curve.png").stat().st_size > 5000
    assert json.loads((out / "config.json").read_text())["ppo"]["total_frames"] == 1024
    # no gait prior: the network alone acts; the baselines play the same test episodes
    assert summary["action_source"] == "policy"
    assert set(summary["baselines"]) == {"zero_action", "random_action"}
    for row in (ev, *summary["baselines"].values()):
        assert {"distance_m", "lateral_m", "vel_error_mps", "reachable_vel_error_mps", "falls"} <= set(row)
    assert summary["baselines"]["zero_action"]["distance_m"] != summary["baselines"]["random_action"]["distance_m"]
    assert len(metrics["test"]["reachable"]) == 45
    # CleanRL's per-iteration diagnostics
    row = metrics["curve"][-1]
    for key in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction", "explained_variance"):
        assert isinstance(row[key], float), key
    assert 0.0 <= row["clip_fraction"] <= 1.0


def test_train_genome_json(robot_dir, tmp_path):
    genome = {"body": "creature", "upper": {"source": "creature", "length_step": 2, "axis": "z"},
              "lower": {"source": "creature", "length_step": 2, "axis": "x"}}
    gfile = tmp_path / "g.json"
    gfile.write_text(json.dumps(genome))
    summary = last_json(t2r("train", str(gfile), "--bank", str(robot_dir / "partbank"), "--out",
                            str(tmp_path / "t"), *TINY_PPO, "--json"))
    assert summary["robot"].endswith("robot.urdf") and "robots" in summary["robot"]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**genome, "body": "unknown"}))
    proc = t2r("train", str(bad), "--bank", str(robot_dir / "partbank"), "--out", str(tmp_path / "t2"), *TINY_PPO)
    assert proc.returncode == 2 and "unknown" in proc.stderr


def test_train_dmc(tmp_path):
    summary = last_json(t2r("train", "--dmc", "pendulum-swingup", "--frames", "1000", "--out", str(tmp_path / "d"),
                            "--set", "ppo.hidden=[32, 32]", "--set", "ppo.steps_per_env=250", "--json"))
    assert summary["dmc"] == "pendulum-swingup" and summary["frames"] >= 1000
    assert summary["n_envs"] == 16 and summary["frame_skip"] == 1  # the --dmc preset batches the envs
    assert summary["stepper"] == "EnvPoolDMControlEnv" and summary["control_steps"] == summary["frames"]
    assert summary["eval_curve"][-1]["return"] == summary["eval"]["mean_return"]
    assert summary["eval"]["distance_m"] is None and summary["eval"]["mean_return"] is not None
    proc = t2r("train", "--dmc", "nosuch-task", "--frames", "10", "--out", str(tmp_path / "e"))
    assert proc.returncode == 2 and "nosuch" in proc.stderr


def test_bench_learn_suite_reports_cleanrls_figure():
    out = last_json(t2r("bench", "learn", "--suite", "cartpole-swingup", "--suite-frames", "2048", "--no-robot-bench",
                        "--set", "ppo.hidden=[16]", "--set", "ppo.epochs=1", "--json"))
    suite = out["suite"]
    assert "trained" not in out and suite["dmc"] == "cartpole-swingup" and suite["control_steps"] >= 2048
    assert suite["reference"]["return"] == 640.86 and suite["reference"]["control_steps"] == 1_000_000
    assert suite["frames_per_s"] > 0 and suite["eval_curve"]


def test_run_until_sim(tmp_path):
    """``t2r run`` runs the pipeline flow (ephemeral Prefect, SQLite MLflow in the workdir); --json
    prints only its summary."""
    out = tmp_path / "run"
    summary = last_json(t2r("run", "frog", "-p", "smoke", "--workdir", str(out), "--until", "sim", "--json"))
    assert summary["stages_run"] == ["mesh", "robot", "sim"]
    sim = summary["stages"]["sim"]
    assert sim["finite"] and not sim["fell"] and sim["base_height_m"] > 0.02
    for key in ("workdir", "tracking_uri", "experiment", "parent_run_id", "best_robot", "tasks_computed",
                "tasks_cached", "wall_s"):
        assert key in summary, key
    assert summary["workdir"] == str(out.resolve()) and summary["tasks_computed"] == 3 and summary["tasks_cached"] == 0
    assert summary["tracking_uri"] == f"sqlite:///{out.resolve()}/mlflow.db" and summary["parent_run_id"]
    robot = out / "robots" / "frog"
    assert summary["best_robot"] == str(robot / "robot" / "robot.urdf")
    for f in ("config.json", "run.json", "mlflow.db"):
        assert (out / f).exists(), f
    for f in ("sim.json", "mesh/report.json", "mesh/contact_sheet.png", "robot/robot.urdf", "robot/partbank"):
        assert (robot / f).exists(), f
    assert json.loads((out / "config.json").read_text())["preset"] == ["smoke"]
    assert json.loads((out / "run.json").read_text())["tasks_computed"] == 3


def test_terrain_picture(tmp_path):
    png = tmp_path / "arena.png"
    summary = last_json(t2r("terrain", "--out", str(png), "--set", "terrain.levels=3", "--set", "terrain.cols=5",
                            "--json"))
    assert summary["levels"] == 3 and summary["boxes"] > 0 and png.stat().st_size > 10_000
    proc = t2r("terrain", "--out", str(png), "--mode", "sketch")
    assert proc.returncode == 2 and "--mode" in proc.stderr


def test_bench_learn_plumbing(peer_frog_urdf):
    summary = last_json(t2r("bench", "learn", "--robot", str(peer_frog_urdf), "--frames", "1024", "--eval-every", "512",
                            "--no-grid", "--set", "sim.n_envs=8", "--set", "ppo.steps_per_env=16",
                            "--set", "sim.episode_s=1", "--set", "sim.gait_prior.population=4",
                            "--set", "sim.gait_prior.rounds=1", "--set", "sim.gait_prior.episode_s=0.4",
                            "--set", "sim.gait_prior.warmup_s=0.1", "--set", "sim.gait_prior.validate_s=0.4",
                            "--preset", "quick", "--preset", "library",
                            "--set", "evaluation.baselines=[zero_action, open_loop, open_loop_search]",
                            "--set", "evaluation.validation_grid=reachable", "--json"))
    assert summary["preset"] == ["quick", "library"]
    # the quick preset trains on a gait prior: its open-loop baseline (here the measured gait library on its
    # lattice) is reported beside zero, and the searched patterns alone beside it
    assert "gain" in summary["gait_prior"]["meta"]["steering"]
    lib = summary["gait_prior"]["meta"]["library"]
    assert summary["gait_prior"]["blend"] == "library" and lib["entries"] > 0 and lib["candidates"] >= lib["entries"]
    assert "library" not in summary["gait_prior"]  # the entries stay in gait_prior.json, out of the summary
    assert len(summary["gait_prior"]["lattice"]) == 3 and summary["sim"]["cmd_yaw_rate_fraction"] == 0.5
    # the evaluation section is the one t2r train uses: its baselines and validation grid
    assert summary["evaluation"]["validation_grid"] == "reachable"
    assert set(summary["baselines"]) == {"zero_action", "open_loop", "open_loop_search"}
    assert set(summary["gait_prior"]["speeds"]) == {"x+", "x-", "y+", "y-", "yaw+", "yaw-"}
    assert summary["throughput"]["env_only_frames_per_s"] > 0 and 0 < summary["throughput"]["ratio"]
    assert summary["curve"] and "distance_m" in summary["trained"]
    # the library preset's actor is the gait + feedback network, cloned on collected + command-augmented rows
    assert summary["ppo"]["phase_harmonics"] == 2
    assert summary["init"]["clone"]["samples"] == 2 * (1 + 2) * 250 * 8  # 2 DAgger rounds, 250 steps, 8 envs
