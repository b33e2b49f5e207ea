"""Evaluation metrics on scripted motions with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from t2r.errors import InputError
from t2r.rl import evaluate as ev

DT = 0.02  # 50 Hz control


def _traj(T=1000, speed=0.3, cmd=(0.3, 0.0, 0.0), joint_hz=2.0, contact=None, jvel=None, torque=1.0, mass=2.0, term=None):
    t = np.arange(T) * DT
    pos = np.zeros((T, 3))
    pos[:, 0] = speed * t  # base moved at a known speed along x
    vel = np.tile([speed, 0.0, 0.0], (T, 1))
    qpos = 0.4 * np.sin(2 * np.pi * joint_hz * t)[:, None] * np.ones((1, 8))
    qvel = jvel if jvel is not None else np.full((T, 8), 1.0)
    if contact is None:
        contact = np.ones((T, 4), dtype=bool)
    return ev.Trajectory(
        dt=DT,
        base_pos=pos,
        base_lin_vel=vel,
        commands=np.tile(cmd, (T, 1)),
        joint_pos=qpos,
        joint_vel=qvel,
        joint_torque=np.full((T, 8), torque),
        foot_contact=contact,
        reward=np.full(T, 0.01),
        reward_terms={"tracking_lin_vel": np.full(T, 0.02), "torques": np.full(T, -0.001)},
        terminated=term,
        mass_kg=mass,
    )


def test_base_at_known_speed_gives_exact_distance_and_zero_error():
    m = ev.summarize(_traj(T=1000, speed=0.3), speed_limit=5.4)  # 20 s at 0.3 m/s
    assert m["distance_m"] == pytest.approx(0.3 * 999 * DT)
    assert m["lateral_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["vel_error_mps"] == pytest.approx(0.0, abs=1e-12)
    assert m["vel_tracking"] == pytest.approx(1.0)
    assert m["mean_return"] == pytest.approx(10.0)
    assert m["reward_terms"] == pytest.approx({"tracking_lin_vel": 20.0, "torques": -1.0})
    assert m["falls"] == 0 and m["duration_s"] == pytest.approx(20.0)


def test_velocity_error_and_tracking_for_a_known_offset():
    m = ev.summarize(_traj(speed=0.2, cmd=(0.3, 0.0, 0.0)), speed_limit=5.4)
    assert m["vel_error_mps"] == pytest.approx(0.1)
    assert m["vel_tracking"] == pytest.approx(np.exp(-0.01 / 0.25))


def test_lateral_drift_and_direction_from_command():
    tr = _traj(speed=0.3, cmd=(0.0, 0.3, 0.0))  # commanded sideways (+y) but moved along x
    m = ev.summarize(tr, speed_limit=5.4)
    assert m["distance_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["lateral_m"] == pytest.approx(0.3 * 999 * DT)
    assert m["cost_of_transport"] == float("inf")
    d, lat = ev.displacement(np.array([[0, 0, 0], [3.0, 4.0, 0]]), (1.0, 0.0))
    assert (d, lat) == (3.0, 4.0)
    with pytest.raises(InputError):
        ev.displacement(np.zeros((2, 3)), (0.0, 0.0))


def test_power_energy_and_cost_of_transport():
    tr = _traj(T=1000, speed=0.3, torque=0.5, jvel=np.full((1000, 8), -2.0), mass=2.0)
    m = ev.summarize(tr, speed_limit=5.4)
    assert m["mean_joint_power_w"] == pytest.approx(8 * 1.0)  # Σ|q̇·τ| = 8 × |−2 × 0.5|
    energy = 8.0 * 1000 * DT
    assert m["energy_j"] == pytest.approx(energy)
    dist = 0.3 * 999 * DT
    assert m["energy_per_m"] == pytest.approx(energy / dist)
    assert m["cost_of_transport"] == pytest.approx(energy / (2.0 * 9.81 * dist))


@pytest.mark.parametrize("hz", [2.0, 1.25, 3.0])
def test_sinusoidal_joint_gives_gait_frequency(hz):
    assert ev.dominant_frequency(_traj(joint_hz=hz).joint_pos, DT) == pytest.approx(hz, abs=0.02)


def test_gait_frequency_off_bin_and_still_joints():
    t = np.arange(777) * DT  # 2 Hz not on an FFT bin (15.54 s)
    x = np.sin(2 * np.pi * 2.0 * t + 0.3)[:, None]
    assert ev.dominant_frequency(x, DT) == pytest.approx(2.0, abs=0.05)
    assert ev.dominant_frequency(np.ones((100, 3)), DT) == 0.0


def test_contact_duty_fraction_and_air_time():
    T = 1000
    phase = np.arange(T) % 50  # 1 s stride at 50 Hz
    c = np.stack(
        [phase < 30, phase >= 20, np.ones(T, bool), np.zeros(T, bool)], axis=1
    )  # duty 0.6, 0.6, 1.0, 0.0
    m = ev.summarize(_traj(T=T, contact=c), speed_limit=5.4)
    assert m["contact_fraction"] == pytest.approx([0.6, 0.6, 1.0, 0.0])
    # feet 0 and 1 swing 20 samples = 0.4 s per stride; feet 2 (never lifts) and 3 (never lands) add none
    assert m["air_time_s"] == pytest.approx(0.4)
    assert ev.mean_air_time(np.ones((10, 2), bool), DT) == 0.0


def test_speed_limit_fraction():
    v = np.full((100, 8), 1.0)
    v[:10, :4] = 5.4  # at the limit counts
    v[10:15, :] = -6.0  # over it, either sign
    frac = (10 * 4 + 5 * 8) / 800
    assert ev.speed_limit_fraction(v, 5.4) == pytest.approx(frac)
    assert ev.summarize(_traj(T=100, jvel=v), speed_limit=5.4)["speed_limit_frac"] == pytest.approx(frac)


def test_falls_count_and_first_done():
    term = np.zeros(1000, bool)
    term[500] = True
    assert ev.summarize(_traj(term=term), speed_limit=5.4)["falls"] == 1
    assert ev.first_done_index(term) == 501 and ev.first_done_index(np.zeros(7, bool)) == 7


def test_grid_of_commands_and_grid_error():
    g = ev.command_grid(0.5, 0.4, 1.0, levels=3)
    assert g.shape == (27, 3) and g.min(0).tolist() == [-0.5, -0.4, -1.0] and g.max(0).tolist() == [0.5, 0.4, 1.0]
    assert any(np.allclose(row, 0) for row in g)
    # two commands: one tracked exactly, one with a 0.2 m/s error → mean 0.1
    trajs = [_traj(speed=0.3, cmd=(0.3, 0, 0)), _traj(speed=0.1, cmd=(0.3, 0, 0))]
    s = ev.summarize_grid(trajs, speed_limit=5.4)
    assert s["vel_error_mps"] == pytest.approx(0.1) and s["commands"] == 2
    assert len(s["contact_fraction"]) == 4
    assert s["mean_vel_error_mps"] == pytest.approx(0.1)  # steady speeds: no within-stride part


def test_grid_mean_velocity_error_averages_the_stride_out():
    # a gait surging 0.3 ± 0.1 m/s within each stride, commanded 0.3: instantaneous error 2/π·0.1, mean-velocity error 0
    tr = _traj(T=1000, speed=0.3)
    tr.base_lin_vel[:, 0] = 0.3 + 0.1 * np.sin(2 * np.pi * 2.0 * np.arange(1000) * DT)
    s = ev.summarize_grid([tr], speed_limit=5.4)
    assert s["vel_error_mps"] == pytest.approx(0.2 / np.pi, rel=5e-3)  # sampled at 50 Hz
    assert s["mean_vel_error_mps"] == pytest.approx(0.0, abs=1e-9)


def test_grid_reports_per_command_and_reach_floor():
    trajs = [_traj(speed=0.3, cmd=(0.3, 0, 0)), _traj(speed=0.1, cmd=(0.3, 0, 0))]
    per = ev.summarize_grid(trajs, speed_limit=5.4)["per_command"]
    assert [round(c["vel_error_mps"], 6) for c in per] == [0.0, 0.2]
    assert per[1]["mean_vel_xy"] == pytest.approx([0.1, 0.0]) and per[1]["command"][:2] == [0.3, 0.0]
    # a robot reaching 0.3 m/s along each axis: axis commands of 0.45 miss by 0.15, diagonal
    # (0.45, 0.45) ones by ‖(0.45, 0.45)‖ − 0.3/√2 · √2 … = distance to the diamond's edge
    grid = ev.command_grid(0.45, 0.45, 1.0)[:, :2]
    diamond = [[0.3, 0], [-0.3, 0], [0, 0.3], [0, -0.3]]
    diag = np.hypot(0.45, 0.45) - 0.3 / np.sqrt(2)
    want = (4 * 0.15 + 4 * diag) / 9
    assert ev.reach_error_floor(grid, diamond) == pytest.approx(want)
    # commands inside the reachable set cost nothing; a single reachable point is a segment from 0
    assert ev.reach_error_floor(np.array([[0.1, 0.0], [0.0, 0.1]]), diamond) == 0.0
    assert ev.reach_error_floor(np.array([[0.2, 0.1]]), [[0.3, 0.0]]) == pytest.approx(0.1)


def test_skip_transient_and_bad_shapes():
    T = 100
    tr = _traj(T=T, speed=0.3)
    tr.base_lin_vel[:50, 0] = 0.0  # standing still for the first second
    assert ev.summarize(tr, speed_limit=5.4)["vel_error_mps"] == pytest.approx(0.15)
    assert ev.summarize(tr, speed_limit=5.4, skip_s=1.0)["vel_error_mps"] == pytest.approx(0.0)
    with pytest.raises(InputError):
        ev.Trajectory(dt=DT, base_pos=np.zeros((5, 3)), base_lin_vel=np.zeros((4, 3)), commands=np.zeros((5, 3)),
                      joint_pos=np.zeros((5, 2)), joint_vel=np.zeros((5, 2)), joint_torque=np.zeros((5, 2)),
                      foot_contact=np.zeros((5, 4)), reward=np.zeros(5))


def test_env_reported_joint_power_is_used():
    tr = _traj(T=100, torque=0.5, jvel=np.full((100, 8), -2.0))
    tr2 = ev.Trajectory(**{**tr.__dict__, "joint_power": np.full(100, 3.0)})
    m = ev.summarize(tr2, speed_limit=5.4)
    assert m["mean_joint_power_w"] == pytest.approx(3.0) and m["energy_j"] == pytest.approx(3.0 * 100 * DT)
    with pytest.raises(InputError):
        ev.Trajectory(**{**tr.__dict__, "joint_power": np.zeros(7)})


@pytest.mark.testdata
def test_record_batched_frog_holds_commands(peer_frog_urdf):
    """Integration with t2r.sim.batched: commands held past the 10 s resampling, metrics finite."""
    torch = pytest.importorskip("torch")
    from t2r.config import SimConfig
    from t2r.rl.networks import make_actor_critic
    from t2r.sim.batched import BatchedLocomotionEnv

    torch.manual_seed(0)
    env = BatchedLocomotionEnv(peer_frog_urdf, SimConfig(n_envs=2), 2, seed=0)
    ac = make_actor_critic(env.observation_spec["observation"].shape[-1], env.action_spec, hidden=[16])
    steps = int(10.4 / env.core.control_dt)  # beyond one resampling period
    trajs = ev.record_batched(env, ac.actor, steps, np.array([[0.3, 0.0, 0.0], [0.0, 0.2, 0.5]]))
    env.close()
    for tr, cmd in zip(trajs, ([0.3, 0.0, 0.0], [0.0, 0.2, 0.5])):
        n = len(tr.reward)
        assert tr.commands.shape == (n, 3) and np.allclose(tr.commands, cmd)
        m = ev.summarize(tr, speed_limit=5.4)
        assert len(m["contact_fraction"]) == 4 and np.isfinite(m["vel_error_mps"]) and m["mean_joint_power_w"] >= 0
        assert 2.0 < tr.mass_kg < 3.0  # the peer frog weighs ≈ 2.2 kg


def test_learning_curve_plot_marks_the_kept_policy(tmp_path):
    from PIL import Image

    from t2r.viz.plots import plot_learning_curve

    curve = [{"frames": f, "mean_reward": 0.01 * i, "episode_return": float(i)} for i, f in enumerate((100, 200, 300))]
    evals = [{"frames": f, "distance_m": d, "grid_mean_return": r} for f, d, r in ((0, 1.0, 5.0), (200, 3.0, 9.0))]
    plain = plot_learning_curve(curve, evals, tmp_path / "a.png")
    marked = plot_learning_curve(curve, evals, tmp_path / "b.png", kept_frames=200, select_key="grid_mean_return")
    a, b = (np.asarray(Image.open(p).convert("RGB"), dtype=float) for p in (plain, marked))
    assert a.shape == b.shape and np.abs(a - b).mean() > 0.5  # the star and the second axis are drawn
    red = (b[..., 0] > 180) & (b[..., 1] < 80) & (b[..., 2] < 80)
    assert red.sum() > 30 and not ((a[..., 0] > 180) & (a[..., 1] < 80) & (a[..., 2] < 80)).any()
    # the held-out test of the kept policy: a purple diamond (tab:purple 148, 103, 189)
    tested = plot_learning_curve(curve, evals, tmp_path / "c.png", kept_frames=200, select_key="grid_mean_return",
                                 test={"distance_m": 2.0})
    c = np.asarray(Image.open(tested).convert("RGB"), dtype=float)

    def purple(img):
        return (np.abs(img - np.array([148.0, 103.0, 189.0])) < 12).all(axis=-1).sum()

    assert purple(c) > 30 and purple(b) == 0


def frog_actor_and_envs(urdf):
    """An untrained small actor for the frog and a factory of its batched envs (seed 3)."""
    torch = pytest.importorskip("torch")
    from t2r.config import SimConfig
    from t2r.rl.networks import make_actor_critic
    from t2r.sim.batched import BatchedLocomotionEnv

    torch.manual_seed(0)
    cfg = SimConfig(self_collision=False)
    probe = BatchedLocomotionEnv(urdf, cfg, 1, seed=0)
    ac = make_actor_critic(probe.observation_spec["observation"].shape[-1], probe.action_spec, hidden=[16])
    probe.close()
    return ac.actor, lambda n: BatchedLocomotionEnv(urdf, cfg, n, seed=3)


@pytest.mark.testdata
def test_locomotion_eval_validation_return_weighs_every_episode(peer_frog_urdf):
    """val_mean_return = the mean return over all validation episodes: the forward tests + the grid's."""
    actor, envs = frog_actor_and_envs(peer_frog_urdf)
    grid = np.array([[0.2, 0.0, 0.0], [0.0, 0.0, 0.5]])
    m = ev.locomotion_eval(envs, actor, speed_limit=5.4, seconds=1.0, grid=grid, forward_episodes=3)
    assert len(m["grid"]) == 2
    assert m["val_mean_return"] == pytest.approx((3 * m["mean_return"] + 2 * m["grid_mean_return"]) / 5)
    assert m["mean_return"] != m["grid_mean_return"]
    # the feet's slip is sampled in both parts (every 10th step): a real, non-negative speed
    assert m["foot_slip_mps"] >= 0 and m["grid_foot_slip_mps"] >= 0 and "foot_slip_mps" in m["grid"][0]


def test_foot_slip_averages_the_sampled_contacts():
    slip = np.full((1000, 4), np.nan)
    slip[::10, :2] = 0.3  # two feet sliding at 0.3 m/s when sampled, the others in the air
    slip[::10, 2] = 0.1
    assert ev.summarize(_traj(), speed_limit=5.4)["foot_slip_mps"] is None  # not measured
    tr = ev.Trajectory(**{**_traj().__dict__, "foot_slip": slip})
    assert ev.summarize(tr, speed_limit=5.4)["foot_slip_mps"] == pytest.approx((0.3 + 0.3 + 0.1) / 3)
    assert ev.mean_or_none([None, 0.2, 0.4]) == pytest.approx(0.3) and ev.mean_or_none([None]) is None
    with pytest.raises(InputError, match="foot_slip"):
        ev.Trajectory(**{**_traj().__dict__, "foot_slip": slip[:10]})


def test_standing_reachable_error_is_a_motionless_robots_error():
    """The analytic normaliser equals mean_command_error of a robot that never moves, over the reachable grid."""
    T = 400
    errs = []
    for cmd in ev.reachable_grid():
        tr = _traj(T=T, speed=0.0, cmd=tuple(cmd))
        tr = ev.Trajectory(**{**tr.__dict__, "yaw_rate": np.zeros(T)})
        errs.append(ev.mean_command_error(tr, skip=100))
    assert len(errs) == 45
    assert ev.standing_reachable_error() == pytest.approx(float(np.mean(errs)), rel=1e-12)
    assert ev.standing_reachable_error() == pytest.approx(0.2519, abs=1e-4)


@pytest.mark.testdata
def test_locomotion_eval_without_the_command_grid(peer_frog_urdf):
    """play_grid=False plays no grid: no grid keys, validation scores the forward test alone, the
    actions are those of the full evaluation (the log-probability is off only while evaluating)."""
    actor, envs = frog_actor_and_envs(peer_frog_urdf)
    full = ev.locomotion_eval(envs, actor, speed_limit=5.4, seconds=0.5, grid=np.array([[0.2, 0.0, 0.0]]),
                              forward_episodes=2)
    bare = ev.locomotion_eval(envs, actor, speed_limit=5.4, seconds=0.5, forward_episodes=2, play_grid=False)
    assert "grid" not in bare and "vel_error_mps" not in bare and "grid_mean_return" not in bare
    assert bare["val_mean_return"] == bare["mean_return"] == pytest.approx(full["mean_return"], rel=1e-9)
    assert bare["distance_m"] == pytest.approx(full["distance_m"], rel=1e-9)
    probabilistic = [m for m in actor.modules() if hasattr(m, "return_log_prob")]
    assert probabilistic and all(m.return_log_prob for m in probabilistic)  # restored for training
