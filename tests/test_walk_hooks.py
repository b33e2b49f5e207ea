"""Walking aids and env hooks: the gait clock, fixed-command evaluation
(``set_commands``), the env snapshot protocol (exact PPO resume on the frog) and the
learning-benchmark helpers."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from t2r.config import PPOConfig, SimConfig
from t2r.rl.bench import check_goals
from t2r.rl.evaluate import forward_test
from t2r.rl.protocol import ScriptedActor
from t2r.rl.ppo import train
from t2r.sim import rewards as R

from reward_ctx import make_ctx, params
from t2r.sim.observations import clock_features, policy_obs_dim

torch.set_num_threads(1)


def _ctx(**kw) -> R.RewardContext:
    return make_ctx(3, 2, 4, **{"commands": np.tile([0.3, 0.0, 0.0], (3, 1)), **kw})


def test_lin_vel_path_cross_hand_computed():
    p = params("lin_vel_path_cross")
    cmd = np.tile([0.3, 0.0, 0.0], (4, 1))
    straight = np.tile([0.3, 0.0, 0.0], (4, 1))
    err = np.array([0.1, -0.1, 0.5, 0.0])  # heading target 0.1 rad left / right of the heading; 0.5 → clipped
    ctx = make_ctx(4, 2, 4, commands=cmd, lin_vel=straight, heading_error=err)
    # walking straight ahead 0.1 rad off the path: the base leaves it at sin(0.1) of its speed
    np.testing.assert_allclose(R.lin_vel_path_cross(ctx, p),
                               np.abs(np.sin([0.1, -0.1, R.PATH_HEADING_CLIP, 0.0])))
    # a crab that cancels the heading offset walks along the path: no price
    along = np.array([[0.3 * np.cos(0.1), 0.3 * np.sin(0.1), 0.0]])
    on_path = make_ctx(1, 2, 4, commands=cmd[:1], lin_vel=along, heading_error=np.array([0.1]))
    np.testing.assert_allclose(R.lin_vel_path_cross(on_path, p), [0.0], atol=1e-12)
    # ... which the body-frame cross-track (no heading mode) prices
    body = make_ctx(1, 2, 4, commands=cmd[:1], lin_vel=along)
    np.testing.assert_allclose(R.lin_vel_path_cross(body, p), [np.sin(0.1)])
    # without heading mode it is the body-frame cross-track term
    vel = np.array([[0.3, -0.03, 0.0], [0.1, 0.4, 0.0], [0.0, 0.05, 0.0], [0.3, 0.0, 0.0]])
    cmds = np.array([[0.3, 0.0, 0.0], [0.0, 0.4, 0.0], [0.05, 0.0, 0.0], [0.3, 0.3, 0.0]])
    plain = make_ctx(4, 2, 4, commands=cmds, lin_vel=vel)
    # 3 cm/s of crab at 0.3 m/s → 0.1; 0.1 m/s across a y command → 0.25; below min_command → 0;
    # a diagonal command met only along x: |v × ĉ| = 0.3/√2 over 0.3·√2 → 0.5
    np.testing.assert_allclose(R.lin_vel_path_cross(plain, p), [0.1, 0.25, 0.0, 0.5])
    fast = make_ctx(1, 2, 4, commands=cmds[:1], lin_vel=np.array([[0.0, 0.9, 0.0]]))
    np.testing.assert_allclose(R.lin_vel_path_cross(fast, p), [1.0])  # capped at 1
    assert R.lin_vel_path_cross(plain, p).min() >= 0.0  # a price on either side: use a negative weight


def test_lin_vel_path_progress_hand_computed():
    p = params("lin_vel_path_progress")
    cmd = np.tile([0.3, 0.0, 0.0], (3, 1))
    straight = np.tile([0.3, 0.0, 0.0], (3, 1))
    err = np.array([0.0, 0.5, np.pi / 2])  # on the path; 0.5 rad off (not clipped); at right angles
    ctx = make_ctx(3, 2, 4, commands=cmd, lin_vel=straight, heading_error=err)
    np.testing.assert_allclose(R.lin_vel_path_progress(ctx, p), [1.0, np.cos(0.5), 0.0], atol=1e-12)
    # no heading mode: progress along the body-frame command
    cmd = np.array([[0.3, 0.0, 0.0], [0.0, 0.4, 0.0], [0.05, 0.0, 0.0]])
    vel = np.array([[0.15, 0.2, 0.0], [0.0, 0.8, 0.0], [0.05, 0.0, 0.0]])
    out = R.lin_vel_path_progress(make_ctx(3, 2, 4, commands=cmd, lin_vel=vel), p)
    np.testing.assert_allclose(out, [0.5, 1.0, 0.0])  # half speed; capped at 1; below min_command → 0
    back = R.lin_vel_path_progress(make_ctx(1, 2, 4, commands=cmd[:1], lin_vel=np.array([[-0.6, 0.0, 0.0]])),
                                   p)
    np.testing.assert_allclose(back, [-1.0])


def test_heading_error_term_hand_computed():
    err = np.array([0.1, -0.3, 0.0])
    np.testing.assert_allclose(R.heading_error(_ctx(heading_error=err), {}), [0.1, 0.3, 0.0])
    # no heading mode (fixed yaw-rate commands) → 0
    np.testing.assert_allclose(R.heading_error(_ctx(), {}), 0.0)


def test_heading_hold_is_the_heading_price_as_a_kernel():
    err = np.array([0.0, -0.25, np.pi])
    c = _ctx(heading_error=err)
    hold = params("heading_hold", scale_rad=0.25)
    np.testing.assert_allclose(R.heading_hold(c, hold), [1.0, np.exp(-1.0), np.exp(-4 * np.pi)])
    np.testing.assert_allclose(R.heading_hold(_ctx(), hold), 0.0)  # no heading mode → 0
    # near the target its slope is the linear price's: weight / scale per radian
    small = _ctx(heading_error=np.array([0.0, 0.001, 0.002]))
    np.testing.assert_allclose(np.diff(R.heading_hold(small, hold)), -0.001 / 0.25, rtol=0.01)
    # the scale is the term's own parameter
    np.testing.assert_allclose(R.heading_hold(c, params("heading_hold", scale_rad=0.5))[1], np.exp(-0.5))


def test_lin_vel_path_straight_is_the_drift_price_as_a_kernel():
    cmd = np.array([[0.3, 0.0, 0.0], [0.3, 0.0, 0.0], [0.05, 0.0, 0.0]])  # the last is below min_command
    vel = np.array([[0.3, 0.0, 0.0], [0.3, 0.03, 0.0], [0.05, 0.0, 0.0]])
    c = make_ctx(3, 2, 4, commands=cmd, lin_vel=vel, heading_error=np.zeros(3))
    cross = R.lin_vel_path_cross(c, params("lin_vel_path_cross"))
    np.testing.assert_allclose(cross[:2], [0.0, 0.1], atol=1e-12)
    straight = params("lin_vel_path_straight", scale=0.2)
    # standing: 0
    np.testing.assert_allclose(R.lin_vel_path_straight(c, straight), [1.0, np.exp(-0.1 / 0.2), 0.0])
    # scale and command gate are the term's own parameters
    narrow = params("lin_vel_path_straight", scale=0.1)
    np.testing.assert_allclose(R.lin_vel_path_straight(c, narrow)[1], np.exp(-1.0))
    gate = params("lin_vel_path_straight", min_command=0.01)
    np.testing.assert_allclose(R.lin_vel_path_straight(c, gate)[2], 1.0)


@pytest.mark.testdata
def test_kernel_prices_keep_the_clipped_reward_above_zero_while_turning(peer_frog_urdf):
    """A heading target 1 rad off: the linear prices sink the clipped total to 0, the kernels do not."""
    from t2r.sim.batched import BatchedLocomotionEnv

    def reward(weights):
        env = BatchedLocomotionEnv(peer_frog_urdf, SimConfig(self_collision=False, rewards=weights), 2, seed=0)
        td = env.reset()
        td["observation"] = env.set_commands(np.array([0.2, 0.0, 0.0]), np.array([1.0, -1.0]))
        td.set("action", torch.zeros(2, env.model.nu))
        r = env.step(td)["next", "reward"].numpy().ravel()
        env.close()
        return r

    linear = reward({"heading_error": -2.0, "lin_vel_path_cross": -5.0})
    kernels = reward({"heading_hold": 0.5, "lin_vel_path_straight": 1.0})
    np.testing.assert_allclose(linear, 0.0)
    assert (kernels > 0).all()


@pytest.mark.testdata
def test_core_reports_the_heading_error_only_in_heading_mode(peer_frog_urdf):
    from t2r.sim.batched import BatchedLocomotionEnv

    cfg = SimConfig(self_collision=False, rewards={"heading_error": -1.0})
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, 2, seed=0)
    col = list(env.core.term_names).index("heading_error")

    def step_terms(heading):
        td = env.reset()
        td["observation"] = env.set_commands(np.array([0.2, 0.0, 0.0]), heading)
        td.set("action", torch.zeros(2, env.model.nu))
        return env.step(td)["next", "reward_terms"][:, col].numpy()

    # a heading target 0.5 rad off the spawn heading (0) costs 0.5 rad × weight × dt per step
    np.testing.assert_allclose(step_terms(np.array([0.5, -0.5])), -0.5 * env.core.control_dt, rtol=0.05)
    np.testing.assert_allclose(step_terms(None), 0.0)  # fixed yaw-rate commands: no heading to hold
    env.close()


def test_clock_features_and_obs_dim():
    np.testing.assert_allclose(clock_features(np.array([0.0, 0.25])), [[0.0, 1.0], [1.0, 0.0]], atol=1e-12)
    assert policy_obs_dim(8, SimConfig()) == 36 and policy_obs_dim(8, SimConfig(gait_clock_hz=2.0)) == 38


@pytest.mark.testdata
def test_clock_in_batched_env_and_task(peer_frog_urdf):
    from t2r.sim.batched import BatchedLocomotionEnv
    from t2r.sim.task import make_torchrl_env

    cfg = SimConfig(gait_clock_hz=2.0)
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, 2, seed=0)
    td = env.reset()
    assert td["observation"].shape == (2, 38)
    torch.testing.assert_close(td["observation"][:, -2:], torch.tensor([[0.0, 1.0]] * 2))
    for k in range(1, 4):
        td = env.step(TensorDict({"action": torch.zeros(2, 8)}, [2]))["next"]
        ang = 2 * np.pi * 2.0 * 0.02 * k
        np.testing.assert_allclose(td["observation"][:, -2:].numpy(), [[np.sin(ang), np.cos(ang)]] * 2, atol=1e-6)
    env.close()
    wrapped = make_torchrl_env(peer_frog_urdf, cfg)
    assert wrapped.observation_spec["observation"].shape == (38,)
    wrapped.close()


@pytest.mark.testdata
def test_set_commands_holds_through_resampling_and_reset(peer_frog_urdf):
    from t2r.sim.batched import BatchedLocomotionEnv

    cfg = SimConfig(resampling_s=0.1)  # resample every 5 control steps
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, 2, seed=0)
    env.reset()
    obs = env.set_commands(np.array([[0.3, 0.0, 0.2], [0.0, -0.1, 0.0]]))
    assert torch.allclose(obs[:, 9:12], torch.tensor([[0.6, 0.0, 0.05], [0.0, -0.2, 0.0]]))
    for _ in range(12):
        env.step(TensorDict({"action": torch.zeros(2, 8)}, [2]))
    np.testing.assert_allclose(env.core.commands.cmd[:, :3], [[0.3, 0.0, 0.2], [0.0, -0.1, 0.0]])
    env.reset()  # held across resets too
    np.testing.assert_allclose(env.core.commands.cmd[:, :3], [[0.3, 0.0, 0.2], [0.0, -0.1, 0.0]])
    env.set_commands([0.2, 0.0, 0.0], heading=np.array([0.5, -0.5]))  # heading mode steers the yaw rate
    np.testing.assert_allclose(env.core.commands.cmd[:, 2], [0.25, -0.25])
    env.set_commands(None)
    for _ in range(6):
        env.step(TensorDict({"action": torch.zeros(2, 8)}, [2]))
    assert not np.allclose(env.core.commands.cmd[0, :2], [0.2, 0.0])  # own command process again
    env.close()


@pytest.mark.testdata
def test_snapshot_restores_the_future_exactly(peer_frog_urdf):
    from t2r.sim.batched import BatchedLocomotionEnv

    cfg = SimConfig(resampling_s=0.1, episode_s=0.3)  # resampling and time-outs inside the window
    rng = np.random.default_rng(0)
    acts = [torch.as_tensor(rng.uniform(-2, 2, (3, 8)), dtype=torch.float32) for _ in range(40)]

    def run(env, td, steps):
        out = []
        for a in steps:
            td.set("action", a)
            nxt, td = env.step_and_maybe_reset(td)
            out.append(torch.cat([nxt["next", "observation"], nxt["next", "reward"]], -1))
        return torch.stack(out)

    a = BatchedLocomotionEnv(peer_frog_urdf, cfg, 3, seed=4)
    td = a.reset()
    run(a, td, acts[:10])
    snap = a.snapshot()
    td_a = TensorDict({"observation": a.snapshot()["obs"].float()}, [3])
    ref = run(a, td_a, acts[10:])
    b = BatchedLocomotionEnv(peer_frog_urdf, cfg, 3, seed=99)  # different seed: everything comes from the snapshot
    b.restore_on_reset(snap)
    td_b = b.reset()
    torch.testing.assert_close(td_b["observation"], snap["obs"].float())
    got = run(b, td_b, acts[10:])
    assert torch.equal(ref, got)
    a.close()
    b.close()


@pytest.mark.testdata
def test_resume_on_the_frog_equals_uninterrupted(peer_frog_urdf, tmp_path):
    from t2r.sim.batched import BatchedLocomotionEnv

    sim = SimConfig(episode_s=0.4)
    cfg = PPOConfig(total_frames=4 * 8 * 4, hidden=[16], steps_per_env=8, epochs=1, minibatches=2)

    def mk():
        return BatchedLocomotionEnv(peer_frog_urdf, sim, 4, seed=0)

    full = train(mk(), cfg, seed=3)
    train(mk(), cfg, seed=3, checkpoint_dir=tmp_path, stop_after_frames=4 * 8 * 2)
    resumed = train(mk(), cfg, seed=3, resume_from=tmp_path)
    assert [r["mean_reward"] for r in resumed.curve] == [r["mean_reward"] for r in full.curve]
    pf, pr = full.actor.state_dict(), resumed.actor.state_dict()
    assert all(torch.equal(pf[k], pr[k]) for k in pf)


def test_check_goals():
    good = dict(distance_m=5.2, lateral_m=0.3, falls=0, vel_error_mps=0.08, gait_hz=2.0, speed_limit_frac=0.001,
                contact_fraction=[0.5, 0.4, 0.6, 0.5])
    assert all(check_goals(good).values())
    bad = check_goals({**good, "distance_m": 4.9, "contact_fraction": [0.95, 0.5, 0.5, 0.5]})
    assert not bad["forward_distance_m"] and not bad["contact_fraction"] and bad["no_falls"]


@pytest.mark.testdata
def test_forward_test_zero_and_random_baselines(peer_frog_urdf):
    from t2r.sim.batched import BatchedLocomotionEnv

    def make_env(n):
        return BatchedLocomotionEnv(peer_frog_urdf, SimConfig(), n, seed=0)

    spec = make_env(1).action_spec
    zero = forward_test(make_env, ScriptedActor(spec, "zero"), speed_limit=5.4, seconds=1.0, n=2)
    assert abs(zero["distance_m"]) < 0.05 and zero["falls"] == 0 and len(zero["contact_fraction"]) == 4
    rand = forward_test(make_env, ScriptedActor(spec, "random"), speed_limit=5.4, seconds=1.0, n=2)
    assert rand["mean_joint_power_w"] > zero["mean_joint_power_w"]


def test_yaw_tracking_sigma_is_separate():
    from t2r.config import RewardsConfig

    cmd = np.array([[0.0, 0.0, 0.6]] * 3)
    c = _ctx(commands=cmd)
    same = R.reward_terms(RewardsConfig(tracking_lin_vel={"sigma": 0.1}))
    assert same["tracking_ang_vel"]["sigma"] == 0.1  # default (null): the linear σ
    np.testing.assert_allclose(R.tracking_ang_vel(c, {"sigma": 0.1}), np.exp(-0.36 / 0.1))
    own = R.reward_terms(RewardsConfig(tracking_lin_vel={"sigma": 0.1}, tracking_ang_vel={"sigma": 0.25}))
    assert own["tracking_ang_vel"]["sigma"] == 0.25 and own["tracking_lin_vel"]["sigma"] == 0.1
    np.testing.assert_allclose(R.tracking_ang_vel(c, {"sigma": 0.25}), np.exp(-0.36 / 0.25))
    np.testing.assert_allclose(R.tracking_lin_vel(c, {"sigma": 0.1}), 1.0)


@pytest.mark.testdata
def test_env_reads_each_terms_parameters_from_its_entry(peer_frog_urdf):
    """The same seeded step with tracking_lin_vel.sigma 0.25 and 0.1: that column alone changes,
    as exp(−e/σ)."""
    from t2r.sim.batched import BatchedLocomotionEnv

    def terms(rewards):
        cfg = SimConfig(self_collision=False, rewards=rewards)
        env = BatchedLocomotionEnv(peer_frog_urdf, cfg, 2, seed=0)
        td = env.reset()
        td["observation"] = env.set_commands(np.array([0.2, 0.0, 0.0]), np.array([0.0, 0.0]))
        td.set("action", torch.zeros(2, env.model.nu))
        out = env.step(td)["next", "reward_terms"].numpy().astype(np.float64)
        dt = env.core.control_dt
        env.close()
        return out, dt

    base, dt = terms({})
    narrow, _ = terms({"tracking_lin_vel": {"sigma": 0.1}, "tracking_ang_vel": {"sigma": 0.25}})
    k = list(R.REWARD_TERMS).index("tracking_lin_vel")
    # exp(−e/0.1) = exp(−e/0.25)^2.5 (weight 1, × dt)
    np.testing.assert_allclose(narrow[:, k] / dt, (base[:, k] / dt) ** 2.5, rtol=1e-4)
    assert (narrow[:, k] < base[:, k]).all()
    others = [i for i in range(base.shape[1]) if i != k]
    np.testing.assert_array_equal(narrow[:, others], base[:, others])


@pytest.mark.testdata
def test_bench_learn_reports_baselines_curve_and_throughput(peer_frog_urdf):
    from t2r.rl.bench import bench_learn

    sim = SimConfig(n_envs=8, gait_clock_hz=1.5)
    ppo = PPOConfig(hidden=[16], steps_per_env=8, epochs=1, minibatches=2, total_frames=8 * 8 * 2)
    r = bench_learn(peer_frog_urdf, sim, ppo, eval_every=64, seconds=0.4, env_only_steps=6, grid_eval=False)
    assert set(r["baselines"]) == {"zero_action", "random_action"} and r["baselines"]["zero_action"]["falls"] == 0
    assert r["action_source"] == "policy"  # no gait prior: the network alone acts
    assert [c["frames"] for c in r["curve"]] == [64, 128] and r["throughput"]["frames"] == 128
    t = r["throughput"]
    assert t["end_to_end_frames_per_s"] > 0 and t["env_only_frames_per_s"] > 0 and t["ratio"] > 0
    assert 0 < t["env_share_of_training"] < 1  # the training env's own step/reset time, within the training clock
    # env-only probes before training, at each evaluation (frames 64 and 128, the last one after training)
    assert [p["frames"] for p in t["env_only_probes"]] == [0, 64, 128]
    fps = [p["frames_per_s"] for p in t["env_only_probes"]]
    assert t["env_only_frames_per_s"] == pytest.approx(sum(fps) / 3)
    assert t["ratio_to_fastest_probe"] == pytest.approx(t["end_to_end_frames_per_s"] / max(fps))
    # a curve point is timed when its evaluation ended: later than its frames' training clock
    assert all(c["wall_s"] > c["train_wall_s"] for c in r["curve"])
    assert r["curve"][1]["wall_s"] > r["curve"][0]["wall_s"]
    assert all("train_mean_reward" in c and "train_episode_return" in c for c in r["curve"])
    assert set(r["goals"]) >= {"forward_distance_m", "no_falls", "contact_fraction"}
    assert r["first_5m"] is None or r["first_5m"]["frames"] in (64, 128)
    # the peer frog's legs could sweep faster than the grid's largest command: kinematics do not cap tracking
    reach = r["reach"]
    assert reach["kinematic_mps"]["x"] > reach["grid_max_mps"][0] and reach["kinematic_mps"]["y"] > reach["grid_max_mps"][1]
    assert len(reach["kinematic_mps"]["per_foot"]) == 4 and reach["gait_prior_mps"] is None
    # ppo.seed drives the bench (training and the random baseline), like `t2r train`
    other = bench_learn(peer_frog_urdf, sim, ppo.model_copy(update={"seed": 1}), eval_every=64, seconds=0.4,
                        env_only_steps=6, grid_eval=False)
    assert other["ppo"]["seed"] == 1
    assert other["baselines"]["random_action"] != r["baselines"]["random_action"]
    assert [c["distance_m"] for c in other["curve"]] != [c["distance_m"] for c in r["curve"]]


def test_training_stretches_average_the_iterations_since_the_previous_evaluation():
    from t2r.rl.bench import _training_stretches

    nan = float("nan")
    rows = [{"frames": 10, "mean_reward": 1.0, "episode_return": nan, "zero_reward_frac": 0.5, "action_std": 0.1,
             "lag_kl": 0.0},
            {"frames": 20, "mean_reward": 3.0, "episode_return": 8.0, "zero_reward_frac": 0.0, "action_std": 0.2,
             "lag_kl": 2e-4},
            {"frames": 30, "mean_reward": 5.0, "episode_return": nan, "zero_reward_frac": 0.1, "action_std": 0.3,
             "lag_kl": 1e-4}]
    out = _training_stretches(rows, [0, 20, 30])
    assert 0 not in out  # the frame-0 evaluation has no training before it
    assert out[20] == {"train_mean_reward": 2.0, "train_zero_reward_frac": 0.25, "train_episode_return": 8.0,
                       "action_std": 0.2, "train_lag_kl": 2e-4}
    assert out[30] == {"train_mean_reward": 5.0, "train_zero_reward_frac": 0.1, "train_episode_return": None,
                       "action_std": 0.3, "train_lag_kl": 1e-4}


@pytest.mark.testdata
def test_bench_learn_reports_the_kept_policy_on_held_out_episodes(peer_frog_urdf):
    """With ppo.keep_best, `trained` is the kept policy replayed on test episodes of other reset noise
    than the validation episodes that chose it; their figures stay in kept.validation."""
    from t2r.rl.bench import bench_learn

    sim = SimConfig(n_envs=8, gait_clock_hz=1.5)
    ppo = PPOConfig(hidden=[16], steps_per_env=8, epochs=1, minibatches=2, total_frames=8 * 8 * 2,
                    keep_best="distance_m")
    r = bench_learn(peer_frog_urdf, sim, ppo, eval_every=64, seconds=0.4, env_only_steps=6, grid_eval=False)
    kept, curve = r["kept"], {c["frames"]: c for c in r["curve"]}
    assert kept["frames"] in curve and kept["test_s"] > 0
    chosen = curve[kept["frames"]]
    assert kept["validation"]["distance_m"] == chosen["distance_m"] == max(c["distance_m"] for c in r["curve"])
    assert r["trained"]["distance_m"] != chosen["distance_m"]  # other episodes, same policy


def test_env_only_drives_the_env_like_an_untrained_policy():
    """policy_scale: actions are a zero-mean TanhNormal squashed onto the spec (the training's own physics)."""
    from point_mass_env import PointMassEnv

    from t2r.rl.bench import env_only_frames_per_s

    def recorded(**kw):
        env, seen = PointMassEnv(64), []
        step = env.step_and_maybe_reset

        def spy(td):
            seen.append(td["action"].clone())
            return step(td)

        env.step_and_maybe_reset = spy
        fps = env_only_frames_per_s(env, steps=12, seed=0, repeats=2, **kw)
        return fps, torch.stack(seen)

    fps, small = recorded(policy_scale=0.05)
    assert fps > 0 and small.shape[0] == 2 + 2 * 12  # warm-up (steps // 6) + repeats × steps
    expected = float(np.tanh(0.05 * np.random.default_rng(0).standard_normal(200_000)).std())  # spec ±1
    assert abs(float(small.std()) - expected) < 0.1 * expected and abs(float(small.mean())) < 0.005
    _, uniform = recorded()
    assert float(uniform.abs().max()) <= 1.0 and 0.5 < float(uniform.std()) < 0.65  # uniform on ±1: std 0.577
