"""Evaluation metrics of a walking policy, computed from recorded trajectories.

Every metric is a pure numpy function of arrays with explicit units; :func:`summarize` bundles
them for one episode, :func:`summarize_grid` for a fixed grid of commands. A :class:`Trajectory`
holds one deterministic episode of one env at the control rate (``dt`` s per sample); the
recorder (:func:`rollout_arrays`) is env-agnostic and returns whatever keys the env writes.

Conventions: commands and base velocities are in the robot's heading (body-yaw) frame —
``(vx, vy)`` m/s and yaw rate rad/s — as in legged_gym; positions are world-frame metres.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping, Sequence

import numpy as np

from t2r.errors import InputError

G = 9.81  # m/s²


@dataclass
class Trajectory:
    """One evaluation episode of one robot, T samples at the control period ``dt``.

    Attributes:
        dt: control period (s).
        base_pos: (T, 3) world position of the base (m).
        base_lin_vel: (T, 3) base linear velocity in the heading/body frame (m/s).
        commands: (T, 3) commanded (vx m/s, vy m/s, yaw-rate rad/s).
        joint_pos, joint_vel, joint_torque: (T, J) rad, rad/s, N·m.
        foot_contact: (T, F) bool, one column per foot.
        reward: (T,) total reward per step.
        reward_terms: name → (T,) weighted per-step value of each reward term.
        terminated: (T,) bool; True where the episode ended by a fall.
        mass_kg: total robot mass (kg) for the cost of transport.
        yaw0: initial heading (rad) — the frame ``commands`` refer to at t = 0.
        joint_power: optional (T,) Σ|q̇·τ| (W) as the env reports it; when given it replaces
            the value computed from ``joint_vel`` × ``joint_torque``.
        foot_slip: optional (T, F) horizontal speed (m/s) of each foot's contact points
            (:func:`t2r.sim.reach.foot_slip_speeds`); NaN where the foot was in the air or the
            step was not sampled.
        yaw_rate: optional (T,) base yaw rate (rad/s).
    """

    dt: float
    base_pos: np.ndarray
    base_lin_vel: np.ndarray
    commands: np.ndarray
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    joint_torque: np.ndarray
    foot_contact: np.ndarray
    reward: np.ndarray
    reward_terms: dict[str, np.ndarray] = field(default_factory=dict)
    terminated: np.ndarray | None = None
    mass_kg: float = 1.0
    yaw0: float = 0.0
    joint_power: np.ndarray | None = None
    foot_slip: np.ndarray | None = None
    yaw_rate: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = len(self.reward)
        fields = ("base_pos", "base_lin_vel", "commands", "joint_pos", "joint_vel", "joint_torque", "foot_contact")
        for name in fields:
            arr = np.asarray(getattr(self, name))
            if arr.ndim != 2 or arr.shape[0] != t:
                raise InputError(f"Trajectory.{name}: expected shape (T={t}, k), got {arr.shape}")
            setattr(self, name, arr)
        if self.joint_power is not None:
            self.joint_power = np.asarray(self.joint_power, dtype=float).reshape(-1)
            if self.joint_power.shape[0] != t:
                got = self.joint_power.shape[0]
                raise InputError(f"Trajectory.joint_power: expected {t} samples, got {got}")
        if self.foot_slip is not None:
            self.foot_slip = np.asarray(self.foot_slip, dtype=float)
            if self.foot_slip.ndim != 2 or self.foot_slip.shape[0] != t:
                raise InputError(f"Trajectory.foot_slip: expected shape (T={t}, F), got {self.foot_slip.shape}")
        if self.dt <= 0:
            raise InputError(f"Trajectory.dt {self.dt}: must be > 0 s")


# --------------------------------------------------------------------------- returns and tracking
def episode_return(reward: np.ndarray) -> float:
    """Σ reward over the episode."""
    return float(np.sum(reward))


def reward_term_sums(terms: Mapping[str, np.ndarray]) -> dict[str, float]:
    """Σ over the episode of each (weighted) reward term."""
    return {k: float(np.sum(v)) for k, v in terms.items()}


def vel_error(cmd_xy: np.ndarray, vel_xy: np.ndarray) -> float:
    """Mean ‖v* − v‖ over samples (m/s); inputs (T, 2) in the same frame."""
    return float(np.mean(np.linalg.norm(np.asarray(cmd_xy) - np.asarray(vel_xy), axis=-1)))


def vel_tracking(cmd_xy: np.ndarray, vel_xy: np.ndarray, sigma: float = 0.25) -> float:
    """Normalised velocity-tracking term: mean exp(−‖v* − v‖² / σ) ∈ (0, 1]; 1 = perfect (paper's ×20 term)."""
    err2 = np.sum(np.square(np.asarray(cmd_xy) - np.asarray(vel_xy)), axis=-1)
    return float(np.mean(np.exp(-err2 / sigma)))


# --------------------------------------------------------------------------- energy and distance
def joint_power(joint_vel: np.ndarray, joint_torque: np.ndarray) -> np.ndarray:
    """Per-sample mechanical joint power Σ_j |q̇_j·τ_j| (W), shape (T,)."""
    return np.sum(np.abs(np.asarray(joint_vel) * np.asarray(joint_torque)), axis=-1)


def energy_j(joint_vel: np.ndarray, joint_torque: np.ndarray, dt: float) -> float:
    """Σ_t Σ_j |q̇·τ| · dt (J)."""
    return float(np.sum(joint_power(joint_vel, joint_torque)) * dt)


def displacement(base_pos: np.ndarray, direction_xy: Sequence[float]) -> tuple[float, float]:
    """(distance along ``direction_xy``, |lateral drift| across it) of the base from start to end (m)."""
    d = np.asarray(direction_xy, dtype=float)
    n = np.linalg.norm(d)
    if n == 0:
        raise InputError("displacement(): direction must be non-zero")
    d = d / n
    delta = np.asarray(base_pos)[-1, :2] - np.asarray(base_pos)[0, :2]
    along = float(delta @ d)
    lateral = float(abs(delta @ np.array([-d[1], d[0]])))
    return along, lateral


def path_length(base_pos: np.ndarray) -> float:
    """Σ‖Δp_xy‖ of the base (m)."""
    return float(np.sum(np.linalg.norm(np.diff(np.asarray(base_pos)[:, :2], axis=0), axis=-1)))


def cost_of_transport(energy: float, mass_kg: float, distance_m: float, g: float = G) -> float:
    """E / (m·g·d) (dimensionless); inf when the robot did not advance."""
    if distance_m <= 1e-9:
        return float("inf")
    return float(energy / (mass_kg * g * distance_m))


def falls(terminated: np.ndarray | None) -> int:
    """Number of fall (termination) events."""
    return 0 if terminated is None else int(np.sum(np.asarray(terminated, dtype=bool)))


# --------------------------------------------------------------------------- gait quality
def dominant_frequency(x: np.ndarray, dt: float) -> float:
    """Dominant frequency (Hz) of joint motion: peak of the summed power spectra of (T, J) signals.

    Each joint's mean is removed; a Hann window limits leakage and a parabolic fit on the
    log-power refines the peak between bins. Returns 0 for motionless joints.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    t = x.shape[0]
    if t < 4:
        return 0.0
    x = (x - x.mean(0)) * np.hanning(t)[:, None]
    power = np.sum(np.abs(np.fft.rfft(x, axis=0)) ** 2, axis=1)
    freqs = np.fft.rfftfreq(t, dt)
    power[0] = 0.0
    k = int(np.argmax(power))
    if power[k] <= 1e-12 * max(1.0, float(np.sum(x**2))):
        return 0.0
    if 0 < k < len(power) - 1 and power[k - 1] > 0 and power[k + 1] > 0:
        a, b, c = np.log(power[k - 1]), np.log(power[k]), np.log(power[k + 1])
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
        return float((k + shift) * (freqs[1] - freqs[0]))
    return float(freqs[k])


def contact_fraction(contact: np.ndarray) -> list[float]:
    """Per-foot fraction of samples in contact (duty factor), shape (F,)."""
    return [float(v) for v in np.mean(np.asarray(contact, dtype=bool), axis=0)]


def _air_phases(c: np.ndarray) -> list[int]:
    """Lengths (samples) of completed swing phases of one foot: lift-off … touchdown."""
    c = np.asarray(c, dtype=bool)
    out: list[int] = []
    seen_contact = False
    run = 0
    for v in c:
        if v:
            if seen_contact and run > 0:
                out.append(run)
            seen_contact, run = True, 0
        elif seen_contact:
            run += 1
    return out


def mean_air_time(contact: np.ndarray, dt: float) -> float:
    """Mean duration (s) of completed swing phases over all feet (0 when no foot ever stepped)."""
    phases = [n for f in range(np.asarray(contact).shape[1]) for n in _air_phases(np.asarray(contact)[:, f])]
    return float(np.mean(phases) * dt) if phases else 0.0


def mean_or_none(values: Sequence[float | None]) -> float | None:
    """Mean of the values that are not None (None when all are)."""
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def foot_slip(slip: np.ndarray | None, start: int = 0) -> float | None:
    """Mean horizontal speed (m/s) of the feet's contact points over the sampled contacts from ``start`` on.

    0 for a gait that steps (stance feet stand still), about the body speed for one that skates;
    None without samples.
    """
    if slip is None:
        return None
    s = np.asarray(slip, dtype=float)[start:]
    return float(np.nanmean(s)) if np.isfinite(s).any() else None


def speed_limit_fraction(joint_vel: np.ndarray, limit: float, rtol: float = 1e-3) -> float:
    """Fraction of joint samples with |q̇| at or over the servo speed limit (within ``rtol``)."""
    v = np.abs(np.asarray(joint_vel))
    return float(np.mean(v >= limit * (1.0 - rtol)))


# --------------------------------------------------------------------------- bundles
#: episodes of the forward test. Lateral drift is chaotic: one gait measured 0.48–0.89 m over four
#: episodes by evaluation seed, 0.92–0.96 m over sixteen (README), so the drift goal needs sixteen.
FORWARD_EPISODES = 16
#: the evaluations sample the feet's contact-point speeds every this many control steps (5 Hz)
SLIP_EVERY = 10


def summarize(
    traj: Trajectory, *, speed_limit: float, sigma: float = 0.25, skip_s: float = 0.0
) -> dict[str, Any]:
    """All per-episode metrics of one trajectory.

    ``skip_s`` drops the first seconds from the tracking, power and gait statistics (start-up
    transient); distance, falls and returns always use the whole episode. The walking direction
    for distance/lateral drift is the initial command (vx, vy) rotated by ``yaw0`` (x if zero).
    """
    k = min(int(round(skip_s / traj.dt)), len(traj.reward) - 1)
    cmd0 = traj.commands[0, :2]
    c, s = np.cos(traj.yaw0), np.sin(traj.yaw0)
    if np.any(cmd0):
        direction = np.array([c * cmd0[0] - s * cmd0[1], s * cmd0[0] + c * cmd0[1]])
    else:
        direction = np.array([c, s])
    dist, lat = displacement(traj.base_pos, direction)
    if traj.joint_power is not None:
        power = traj.joint_power[k:]
    else:
        power = joint_power(traj.joint_vel[k:], traj.joint_torque[k:])
    energy = float(np.sum(power) * traj.dt)
    return {
        "duration_s": len(traj.reward) * traj.dt,
        "mean_return": episode_return(traj.reward),
        "reward_terms": reward_term_sums(traj.reward_terms),
        "vel_tracking": vel_tracking(traj.commands[k:, :2], traj.base_lin_vel[k:, :2], sigma),
        "vel_error_mps": vel_error(traj.commands[k:, :2], traj.base_lin_vel[k:, :2]),
        "mean_joint_power_w": float(np.mean(power)),
        "energy_j": energy,
        "energy_per_m": energy / dist if dist > 1e-9 else float("inf"),
        "cost_of_transport": cost_of_transport(energy, traj.mass_kg, dist),
        "distance_m": dist,
        "lateral_m": lat,
        "path_m": path_length(traj.base_pos),
        "falls": falls(traj.terminated),
        "gait_hz": dominant_frequency(traj.joint_pos[k:], traj.dt),
        "contact_fraction": contact_fraction(traj.foot_contact[k:]),
        "air_time_s": mean_air_time(traj.foot_contact[k:], traj.dt),
        "speed_limit_frac": speed_limit_fraction(traj.joint_vel[k:], speed_limit),
        "foot_slip_mps": foot_slip(traj.foot_slip, k),
    }


def summarize_grid(
    trajs: Sequence[Trajectory], *, speed_limit: float, sigma: float = 0.25, skip_s: float = 0.0
) -> dict[str, Any]:
    """Metrics over a grid of commands (one trajectory per command): means of the per-episode values.

    ``vel_error_mps`` is the mean ‖v* − v‖ over all samples of all grid episodes;
    ``mean_vel_error_mps`` the mean over commands of ‖v* − v̄‖ with v̄ the episode's mean velocity —
    what is left of the error once the surge and sway within each stride are averaged out (by
    Jensen's inequality never above ``vel_error_mps``); ``falls`` is the total;
    ``contact_fraction`` is averaged foot by foot.
    """
    if not trajs:
        raise InputError("summarize_grid(): no trajectories")
    rows = [summarize(t, speed_limit=speed_limit, sigma=sigma, skip_s=skip_s) for t in trajs]
    k = [min(int(round(skip_s / t.dt)), len(t.reward) - 1) for t in trajs]
    cmd = np.concatenate([t.commands[i:, :2] for t, i in zip(trajs, k)])
    vel = np.concatenate([t.base_lin_vel[i:, :2] for t, i in zip(trajs, k)])
    scalar = ["mean_return", "vel_tracking", "mean_joint_power_w", "gait_hz", "air_time_s", "speed_limit_frac"]
    out: dict[str, Any] = {name: float(np.mean([r[name] for r in rows])) for name in scalar}
    out["vel_error_mps"] = vel_error(cmd, vel)
    out["foot_slip_mps"] = mean_or_none([r["foot_slip_mps"] for r in rows])
    # per command: (vx*, vy*) and the mean velocity reached, for the reachable-set floor
    out["per_command"] = [
        {"command": [float(v) for v in t.commands[i, :3]], "mean_vel_xy": [float(v) for v in t.base_lin_vel[i:, :2].mean(0)],
         "vel_error_mps": vel_error(t.commands[i:, :2], t.base_lin_vel[i:, :2]), "falls": r["falls"],
         "foot_slip_mps": r["foot_slip_mps"]}
        for t, i, r in zip(trajs, k, rows)
    ]
    out["mean_vel_error_mps"] = float(np.mean([
        np.linalg.norm(np.asarray(c["command"][:2]) - np.asarray(c["mean_vel_xy"])) for c in out["per_command"]]))
    out["falls"] = int(sum(r["falls"] for r in rows))
    out["contact_fraction"] = [float(v) for v in np.mean([r["contact_fraction"] for r in rows], axis=0)]
    out["commands"] = len(rows)
    return out


def reach_error_floor(commands_xy: np.ndarray, reach_xy: np.ndarray) -> float:
    """Mean distance (m/s) from commands (K, 2) to the convex hull of reachable velocities (M, 2) and 0.

    The velocity-tracking error a robot cannot beat if its velocities stay inside that hull:
    e.g. a robot that tops out at 0.3 m/s along each axis cannot get below ≈ 0.2 m/s mean error
    over a ±0.45 m/s grid whose corners ask for 0.64 m/s.
    """
    from scipy.spatial import ConvexHull, QhullError

    cmd = np.atleast_2d(np.asarray(commands_xy, dtype=np.float64))
    pts = np.vstack([np.zeros((1, 2)), np.atleast_2d(np.asarray(reach_xy, dtype=np.float64))])
    try:
        hull = ConvexHull(pts)
    except (QhullError, ValueError):  # degenerate (a point or a segment): distance to the segment hull
        seg = [(pts[i], pts[j]) for i in range(len(pts)) for j in range(i + 1, len(pts))] or [(pts[0], pts[0])]
        return float(np.mean([min(_point_segment(c, a, b) for a, b in seg) for c in cmd]))
    inside = (cmd @ hull.equations[:, :2].T + hull.equations[:, 2]).max(axis=1) <= 1e-12
    edges = [(pts[i], pts[j]) for i, j in hull.simplices]
    dist = [0.0 if ok else min(_point_segment(c, a, b) for a, b in edges) for c, ok in zip(cmd, inside)]
    return float(np.mean(dist))


def _point_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    t = 0.0 if not ab.any() else float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


#: the reachable command grid (issue 17): what a robot of this size can follow
REACHABLE_VX = (-0.3, -0.15, 0.0, 0.15, 0.3)
REACHABLE_VY = (-0.15, 0.0, 0.15)
REACHABLE_YAW = (-0.5, 0.0, 0.5)
#: lever arm (m) turning a yaw-rate error (rad/s) into a speed error (m/s)
YAW_LEVER_M = 0.25


def reachable_grid() -> np.ndarray:
    """The 45 commands (vx, vy, yaw) of the reachable grid: vx ±0.3/±0.15/0, vy ±0.15/0, yaw ±0.5/0."""
    g = np.stack(np.meshgrid(REACHABLE_VX, REACHABLE_VY, REACHABLE_YAW, indexing="ij"), -1).reshape(-1, 3)
    return g.astype(np.float64)


def mean_command_error(traj: Trajectory, skip: int = 0, lever_m: float = YAW_LEVER_M) -> float:
    """‖(vx* − v̄x, vy* − v̄y, lever·(ω* − ω̄))‖ with v̄, ω̄ the episode's mean velocities after ``skip`` samples."""
    cmd = traj.commands[skip:].mean(0)
    vel = traj.base_lin_vel[skip:, :2].mean(0)
    yaw = float(np.mean(traj.yaw_rate[skip:])) if traj.yaw_rate is not None else 0.0
    err = np.array([cmd[0] - vel[0], cmd[1] - vel[1], lever_m * (cmd[2] - yaw)])
    return float(np.linalg.norm(err))


def standing_reachable_error(lever_m: float = YAW_LEVER_M) -> float:
    """The :func:`reachable_grid`'s mean error of a robot that does not move: the mean of ‖(vx, vy, lever·yaw)‖
    over its commands (what the zero-action baseline measures, up to its drift)."""
    g = reachable_grid() * np.array([1.0, 1.0, lever_m])
    return float(np.mean(np.linalg.norm(g, axis=1)))


def command_grid(vx_max: float, vy_max: float, yaw_max: float, levels: int = 3) -> np.ndarray:
    """A fixed grid of commands covering ±ranges: ``levels`` values per axis → (levels³, 3) (vx, vy, yaw)."""
    if levels < 1:
        raise InputError(f"command_grid(): levels {levels} must be ≥ 1")
    axes = [np.linspace(-m, m, levels) if levels > 1 else np.zeros(1) for m in (vx_max, vy_max, yaw_max)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    return g.astype(np.float64)


def rollout_arrays(env, actor, steps: int, keys: Sequence[Any]) -> dict[Any, np.ndarray]:
    """Run one deterministic rollout of ``steps`` control steps (no auto-reset) and return the requested
    tensordict entries as numpy arrays of shape (*env.batch_size, T, ...).

    Env-agnostic: the keys (e.g. ``("next", "base_pos")``) are whatever the env writes. Samples of
    an env after its first ``done`` are not meaningful; cut them with :func:`first_done_index`.
    """
    import torch
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(steps, actor, break_when_any_done=False, auto_reset=True)
    return {k: td.get(k).cpu().numpy() for k in keys}


def first_done_index(done: np.ndarray) -> int:
    """Samples to keep from a (T,) done flag: up to and including the first True (all if none)."""
    idx = np.flatnonzero(np.asarray(done, dtype=bool).reshape(-1))
    return int(idx[0]) + 1 if idx.size else int(np.asarray(done).reshape(-1).shape[0])


@contextlib.contextmanager
def _without_log_prob(actor) -> Iterator[None]:
    """Deterministic evaluation needs no log-probability: switch it off on the actor's probabilistic
    modules for the duration (the same actions, about half the actor's cost)."""
    mods = [m for m in actor.modules() if getattr(m, "return_log_prob", False)] if hasattr(actor, "modules") else []
    for m in mods:
        m.return_log_prob = False
    try:
        yield
    finally:
        for m in mods:
            m.return_log_prob = True


# --------------------------------------------------------------------------- batched locomotion env
def record_batched(
    env,
    actor,
    steps: int,
    commands: np.ndarray | None = None,
    *,
    heading: np.ndarray | None = None,
    slip_every: int = 0,
) -> list[Trajectory]:
    """Deterministic episodes of a :class:`t2r.sim.batched.BatchedLocomotionEnv`, one per env.

    ``commands`` (N, 3) holds (vx, vy, yaw-rate) fixed for the whole episode (no resampling);
    with ``heading`` (N,) the yaw rate instead steers to that heading (legged_gym heading mode,
    how the forward test keeps a straight line); ``None`` keeps the env's own command process.
    Each trajectory stops at its first done. Reads the env through ``reset``/``step``,
    ``set_commands`` (when the env has it) and the read-only hooks ``qpos_qvel()``, ``index``,
    ``core`` (commands, foot contacts) and ``model``;
    joint power is the env's own ``joint_power`` output (torques are not exposed, so
    ``joint_torque`` is zero). With ``slip_every`` k > 0 every k-th step's state is replayed
    through ``mj_forward`` for the feet's contact-point speeds (``Trajectory.foot_slip``;
    ≈ 0.3 ms per sampled env step).
    """
    import dataclasses

    import torch
    from tensordict import TensorDictBase
    from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

    from t2r.sim.observations import BaseState
    from t2r.sim.reach import slip_along

    core, n = env.core, env.n
    hook = hasattr(env, "set_commands")  # public hook of BatchedLocomotionEnv; else reach into the core
    saved = (core.ranges, core.commands.ranges)
    if commands is not None:
        commands = np.broadcast_to(np.asarray(commands, dtype=float), (n, 3))
        if not hook:
            ranges = dataclasses.replace(core.ranges, resample_steps=10**9, heading_mode=heading is not None)
            core.ranges = core.commands.ranges = ranges
    keys = ("pos", "vel", "yaw", "cmd", "qp", "qv", "foot", "r", "terms", "pw", "term", "done", "fq", "fv")
    rec: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    try:
        td: TensorDictBase = env.reset()
        if commands is not None and hook:
            head = None if heading is None else np.broadcast_to(heading, (n,))
            td["observation"] = env.set_commands(commands, head).to(td["observation"].dtype)
        elif commands is not None:
            core.commands.cmd[:, :3] = commands
            core.commands.cmd[:, 3] = 0.0 if heading is None else np.broadcast_to(heading, (n,))
            qpos, qvel = env.qpos_qvel()
            td["observation"] = torch.as_tensor(core.observe(qpos, qvel), dtype=td["observation"].dtype)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC), _without_log_prob(actor):
            for _ in range(steps):
                td = env.step(actor(td))
                nxt = td["next"]
                qpos, qvel = env.qpos_qvel()
                s = BaseState.from_qpos_qvel(qpos, qvel, env.index)
                rec["pos"].append(s.base_pos.copy())
                rec["vel"].append(s.lin_vel.copy())
                rec["yaw"].append(s.ang_vel[:, 2].copy())
                rec["cmd"].append(core.commands.cmd[:, :3].copy())
                rec["qp"].append(s.joint_pos.copy())
                rec["qv"].append(s.joint_vel.copy())
                rec["foot"].append(core.last_contact.copy())
                rec["r"].append(nxt["reward"].reshape(n).numpy().copy())
                rec["terms"].append(nxt["reward_terms"].numpy().copy())
                rec["pw"].append(nxt["joint_power"].reshape(n).numpy().copy())
                rec["term"].append(nxt["terminated"].reshape(n).numpy().copy())
                rec["done"].append(nxt["done"].reshape(n).numpy().copy())
                if slip_every and len(rec["done"]) % slip_every == 0:
                    rec["fq"].append(qpos.copy())
                    rec["fv"].append(qvel.copy())
                td = step_mdp(td)
    finally:
        if hook and commands is not None:
            env.set_commands(None)
        else:
            core.ranges, core.commands.ranges = saved
    arr = {k: np.stack(v, axis=1) for k, v in rec.items() if v}  # (N, T, ...)
    dt = core.control_dt
    mass = float(np.sum(env.model.body_mass))
    names = list(core.term_names)
    out = []
    for i in range(n):
        t = first_done_index(arr["done"][i])
        slip = None
        if "fq" in arr:  # sampled steps k·slip_every − 1 (0-based) before the episode's end
            slip = np.full((t, len(env.index.foot_body)), np.nan)
            rows = np.arange(slip_every - 1, t, slip_every)
            slip[rows] = slip_along(env.model, env.index.foot_body, arr["fq"][i, : rows.size], arr["fv"][i, : rows.size])
        out.append(
            Trajectory(
                dt=dt,
                base_pos=arr["pos"][i, :t],
                base_lin_vel=arr["vel"][i, :t],
                commands=arr["cmd"][i, :t],
                joint_pos=arr["qp"][i, :t],
                joint_vel=arr["qv"][i, :t],
                joint_torque=np.zeros_like(arr["qv"][i, :t]),
                foot_contact=arr["foot"][i, :t],
                reward=arr["r"][i, :t],
                reward_terms={name: arr["terms"][i, :t, j] for j, name in enumerate(names)},
                terminated=arr["term"][i, :t],
                mass_kg=mass,
                joint_power=arr["pw"][i, :t],
                foot_slip=slip,
                yaw_rate=arr["yaw"][i, :t],
            )
        )
    return out


#: env seed offsets of the episodes that choose the kept policy (validation) and of those that
#: report it (test): figures from the episodes that chose a policy flatter it
VALIDATION_SEED, TEST_SEED = 10_000, 20_000
#: the figures of a validation row kept beside the held-out test
VALIDATION_KEYS = ("mean_return", "distance_m", "lateral_m", "falls", "vel_error_mps", "grid_mean_return",
                   "val_mean_return")


#: the scalar metrics of :func:`forward_test`
FORWARD_KEYS = ("distance_m", "lateral_m", "vel_error_mps", "gait_hz", "speed_limit_frac", "mean_joint_power_w")


def forward_test(make_env, actor, *, speed_limit: float, vx: float = 0.3, seconds: float = 20.0,
                 n: int = FORWARD_EPISODES):
    """Forward test: ``n`` envs at command (vx, 0, 0) with heading target 0 for ``seconds`` → mean metrics.

    Returns distance_m, lateral_m, vel_error_mps, gait_hz, speed_limit_frac, mean_joint_power_w
    and foot_slip_mps (means over envs), falls (sum) and contact_fraction (per foot, mean over envs).
    """
    env = make_env(n)
    try:
        steps = int(round(seconds / env.core.control_dt))
        trajs = record_batched(env, actor, steps, np.array([vx, 0.0, 0.0]), heading=np.zeros(env.n),
                               slip_every=SLIP_EVERY)
    finally:
        env.close()
    rows = [summarize(t, speed_limit=speed_limit) for t in trajs]
    out: dict[str, Any] = {k: float(np.mean([r[k] for r in rows])) for k in FORWARD_KEYS}
    out["foot_slip_mps"] = mean_or_none([r["foot_slip_mps"] for r in rows])
    out["falls"] = int(sum(r["falls"] for r in rows))
    out["contact_fraction"] = [float(v) for v in np.mean([r["contact_fraction"] for r in rows], axis=0)]
    return out


def validation_summary(row: dict[str, Any]) -> dict[str, Any]:
    """The selection figures of an evaluation row (those of :data:`VALIDATION_KEYS` it has)."""
    return {k: row[k] for k in VALIDATION_KEYS if k in row}


def locomotion_eval(
    make_env,
    actor,
    *,
    speed_limit: float,
    vx: float = 0.3,
    seconds: float = 20.0,
    grid: np.ndarray | None = None,
    sigma: float = 0.25,
    reach_xy: Sequence[Sequence[float]] | None = None,
    forward_episodes: int = FORWARD_EPISODES,
    slip_every: int = SLIP_EVERY,
    reachable: bool = False,
    play_grid: bool = True,
) -> dict[str, Any]:
    """The `--json` eval block for a robot: forward test + command-grid tracking error.

    With ``play_grid`` False the grid is not played: the keys it makes are absent and
    ``val_mean_return`` is the forward test's ``mean_return``.

    With ``reachable``, also the :func:`reachable_grid` (45 commands a robot of this size can
    follow, held fixed for ``seconds``): ``reachable_vel_error_mps`` is the mean over its
    commands of :func:`mean_command_error` (yaw error × :data:`YAW_LEVER_M`) after a 2 s start,
    ``reachable_falls`` their falls and ``reachable`` the per-command rows.

    ``make_env(n)`` builds a batched env with n envs. Forward test: ``forward_episodes`` envs
    (other reset noise each) at (vx, 0, 0) with heading target 0 for ``seconds`` → means of
    :func:`summarize` (``falls`` summed; ``foot_slip_mps`` from every ``slip_every``-th step, 0 =
    not measured). Grid:
    ``grid`` (K, 3) commands (default :func:`command_grid` over the env's command ranges, 3
    levels) held fixed → ``vel_error_mps``, ``mean_vel_error_mps`` (see :func:`summarize_grid`)
    and ``grid_vel_tracking``; ``vel_error_floor_mps`` is
    :func:`reach_error_floor` of the grid against the convex hull of the mean velocities the
    policy reached on it (and the velocities ``reach_xy``, e.g. the gait prior's speeds): the
    part of the error that is a speed limit rather than poor tracking. ``grid`` lists the
    commands with their mean velocity and error. ``val_mean_return`` is the mean return over all
    validation episodes (forward test and grid), a ``ppo.keep_best`` score that also sees heading
    hold, which the fixed-yaw-rate grid does not.
    """
    env = make_env(forward_episodes)
    steps = int(round(seconds / env.core.control_dt))
    fwd = record_batched(env, actor, steps, np.array([vx, 0.0, 0.0]), heading=np.zeros(env.n), slip_every=slip_every)
    rows = [summarize(t, speed_limit=speed_limit, sigma=sigma) for t in fwd]
    out: dict[str, Any] = {}
    for key in ("mean_return", "distance_m", "lateral_m", "vel_tracking", "mean_joint_power_w", "energy_per_m",
                "cost_of_transport", "gait_hz", "air_time_s", "speed_limit_frac"):
        out[key] = float(np.mean([r[key] for r in rows]))
    out["foot_slip_mps"] = mean_or_none([r["foot_slip_mps"] for r in rows])
    out["falls"] = int(sum(r["falls"] for r in rows))
    out["contact_fraction"] = [float(v) for v in np.mean([r["contact_fraction"] for r in rows], axis=0)]
    terms = rows[0]["reward_terms"]
    out["reward_terms"] = {k: float(np.mean([r["reward_terms"][k] for r in rows])) for k in terms}
    env.close()
    if not play_grid:
        out["val_mean_return"] = out["mean_return"]
        if reachable:
            out.update(reachable_eval(make_env, actor, seconds=seconds, speed_limit=speed_limit))
        return out
    if grid is None:
        rg = env.core.ranges
        grid = command_grid(rg.lin_vel_x, rg.lin_vel_y, rg.ang_vel_yaw, levels=3)
    genv = make_env(len(grid))
    grid_trajs = record_batched(genv, actor, steps, np.asarray(grid), slip_every=slip_every)
    g = summarize_grid(grid_trajs, speed_limit=speed_limit, sigma=sigma)
    genv.close()
    out["vel_error_mps"] = g["vel_error_mps"]
    out["mean_vel_error_mps"] = g["mean_vel_error_mps"]
    out["grid_vel_tracking"] = g["vel_tracking"]
    out["grid_mean_return"] = g["mean_return"]  # the training objective over the grid (a validation score)
    # every validation episode counts once: the heading-mode forward test and the fixed-command grid
    n_fwd, n_grid = len(rows), len(grid_trajs)
    out["val_mean_return"] = (n_fwd * out["mean_return"] + n_grid * g["mean_return"]) / (n_fwd + n_grid)
    out["grid_falls"] = g["falls"]
    out["grid_foot_slip_mps"] = g["foot_slip_mps"]
    # what no policy staying inside the velocities this one reached could beat (plus extra known speeds)
    reached = np.array([c["mean_vel_xy"] for c in g["per_command"]] + [list(v) for v in (reach_xy or [])])
    cmds = np.array([c["command"][:2] for c in g["per_command"]])
    out["vel_error_floor_mps"] = reach_error_floor(cmds, reached)
    out["grid"] = g["per_command"]
    if reachable:
        out.update(reachable_eval(make_env, actor, seconds=seconds, speed_limit=speed_limit))
    return out


def reachable_eval(make_env, actor, *, seconds: float, speed_limit: float, skip_s: float = 2.0) -> dict[str, Any]:
    """Mean-velocity tracking error over the :func:`reachable_grid` (see :func:`locomotion_eval`)."""
    grid = reachable_grid()
    env = make_env(len(grid))
    try:
        steps = int(round(seconds / env.core.control_dt))
        trajs = record_batched(env, actor, steps, grid)
    finally:
        env.close()
    skip = int(round(skip_s / trajs[0].dt))
    errors = [mean_command_error(t, min(skip, max(len(t.reward) - 1, 0))) for t in trajs]
    return {
        "reachable_vel_error_mps": float(np.mean(errors)),
        "reachable_falls": int(sum(falls(t.terminated) for t in trajs)),
        "reachable": [{"command": [float(v) for v in c], "error_mps": e} for c, e in zip(grid, errors)],
    }
