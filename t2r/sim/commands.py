"""Velocity commands (vx, vy, yaw rate) with resampling and heading mode, vectorised.

Each env draws from its own ``numpy.random.Generator`` so that env i of a batch and a
single dm-control task seeded the same way see the same commands. Heading mode (legged_gym /
official Text2Robot code): a heading target is drawn and the yaw-rate command becomes
``clip(k·wrap(heading* − heading), ±yaw_max)`` every control step (except for draws that hold
their yaw rate, ``cmd_yaw_rate_fraction``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from t2r.config import SimConfig


@dataclass(frozen=True)
class CommandRanges:
    """Symmetric command bounds and the resampling/heading settings."""

    lin_vel_x: float  # m/s
    lin_vel_y: float  # m/s
    ang_vel_yaw: float  # rad/s
    heading_mode: bool
    heading_stiffness: float  # 1/s
    resample_steps: int  # control steps
    zero_below: float  # m/s
    heading_relative: bool = False  # heading targets drawn around the current heading (else absolute, ±π)
    heading_max: float = float(np.pi)  # rad: |target − current heading| ≤ this when heading_relative
    forward_fraction: float = 0.0  # share of draws that are straight-ahead commands (vx ∈ [0, max], vy 0)
    yaw_rate_fraction: float = 0.0  # share of draws that hold their yaw rate (no heading target: NaN), as the grid does
    lattice_fraction: float = 0.0  # share of draws at a node of ``lattice`` (holding its yaw rate)
    lattice: tuple[tuple[float, ...], ...] = ()  # node values of the vx, vy (m/s) and yaw-rate (rad/s) axes

    @classmethod
    def from_config(cls, cfg: SimConfig, robot_size_m: float) -> CommandRanges:
        """Ranges from config, scaled by sqrt(max bbox extent / 0.5 m) when configured."""
        scale = float(np.sqrt(robot_size_m / 0.5)) if cfg.cmd_scale_by_size else 1.0
        control_dt = cfg.dt * cfg.decimation
        return cls(
            lin_vel_x=cfg.cmd_lin_vel_x * scale,
            lin_vel_y=cfg.cmd_lin_vel_y * scale,
            ang_vel_yaw=cfg.cmd_ang_vel_yaw * scale,
            heading_mode=cfg.heading_mode,
            heading_stiffness=cfg.heading_stiffness,
            resample_steps=max(1, int(round(cfg.resampling_s / control_dt))),
            zero_below=cfg.cmd_zero_below,
            heading_relative=cfg.cmd_heading_relative,
            heading_max=cfg.cmd_heading_max,
            forward_fraction=cfg.cmd_forward_fraction,
            yaw_rate_fraction=cfg.cmd_yaw_rate_fraction,
            lattice_fraction=cfg.cmd_lattice_fraction,
            lattice=tuple(tuple(float(v) for v in axis) for axis in cfg.gait_prior.library_lattice),
        )


def wrap_to_pi(angle: np.ndarray) -> np.ndarray:
    """Wrap angles (rad) into [−π, π)."""
    return (angle + np.pi) % (2 * np.pi) - np.pi


def sample_command(rng: np.random.Generator, ranges: CommandRanges, heading_now: float = 0.0) -> np.ndarray:
    """One command ``[vx, vy, yaw_rate, heading_target]`` (m/s, m/s, rad/s, rad).

    With ``heading_relative`` the heading target lies within ±``heading_max`` of ``heading_now``
    (the evaluated tasks keep a heading; a fresh ±π target makes most of training a turn); with
    ``forward_fraction`` > 0 that share of the draws is straight ahead (vy 0, vx ≥ 0, heading kept),
    as the forward test is; with ``lattice_fraction`` > 0 that share of the other draws is a node of ``lattice``
    (each axis's value drawn uniformly; the gait library's nodes, where its teacher plays a measured gait) and
    holds its yaw rate; with ``yaw_rate_fraction`` > 0 that share of the (other) draws holds its yaw rate
    for the whole draw, as the command grid's episodes do: its heading target is NaN and heading mode leaves it.
    """
    vx, vy, yaw, heading = rng.uniform(-1.0, 1.0, size=4) * np.array(
        [ranges.lin_vel_x, ranges.lin_vel_y, ranges.ang_vel_yaw, np.pi]
    )
    if ranges.heading_relative:
        heading = float(wrap_to_pi(heading_now + heading / np.pi * ranges.heading_max))
    if ranges.forward_fraction > 0 and rng.uniform() < ranges.forward_fraction:
        vx, vy, heading = abs(vx), 0.0, heading_now
    elif ranges.lattice_fraction > 0 and rng.uniform() < ranges.lattice_fraction:
        vx, vy, yaw = (axis[rng.integers(len(axis))] for axis in ranges.lattice)
        heading = np.nan
    elif ranges.yaw_rate_fraction > 0 and rng.uniform() < ranges.yaw_rate_fraction:
        heading = np.nan
    if np.hypot(vx, vy) < ranges.zero_below:
        vx = vy = 0.0
    return np.array([vx, vy, yaw, heading])


def heading_yaw_command(heading_target: np.ndarray, heading: np.ndarray, ranges: CommandRanges) -> np.ndarray:
    """Yaw-rate command that turns the base towards ``heading_target`` (rad/s)."""
    yaw = ranges.heading_stiffness * wrap_to_pi(heading_target - heading)
    return np.clip(yaw, -ranges.ang_vel_yaw, ranges.ang_vel_yaw)


class CommandState:
    """Commands of N envs: ``cmd`` is (N, 4) = [vx, vy, yaw_rate, heading_target]."""

    def __init__(self, n: int, ranges: CommandRanges) -> None:
        self.ranges = ranges
        self.cmd = np.zeros((n, 4))
        self.steps = np.zeros(n, dtype=np.int64)

    def resample(self, ids: np.ndarray, rngs: list[np.random.Generator], heading: np.ndarray | None = None) -> None:
        """Draw new commands for envs ``ids`` (each from its own generator); ``heading`` (N,) = current headings."""
        for i in np.asarray(ids).ravel():
            self.cmd[i] = sample_command(rngs[i], self.ranges, 0.0 if heading is None else float(heading[i]))

    def reset(self, ids: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """New episode for envs ``ids``: step counter to 0 and fresh commands."""
        self.steps[ids] = 0
        self.resample(ids, rngs)

    def update(self, heading: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Advance one control step: resample due envs, then apply heading mode."""
        self.steps += 1
        due = np.flatnonzero(self.steps % self.ranges.resample_steps == 0)
        if due.size:
            self.resample(due, rngs, heading)
        self.steer_to_heading(np.arange(self.cmd.shape[0]), heading)

    def heading_error(self, heading: np.ndarray) -> np.ndarray | None:
        """(N,) wrap(heading target − heading) in heading mode (0 for draws that hold a yaw rate), else None."""
        if not self.ranges.heading_mode:
            return None
        return np.nan_to_num(wrap_to_pi(self.cmd[:, 3] - heading))

    def steer_to_heading(self, ids: np.ndarray, heading: np.ndarray) -> None:
        """Heading mode: the yaw-rate command of envs ``ids`` (headings ``heading``, aligned with ``ids``) turns
        towards their heading target; draws without one (NaN, ``yaw_rate_fraction``) keep their yaw rate."""
        if not self.ranges.heading_mode:
            return
        ids = np.asarray(ids).ravel()
        target = self.cmd[ids, 3]
        held = np.isfinite(target)
        self.cmd[ids[held], 2] = heading_yaw_command(target[held], np.asarray(heading)[held], self.ranges)
