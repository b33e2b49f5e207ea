"""Observation terms and scales (DESIGN §4), vectorised over envs.

The policy observation is the concatenation, in :data:`OBS_TERMS` order, of
base linear velocity ×2 (body frame), base angular velocity ×0.25 (body frame), projected
gravity, commands × (2, 2, 0.25), joint positions minus default, joint velocities ×0.05 and the
last actions; then clipped to ±obs_clip. Every term reads a :class:`BaseState`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from t2r.config import SimConfig


def quat_rotate_inverse(quat: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """Rotate world vectors ``vec`` (N, 3) into the frames of unit quaternions ``quat`` (N, 4, wxyz)."""
    w = quat[:, :1]
    u = quat[:, 1:]
    dot = np.sum(u * vec, axis=1, keepdims=True)
    return vec * (2.0 * w**2 - 1.0) - np.cross(u, vec) * (2.0 * w) + u * (2.0 * dot)


def yaw_from_quat(quat: np.ndarray) -> np.ndarray:
    """Heading (yaw about world z, rad) of quaternions (N, 4, wxyz)."""
    w, x, y, z = quat.T
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


@dataclass
class BaseState:
    """Per-env quantities derived from (qpos, qvel) after a control step, SI units."""

    base_pos: np.ndarray  # (N, 3) world, m
    base_quat: np.ndarray  # (N, 4) wxyz
    lin_vel: np.ndarray  # (N, 3) body frame, m/s
    ang_vel: np.ndarray  # (N, 3) body frame, rad/s
    gravity: np.ndarray  # (N, 3) unit gravity in body frame
    heading: np.ndarray  # (N,) rad
    joint_pos: np.ndarray  # (N, J) rad
    joint_vel: np.ndarray  # (N, J) rad/s

    @classmethod
    def from_qpos_qvel(cls, qpos: np.ndarray, qvel: np.ndarray, index) -> BaseState:
        """Build from full qpos (N, nq) and qvel (N, nv) using a :class:`~t2r.robot.model.SceneIndex`."""
        b, v = index.base_qpos, index.base_qvel
        quat = qpos[:, b + 3 : b + 7]
        quat = quat / np.linalg.norm(quat, axis=1, keepdims=True)
        n = qpos.shape[0]
        down = np.broadcast_to(np.array([0.0, 0.0, -1.0]), (n, 3))
        return cls(
            base_pos=qpos[:, b : b + 3],
            base_quat=quat,
            # free-joint linear velocity is in the world frame
            lin_vel=quat_rotate_inverse(quat, qvel[:, v : v + 3]),
            ang_vel=qvel[:, v + 3 : v + 6].copy(),  # free-joint angular velocity is in the body frame
            gravity=quat_rotate_inverse(quat, down),
            heading=yaw_from_quat(quat),
            joint_pos=qpos[:, index.joint_qpos],
            joint_vel=qvel[:, index.joint_qvel],
        )


ObsFn = Callable[[BaseState, np.ndarray, np.ndarray, np.ndarray, SimConfig], np.ndarray]


def _lin_vel(s, cmd, last_actions, default, cfg):
    return s.lin_vel * cfg.obs_lin_vel


def _ang_vel(s, cmd, last_actions, default, cfg):
    return s.ang_vel * cfg.obs_ang_vel


def _gravity(s, cmd, last_actions, default, cfg):
    return s.gravity


def _commands(s, cmd, last_actions, default, cfg):
    return cmd[:, :3] * np.asarray(cfg.obs_commands)


def _joint_pos(s, cmd, last_actions, default, cfg):
    return (s.joint_pos - default) * cfg.obs_dof_pos


def _joint_vel(s, cmd, last_actions, default, cfg):
    return s.joint_vel * cfg.obs_dof_vel


def _actions(s, cmd, last_actions, default, cfg):
    return last_actions


#: name → (function, width or -1 for "number of joints")
OBS_TERMS: dict[str, tuple[ObsFn, int]] = {
    "base_lin_vel": (_lin_vel, 3),
    "base_ang_vel": (_ang_vel, 3),
    "projected_gravity": (_gravity, 3),
    "commands": (_commands, 3),
    "joint_pos": (_joint_pos, -1),
    "joint_vel": (_joint_vel, -1),
    "last_actions": (_actions, -1),
}


def term_index(name: str, n_joints: int) -> int:
    """Where observation term ``name`` starts in the observation vector."""
    start = 0
    for term, (_, width) in OBS_TERMS.items():
        if term == name:
            return start
        start += n_joints if width < 0 else width
    raise KeyError(name)


def obs_dim(n_joints: int) -> int:
    """Length of the observation vector for a robot with ``n_joints`` actuated joints."""
    return sum(n_joints if w < 0 else w for _, w in OBS_TERMS.values())


def compute_observation(
    state: BaseState, cmd: np.ndarray, last_actions: np.ndarray, default_joint_pos: np.ndarray, cfg: SimConfig
) -> np.ndarray:
    """Policy observations (N, obs_dim), scaled and clipped."""
    parts = [fn(state, cmd, last_actions, default_joint_pos, cfg) for fn, _ in OBS_TERMS.values()]
    return np.clip(np.concatenate(parts, axis=1), -cfg.obs_clip, cfg.obs_clip)


def clock_features(phase: np.ndarray) -> np.ndarray:
    """Gait-clock observation (N, 2): sin and cos of 2π·phase (phase in cycles)."""
    ang = 2.0 * np.pi * np.asarray(phase, dtype=np.float64)
    return np.stack([np.sin(ang), np.cos(ang)], axis=1)


def policy_obs_dim(n_joints: int, cfg: SimConfig, gait_prior=None) -> int:
    """Observation length including the optional gait clock (``cfg.gait_clock_hz > 0`` adds 2) and,
    with ``cfg.gait_prior.observe_weights``, one blend weight per pattern of ``gait_prior`` (a
    :class:`~t2r.sim.gait_prior.GaitPrior` or None)."""
    extra = len(gait_prior.patterns) if gait_prior is not None and cfg.gait_prior.observe_weights else 0
    return obs_dim(n_joints) + (2 if cfg.gait_clock_hz > 0 else 0) + extra
