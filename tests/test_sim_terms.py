"""Reward terms, commands and observation helpers on hand-computed cases (no physics)."""

from __future__ import annotations

import numpy as np
import pytest

from t2r.config import RewardsConfig, SimConfig
from t2r.sim import rewards as R

from reward_ctx import make_ctx, params
from t2r.sim.commands import CommandRanges, CommandState, heading_yaw_command, sample_command, wrap_to_pi
from t2r.sim.core import env_generators
from t2r.sim.observations import OBS_TERMS, obs_dim, quat_rotate_inverse, yaw_from_quat


def _ctx(**kw) -> R.RewardContext:
    return make_ctx(2, 3, 2, **kw)


def test_registry_matches_config_entries():
    assert set(R.REWARD_TERMS) == set(RewardsConfig.model_fields)
    w = RewardsConfig()
    assert (w.tracking_lin_vel.weight, w.tracking_ang_vel.weight, w.lin_vel_z.weight, w.orientation.weight,
            w.joint_power.weight) == (1.0, 0.5, -4.0, -0.5, 0.0)
    # each term's own parameters, with the official defaults
    assert (w.tracking_lin_vel.sigma, w.tracking_ang_vel.sigma) == (0.25, None)
    assert (w.feet_air_time.target_s, w.feet_stance_time.target_s) == (0.5, 0.5)
    assert w.feet_air_time.min_command == w.lin_vel_path_cross.min_command == 0.1
    assert (w.heading_hold.scale_rad, w.lin_vel_path_straight.scale) == (0.25, 0.2)
    terms = R.reward_terms(w)
    assert set(terms) == set(R.REWARD_TERMS) and terms["lin_vel_z"] == {"weight": -4.0}
    # null σ: the linear term's; not gated by default
    assert terms["tracking_ang_vel"] == {"weight": 0.5, "sigma": 0.25, "gated": False, "gate_min_command": 0.1}


def test_tracking_terms():
    c = _ctx(commands=np.array([[0.5, 0.0, 1.0], [0.0, 0.0, 0.0]]), lin_vel=np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(R.tracking_lin_vel(c, params("tracking_lin_vel")), [np.exp(-0.25 / 0.25), 1.0])
    np.testing.assert_allclose(R.tracking_ang_vel(c, params("tracking_ang_vel")), [np.exp(-1.0 / 0.25), 1.0])


def test_tracking_terms_use_the_averaged_velocity_when_given():
    cmd = np.array([[0.3, 0.0, 0.5]])
    # instantaneous velocity mid-stride is far off, the stride average is on the command
    ctx = make_ctx(1, 8, 4, commands=cmd, lin_vel=np.array([[0.0, 0.2, 0.0]]), ang_vel=np.array([[0, 0, -1.0]]),
                   tracked_vel=np.array([[0.3, 0.0, 0.5]]))
    assert R.tracking_lin_vel(ctx, params("tracking_lin_vel"))[0] == pytest.approx(1.0)
    assert R.tracking_ang_vel(ctx, params("tracking_ang_vel"))[0] == pytest.approx(1.0)
    assert R.lin_vel_path_progress(ctx, params("lin_vel_path_progress"))[0] == pytest.approx(1.0)
    plain = make_ctx(1, 8, 4, commands=cmd, lin_vel=np.array([[0.0, 0.2, 0.0]]), ang_vel=np.array([[0, 0, -1.0]]))
    lin = R.tracking_lin_vel(plain, params("tracking_lin_vel"))
    assert lin[0] == pytest.approx(np.exp(-(0.09 + 0.04) / 0.25))


@pytest.mark.testdata
def test_core_averages_velocity_over_the_tracking_window(peer_frog_urdf):
    import torch
    from torchrl.envs.utils import step_mdp

    from t2r.sim.batched import BatchedLocomotionEnv

    env = BatchedLocomotionEnv(peer_frog_urdf, SimConfig(tracking_window_s=0.5, self_collision=False), 2, seed=0)
    td = env.reset()
    for _ in range(5):
        td.set("action", torch.zeros(2, env.model.nu))
        td = step_mdp(env.step(td))
    _, qvel = env.qpos_qvel()
    # the EMA state is bounded by the velocities seen and is reset with the env
    assert np.all(np.abs(env.core.tracked_vel) < 1.0) and np.any(env.core.tracked_vel != 0)
    env.core.reset(np.array([0]), env.model.qpos0)
    assert np.all(env.core.tracked_vel[0] == 0) and np.any(env.core.tracked_vel[1] != 0)
    assert "tracked_vel" in env.snapshot()


@pytest.mark.testdata
def test_yaw_rate_draws_score_finite_rewards_in_the_env(peer_frog_urdf):
    import torch
    from torchrl.envs.utils import step_mdp

    from t2r.config import RewardsConfig
    from t2r.sim.batched import BatchedLocomotionEnv

    rewards = RewardsConfig(heading_error=-2.0, lin_vel_path_cross=-5.0, lin_vel_path_progress=1.0)
    sim = SimConfig(self_collision=False, cmd_yaw_rate_fraction=1.0, rewards=rewards)
    env = BatchedLocomotionEnv(peer_frog_urdf, sim, 3, seed=0)
    td = env.reset()
    assert np.isnan(env.core.commands.cmd[:, 3]).all()
    yaw = env.core.commands.cmd[:, 2].copy()
    for _ in range(3):
        td.set("action", torch.zeros(3, env.model.nu))
        td = env.step(td)
        assert torch.isfinite(td["next", "reward"]).all() and torch.isfinite(td["next", "observation"]).all()
        td = step_mdp(td)
    np.testing.assert_array_equal(env.core.commands.cmd[:, 2], yaw)  # held, not turned towards a heading


def test_base_and_regularisation_terms():
    c = _ctx(
        lin_vel=np.array([[0.0, 0.0, 0.3], [1.0, 0.0, -0.1]]),
        ang_vel=np.array([[1.0, 2.0, 5.0], [0.0, 0.0, 0.0]]),
        gravity=np.array([[0.6, 0.0, -0.8], [0.0, 0.0, -1.0]]),
        torques=np.array([[1.0, 2.0, 0.0], [3.8, 0.0, 0.0]]),
        joint_vel=np.array([[1.0, -1.0, 0.0], [2.0, 0.0, 0.0]]),
        last_joint_vel=np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0]]),
        actions=np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]),
        last_actions=np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 0.0]]),
    )
    np.testing.assert_allclose(R.lin_vel_z(c, {}), [0.09, 0.01])
    np.testing.assert_allclose(R.ang_vel_xy(c, {}), [5.0, 0.0])
    np.testing.assert_allclose(R.orientation(c, {}), [0.36, 0.0])
    np.testing.assert_allclose(R.torques(c, {}), [5.0, 3.8**2])
    np.testing.assert_allclose(R.dof_acc(c, {}), [2 * (1 / 0.02) ** 2, 0.0])
    np.testing.assert_allclose(R.action_rate(c, {}), [5.0, 0.0])
    np.testing.assert_allclose(R.joint_power(c, {}), [3.0, 7.6])


def test_feet_timing_terms():
    cmd = np.array([[0.5, 0.0, 0.0], [0.05, 0.0, 0.0]])  # env 1 is below the 0.1 m/s gate
    c = _ctx(
        commands=cmd,
        first_contact=np.array([[True, False], [True, True]]),
        air_time=np.array([[0.7, 0.2], [0.9, 0.9]]),
        first_liftoff=np.array([[True, True], [False, False]]),
        stance_time=np.array([[0.3, 0.6], [0.0, 0.0]]),
    )
    np.testing.assert_allclose(R.feet_air_time(c, params("feet_air_time")), [0.2, 0.0])
    np.testing.assert_allclose(R.feet_stance_time(c, params("feet_stance_time")), [-0.2 + 0.1, 0.0])
    # each timing term has its own target and command gate
    np.testing.assert_allclose(R.feet_air_time(c, params("feet_air_time", target_s=0.3)), [0.4, 0.0])
    np.testing.assert_allclose(R.feet_air_time(c, params("feet_air_time", min_command=0.01)), [0.2, 0.8])
    stance = R.feet_stance_time(c, params("feet_stance_time", target_s=0.2))
    np.testing.assert_allclose(stance, [0.1 + 0.4, 0.0])


def test_compute_rewards_weights_dt_and_clip():
    c = _ctx(lin_vel=np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 0.0]]))
    weights = R.reward_terms(RewardsConfig())
    total, terms = R.compute_rewards(c, weights, only_positive=True)
    names = list(R.REWARD_TERMS)
    # env 1: perfect tracking at rest → (1.0 + 0.5)·dt
    assert total[1] == pytest.approx(1.5 * 0.02)
    # env 0: v_z = 2 → −4·4·dt dominates → clipped to 0, raw sum negative
    assert terms[0, names.index("lin_vel_z")] == pytest.approx(-4 * 4 * 0.02)
    assert total[0] == 0.0 and terms[0].sum() < 0
    total_raw, _ = R.compute_rewards(c, weights, only_positive=False)
    assert total_raw[0] == pytest.approx(terms[0].sum())
    with pytest.raises(KeyError):
        R.compute_rewards(c, {"bogus": {"weight": 1.0}})


def test_progress_gate_pays_gated_terms_only_for_progress_along_the_commanded_path():
    # walking command 0.3 m/s ahead: standing, half speed, full speed, backwards; then a turn on the spot
    cmd = np.array([[0.3, 0.0, 0.0]] * 4 + [[0.0, 0.0, 0.5]])
    vel = np.array([[0.0, 0.0, 0.0], [0.15, 0.0, 0.0], [0.3, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.0, 0.0, 0.0]])
    c = make_ctx(5, 3, 2, commands=cmd, lin_vel=vel, ang_vel=np.array([[0.0, 0.0, 0.0]] * 4 + [[0.0, 0.0, 0.5]]))
    np.testing.assert_allclose(R.progress_gate(c, 0.1), [0.0, 0.5, 1.0, 0.0, 1.0])
    names = list(R.REWARD_TERMS)
    plain = R.reward_terms(RewardsConfig())
    gated = R.reward_terms(RewardsConfig(tracking_lin_vel={"gated": True}, tracking_ang_vel={"gated": True}))
    _, t_plain = R.compute_rewards(c, plain, only_positive=False)
    _, t_gated = R.compute_rewards(c, gated, only_positive=False)
    for term in ("tracking_lin_vel", "tracking_ang_vel"):
        k = names.index(term)
        assert t_plain[0, k] > 0 and t_gated[0, k] == 0.0  # standing on a walking command earns nothing
        np.testing.assert_allclose(t_gated[:, k], t_plain[:, k] * [0.0, 0.5, 1.0, 0.0, 1.0])
    # the other terms are untouched
    others = [k for k, n in enumerate(names) if n not in ("tracking_lin_vel", "tracking_ang_vel")]
    np.testing.assert_allclose(t_gated[:, others], t_plain[:, others])


def test_command_ranges_sampling_and_resampling():
    cfg = SimConfig(resampling_s=0.1, heading_mode=False)
    ranges = CommandRanges.from_config(cfg, robot_size_m=0.5)
    assert ranges.resample_steps == 5 and ranges.lin_vel_x == pytest.approx(0.5)
    big = CommandRanges.from_config(cfg, robot_size_m=2.0)
    assert big.lin_vel_x == pytest.approx(1.0) and big.ang_vel_yaw == pytest.approx(2.0)
    rngs = env_generators(0, 3)
    cmds = np.array([sample_command(np.random.default_rng(s), ranges) for s in range(200)])
    assert (np.abs(cmds[:, 0]) <= 0.5).all() and (np.abs(cmds[:, 2]) <= 1.0).all() and (np.abs(cmds[:, 3]) <= np.pi).all()
    state = CommandState(3, ranges)
    state.reset(np.arange(3), rngs)
    first = state.cmd.copy()
    for _ in range(4):
        state.update(np.zeros(3), rngs)
    np.testing.assert_array_equal(state.cmd, first)  # not yet due
    state.update(np.zeros(3), rngs)
    assert not np.allclose(state.cmd, first)  # resampled at step 5
    # same seed & index → same stream (env i of a batch == a single env i)
    single = CommandState(1, ranges)
    single.reset(np.array([0]), env_generators(0, 1, start=2))
    np.testing.assert_array_equal(single.cmd[0], first[2])


def test_heading_mode():
    ranges = CommandRanges.from_config(SimConfig(cmd_scale_by_size=False), robot_size_m=0.5)
    yaw = heading_yaw_command(np.array([0.5, 3.0, -3.0]), np.array([0.0, -3.0, 3.0]), ranges)
    # 0.5·0.5; wrap(6) = 6 − 2π → 0.5·(−0.283); wrap(−6) → +0.283·0.5 ; all within ±1
    np.testing.assert_allclose(yaw, [0.25, 0.5 * (6 - 2 * np.pi), -0.5 * (6 - 2 * np.pi)])
    assert np.abs(heading_yaw_command(np.array([3.0]), np.array([0.0]), ranges)).max() <= 1.0
    np.testing.assert_allclose(wrap_to_pi(np.array([np.pi + 0.1, -np.pi - 0.1])), [-np.pi + 0.1, np.pi - 0.1])


def test_quaternion_helpers():
    # 90° about z: world x → body −y; yaw = π/2; gravity stays −z
    q = np.array([[np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)]])
    np.testing.assert_allclose(quat_rotate_inverse(q, np.array([[1.0, 0, 0]])), [[0, -1, 0]], atol=1e-12)
    np.testing.assert_allclose(yaw_from_quat(q), [np.pi / 2])
    # pitched 30° about y: projected gravity has an x component sin(30°)
    qp = np.array([[np.cos(np.pi / 12), 0, np.sin(np.pi / 12), 0]])
    np.testing.assert_allclose(quat_rotate_inverse(qp, np.array([[0, 0, -1.0]])), [[0.5, 0, -np.cos(np.pi / 6)]], atol=1e-12)
    assert obs_dim(8) == 36 and list(OBS_TERMS)[0] == "base_lin_vel"


def test_zero_weight_terms_are_not_computed(monkeypatch):
    def boom(c, p):
        raise AssertionError("a zero-weight term was evaluated")

    monkeypatch.setitem(R.REWARD_TERMS, "heading_hold", boom)
    ctx = _ctx()
    terms_cfg = {"tracking_lin_vel": {"weight": 1.0, "sigma": 0.25},
                 "heading_hold": {"weight": 0.0, "scale_rad": 0.25}}
    total, terms = R.compute_rewards(ctx, terms_cfg, only_positive=False)
    k = list(R.REWARD_TERMS).index("heading_hold")
    assert (terms[:, k] == 0).all() and (total == terms.sum(1)).all()
    with pytest.raises(AssertionError, match="zero-weight"):
        R.compute_rewards(ctx, {"heading_hold": {"weight": 1.0, "scale_rad": 0.25}})
    # the default config's zero-weight terms are skipped too
    R.compute_rewards(ctx, R.reward_terms(RewardsConfig()))


def test_a_term_gets_its_own_parameters(monkeypatch):
    """compute_rewards passes each term the parameters of its own entry, and nothing else."""
    c = _ctx(commands=np.array([[0.5, 0.0, 0.6], [0.0, 0.0, 0.0]]))
    cfg = RewardsConfig(tracking_lin_vel={"sigma": 0.1}, feet_air_time={"weight": 0.2, "target_s": 0.3})
    terms = R.reward_terms(cfg)
    _, weighted = R.compute_rewards(c, terms, only_positive=False)
    names = list(R.REWARD_TERMS)
    # σ 0.1 for the linear kernel and (yaw σ null) for the yaw kernel too; the weights are unchanged
    assert weighted[0, names.index("tracking_lin_vel")] == pytest.approx(np.exp(-0.25 / 0.1) * 1.0 * 0.02)
    assert weighted[0, names.index("tracking_ang_vel")] == pytest.approx(np.exp(-0.36 / 0.1) * 0.5 * 0.02)
    _, base = R.compute_rewards(c, R.reward_terms(RewardsConfig()), only_positive=False)
    assert base[0, names.index("tracking_lin_vel")] == pytest.approx(np.exp(-0.25 / 0.25) * 1.0 * 0.02)
    # an explicit yaw σ is the yaw kernel's own
    yaw = R.reward_terms(RewardsConfig(tracking_lin_vel={"sigma": 0.1}, tracking_ang_vel={"sigma": 0.25}))
    assert yaw["tracking_ang_vel"]["sigma"] == 0.25 and yaw["tracking_lin_vel"]["sigma"] == 0.1
    seen = {}
    for name in names:
        def spy(ctx, p, name=name):
            seen[name] = dict(p)
            return np.zeros(ctx.commands.shape[0])
        monkeypatch.setitem(R.REWARD_TERMS, name, spy)
    R.compute_rewards(c, terms)
    assert seen["tracking_lin_vel"] == {"sigma": 0.1} and seen["tracking_ang_vel"] == {"sigma": 0.1}
    assert seen["feet_air_time"] == {"target_s": 0.3, "min_command": 0.1}
    assert seen["lin_vel_z"] == {} and "heading_hold" not in seen  # zero weight: not called


def test_lattice_draws_are_nodes_of_the_library_lattice():
    cfg = SimConfig(cmd_heading_relative=True, cmd_heading_max=0.5, cmd_forward_fraction=0.3, cmd_lattice_fraction=0.5,
                    cmd_yaw_rate_fraction=0.5)
    ranges = CommandRanges.from_config(cfg, robot_size_m=0.5)
    axes = cfg.gait_prior.library_lattice
    cmds = np.array([sample_command(np.random.default_rng(s), ranges, heading_now=0.0) for s in range(3000)])
    at_node = np.all([np.isin(cmds[:, k], axes[k]) for k in range(3)], axis=0)
    assert at_node.mean() == pytest.approx(0.7 * 0.5, abs=0.04)  # half of the draws that are not straight ahead
    assert np.isnan(cmds[at_node, 3]).all()  # they hold their yaw rate
    for k in range(3):  # every node value of every axis is drawn
        assert set(np.unique(cmds[at_node, k])) == set(axes[k])
    # of the other draws, half hold a yaw rate as before; with no lattice share the draws are unchanged
    rest = ~at_node & ~(cmds[:, 1] == 0.0)
    assert np.isnan(cmds[rest, 3]).mean() == pytest.approx(0.5, abs=0.06)
    # with no lattice share no extra random number is drawn: the stream is the draw (4 numbers), the forward coin,
    # then the yaw-rate coin for the draws that are not straight ahead, exactly as before the lattice existed
    plain = CommandRanges.from_config(cfg.model_copy(update={"cmd_lattice_fraction": 0.0}), robot_size_m=0.5)
    for s in range(20):
        rng, ref = np.random.default_rng(s), np.random.default_rng(s)
        sample_command(rng, plain)
        ref.uniform(-1.0, 1.0, size=4)
        if ref.uniform() >= plain.forward_fraction:
            ref.uniform()
        assert rng.uniform() == ref.uniform()  # the next number of both streams: nothing else was drawn


def test_yaw_rate_draws_hold_their_yaw_rate_in_heading_mode():
    cfg = SimConfig(cmd_heading_relative=True, cmd_heading_max=0.5, cmd_forward_fraction=0.3, cmd_yaw_rate_fraction=0.5)
    ranges = CommandRanges.from_config(cfg, robot_size_m=0.5)
    cmds = np.array([sample_command(np.random.default_rng(s), ranges, heading_now=0.0) for s in range(2000)])
    held = np.isnan(cmds[:, 3])
    assert held.mean() == pytest.approx(0.7 * 0.5, abs=0.04)  # half of the draws that are not straight ahead
    assert np.abs(cmds[held, 2]).max() > 0.9 * ranges.ang_vel_yaw  # the full yaw range, not 0.5 rad × stiffness
    state = CommandState(3, ranges)
    state.cmd[:] = [[0.1, 0.0, 0.8, np.nan], [0.1, 0.0, 0.8, 0.4], [0.0, 0.0, -0.3, np.nan]]
    state.update(np.zeros(3), [np.random.default_rng(0)] * 3)
    np.testing.assert_allclose(state.cmd[:, 2], [0.8, heading_yaw_command(np.array([0.4]), np.zeros(1), ranges)[0],
                                                 -0.3])
    np.testing.assert_allclose(state.heading_error(np.full(3, 0.1)), [0.0, 0.3, 0.0])  # held draws: no heading error


def test_relative_heading_and_forward_commands():
    cfg = SimConfig(cmd_heading_relative=True, cmd_heading_max=0.5, cmd_forward_fraction=0.3)
    ranges = CommandRanges.from_config(cfg, robot_size_m=0.5)
    cmds = np.array([sample_command(np.random.default_rng(s), ranges, heading_now=2.0) for s in range(2000)])
    assert (np.abs(wrap_to_pi(cmds[:, 3] - 2.0)) <= 0.5 + 1e-12).all()  # targets near the current heading
    forward = (cmds[:, 1] == 0) & (cmds[:, 3] == 2.0)
    assert forward.mean() == pytest.approx(0.3, abs=0.04) and (cmds[forward, 0] >= 0).all()
    # the defaults keep legged_gym's absolute ±π targets and the same random stream
    plain = CommandRanges.from_config(SimConfig(), robot_size_m=0.5)
    a = sample_command(np.random.default_rng(7), plain, heading_now=2.0)
    u = np.random.default_rng(7).uniform(-1.0, 1.0, size=4) * np.array([0.5, 0.5, 1.0, np.pi])
    np.testing.assert_array_equal(a, u)


def test_gated_preset_pays_walking_and_not_standing_on_a_walking_command():
    from t2r.config import load_config

    quick = load_config(["quick", "library"]).sim.rewards
    gated = load_config(["quick", "library", "gated"]).sim.rewards
    assert gated.heading_error.weight == gated.lin_vel_path_cross.weight == 0.0
    assert gated.tracking_lin_vel.sigma == quick.tracking_lin_vel.sigma  # the budget preset's σ is kept
    # forward command 0.3 m/s in heading mode: standing, and walking it with a 0.1 rad heading error
    cmd = np.array([[0.3, 0.0, 0.0], [0.3, 0.0, 0.05]])
    vel = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    c = make_ctx(2, 3, 2, commands=cmd, lin_vel=vel, heading_error=np.array([0.0, 0.1]))
    stand_q, walk_q = R.compute_rewards(c, R.reward_terms(quick))[0]
    stand_g, walk_g = R.compute_rewards(c, R.reward_terms(gated))[0]
    assert stand_q > 0.4 * walk_q  # the quick preset pays standing almost half of walking
    assert stand_g == 0.0 and walk_g > 0.0
