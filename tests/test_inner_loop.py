"""The second inner loop: the cloned gait (network alone), the protocol's baselines, the reachable
grid, CleanRL diagnostics, weight inheritance, batched --dmc envs and the curriculum in training."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from t2r.config import PPOConfig, SimConfig, TerrainConfig
from t2r.rl.evaluate import Trajectory, mean_command_error, reachable_grid
from t2r.rl.protocol import LocomotionProtocol, ScriptedActor, improvement_goals
from t2r.rl.ppo import build_actor_critic_from_meta, explained_variance, network_meta, train
from t2r.sim.gait_prior import GaitPattern, GaitPrior

pytestmark = pytest.mark.testdata


def hand_prior(n_joints: int = 8, hz: float = 1.5) -> GaitPrior:
    """A forward pattern that swings every joint (no search needed)."""
    amp = np.full(n_joints, 0.25)
    phase = np.linspace(0, 0.5, n_joints)
    x = GaitPattern(amp, phase, np.zeros(n_joints), speed=0.2)
    return GaitPrior(hz, {"x+": x}, full_at=0.5)


def test_reachable_grid_and_mean_command_error():
    g = reachable_grid()
    assert g.shape == (45, 3)
    assert set(np.round(g[:, 0], 3)) == {-0.3, -0.15, 0.0, 0.15, 0.3}
    assert set(np.round(g[:, 1], 3)) == {-0.15, 0.0, 0.15} and set(np.round(g[:, 2], 3)) == {-0.5, 0.0, 0.5}
    t = 50
    traj = Trajectory(dt=0.02, base_pos=np.zeros((t, 3)), base_lin_vel=np.tile([0.1, 0.0, 0.0], (t, 1)),
                      commands=np.tile([0.3, 0.0, 0.5], (t, 1)), joint_pos=np.zeros((t, 1)),
                      joint_vel=np.zeros((t, 1)), joint_torque=np.zeros((t, 1)), foot_contact=np.zeros((t, 1), bool),
                      reward=np.zeros(t), yaw_rate=np.full(t, 0.1))
    # error (0.2, 0, 0.25 × 0.4) m/s
    assert mean_command_error(traj) == pytest.approx(np.hypot(0.2, 0.1))


def test_improvement_goal_compares_with_the_open_loop_gait():
    assert improvement_goals({"reachable_vel_error_mps": 0.06}, {"open_loop": {"reachable_vel_error_mps": 0.1}}) == {
        "reachable_30pct_below_open_loop": True}
    assert not improvement_goals({"reachable_vel_error_mps": 0.08},
                                 {"open_loop": {"reachable_vel_error_mps": 0.1}})["reachable_30pct_below_open_loop"]
    assert improvement_goals({"reachable_vel_error_mps": 0.08}, {}) == {}


def test_standing_goal_compares_the_zero_actions_return_with_a_walking_gaits():
    # the peer frog under the v0.17 preset: standing 17.4, its open-loop teacher 6.1 — the reward pays standing more
    assert not improvement_goals({"mean_return": 13.0}, {"zero_action": {"mean_return": 17.4},
                                                         "open_loop": {"mean_return": 6.1}})["zero_action_return_below_half_walking"]
    assert improvement_goals({"mean_return": 13.0}, {"zero_action": {"mean_return": 0.0},
                                                     "open_loop": {"mean_return": 32.7}}) == {
        "zero_action_return_below_half_walking": True}
    # without a gait search the kept policy is the walking gait compared with
    assert not improvement_goals({"mean_return": 30.0}, {"zero_action": {"mean_return": 17.0}})[
        "zero_action_return_below_half_walking"]


def test_validation_plays_the_chosen_grid(monkeypatch):
    import t2r.rl.protocol as P
    from t2r.config import EvaluationConfig

    seen = []
    monkeypatch.setattr(P, "locomotion_eval", lambda make_env, actor, **kw: seen.append(kw) or {"val_mean_return": 1.0})
    for which in ("training_ranges", "reachable"):
        proto = LocomotionProtocol("robot.urdf", SimConfig(), 0, evaluation=EvaluationConfig(validation_grid=which))
        assert proto.validate(None) == {"val_mean_return": 1.0}
    assert seen[0]["grid"] is None  # locomotion_eval's 27 commands over the training ranges
    np.testing.assert_array_equal(seen[1]["grid"], reachable_grid())


def test_cloned_network_reproduces_the_gait_without_the_prior_in_the_env(peer_frog_urdf):
    from t2r.rl.imitation import clone_gait, expert_actions

    sim = SimConfig(n_envs=8, gait_clock_hz=1.5, episode_s=2.0, self_collision=False,
                    gait_prior={"enabled": True, "use": "clone"})
    prior = hand_prior()
    proto = LocomotionProtocol(peer_frog_urdf, sim, 0, prior)
    assert proto.clone and proto.env_prior is None and proto.action_source == "policy"
    env = proto.make_env(8)
    meta = network_meta(PPOConfig(hidden=[64, 64]), int(env.observation_spec["observation"].shape[-1]), 8)
    torch.manual_seed(0)
    ac = build_actor_critic_from_meta(meta, env.action_spec)
    rep = clone_gait(ac, env, prior, steps=60, epochs=60, lr=3e-3)
    assert rep.samples == 480 and rep.rms_rad < 0.05  # joint targets within 0.05 rad of the pattern's
    # the network alone now plays the pattern: compare with the expert on fresh states
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(10):
            act = ac.actor(td.clone())["action"].numpy()
            want = expert_actions(env, prior)
            td.set("action", torch.as_tensor(act))
            _, td = env.step_and_maybe_reset(td)
    assert np.sqrt(np.mean((act - want) ** 2)) * sim.action_scale < 0.08
    env.close()
    # the residual use keeps the prior in the env
    residual = LocomotionProtocol(peer_frog_urdf, sim.model_copy(update={"gait_prior": sim.gait_prior.model_copy(
        update={"use": "residual"})}), 0, prior)
    assert residual.env_prior is prior and residual.action_source == "policy+gait_prior"


def test_baselines_play_the_test_episodes_with_and_without_the_prior(peer_frog_urdf):
    sim = SimConfig(n_envs=4, gait_clock_hz=1.5, episode_s=0.6, self_collision=False,
                    gait_prior={"enabled": True, "use": "clone"})
    proto = LocomotionProtocol(peer_frog_urdf, sim, 0, hand_prior(), grid=False)
    base = proto.baselines()
    assert set(base) == {"zero_action", "random_action", "open_loop"}
    assert base["zero_action"]["mean_joint_power_w"] < base["open_loop"]["mean_joint_power_w"]
    again = proto.baselines()
    assert again["open_loop"]["distance_m"] == base["open_loop"]["distance_m"]  # same test episodes
    # evaluation.baselines chooses which are played (the evolution presets play none)
    from t2r.config import EvaluationConfig

    only = LocomotionProtocol(peer_frog_urdf, sim, 0, hand_prior(), grid=False,
                              evaluation=EvaluationConfig(baselines=["open_loop"])).baselines()
    assert set(only) == {"open_loop"} and only["open_loop"]["distance_m"] == base["open_loop"]["distance_m"]
    assert LocomotionProtocol(peer_frog_urdf, sim, 0, hand_prior(), grid=False,
                              evaluation=EvaluationConfig(baselines=[])).baselines() == {}


def test_init_actor_hook_and_weight_inheritance(tmp_path):
    from point_mass_env import PointMassEnv

    from t2r.rl.runner import inherit_weights

    cfg = PPOConfig(hidden=[16], steps_per_env=8, epochs=1, minibatches=1, total_frames=64, lr=1e-3)
    seen = {}

    def init(ac):
        seen["called"] = True
        return {"note": "hello"}

    parent = train(lambda: PointMassEnv(4), cfg, seed=0, checkpoint_dir=tmp_path / "p", init_actor=init)
    assert seen["called"] and parent.meta["init"] == {"note": "hello"}
    child = train(lambda: PointMassEnv(4), cfg.model_copy(update={"total_frames": 1}), seed=3,
                  init_actor=inherit_weights(parent.policy_path))
    assert child.meta["init"]["inherited_from"] == str(parent.policy_path)
    # one iteration of a small lr from the parent's weights stays near them; a fresh seed-3 actor does not
    fresh = train(lambda: PointMassEnv(4), cfg.model_copy(update={"total_frames": 1}), seed=3)
    key = next(k for k in parent.actor.state_dict() if k.endswith("weight"))
    d_child = (child.actor.state_dict()[key] - parent.actor.state_dict()[key]).abs().max()
    d_fresh = (fresh.actor.state_dict()[key] - parent.actor.state_dict()[key]).abs().max()
    assert d_child < d_fresh
    # a policy of other shapes is refused with the reason
    from t2r.errors import InputError

    other = train(lambda: PointMassEnv(4), cfg.model_copy(update={"hidden": [8]}), seed=0, checkpoint_dir=tmp_path / "o")
    with pytest.raises(InputError, match="do not fit"):
        train(lambda: PointMassEnv(4), cfg, seed=0, init_actor=inherit_weights(other.policy_path))


def test_explained_variance():
    from tensordict import TensorDict

    target = torch.linspace(0, 1, 100)
    td = TensorDict({"value_target": target, "state_value": target}, batch_size=[100])
    assert explained_variance(td) == pytest.approx(1.0)
    td["state_value"] = torch.zeros(100) + target.mean()
    assert explained_variance(td) == pytest.approx(0.0, abs=1e-6)


def test_dmc_envs_are_batched():
    from t2r.rl.bench import make_dmc_env

    env = make_dmc_env("pendulum", "swingup", frame_skip=2, seed=0, n_envs=4)
    td = env.rand_step(env.reset())
    assert td.batch_size == torch.Size([4]) and td["observation"].shape == (4, 3)
    env.close()
    from t2r.errors import InputError

    with pytest.raises(InputError, match="n_envs"):
        make_dmc_env("pendulum", "swingup", n_envs=0)


def test_curriculum_env_in_training_moves_levels_both_ways(peer_frog_urdf):
    tcfg = TerrainConfig(kind="curriculum", levels=4, cols=2, initial_max_level=2,
                         proportions={"smooth_slope": 0.5, "stairs_up": 0.5})
    sim = SimConfig(n_envs=4, self_collision=False, episode_s=1.0)
    proto = LocomotionProtocol(peer_frog_urdf, sim, 0, terrain=tcfg)
    env = proto.training_env()
    assert proto.terrain_env is not None and env.metrics_fn is not None
    td = env.reset()
    levels0 = proto.terrain_env.curriculum.levels.copy()
    m0 = env.metrics_fn()
    assert m0["terrain_mean_level"] == pytest.approx(levels0.mean())
    assert set(m0["terrain_levels"]) == {"smooth_slope", "stairs_up"}
    # scripted outcomes: env 0 walked 3 m (promoted), env 1 stood still under a 0.5 m/s command (demoted)
    qpos, _ = env.qpos_qvel()
    env._state[0, 1] += 3.0
    env.core.commands.cmd[1, :2] = [0.5, 0.0]
    td["_reset"] = torch.tensor([[True], [True], [False], [False]])
    env.reset(td)
    lv = proto.terrain_env.curriculum.levels
    assert lv[0] == min(levels0[0] + 1, 3) and lv[1] == max(levels0[1] - 1, 0)
    assert env.metrics_fn()["terrain_mean_level"] == pytest.approx(lv.mean())
    # PPO logs the levels every iteration
    res = train(env, PPOConfig(hidden=[16], steps_per_env=8, epochs=1, minibatches=1, total_frames=64), seed=0)
    assert all("terrain_mean_level" in row and "terrain_levels" in row for row in res.curve)
    summary = proto.terrain_summary(ScriptedActor(env.action_spec, "zero"))["terrain"]
    assert set(summary["eval"]) == {"smooth_slope", "stairs_up"} and summary["eval_level"] == 3
    assert all(abs(r["distance_m"]) < 0.3 for r in summary["eval"].values())  # zero action stands


def test_train_cli_on_the_curriculum(peer_frog_urdf, tmp_path):
    import subprocess
    import sys

    out = tmp_path / "t"
    proc = subprocess.run(
        [sys.executable, "-m", "t2r.cli", "train", str(peer_frog_urdf), "--out", str(out), "--terrain", "curriculum",
         "--set", "ppo.total_frames=256", "--set", "sim.n_envs=8", "--set", "ppo.steps_per_env=16",
         "--set", "ppo.hidden=[16]", "--set", "sim.episode_s=0.5", "--set", "terrain.levels=3",
         "--set", "terrain.cols=2", "--set", "terrain.eval_level=1", "--json"],
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert set(summary["terrain"]) >= {"mean_level", "by_type", "eval"} and summary["terrain"]["eval_level"] == 1
    metrics = json.loads((out / "metrics.json").read_text())
    assert all("terrain_mean_level" in r for r in metrics["curve"])
    bad = subprocess.run([sys.executable, "-m", "t2r.cli", "train", str(peer_frog_urdf), "--terrain", "moon"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--terrain" in bad.stderr
