"""The PPO evaluator on a real part bank (one crafted design, built cheaply), with the trainer
replaced by a stub: URDF assembly into the work folder, banks spread over folders, the summary →
Evaluation mapping, every exception a failure, the continuation of a lower rung's checkpoint; and a
mutation reaching all four legs."""

from __future__ import annotations

import json
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from t2r.config import GeometryConfig, load_config
from t2r.evolution.banks import BankSet
from t2r.evolution.operators import OperatorContext, mutate
from t2r.evolution.ppo_evaluator import N_JOINTS, PPOEvaluator, summary_to_evaluation
from t2r.robot.genome import LimbGene, RobotGenome

FAST = {"coacd_max_hulls": 1, "coacd_resolution": 100, "coacd_max_input_faces": 300, "visual_max_faces": 300,
        "remesh_resolution": 48}


@pytest.fixture(scope="module")
def banks(tmp_path_factory) -> tuple[Path, Path]:
    """Bank A holds the crafted 'sprawl' design; bank B the same parts as design 'twin'."""
    from t2r.geometry.creatures import sprawled
    from t2r.geometry.pipeline import build_robot

    root = tmp_path_factory.mktemp("ppo-banks")
    build_robot(sprawled(), GeometryConfig(**FAST), root / "sprawl", variants=0, source="sprawl", render=False)
    a = root / "sprawl" / "partbank"
    b = root / "b"
    shutil.copytree(a / "parts", b / "parts")
    (b / "designs").mkdir()
    shutil.copy(a / "designs" / "sprawl.json", b / "designs" / "twin.json")
    return a, b


def fake_summary(out_dir: Path, frames: int, write: bool = True) -> dict:
    if write:
        out_dir.mkdir(parents=True, exist_ok=True)
        (out_dir / "policy.pt").write_bytes(b"stub")
    return {"frames": frames, "frames_per_s": 1000.0, "policy": str(out_dir / "policy.pt"),
            "eval": {"mean_return": 14.5, "vel_tracking": 0.42, "mean_joint_power_w": 16.416, "gait_hz": 1.8,
                     "speed_limit_frac": 0.0, "falls": 0, "distance_m": 3.1, "grid": [{"big": "rows"}],
                     "contact_fraction": [0.5, 0.5, 0.4, 0.6]},
            "kept": {"frames": frames // 2, "stopped_early": True},
            "baselines": {"zero_action": {"mean_return": 11.0, "vel_tracking": 0.7}, "random_action": None}}


def test_summary_mapping(tmp_path):
    cfg = load_config()
    ev = summary_to_evaluation("h", fake_summary(tmp_path / "none", 100, write=False), cfg, urdf=None, wall_s=1.0)
    assert ev.ok and ev.episode_return == 14.5 and ev.velocity_term == 0.42
    assert ev.energy_term == pytest.approx(-16.416 / (cfg.sim.effort * cfg.sim.velocity * N_JOINTS))
    assert ev.metrics["gait_hz"] == 1.8 and "grid" not in ev.metrics and ev.metrics["kept_frames"] == 50
    assert ev.policy is None  # the policy file does not exist
    assert ev.metrics["baseline_zero_action_mean_return"] == 11.0 and ev.metrics["baseline_zero_action_vel_tracking"] == 0.7
    bare = summary_to_evaluation("h", {"eval": {"mean_return": 3.0}}, cfg, urdf=None, wall_s=0.0)
    assert bare.ok and bare.velocity_term == 0.0 and bare.metrics["energy_term_missing"]
    none = summary_to_evaluation("h", {"eval": {"mean_return": None}}, cfg, urdf=None, wall_s=0.0)
    assert none.failure == "training summary has no test mean_return"
    # with the reachable grid: 1 − error / a motionless robot's error (standing = 0, perfect = 1)
    s = fake_summary(tmp_path / "none", 100, write=False)
    s["eval"]["reachable_vel_error_mps"] = 0.063
    reach = summary_to_evaluation("h", s, cfg, urdf=None, wall_s=0.0)
    assert reach.velocity_term == pytest.approx(1 - 0.063 / 0.2519, abs=1e-3)
    assert reach.metrics["velocity_term_source"] == "reachable_grid_vs_standing"
    s["baselines"]["zero_action"]["reachable_vel_error_mps"] = 0.2  # a played baseline's drift does not move it
    assert summary_to_evaluation("h", s, cfg, urdf=None, wall_s=0.0).velocity_term == reach.velocity_term
    s["eval"]["reachable_vel_error_mps"] = 0.3  # worse than standing still
    assert summary_to_evaluation("h", s, cfg, urdf=None, wall_s=0.0).velocity_term == 0.0


def test_ppo_evaluator_assembles_trains_and_maps(banks, tmp_path, monkeypatch):
    from t2r.rl import runner

    seen = {}

    def train_robot(robot, cfg, out_dir, progress=None, bank=None, init_policy=None):
        seen["robot"], seen["frames"], seen["init_policy"] = Path(robot), cfg.ppo.total_frames, init_policy
        assert Path(robot).exists()
        return fake_summary(Path(out_dir), cfg.ppo.total_frames)

    monkeypatch.setattr(runner, "train_robot", train_robot)
    a, b = banks
    cfg = load_config(overrides=["evolution.inner_frames=5000"])
    g = RobotGenome(body="sprawl", upper=LimbGene(source="twin", length_step=0, axis="z"),
                    lower=LimbGene(source="sprawl", length_step=3, axis="x"))  # designs in two banks
    ev = PPOEvaluator()(g, [a, b], cfg, tmp_path / "work", init_policy=tmp_path / "parent.pt")
    assert ev.ok, ev.failure
    assert seen["frames"] == 5000 and ev.frames == 5000
    assert Path(ev.urdf) == tmp_path / "work" / "robot" / "robot.urdf" and seen["robot"] == Path(ev.urdf)
    assert json.loads((tmp_path / "work" / "robot" / "genome.json").read_text()) == g.model_dump(mode="json")
    assert (tmp_path / "work" / "bank" / "designs" / "twin.json").exists()  # the spread designs, gathered
    assert seen["init_policy"] == tmp_path / "parent.pt" and ev.metrics["init_policy_used"] is True
    assert ev.metrics["resumed_from_checkpoint"] is False  # no checkpoint in the work dir: trained from scratch
    assert Path(ev.policy).exists()
    short = PPOEvaluator()(g, [a, b], cfg, tmp_path / "work", budget_frames=1250)
    assert seen["frames"] == 1250 and short.frames == 1250 and seen["init_policy"] is None


def test_a_survivor_of_a_lower_rung_continues_from_its_checkpoint(banks, tmp_path, monkeypatch):
    """Successive halving: the genome's work dir holds the checkpoint of its 25 % rung, so the full budget
    continues it (resume_from) instead of training from scratch; a checkpoint that does not fit retrains."""
    from t2r.errors import InputError
    from t2r.rl import runner

    calls = []

    def train_robot(robot, cfg, out_dir, progress=None, bank=None, init_policy=None, resume_from=None):
        out = Path(out_dir)
        calls.append({"frames": cfg.ppo.total_frames, "resume_from": resume_from, "init_policy": init_policy})
        if resume_from is not None and cfg.ppo.gamma != 0.99:
            raise InputError(f"{resume_from}: the checkpoint was trained with another PPO config")
        summary = fake_summary(out, cfg.ppo.total_frames)
        (out / "checkpoint.pt").write_bytes(b"stub")  # what the real train_robot leaves behind
        (out / "config.json").write_text(json.dumps(cfg.model_dump(mode="json")))
        (out / "metrics.json").write_text(json.dumps({**summary, "init": {"inherited_from": str(init_policy)}
                                                      if init_policy else None}))
        return summary

    monkeypatch.setattr(runner, "train_robot", train_robot)
    a, _ = banks
    g = RobotGenome.uniform("sprawl", 2, "y")
    cfg = load_config(overrides=["evolution.inner_frames=4000"])
    work = tmp_path / "w"
    parent = tmp_path / "parent.pt"
    low = PPOEvaluator()(g, [a], cfg, work, budget_frames=1000, init_policy=parent)
    assert low.ok and low.metrics["resumed_from_checkpoint"] is False and calls[-1]["resume_from"] is None
    assert calls[-1]["init_policy"] == parent
    full = PPOEvaluator()(g, [a], cfg, work, init_policy=parent)
    assert full.ok and full.frames == 4000 and full.metrics["resumed_from_checkpoint"] is True
    assert calls[-1] == {"frames": 4000, "resume_from": work / "train", "init_policy": None}
    assert full.metrics["resumed_from_frames"] == 1000 and full.metrics["init_policy_used"] is True
    # the work dir now holds the full budget: a re-evaluation (cache lost) does not continue it
    again = PPOEvaluator()(g, [a], cfg, work)
    assert again.metrics["resumed_from_checkpoint"] is False and calls[-1]["resume_from"] is None
    # a checkpoint that does not fit the config: train from scratch, say why
    PPOEvaluator()(g, [a], cfg, tmp_path / "w2", budget_frames=1000)
    other = load_config(overrides=["evolution.inner_frames=4000", "ppo.gamma=0.9"])
    ev = PPOEvaluator()(g, [a], other, tmp_path / "w2")
    assert ev.ok and ev.metrics["resumed_from_checkpoint"] is False
    assert "another PPO config" in ev.metrics["resume_error"]
    assert [c["resume_from"] is not None for c in calls[-2:]] == [True, False]


def test_ppo_evaluator_turns_every_error_into_a_failure(banks, tmp_path, monkeypatch):
    from t2r.rl import runner

    def broken(*args, **kwargs):
        raise FloatingPointError("physics went to NaN")

    monkeypatch.setattr(runner, "train_robot", broken)
    a, _ = banks
    ev = PPOEvaluator()(RobotGenome.uniform("sprawl"), [a], load_config(), tmp_path / "w")
    assert ev.failure == "FloatingPointError: physics went to NaN" and not ev.ok
    missing = PPOEvaluator()(RobotGenome.uniform("ghost"), [a], load_config(), tmp_path / "w2")
    assert "design 'ghost' is not in the banks" in missing.failure


def _axes(urdf: Path) -> dict[str, np.ndarray]:
    root = ET.parse(urdf).getroot()
    return {j.get("name"): np.array([float(v) for v in j.find("axis").get("xyz").split()])
            for j in root.findall("joint")}


def test_a_joint_axis_mutation_turns_all_four_legs_of_that_level(banks):
    from t2r.robot.assembly import assemble_urdf

    a, _ = banks
    parent = RobotGenome.uniform("sprawl", 0, "y")
    rng = np.random.default_rng(3)
    ctx = OperatorContext(designs=("sprawl",))
    child, _ = mutate(parent, rng, ctx, {"joint_axis": 1.0})
    level = "upper" if child.upper != parent.upper else "lower"
    kind = "shoulder" if level == "upper" else "knee"
    before, after = _axes(assemble_urdf(parent, a)), _axes(assemble_urdf(child, a))
    turned = {n for n in before if not np.allclose(before[n], after[n])}
    assert turned == {n for n in before if n.endswith(kind)} and len(turned) == 4
    assert BankSet.load([a]).problems(child) == []


def test_weight_inheritance_is_passed_and_falls_back_to_scratch(banks, tmp_path, monkeypatch):
    from t2r.errors import InputError
    from t2r.rl import runner

    calls = []

    def train_robot(robot, cfg, out_dir, progress=None, bank=None, init_policy=None):
        calls.append(init_policy)
        if init_policy is not None and "misfit" in str(init_policy):
            raise InputError(f"{init_policy}: its networks do not fit this robot's")
        return fake_summary(Path(out_dir), cfg.ppo.total_frames)

    monkeypatch.setattr(runner, "train_robot", train_robot)
    a, _ = banks
    g = RobotGenome.uniform("sprawl", 1, "x")
    ev = PPOEvaluator()(g, [a], load_config(), tmp_path / "w1", init_policy=tmp_path / "parent.pt")
    assert ev.ok and ev.metrics["init_policy_used"] is True and calls == [tmp_path / "parent.pt"]
    calls.clear()
    ev = PPOEvaluator()(g, [a], load_config(), tmp_path / "w2", init_policy=tmp_path / "misfit.pt")
    assert ev.ok and ev.metrics["init_policy_used"] is False and "do not fit" in ev.metrics["init_policy_error"]
    assert calls == [tmp_path / "misfit.pt", None]


@pytest.mark.slow
def test_real_ppo_evolution_with_weight_inheritance(banks, tmp_path, request):
    """Two real (tiny) PPO evaluations through the loop: a parent and a child that inherits its policy.

    About a minute on 2 shared cores: it runs with ``-m slow`` (or T2R_SLOW_TESTS=1) only, so that
    ``pytest tests/test_evolution*.py`` stays fast.
    """
    import os

    if (request.config.getoption("markexpr") or "").strip() != "slow" and not os.environ.get("T2R_SLOW_TESTS"):
        pytest.skip("a real PPO run (~1 min): run with -m slow or T2R_SLOW_TESTS=1")
    import torch

    from t2r.evolution.loop import load_generations, run_evolution

    torch.set_num_threads(1)
    a, _ = banks
    cfg = load_config(["smoke"], overrides=[
        "evolution.generations=1", "evolution.initial_population=1", "evolution.top_k=1", "evolution.children=1",
        "evolution.mutation={joint_axis: 1.0}", "evolution.mutation_fraction=1.0", "evolution.inner_frames=512",
        "evolution.inherit_weights=true", "evolution.workers=1", "sim.episode_s=1.0", "ppo.threads=1"])
    s = run_evolution([a], cfg, tmp_path / "out", PPOEvaluator(), cache=tmp_path / "cache", plots=False)
    st = load_generations(tmp_path / "out")[1]
    reasons = {h: r["reason"] for h, r in st["evaluations"].items() if r["reason"]}
    assert s["evaluated"] == 2 and not reasons, reasons
    child = st["children"][0]["hash"]
    from t2r.evolution.archive import Archive

    ev = Archive(tmp_path / "cache").get(st["evaluations"][child]["key"])
    assert ev.ok and ev.metrics["init_policy_used"] is True and Path(ev.policy).exists()
    assert Path(s["best"]["urdf"]).exists() and Path(s["best"]["policy"]).exists()
