"""Kinematic reach: how fast the legs could carry the body under the servo speed limit.

In a stance that does not slip, the foot stands still on the ground, so the body moves at
minus the foot's velocity relative to the base. That velocity is ``J(q) q̇`` with ``J`` the
foot tip's translational Jacobian over the leg joints and every ``|q̇_j| ≤ ω_max`` (the servo
speed limit), so along a unit direction e no foot can sweep faster than
``ω_max · Σ_j |e · J_j(q)|``. The largest of these over the feet and the poses tried is an
upper bound on the speed of any no-slip walk along e (it ignores base rotation, hopping and
sliding). Comparing it with the speeds the gaits reach tells a kinematic limit (the legs
cannot go faster) from a dynamic or a search limit (they could, but no gait found does).

:func:`foot_slip_speeds` measures the other side of that assumption in a rollout: how fast the
feet's contact points slide (a gait that skates instead of stepping).
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np

from t2r.robot.model import SceneIndex, geom_world_points, is_collision_geom


def foot_tips(m: mujoco.MjModel, d: mujoco.MjData, foot_body: Sequence[int]) -> np.ndarray:
    """World position (F, 3) of each foot's lowest collision point (``d`` after kinematics)."""
    tips = []
    for b in foot_body:
        pts = [geom_world_points(m, d, g) for g in range(m.ngeom) if m.geom_bodyid[g] == b and is_collision_geom(m, g)]
        pts = np.concatenate(pts) if pts else d.xpos[b][None, :]
        tips.append(pts[np.argmin(pts[:, 2])])
    return np.asarray(tips)


def foot_sweep_speed(
    m: mujoco.MjModel, index: SceneIndex, joint_speed: float, poses: np.ndarray | None = None
) -> np.ndarray:
    """Top speed (F, 2) m/s of each foot tip relative to the base along body x and y, best over ``poses``.

    ``poses`` (P, J) joint angles (default: the default pose); the base stays at the origin,
    level, heading x. Each entry is ``joint_speed · Σ_j |J_xj|`` (resp. ``J_yj``) at the foot tip.
    """
    d = mujoco.MjData(m)
    q = np.atleast_2d(index.default_joint_pos if poses is None else np.asarray(poses, float))
    best = np.zeros((len(index.foot_body), 2))
    jac = np.zeros((3, m.nv))
    for pose in q:
        d.qpos[:] = m.qpos0
        d.qpos[index.base_qpos : index.base_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        d.qpos[index.joint_qpos] = pose
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        for f, (b, tip) in enumerate(zip(index.foot_body, foot_tips(m, d, index.foot_body))):
            mujoco.mj_jac(m, d, jac, None, tip, int(b))
            legs = np.abs(jac[:2, index.joint_qvel]).sum(axis=1) * joint_speed
            best[f] = np.maximum(best[f], legs)
    return best


def walk_speed_bound(
    m: mujoco.MjModel, index: SceneIndex, joint_speed: float, joint_range: float, *, n_poses: int = 256, seed: int = 0
) -> dict[str, object]:
    """Upper bound on no-slip walking speed along body x and y (see module doc), m/s.

    Tries the default pose and ``n_poses`` poses drawn uniformly in ±``joint_range`` rad;
    returns ``{"x": …, "y": …, "per_foot": [[x, y], …]}`` (the bound is the fastest foot's).
    """
    rng = np.random.default_rng(seed)
    poses = np.vstack([index.default_joint_pos[None, :],
                       rng.uniform(-joint_range, joint_range, (n_poses, index.n_joints))])
    per_foot = foot_sweep_speed(m, index, joint_speed, poses)
    top = per_foot.max(axis=0) if per_foot.size else np.zeros(2)
    return {"x": float(top[0]), "y": float(top[1]), "per_foot": per_foot.round(4).tolist()}


def foot_slip_speeds(m: mujoco.MjModel, d: mujoco.MjData, foot_body: Sequence[int]) -> np.ndarray:
    """Horizontal speed (F,) m/s of each foot's contact points, NaN for a foot not touching anything.

    ``d`` must hold a state after :func:`mujoco.mj_forward` (contacts detected). The speed is the
    foot's material velocity at the contact position (``J(p) q̇``), the mean over a foot's
    contacts: 0 for a foot that stands or rolls, the sliding speed for one that skates.
    """
    out = np.full(len(foot_body), np.nan)
    sums, counts = np.zeros(len(foot_body)), np.zeros(len(foot_body))
    row = {int(b): i for i, b in enumerate(foot_body)}
    jac = np.zeros((3, m.nv))
    for c in d.contact[: d.ncon]:
        for g in (c.geom1, c.geom2):
            i = row.get(int(m.geom_bodyid[g]))
            if i is not None:
                mujoco.mj_jac(m, d, jac, None, c.pos, int(m.geom_bodyid[g]))
                sums[i] += np.linalg.norm((jac @ d.qvel)[:2])
                counts[i] += 1
    np.divide(sums, counts, out=out, where=counts > 0)
    return out


def slip_along(m: mujoco.MjModel, foot_body: Sequence[int], qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """:func:`foot_slip_speeds` for a sequence of states (T, nq), (T, nv) → (T, F)."""
    d = mujoco.MjData(m)
    out = np.empty((len(qpos), len(foot_body)))
    for t, (q, v) in enumerate(zip(qpos, qvel)):
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        out[t] = foot_slip_speeds(m, d, foot_body)
    return out
