"""The actor/critic builder: the plain MLP actor and the gait + feedback actor (a Fourier gait of the command)."""

from __future__ import annotations

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from t2r.errors import InputError
from t2r.rl.networks import GaitFeedbackHead, make_actor_critic

torch.set_num_threads(1)
SPEC = Bounded(-2.4, 2.4, (3,))


def _obs_at(phase: torch.Tensor, width: int = 6, clock: int = 2) -> torch.Tensor:
    obs = torch.zeros(phase.numel(), width)
    obs[:, clock], obs[:, clock + 1] = torch.sin(2 * math.pi * phase), torch.cos(2 * math.pi * phase)
    return obs


def test_fourier_basis_is_the_clock_harmonics():
    ident = torch.nn.Identity()
    head = GaitFeedbackHead(ident, ident, ident, act_dim=1, harmonics=3, clock_index=2, command_index=0)
    phase = torch.linspace(0, 1, 17)
    ang = 2 * math.pi * phase
    want = torch.stack([torch.ones_like(ang), ang.sin(), ang.cos(), (2 * ang).sin(), (2 * ang).cos(),
                        (3 * ang).sin(), (3 * ang).cos()], dim=-1)
    torch.testing.assert_close(head.basis(_obs_at(phase)), want, atol=1e-6, rtol=0)


def _head(ac):
    return next(m for m in ac.actor.modules() if isinstance(m, GaitFeedbackHead))


def test_gait_feedback_actor_loc_is_the_gait_of_the_command_plus_the_feedback():
    torch.manual_seed(0)
    ac = make_actor_critic(8, SPEC, hidden=[8], obs_norm=False, phase_harmonics=2, clock_index=2, command_index=5)
    head = _head(ac)
    obs = _obs_at(torch.rand(5), width=8) + torch.cat([torch.randn(5, 2), torch.zeros(5, 2), torch.randn(5, 4)], 1)
    loc = lambda o: ac.actor(TensorDict({"observation": o}, [o.shape[0]]))["loc"]  # noqa: E731
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        # the feedback network starts at zero output: the actor is the gait network alone
        assert float(head.feedback(obs).abs().max()) == 0.0
        coef = head.gait(obs[:, 5:8]).reshape(5, 5, 3)  # (batch, 2K + 1, act_dim) from the commands only
        torch.testing.assert_close(loc(obs), (head.basis(obs).unsqueeze(-1) * coef).sum(1))
        # the gait part ignores everything but the clock and the commands
        other = obs.clone()
        other[:, [0, 1, 4]] += 3.0
        torch.testing.assert_close(head.gait_loc(other), head.gait_loc(obs))
        # once the feedback network is non-zero it adds a function of the whole observation
        for p in head.feedback.parameters():
            p.normal_(0, 0.5)
        torch.testing.assert_close(loc(obs), head.gait_loc(obs) + head.feedback(obs))
        assert not torch.allclose(loc(other), loc(obs))


def test_cloning_fits_the_gait_network_only():
    from t2r.rl.networks import imitation_parameters

    ac = make_actor_critic(8, SPEC, hidden=[8], phase_harmonics=1, clock_index=2, command_index=5)
    fitted = {id(p) for p in imitation_parameters(ac.actor)}
    head = _head(ac)
    assert all(id(p) in fitted for p in head.gait.parameters())
    assert not any(id(p) in fitted for p in head.feedback.parameters())
    plain = make_actor_critic(8, SPEC, hidden=[8])
    assert len(imitation_parameters(plain.actor)) == len([p for p in plain.actor.parameters() if p.requires_grad])


def test_gait_feedback_actor_without_a_clock_or_commands_is_a_clear_error():
    with pytest.raises(InputError, match="gait clock"):
        make_actor_critic(6, SPEC, hidden=[8], phase_harmonics=2, clock_index=None, command_index=0)
    with pytest.raises(InputError, match="gait clock"):
        make_actor_critic(6, SPEC, hidden=[8], phase_harmonics=2, clock_index=5, command_index=0)  # cos past the end
    with pytest.raises(InputError, match="no command"):
        make_actor_critic(6, SPEC, hidden=[8], phase_harmonics=2, clock_index=0, command_index=None)


def test_trainer_builds_the_phase_actor_on_the_envs_clock(tmp_path):
    from box_robot import box_quadruped_urdf

    from t2r.config import Config
    from t2r.rl.ppo import PPOTrainer
    from t2r.sim.batched import BatchedLocomotionEnv

    cfg = Config.model_validate({"sim": {"gait_clock_hz": 1.8}, "ppo": {
        "hidden": [16], "gait_hidden": [8, 8, 8], "phase_harmonics": 2, "total_frames": 48, "steps_per_env": 12}})
    env = BatchedLocomotionEnv(box_quadruped_urdf(tmp_path / "box.urdf"), cfg.sim, 4, seed=0, nthreads=1)
    assert env.clock_index == env.core.obs_dim - 2  # the clock follows the base observation terms
    tr = PPOTrainer(env, cfg.ppo, seed=0)
    assert tr.meta["phase_harmonics"] == 2 and tr.meta["clock_index"] == env.clock_index
    assert tr.meta["command_index"] == env.command_index == 9  # base lin vel, ang vel, gravity, then commands
    head = _head(tr.ac)
    widths = [m.out_features for m in head.gait.modules() if isinstance(m, torch.nn.Linear)]
    assert widths == [8, 8, 8, 8 * 5] and tr.meta["gait_hidden"] == [8, 8, 8]  # 2K + 1 coefficient vectors
    assert [m.out_features for m in head.feedback.modules() if isinstance(m, torch.nn.Linear)] == [16, 8]
    result = tr.run()
    assert result.frames >= 48 and result.meta["clock_index"] == env.clock_index


def _two_gait_prior():
    import numpy as np

    from t2r.sim.gait_prior import GaitPattern, GaitPrior

    n = 8
    x = GaitPattern(np.full(n, 0.25), np.linspace(0, 0.5, n), np.zeros(n), speed=0.2)
    y = GaitPattern(np.full(n, 0.15), np.linspace(0.5, 0.0, n), np.full(n, 0.05), speed=0.1)
    return GaitPrior(1.5, {"x+": x, "y+": y}, full_at=0.5)


def test_command_augmented_rows_carry_fresh_commands_and_their_expert_labels(tmp_path):
    import numpy as np

    from box_robot import box_quadruped_urdf
    from t2r.config import SimConfig
    from t2r.rl.imitation import collect_demonstrations, command_augmented
    from t2r.sim.batched import BatchedLocomotionEnv

    sim = SimConfig(gait_clock_hz=1.5, episode_s=2.0)
    prior = _two_gait_prior()
    env = BatchedLocomotionEnv(box_quadruped_urdf(tmp_path / "box.urdf"), sim, 4, seed=0, nthreads=1)
    obs, _ = collect_demonstrations(env, prior, 20)
    aug, labels = command_augmented(env, prior, obs, seed=3)
    c, k = env.command_index, env.clock_index
    keep = [i for i in range(obs.shape[1]) if i not in (c, c + 1, c + 2, k, k + 1)]
    torch.testing.assert_close(aug[:, keep], obs[:, keep])  # the states are the collected ones
    # 4 envs hold 4 (vx, vy) commands over the collection (heading mode moves the yaw rate); the copies one per row
    assert len({tuple(r) for r in obs[:, c : c + 2].tolist()}) == 4
    assert len({tuple(r) for r in aug[:, c : c + 2].tolist()}) > 0.9 * obs.shape[0]
    # each label is the expert's action at the row's own (decoded) command and clock
    o = aug.numpy().astype(np.float64)
    cmd = o[:, c : c + 3] / np.asarray(sim.obs_commands)
    phase = np.arctan2(o[:, k], o[:, k + 1]) / (2 * np.pi)
    want = np.clip(prior.offsets(phase, cmd) / sim.action_scale, -0.98 * sim.action_clip, 0.98 * sim.action_clip)
    np.testing.assert_allclose(labels.numpy(), want, atol=1e-5)
    env.close()


def test_command_augmented_rows_carry_the_blend_weights_of_their_new_command(tmp_path):
    """With the prior's blend weights in the observation (after the clock), a copy's weights are the ones the env
    shows for the copy's command, not the collected row's."""
    import numpy as np

    from box_robot import box_quadruped_urdf
    from t2r.config import SimConfig
    from t2r.rl.imitation import collect_demonstrations, command_augmented
    from t2r.sim.batched import BatchedLocomotionEnv

    sim = SimConfig(gait_clock_hz=1.5, episode_s=2.0, gait_prior={"observe_weights": True})
    prior = _two_gait_prior()
    env = BatchedLocomotionEnv(box_quadruped_urdf(tmp_path / "box.urdf"), sim, 4, seed=0, nthreads=1, gait_prior=prior)
    obs, _ = collect_demonstrations(env, prior, 10)
    c, k = env.command_index, env.clock_index
    assert obs.shape[1] == k + 2 + len(prior.patterns)  # clock, then one weight per gait
    aug, _ = command_augmented(env, prior, obs, seed=1)
    cmd = aug[:, c : c + 3].numpy().astype(np.float64) / np.asarray(sim.obs_commands)
    np.testing.assert_allclose(aug[:, k + 2 :].numpy(), prior.weights(cmd), atol=1e-5)
    assert not torch.allclose(aug[:, k + 2 :], obs[:, k + 2 :])
    env.close()


def test_cloning_a_gait_feedback_actor_fits_the_gait_on_augmented_commands(tmp_path):
    from box_robot import box_quadruped_urdf
    from t2r.config import PPOConfig, SimConfig
    from t2r.rl.imitation import clone_gait
    from t2r.rl.ppo import build_actor_critic_from_meta, network_meta
    from t2r.sim.batched import BatchedLocomotionEnv

    sim = SimConfig(gait_clock_hz=1.5, episode_s=2.0)
    env = BatchedLocomotionEnv(box_quadruped_urdf(tmp_path / "box.urdf"), sim, 8, seed=0, nthreads=1)
    meta = network_meta(PPOConfig(hidden=[32], gait_hidden=[64, 64], phase_harmonics=1), env.core.obs_dim, 8,
                        env.clock_index, env.command_index)
    torch.manual_seed(0)
    ac = build_actor_critic_from_meta(meta, env.action_spec)
    rep = clone_gait(ac, env, _two_gait_prior(), steps=40, epochs=40, lr=3e-3, batch=256, dagger_rounds=1)
    assert rep.samples == 2 * 2 * 40 * 8  # (demonstrations + one DAgger round) × (collected + re-drawn copy)
    assert rep.rms_rad < 0.05 and rep.dagger_rms_rad[0] < 0.08  # also on states and commands it was not fitted on
    head = _head(ac)
    assert all(float(p.detach().abs().max()) == 0.0 for p in list(head.feedback.parameters())[-2:])  # feedback still 0
    env.close()
