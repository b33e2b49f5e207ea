"""The PPO update object's diagnostics and the typed train state's checkpoint round trip."""

from __future__ import annotations

import copy
import math
import sys
from pathlib import Path

import pytest
import torch
from torchrl.collectors import Collector

from t2r.config import PPOConfig
from t2r.rl.networks import make_actor_critic
from t2r.rl.state import BestPolicy, FinalEval, TrainState
from t2r.rl.update import PPOUpdate, UpdateStats, adapt_lr, make_advantage

sys.path.insert(0, str(Path(__file__).parent))
from point_mass_env import PointMassEnv  # noqa: E402

torch.set_num_threads(1)

TINY = dict(hidden=[32, 32], steps_per_env=20, epochs=2, minibatches=2, lr=3e-3)


def _batch(seed: int = 0, n: int = 8, steps: int = 20):
    """Fresh networks and one collected batch (n envs × steps) of the point mass."""
    torch.manual_seed(seed)
    env = PointMassEnv(n)
    env.set_seed(seed)
    ac = make_actor_critic(4, env.action_spec, hidden=[32, 32])
    coll = Collector(env, ac.actor, frames_per_batch=n * steps, total_frames=n * steps,
                     auto_register_policy_transforms=False)
    data = next(iter(coll))
    coll.shutdown()
    return ac, data


def _flat(module) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in module.state_dict().items()}


def test_update_returns_cleanrl_diagnostics():
    cfg = PPOConfig(**TINY)
    ac, data = _batch()
    learner = PPOUpdate(ac, cfg, data.numel())
    # the explained variance is the batch's, under the critic before the update
    ref = data.clone()
    make_advantage(copy.deepcopy(ac.critic), cfg)(ref)
    target, value = ref["value_target"], ref["state_value"]
    want_ev = 1.0 - float((target - value).var()) / float(target.var())
    before = _flat(ac.actor)
    stats = learner.update(data, iteration=1)
    assert isinstance(stats, UpdateStats)
    assert set(stats.as_dict()) == {"policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction",
                                    "explained_variance", "lr", "kl", "lag_kl"}
    assert stats.lag_kl == 0.0  # the batch came from the actor it trains (the behaviour's loc and scale)
    assert stats.explained_variance == pytest.approx(want_ev, rel=1e-5)
    assert all(math.isfinite(v) for v in stats.as_dict().values())
    assert stats.value_loss > 0 and 0.0 <= stats.clip_fraction <= 1.0 and stats.kl >= 0.0
    # adaptive lr: the rule's steps, never outside [lr_min, lr_max]; the optimizer follows it
    assert cfg.lr_min <= stats.lr <= cfg.lr_max and stats.lr == learner.lr
    assert learner.optimizer.param_groups[0]["lr"] == stats.lr
    assert not all(torch.equal(before[k], v) for k, v in ac.actor.state_dict().items())


def test_a_tiny_step_clips_nothing_and_a_huge_one_clips():
    fixed = dict(TINY, lr_schedule="fixed", epochs=1, minibatches=1)
    ac, data = _batch(1)
    small = PPOUpdate(ac, PPOConfig(**{**fixed, "lr": 1e-9}), data.numel()).update(data.clone(), iteration=1)
    assert small.clip_fraction == 0.0 and abs(small.approx_kl) < 1e-6 and math.isnan(small.kl)
    assert small.lr == 1e-9  # a fixed lr stays
    ac, data = _batch(1)
    big = PPOUpdate(ac, PPOConfig(**{**fixed, "lr": 1.0, "epochs": 3}), data.numel()).update(data, iteration=1)
    assert big.clip_fraction > 0.1


def test_critic_warmup_steps_only_the_critic_and_rests_the_lr_rule():
    cfg = PPOConfig(critic_warmup_iters=1, **TINY)
    ac, data = _batch(2)
    learner = PPOUpdate(ac, cfg, data.numel())
    actor0, critic0 = _flat(ac.actor), _flat(ac.critic)
    assert not learner.actor_trains(1) and learner.actor_trains(2)
    stats = learner.update(data, iteration=1)
    assert all(torch.equal(actor0[k], v) for k, v in ac.actor.state_dict().items())
    assert not all(torch.equal(critic0[k], v) for k, v in ac.critic.state_dict().items())
    assert math.isnan(stats.kl) and stats.lr == cfg.lr  # no KL rule while the actor rests
    assert math.isfinite(stats.policy_loss)  # still measured


def test_update_state_round_trip(tmp_path):
    cfg = PPOConfig(critic_lr=1e-3, **TINY)
    ac, data = _batch(3)
    learner = PPOUpdate(ac, cfg, data.numel())
    learner.update(data, iteration=1)
    torch.save(learner.state_dict(), tmp_path / "u.pt")
    other = PPOUpdate(make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[32, 32]), cfg, data.numel())
    other.load_state_dict(torch.load(tmp_path / "u.pt", weights_only=True))
    assert other.lr == learner.lr
    assert {g["name"]: g["lr"] for g in other.optimizer.param_groups} == {"actor": learner.lr, "critic": 1e-3}
    a, b = learner.optimizer.state_dict()["state"], other.optimizer.state_dict()["state"]
    assert a.keys() == b.keys() and all(torch.equal(a[k]["exp_avg"], b[k]["exp_avg"]) for k in a)
    assert adapt_lr(learner.lr, float("nan"), cfg) == learner.lr


def test_train_state_round_trip_weights_only(tmp_path):
    st = TrainState.fresh(3e-4, 4)
    st.frames, st.iteration, st.wall_s, st.since_best, st.lr = 640, 2, 1.5, 1, 2e-4
    st.running_return += torch.tensor([1.0, 2.0, 0.0, 0.5], dtype=torch.float64)
    st.curve = [{"frames": 320, "eval": None}, {"frames": 640, "eval": {"frames": 640, "score": 2.0}}]
    st.evals = [{"frames": 0, "score": 1.0}, {"frames": 640, "score": 2.0}]
    st.best = BestPolicy(2.0, st.evals[-1], {"w": torch.arange(3.0)})
    st.capture_rng()
    st.final_eval = FinalEval({"frames": 640, "score": 2.5}, st.rng)
    torch.save(st.to_dict(), tmp_path / "s.pt")
    back = TrainState.from_dict(torch.load(tmp_path / "s.pt", weights_only=True))
    assert (back.frames, back.iteration, back.wall_s, back.since_best, back.lr) == (640, 2, 1.5, 1, 2e-4)
    assert torch.equal(back.running_return, st.running_return) and back.running_return.dtype == torch.float64
    assert back.curve == st.curve and back.evals == st.evals and not back.stopped_early
    assert back.best.score == 2.0 and back.best.row == st.evals[-1]
    assert torch.equal(back.best.actor["w"], torch.arange(3.0))
    assert back.final_eval.row == {"frames": 640, "score": 2.5}
    assert torch.equal(back.rng["torch"], st.rng["torch"]) and back.rng["python"] == st.rng["python"]
    # a copy is independent of later evaluations
    snap = st.copy()
    st.evals.append({"frames": 960})
    st.curve[-1]["eval"] = "changed"
    assert len(snap.evals) == 2 and snap.curve[-1]["eval"] == {"frames": 640, "score": 2.0}


def test_train_state_reads_a_checkpoint_without_the_newer_entries():
    old = {"frames": 320, "iteration": 1, "lr": 1e-3, "wall_s": 0.2, "curve": [], "evals": [],
           "running_return": torch.zeros(2, dtype=torch.float64), "rng": None}
    st = TrainState.from_dict(old)
    assert st.best is None and st.final_eval is None and st.since_best == 0 and not st.stopped_early
    assert "best_actor" not in st.to_dict() and "final_eval" not in st.to_dict()
