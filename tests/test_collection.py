"""Batch sources: the generator-driven collection copy of the actor, and PPO with the next batch
collected in a second thread (policy lag of one update, deterministic, resumable)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict

from t2r.config import PPOConfig
from t2r.rl.collection import GeneratorPolicy
from t2r.rl.networks import make_actor_critic
from t2r.rl.ppo import train
from t2r.rl.update import PPOUpdate

sys.path.insert(0, str(Path(__file__).parent))
from point_mass_env import PointMassEnv  # noqa: E402

torch.set_num_threads(1)

TINY = dict(hidden=[32, 32], steps_per_env=20, epochs=2, minibatches=2, lr=3e-3)


def _actor(init_log_std: float = -0.5):
    torch.manual_seed(0)
    return make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[16], init_log_std=init_log_std).actor


def _params(res) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in res.actor.state_dict().items()}


@torch.no_grad()
def test_generator_policy_samples_the_actors_distribution_from_its_own_generator():
    actor = _actor()
    obs = torch.randn(4000, 4)
    policy = GeneratorPolicy(actor, seed=3)
    td = policy(TensorDict({"observation": obs}, [4000]))
    assert set(actor.out_keys) <= set(td.keys())
    ref = actor(TensorDict({"observation": obs}, [4000]))
    assert torch.equal(td["loc"], ref["loc"]) and torch.equal(td["scale"], ref["scale"])
    # the stored log-probability is the actor's own of the stored action (what PPO's ratio divides by)
    assert torch.allclose(td[actor.log_prob_key], actor.get_dist(td).log_prob(td["action"]), atol=1e-5)
    space = actor.spec["action"].space  # the bounds of one env's action
    low, high = (torch.as_tensor(b).reshape(-1, b.shape[-1])[0] for b in (space.low, space.high))
    assert bool(((td["action"] >= low) & (td["action"] <= high)).all())
    # pushed back through tanh and the bounds, the actions are Normal(loc, scale): z-scores ~ N(0, 1)
    unit = (2 * (td["action"] - low) / (high - low) - 1).clamp(-1 + 1e-6, 1 - 1e-6)
    z = (torch.atanh(unit) - td["loc"]) / td["scale"]
    assert abs(float(z.mean())) < 0.05 and float(z.std()) == pytest.approx(1.0, abs=0.05)
    # its noise is its generator's, whatever torch's global generator does in between
    again = GeneratorPolicy(actor, seed=3)
    torch.manual_seed(123)
    torch.randn(10)
    assert torch.equal(again(TensorDict({"observation": obs}, [4000]))["action"], td["action"])
    other = GeneratorPolicy(actor, seed=4)(TensorDict({"observation": obs}, [4000]))["action"]
    assert not torch.equal(other, td["action"])


def test_generator_policy_copies_weights_only_when_told():
    actor = _actor()
    policy = GeneratorPolicy(actor, seed=0)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(1.0)
    obs = TensorDict({"observation": torch.randn(8, 4)}, [8])
    assert not torch.equal(policy(obs.clone())["loc"], actor(obs.clone())["loc"])
    policy.load_from(actor)
    assert torch.equal(policy(obs.clone())["loc"], actor(obs.clone())["loc"])


def test_async_collection_trains_each_batch_one_update_behind_the_learner(monkeypatch):
    """Batch k (k ≥ 2) is collected with the weights the learner had before update k − 1."""
    cfg = PPOConfig(total_frames=16 * 20 * 5, async_collection=True, **TINY)
    loaded, updated = [], []
    load_from, update = GeneratorPolicy.load_from, PPOUpdate.update

    def spy_load(self, actor):
        loaded.append({k: v.clone() for k, v in actor.state_dict().items()})
        load_from(self, actor)

    def spy_update(self, data, iteration):
        updated.append({k: v.clone() for k, v in self.ac.actor.state_dict().items()})
        return update(self, data, iteration)

    monkeypatch.setattr(GeneratorPolicy, "load_from", spy_load)
    monkeypatch.setattr(PPOUpdate, "update", spy_update)
    res = train(PointMassEnv(16), cfg, seed=2)
    assert res.iterations == 5 and len(updated) == 5
    # the first batch with the initial weights; then batch k + 1 starts before update k, with its weights
    # (the last iteration too: its batch is what a continuation trains on)
    assert len(loaded) == 6
    same = [all(torch.equal(a[n], b[n]) for n in a) for a, b in zip(loaded[1:], updated)]
    assert same == [True] * 5
    assert all(torch.equal(loaded[0][n], updated[0][n]) for n in loaded[0])
    moved = [not all(torch.equal(a[n], b[n]) for n in a) for a, b in zip(updated[:-1], updated[1:])]
    assert moved == [True] * 4  # the learner did move between updates, so the lag is real


def test_async_collection_is_deterministic_learns_and_differs_from_in_line():
    cfg = PPOConfig(total_frames=16 * 20 * 6, async_collection=True, **TINY)
    a, b = train(PointMassEnv(16), cfg, seed=1), train(PointMassEnv(16), cfg, seed=1)
    pa, pb = _params(a), _params(b)
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert [r["mean_reward"] for r in a.curve] == [r["mean_reward"] for r in b.curve]
    in_line = train(PointMassEnv(16), cfg.model_copy(update={"async_collection": False}), seed=1)
    line = _params(in_line)
    assert not all(torch.equal(pa[k], line[k]) for k in pa)
    # the curve's lag_kl: the behaviour policy's distance from the learner at the start of each update
    assert all(r["lag_kl"] == 0.0 for r in in_line.curve)
    assert a.curve[0]["lag_kl"] == 0.0  # the first batch: collected with the weights it trains
    assert all(r["lag_kl"] > 1e-4 for r in a.curve[1:])  # then one update behind


def test_async_collection_resume_equals_uninterrupted(tmp_path):
    every = 16 * 20 * 2
    cfg = PPOConfig(total_frames=16 * 20 * 6, async_collection=True, checkpoint_every_frames=16 * 20 * 3, **TINY)

    def eval_fn(actor, frames):
        with torch.no_grad():
            loc = actor(TensorDict({"observation": torch.ones(1, 4)}, [1]))["loc"]
        return {"loc0": float(loc[0, 0])}

    full = train(PointMassEnv(16), cfg, seed=1, eval_fn=eval_fn, eval_every=every)
    part = train(PointMassEnv(16), cfg, seed=1, eval_fn=eval_fn, eval_every=every,
                 checkpoint_dir=tmp_path, stop_after_frames=16 * 20 * 4)
    assert part.frames == 1280 and (tmp_path / "checkpoint.pt").is_file()
    resumed = train(PointMassEnv(16), cfg, seed=1, eval_fn=eval_fn, eval_every=every, resume_from=tmp_path)
    pf, pr = _params(full), _params(resumed)
    assert resumed.frames == full.frames == 1920 and resumed.iterations == 6
    assert all(torch.equal(pf[k], pr[k]) for k in pf), [k for k in pf if not torch.equal(pf[k], pr[k])]
    assert [r["mean_reward"] for r in resumed.curve] == [r["mean_reward"] for r in full.curve]
    assert [e["loc0"] for e in resumed.evals] == [e["loc0"] for e in full.evals]


def test_the_collection_thread_keeps_its_interaction_type_to_itself():
    """The collector sets the interaction type around every batch; evaluations in the main thread never see it."""
    from tensordict.nn import interaction_type

    seen = []

    def eval_fn(actor, frames):
        seen.append(interaction_type())
        return {"score": 0.0}

    cfg = PPOConfig(total_frames=16 * 20 * 8, async_collection=True, **TINY)
    train(PointMassEnv(16), cfg, seed=0, eval_fn=eval_fn, eval_every=16 * 20)
    assert len(seen) == 8 and seen == [None] * 8


def test_a_checkpoint_resumes_only_with_the_collection_it_was_trained_with(tmp_path):
    from t2r.errors import InputError

    cfg = PPOConfig(total_frames=16 * 20 * 4, async_collection=True, **TINY)
    train(PointMassEnv(16), cfg, seed=1, checkpoint_dir=tmp_path, stop_after_frames=16 * 20 * 2)
    with pytest.raises(InputError, match="async_collection"):
        train(PointMassEnv(16), cfg.model_copy(update={"async_collection": False}), seed=1, resume_from=tmp_path)
    # a checkpoint from before the field existed reads as its default (in line)
    ckpt = torch.load(tmp_path / "checkpoint.pt", weights_only=True)
    ckpt["ppo_config"].pop("async_collection")
    for key in ("behaviour_rng", "ahead_batch"):
        ckpt.pop(key)
    torch.save(ckpt, tmp_path / "checkpoint.pt")
    line = train(PointMassEnv(16), cfg.model_copy(update={"async_collection": False}), seed=1, resume_from=tmp_path)
    assert line.frames == 16 * 20 * 4


class _BreaksAfter(PointMassEnv):
    """A point mass whose physics fails at step ``at`` (a stand-in for a simulator error)."""

    def __init__(self, n: int, at: int) -> None:
        super().__init__(n)
        self.steps, self.at = 0, at

    def _step(self, tensordict):
        self.steps += 1
        if self.steps == self.at:
            raise RuntimeError("simulator failed")
        return super()._step(tensordict)


def test_an_error_in_the_collection_thread_reaches_the_caller_and_stops_the_thread():
    import threading

    before = threading.active_count()
    cfg = PPOConfig(total_frames=16 * 20 * 6, async_collection=True, **TINY)
    with pytest.raises(RuntimeError, match="simulator failed"):
        train(_BreaksAfter(16, at=50), cfg, seed=0)  # in the third batch, collected during the second update
    assert threading.active_count() == before  # no worker thread left behind
