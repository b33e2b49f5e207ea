"""gSDE exploration (``ppo.exploration: gsde``): a state-dependent std whose collection noise is a
function of the state held for a batch; its marginal is the actor's Normal; deterministic, resumable,
and exported like the white-noise actor."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from t2r.config import PPOConfig
from t2r.errors import InputError
from t2r.rl.collection import GeneratorPolicy
from t2r.rl.export_onnx import DeterministicPolicy
from t2r.rl.networks import StateDependentScale, make_actor_critic, policy_std, state_dependent_body
from t2r.rl.ppo import build_actor_critic_from_meta, network_meta, train

sys.path.insert(0, str(Path(__file__).parent))
from point_mass_env import PointMassEnv  # noqa: E402

torch.set_num_threads(1)

TINY = dict(hidden=[32, 32], steps_per_env=20, epochs=2, minibatches=2, lr=3e-3, exploration="gsde")


def _gsde_actor(init_log_std: float = -0.5, **kw):
    torch.manual_seed(0)
    return make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[16], init_log_std=init_log_std,
                             exploration="gsde", **kw).actor


def _params(res) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in res.actor.state_dict().items()}


@torch.no_grad()
def test_state_dependent_scale_is_the_std_of_its_noise():
    scale = StateDependentScale(act_dim=3, obs_dim=5, init_log_std=-1.0)
    scale.log_sigma.add_(torch.randn(3, 6) * 0.3)  # σ differs per entry
    f = scale.features(torch.tensor([[0.5, -2.0, 1.0, 0.0, 3.0]]))
    assert f[0, -1] == 1.0  # the constant feature
    sigma = scale.log_sigma.exp()
    want = (sigma.square() * f.square()).sum(-1).sqrt().unsqueeze(0)  # (1, act_dim)
    torch.testing.assert_close(scale(f), want)
    # the noise (σ ∘ E) f over many draws of E has exactly that std, zero mean
    eps = torch.randn(20000, 3, 6)
    noise = scale.noise(f.expand(20000, 6), eps)
    torch.testing.assert_close(noise.std(0), want[0], rtol=0.03, atol=0)
    assert float(noise.mean(0).abs().max()) < 0.03 * float(want.max())
    # at the initial σ, features of unit square give the state-independent actor's std
    fresh = StateDependentScale(act_dim=3, obs_dim=5, init_log_std=-1.0)
    torch.testing.assert_close(fresh(torch.ones(1, 6)), torch.full((1, 3), math.exp(-1.0)))
    assert policy_std(torch.nn.Sequential(fresh)) == pytest.approx(math.exp(-1.0))


@torch.no_grad()
def test_gsde_collection_holds_a_noise_per_env_until_renewed():
    actor = _gsde_actor()
    policy = GeneratorPolicy(actor, seed=3)
    obs = torch.randn(4000, 4)
    first = policy(TensorDict({"observation": obs}, [4000]))
    again = policy(TensorDict({"observation": obs}, [4000]))
    assert torch.equal(first["action"], again["action"])  # the same state, the same held noise: no new draw
    # the noise is a function of the state: a nearby state moves it a little, not a fresh draw's std
    near = policy(TensorDict({"observation": obs + 1e-3}, [4000]))
    assert float((near["action"] - first["action"]).abs().max()) < 1e-2
    # the stored log-probability is the actor's own (state-dependent scale) of the stored action
    ref = actor(TensorDict({"observation": obs}, [4000]))
    assert torch.equal(first["scale"], ref["scale"]) and torch.equal(first["loc"], ref["loc"])
    assert torch.allclose(first[actor.log_prob_key], actor.get_dist(first).log_prob(first["action"]), atol=1e-5)
    # each env's matrix is its own draw: across envs, the pre-tanh z-scores are N(0, 1)
    space = actor.spec["action"].space
    low, high = (torch.as_tensor(b).reshape(-1, b.shape[-1])[0] for b in (space.low, space.high))
    unit = (2 * (first["action"] - low) / (high - low) - 1).clamp(-1 + 1e-6, 1 - 1e-6)
    z = (torch.atanh(unit) - first["loc"]) / first["scale"]
    assert abs(float(z.mean())) < 0.05 and float(z.std()) == pytest.approx(1.0, abs=0.05)
    policy.renew_noise()
    renewed = policy(TensorDict({"observation": obs}, [4000]))
    assert not torch.equal(renewed["action"], first["action"])


def test_gsde_actor_rebuilds_from_its_meta_and_exports_its_loc():
    cfg = PPOConfig(hidden=[16], init_log_std=-0.5, exploration="gsde")
    meta = network_meta(cfg, 4, 2)
    assert meta["exploration"] == "gsde"
    assert "exploration" not in network_meta(cfg.model_copy(update={"exploration": "white"}), 4, 2)  # older files
    ac = build_actor_critic_from_meta(meta, PointMassEnv(2).action_spec)
    assert state_dependent_body(ac.actor) is not None
    assert state_dependent_body(build_actor_critic_from_meta({**meta, "exploration": "white"},
                                                             PointMassEnv(2).action_spec).actor) is None
    actor = _gsde_actor()
    ac.actor.load_state_dict(actor.state_dict())
    obs = torch.randn(16, 4)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        want = actor(TensorDict({"observation": obs}, [16]))["action"]
        got = DeterministicPolicy(ac.actor)(obs)
    torch.testing.assert_close(got, want)
    with pytest.raises(InputError, match="ppo.exploration"):
        make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[16], exploration="pink")


@pytest.mark.parametrize("async_collection", [False, True], ids=["in_line", "async"])
def test_gsde_training_is_deterministic_and_resumes(tmp_path, async_collection):
    cfg = PPOConfig(total_frames=16 * 20 * 4, async_collection=async_collection, **TINY)
    full = train(PointMassEnv(16), cfg, seed=1)
    twin = train(PointMassEnv(16), cfg, seed=1)
    pf, pt = _params(full), _params(twin)
    assert all(torch.equal(pf[k], pt[k]) for k in pf)
    white = _params(train(PointMassEnv(16), cfg.model_copy(update={"exploration": "white"}), seed=1))
    assert "module.0.module.scale.log_sigma" in pf and set(white) != set(pf)
    part = train(PointMassEnv(16), cfg, seed=1, checkpoint_dir=tmp_path, stop_after_frames=16 * 20 * 2)
    assert part.frames == 640
    resumed = train(PointMassEnv(16), cfg, seed=1, resume_from=tmp_path)
    pr = _params(resumed)
    assert all(torch.equal(pf[k], pr[k]) for k in pf), [k for k in pf if not torch.equal(pf[k], pr[k])]
    assert [r["mean_reward"] for r in resumed.curve] == [r["mean_reward"] for r in full.curve]
    # the learnt σ moves the curve's action std away from its start after the first update
    assert full.curve[-1]["action_std"] != pytest.approx(math.exp(cfg.init_log_std), abs=1e-7)


def test_gsde_training_improves_return():
    from test_ppo import _deterministic_mean_reward

    cfg = PPOConfig(total_frames=32 * 20 * 25, hidden=[32, 32], steps_per_env=20, epochs=4, minibatches=2, lr=3e-3,
                    exploration="gsde")
    torch.manual_seed(0)
    untrained = make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[32, 32], exploration="gsde").actor
    before = _deterministic_mean_reward(untrained)
    res = train(PointMassEnv(32), cfg, seed=0)
    after = _deterministic_mean_reward(res.actor)
    assert after > before + 0.3, (before, after)  # as the white-noise actor's smoke test
