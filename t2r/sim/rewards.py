"""Reward terms: a registry of small pure vectorised functions, each configured by its own entry.

Each term maps a :class:`RewardContext` (arrays over N envs: the physical state) and its own
parameters (a mapping, e.g. ``{"sigma": 0.25}``) to an (N,) array. ``sim.rewards.<term>`` holds
the term's weight and parameters (IsaacLab's shape: one config entry per term). The reward of a
control step is ``Σ_k w_k · term_k · dt`` (dt = control period), clipped at ≥ 0 when
``only_positive_rewards`` (DESIGN §4, official Text2Robot code / legged_gym); zero-weight terms are
not computed. Adding a term = one function here + one entry class in :class:`~t2r.config.RewardsConfig`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from t2r.config import RewardsConfig


@dataclass
class RewardContext:
    """The physical state the reward terms read, for N envs (SI units, body frame velocities).

    The terms' parameters (σ, targets, scales) are not here: each term gets its own from its
    ``sim.rewards`` entry.
    """

    commands: np.ndarray  # (N, 3) vx, vy (m/s), yaw rate (rad/s)
    lin_vel: np.ndarray  # (N, 3) m/s
    ang_vel: np.ndarray  # (N, 3) rad/s
    gravity: np.ndarray  # (N, 3) projected unit gravity
    torques: np.ndarray  # (N, J) net servo torque, N·m
    joint_vel: np.ndarray  # (N, J) rad/s
    last_joint_vel: np.ndarray  # (N, J) rad/s
    actions: np.ndarray  # (N, J)
    last_actions: np.ndarray  # (N, J)
    first_contact: np.ndarray  # (N, F) bool: foot touched down this step
    air_time: np.ndarray  # (N, F) s in the air before this touch-down
    first_liftoff: np.ndarray  # (N, F) bool: foot lifted off this step
    stance_time: np.ndarray  # (N, F) s on the ground before this lift-off
    dt: float  # control period, s
    contact: np.ndarray | None = None  # (N, F) bool foot contact now
    tracked_vel: np.ndarray | None = None  # (N, 3) vx, vy, yaw rate averaged over the tracking window
    heading_error: np.ndarray | None = None  # (N,) wrap(heading target − heading), rad (None: no heading mode)

    @property
    def track_xy(self) -> np.ndarray:
        """(N, 2) body vx, vy the tracking terms compare with the command.

        The instantaneous velocity (the paper's) or, with ``sim.tracking_window_s > 0``, its
        moving average over about a gait cycle — a walking body surges and yaws within every
        stride, and an instantaneous kernel pays a robot more for standing than for a gait whose
        mean velocity is right.
        """
        return self.lin_vel[:, :2] if self.tracked_vel is None else self.tracked_vel[:, :2]

    @property
    def track_yaw(self) -> np.ndarray:
        """(N,) yaw rate the tracking term compares with the command (see :attr:`track_xy`)."""
        return self.ang_vel[:, 2] if self.tracked_vel is None else self.tracked_vel[:, 2]


#: a term's own parameters (its ``sim.rewards`` entry less the weight)
Params = Mapping[str, Any]
RewardFn = Callable[[RewardContext, Params], np.ndarray]


def tracking_lin_vel(c: RewardContext, p: Params) -> np.ndarray:
    """exp(−‖v*_xy − v_xy‖² / ``sigma``)."""
    return np.exp(-np.sum((c.commands[:, :2] - c.track_xy) ** 2, axis=1) / p["sigma"])


def tracking_ang_vel(c: RewardContext, p: Params) -> np.ndarray:
    """exp(−(ω*_z − ω_z)² / ``sigma``) (:func:`reward_terms` turns a null σ into the linear term's)."""
    return np.exp(-((c.commands[:, 2] - c.track_yaw) ** 2) / p["sigma"])


def lin_vel_z(c: RewardContext, p: Params) -> np.ndarray:
    """v_z² (m²/s²)."""
    return c.lin_vel[:, 2] ** 2


def ang_vel_xy(c: RewardContext, p: Params) -> np.ndarray:
    """‖ω_xy‖² (rad²/s²)."""
    return np.sum(c.ang_vel[:, :2] ** 2, axis=1)


def orientation(c: RewardContext, p: Params) -> np.ndarray:
    """‖g_xy‖² of the projected gravity (0 when level)."""
    return np.sum(c.gravity[:, :2] ** 2, axis=1)


def torques(c: RewardContext, p: Params) -> np.ndarray:
    """‖τ‖² (N²·m²)."""
    return np.sum(c.torques**2, axis=1)


def dof_acc(c: RewardContext, p: Params) -> np.ndarray:
    """‖q̈‖² with q̈ = Δq̇ / dt (rad²/s⁴)."""
    return np.sum(((c.last_joint_vel - c.joint_vel) / c.dt) ** 2, axis=1)


def action_rate(c: RewardContext, p: Params) -> np.ndarray:
    """‖a − a_prev‖²."""
    return np.sum((c.last_actions - c.actions) ** 2, axis=1)


def _moving(c: RewardContext, min_command: float) -> np.ndarray:
    """(N,) bool: the xy command is above ``min_command`` (m/s)."""
    return np.linalg.norm(c.commands[:, :2], axis=1) > min_command


def feet_air_time(c: RewardContext, p: Params) -> np.ndarray:
    """Σ_feet (t_air − ``target_s``) at touch-down; 0 when ‖cmd_xy‖ ≤ ``min_command``."""
    return np.sum((c.air_time - p["target_s"]) * c.first_contact, axis=1) * _moving(c, p["min_command"])


def feet_stance_time(c: RewardContext, p: Params) -> np.ndarray:
    """Σ_feet (t_stance − ``target_s``) at lift-off; 0 when ‖cmd_xy‖ ≤ ``min_command``."""
    return np.sum((c.stance_time - p["target_s"]) * c.first_liftoff, axis=1) * _moving(c, p["min_command"])


def _along_fraction(c: RewardContext, cmd: np.ndarray, min_command: float) -> np.ndarray:
    """(track_xy · ĉmd) / ‖cmd‖ clipped to [−1, 1]; 0 when ‖cmd_xy‖ ≤ ``min_command``."""
    safe = np.maximum(np.linalg.norm(cmd, axis=1), 1e-9)
    along = np.sum(c.track_xy * cmd, axis=1) / safe
    return np.where(_moving(c, min_command), np.clip(along / safe, -1.0, 1.0), 0.0)


def _across_fraction(c: RewardContext, cmd: np.ndarray, min_command: float) -> np.ndarray:
    """|track_xy × ĉmd| / ‖cmd‖ clipped to [0, 1]; 0 when ‖cmd_xy‖ ≤ ``min_command``."""
    speed = np.maximum(np.linalg.norm(cmd, axis=1), 1e-9)
    across = np.abs(c.track_xy[:, 0] * cmd[:, 1] - c.track_xy[:, 1] * cmd[:, 0]) / speed
    return np.where(_moving(c, min_command), np.clip(across / speed, 0.0, 1.0), 0.0)


#: rad: the heading error :func:`lin_vel_path_cross` counts at most (beyond it the robot is turning
#: towards a new target, and walking on while it turns must not be priced as drift)
PATH_HEADING_CLIP = 0.15


def lin_vel_path_cross(c: RewardContext, p: Params) -> np.ndarray:
    """Base speed across the *world* direction the command asks for, over the commanded speed, in [0, 1].

    In heading mode the command means "walk at (vx, vy) in the frame of the heading target", so
    the path runs along the command rotated by the heading error e = wrap(heading* − heading);
    seen from the body, that direction is R(e)·(vx, vy). This term is the base speed across that
    direction (e clipped to ±:data:`PATH_HEADING_CLIP`) over the commanded speed, 0 when
    ‖cmd_xy‖ ≤ ``min_command``: linear in the sideways speed, it prices the crab and the standing
    heading offset together — exactly the rate at which a forward test drifts sideways — where
    the exponential tracking kernel cannot see a crab of a few cm/s and the yaw-rate kernel
    cannot see a heading held 0.1 rad off (see :func:`heading_error`). Without heading mode the
    direction is the body-frame command's.
    """
    return _across_fraction(c, _path_command(c, PATH_HEADING_CLIP), p["min_command"])


def _path_command(c: RewardContext, clip: float | None) -> np.ndarray:
    """(N, 2) the xy command seen from the body along the heading target's frame: R(e)·(vx, vy).

    e = wrap(heading* − heading), clipped to ±``clip`` (None: unclipped); the body command
    itself without heading mode.
    """
    cmd = c.commands[:, :2]
    if c.heading_error is None:
        return cmd
    e = c.heading_error if clip is None else np.clip(c.heading_error, -clip, clip)
    cos, sin = np.cos(e), np.sin(e)
    return np.stack([cos * cmd[:, 0] - sin * cmd[:, 1], sin * cmd[:, 0] + cos * cmd[:, 1]], axis=1)


def lin_vel_path_progress(c: RewardContext, p: Params) -> np.ndarray:
    """Base speed along the *world* path the command asks for, over the commanded speed, in [−1, 1].

    The base speed along the command turned by the full heading error (see
    :func:`lin_vel_path_cross`) over the commanded speed, 0 when ‖cmd_xy‖ ≤ ``min_command``.
    Linear in speed, so unlike the exponential tracking kernel it pays for the first centimetres
    per second of progress, and the cap at 1 leaves nothing to gain from overshooting the
    command. A robot that walks its body-frame command while its heading wanders is paid only
    for the part of its speed that follows the path (cos e), so turning away from the heading
    target costs progress. Without heading mode the path is the body-frame command's direction.
    """
    return _along_fraction(c, _path_command(c, None), p["min_command"])


def progress_gate(c: RewardContext, min_command: float) -> np.ndarray:
    """(N,) clip(speed along the commanded path / commanded speed, 0, 1) (:func:`lin_vel_path_progress`'s
    fraction), 1 while ‖cmd_xy‖ ≤ ``min_command`` (a stand or a turn on the spot: nothing to progress along).

    A term with ``gated: true`` is multiplied by it (:func:`compute_rewards`), so a robot that stands on a
    walking command earns nothing from that term, and one that walks half the commanded speed half of it.
    """
    along = _along_fraction(c, _path_command(c, None), min_command)
    return np.where(_moving(c, min_command), np.clip(along, 0.0, 1.0), 1.0)


def _abs_heading_error(c: RewardContext) -> np.ndarray:
    """(N,) |wrap(heading* − heading)| (rad) in heading mode, else 0."""
    if c.heading_error is None:
        return np.zeros(c.commands.shape[0])
    return np.abs(c.heading_error)


def heading_error(c: RewardContext, p: Params) -> np.ndarray:
    """|wrap(heading* − heading)| (rad) in heading mode, else 0.

    A linear price on the heading error itself (use a negative weight). Heading mode turns the
    error into a yaw-rate command of 0.5 × error, and the yaw kernel barely notices a miss of
    that size: a 0.1 rad error asks 0.05 rad/s, which exp(−0.05²/0.25) pays 99 %. Yet 0.1 rad
    held over a 5.5 m walk is 0.55 m of lateral drift.
    """
    return _abs_heading_error(c)


def heading_hold(c: RewardContext, p: Params) -> np.ndarray:
    """exp(−|wrap(heading* − heading)| / ``scale_rad``) in heading mode, else 0.

    The heading price of :func:`heading_error` as a *reward* (use a positive weight w): near the
    target it falls off linearly at w / scale per radian, like a price of that weight, but it
    never goes below 0. The total reward is clipped at ≥ 0, and a linear price makes it negative
    — a zero reward, no gradient — wherever the robot is still turning towards a fresh heading
    target: with ``heading_error`` −2 and ``lin_vel_path_cross`` −5 that was 94 % of the peer
    frog's training steps under its gait prior, against 19 % without them.
    """
    if c.heading_error is None:
        return np.zeros(c.commands.shape[0])
    return np.exp(-_abs_heading_error(c) / p["scale_rad"])


def lin_vel_path_straight(c: RewardContext, p: Params) -> np.ndarray:
    """exp(−cross / ``scale``), cross the fraction of :func:`lin_vel_path_cross`; 0 standing.

    The drift price of :func:`lin_vel_path_cross` as a reward that stays ≥ 0 (positive weight;
    see :func:`heading_hold`): near a straight path it falls off at weight / scale per unit of
    cross-speed fraction. "Standing" is ‖cmd_xy‖ ≤ ``min_command``.
    """
    moving = _moving(c, p["min_command"])
    cross = _across_fraction(c, _path_command(c, PATH_HEADING_CLIP), p["min_command"])
    return np.where(moving, np.exp(-cross / p["scale"]), 0.0)


def joint_power(c: RewardContext, p: Params) -> np.ndarray:
    """Σ|q̇·τ| (W), mechanical power of the servos."""
    return np.sum(np.abs(c.joint_vel * c.torques), axis=1)


#: the registry; keys match the entries of :class:`~t2r.config.RewardsConfig`
REWARD_TERMS: dict[str, RewardFn] = {
    "tracking_lin_vel": tracking_lin_vel,
    "tracking_ang_vel": tracking_ang_vel,
    "lin_vel_z": lin_vel_z,
    "ang_vel_xy": ang_vel_xy,
    "orientation": orientation,
    "torques": torques,
    "dof_acc": dof_acc,
    "action_rate": action_rate,
    "feet_air_time": feet_air_time,
    "feet_stance_time": feet_stance_time,
    "joint_power": joint_power,
    "lin_vel_path_cross": lin_vel_path_cross,
    "lin_vel_path_progress": lin_vel_path_progress,
    "heading_error": heading_error,
    "heading_hold": heading_hold,
    "lin_vel_path_straight": lin_vel_path_straight,
}


def reward_terms(cfg: RewardsConfig) -> dict[str, dict[str, Any]]:
    """``sim.rewards`` as ``{term: {"weight": w, param: value, ...}}`` for :func:`compute_rewards`.

    Read once when an env is built. ``tracking_ang_vel.sigma`` null is the linear term's σ (the
    official code uses one σ for both).
    """
    terms = cfg.model_dump()
    yaw = terms["tracking_ang_vel"]
    if yaw["sigma"] is None:
        yaw["sigma"] = terms["tracking_lin_vel"]["sigma"]
    return terms


#: entry keys that compute_rewards reads itself (the term function gets the others)
_NOT_PARAMS = ("weight", "gated", "gate_min_command")


def compute_rewards(
    ctx: RewardContext, terms: Mapping[str, Mapping[str, Any]], only_positive: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """(total (N,), weighted terms (N, len(REWARD_TERMS)) in registry order), each × dt.

    ``terms`` maps a term name to its entry ``{"weight": w, **params}`` (see :func:`reward_terms`);
    the function gets the params. Terms with weight 0 (or no entry) are not computed (their
    column is 0); joint power, which the evaluation reports, comes from the env itself. An entry with
    ``gated: true`` is multiplied by :func:`progress_gate` (at its ``gate_min_command``).
    """
    names = list(REWARD_TERMS)
    unknown = set(terms) - set(names)
    if unknown:
        raise KeyError(f"unknown reward terms {sorted(unknown)}; known: {names}")
    n = ctx.commands.shape[0]
    weighted = np.zeros((n, len(names)))
    gates: dict[float, np.ndarray] = {}  # progress_gate by its min_command, computed once per call
    for k, name in enumerate(names):
        entry = terms.get(name)
        w = 0.0 if entry is None else entry["weight"]
        if w != 0.0:
            params = {key: value for key, value in entry.items() if key not in _NOT_PARAMS}
            value = REWARD_TERMS[name](ctx, params)
            if entry.get("gated"):
                at = entry["gate_min_command"]
                if at not in gates:
                    gates[at] = progress_gate(ctx, at)
                value = value * gates[at]
            weighted[:, k] = value * (w * ctx.dt)
    total = weighted.sum(axis=1)
    if only_positive:
        total = np.maximum(total, 0.0)
    return total, weighted


def raw_terms(ctx: RewardContext, terms: Mapping[str, Mapping[str, Any]]) -> dict[str, np.ndarray]:
    """Unweighted values of every term with its params from ``terms`` (for logging, e.g. joint power in W)."""
    return {
        name: fn(ctx, {key: value for key, value in terms[name].items() if key not in _NOT_PARAMS})
        for name, fn in REWARD_TERMS.items()
    }
