"""Left/right mirror symmetry of a robot's joints, and mirror-symmetric periodic gaits.

A quadruped built from a bilaterally symmetric body has a mirror map on its joints: joint
``j`` on the left has a partner ``pair[j]`` on the right (a joint on the sagittal plane is its
own partner) and a sign ``sign[j]`` such that the mirror image of a posture ``q`` is
``q'[pair[j]] = sign[j] · q[j]``. It is found from the model at the default pose: the
partner is the joint whose anchor and axis best match the joint's own reflected in the
robot's xz plane, and, since reflecting a rotation reverses its sense,
``sign = −(axis_partner · R axis)`` with R = diag(1, −1, 1) (a pitch joint about +y keeps its
angle, a roll joint about +x flips it).

A gait is *mirror-symmetric* when the right side plays the left side's motion mirrored, either
at once (``delta`` 0: bound, pronk) or half a cycle later (``delta`` 0.5: trot, pace, walk).
Such a gait cannot crab or turn on average: every sideways push of one half-cycle is undone
by its mirror image (Raibert's symmetric gaits; the symmetry terms of Mittal et al. 2024).
:func:`symmetrize_patterns` projects sinusoid parameters onto that set.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

if TYPE_CHECKING:
    from t2r.sim.gait_prior import GaitPattern

_REFLECT = np.array([1.0, -1.0, 1.0])


@dataclass(frozen=True)
class MirrorMap:
    """Joint partners and signs under the left/right mirror (see module doc)."""

    pair: np.ndarray  # (nu,) int: index of the mirror joint
    sign: np.ndarray  # (nu,) ±1.0
    max_mismatch_m: float  # worst anchor distance between a joint's mirror image and its partner

    def mirror(self, q: np.ndarray) -> np.ndarray:
        """Mirror image of postures ``q`` (..., nu)."""
        q = np.asarray(q)
        out = np.empty_like(q)
        out[..., self.pair] = q * self.sign
        return out

    def to_dict(self) -> dict:
        return {"pair": self.pair.tolist(), "sign": self.sign.tolist(), "max_mismatch_m": self.max_mismatch_m}


def joint_anchors_axes(model: mujoco.MjModel, joint_qpos: np.ndarray, base_qpos: int,
                       default_joint_pos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World anchors (nu, 3) and unit axes (nu, 3) of the joints at ``joint_qpos`` with the base at the origin."""
    by_adr = {int(model.jnt_qposadr[j]): j for j in range(model.njnt)}
    ids = np.array([by_adr[int(a)] for a in joint_qpos])
    d = mujoco.MjData(model)
    d.qpos[base_qpos : base_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
    d.qpos[joint_qpos] = default_joint_pos
    mujoco.mj_kinematics(model, d)
    return d.xanchor[ids].copy(), d.xaxis[ids].copy()


def env_joint_geometry(env) -> tuple[np.ndarray, np.ndarray]:
    """:func:`joint_anchors_axes` of a :class:`~t2r.sim.batched.BatchedLocomotionEnv`'s robot at its default pose."""
    idx = env.index
    return joint_anchors_axes(env.model, idx.joint_qpos, idx.base_qpos, idx.default_joint_pos)


def joint_sides(anchors: np.ndarray, size_m: float) -> np.ndarray:
    """+1 for joints left of the midplane (y > mean anchor y), −1 right, 0 within 2 % of ``size_m`` of it."""
    dy = np.asarray(anchors, float)[:, 1] - np.asarray(anchors, float)[:, 1].mean()
    return np.where(np.abs(dy) > 0.02 * size_m, np.sign(dy), 0.0)


def find_mirror_map(anchors: np.ndarray, axes: np.ndarray, size_m: float,
                    tol: float = 0.15) -> tuple[MirrorMap | None, str]:
    """The mirror map of joints with world ``anchors``/``axes`` (nu, 3) about the plane y = mean anchor y.

    Returns ``(map, "")``, or ``(None, reason)`` when some joint has no partner within
    ``tol × size_m`` (anchor distance) and 25° (axis), i.e. the robot is not left/right symmetric.
    """
    from scipy.optimize import linear_sum_assignment

    anchors, axes = np.asarray(anchors, float), np.asarray(axes, float)
    n = len(anchors)
    if n == 0:
        return None, "no joints"
    y0 = anchors[:, 1].mean()
    mirrored = anchors * _REFLECT + np.array([0.0, 2.0 * y0, 0.0])
    dist = np.linalg.norm(mirrored[:, None, :] - anchors[None, :, :], axis=-1)  # (i's image, j)
    align = np.abs((axes * _REFLECT) @ axes.T)  # |R a_i · a_j|
    cost = dist / max(size_m, 1e-9) + (1.0 - align)
    rows, cols = linear_sum_assignment(cost)
    pair = np.empty(n, dtype=np.int64)
    pair[rows] = cols
    if not np.array_equal(pair[pair], np.arange(n)):
        return None, "the best joint matching is not a mirror pairing"
    mismatch = dist[np.arange(n), pair]
    worst = int(np.argmax(mismatch))
    if mismatch[worst] > tol * size_m:
        return None, f"joint {worst} has no mirror partner within {tol * size_m:.3f} m (nearest {mismatch[worst]:.3f} m)"
    cos = np.sum((axes * _REFLECT) * axes[pair], axis=1)
    if np.any(np.abs(cos) < np.cos(np.radians(25.0))):
        return None, f"joint {int(np.argmin(np.abs(cos)))}'s axis does not mirror its partner's"
    return MirrorMap(pair, -np.sign(cos), float(mismatch.max())), ""


def symmetrize_patterns(amp: np.ndarray, phase: np.ndarray, bias: np.ndarray, delta: np.ndarray,
                        mm: MirrorMap) -> None:
    """Make sinusoid patterns (K, nu) mirror-symmetric in place: each pair's lower index leads.

    ``delta`` (K,) in {0, 0.5} cycles is each pattern's left/right phase lag; the follower
    ``j' = pair[j]`` gets ``bias' = sign·bias``, ``amp' = amp`` and ``phase' = phase + delta``
    (+ 0.5 when ``sign`` is −1, a negated sinusoid). A joint that is its own partner keeps only
    what the symmetry allows: no oscillation at a half-cycle lag with sign +1 or at no lag with
    sign −1, no offset with sign −1.
    """
    delta = np.asarray(delta, float)
    for j in range(len(mm.pair)):
        k, s = int(mm.pair[j]), float(mm.sign[j])
        if k > j:
            bias[:, k] = s * bias[:, j]
            amp[:, k] = amp[:, j]
            phase[:, k] = np.mod(phase[:, j] + delta + (0.5 if s < 0 else 0.0), 1.0)
        elif k == j:
            lagged = delta > 0.25
            if s > 0:
                amp[lagged, j] = 0.0
            else:
                bias[:, j] = 0.0
                amp[~lagged, j] = 0.0


def mirror_pattern(pattern: GaitPattern, mm: MirrorMap) -> GaitPattern:
    """The left/right mirror image of a periodic ``pattern``: joint ``pair[j]`` plays ``sign[j]`` × joint
    ``j``'s sinusoid (a negated sinusoid is the same one half a cycle later). It walks with the sideways
    speed and the yaw rate negated (``pattern.speed`` is kept: measure it again)."""
    from t2r.sim.gait_prior import GaitPattern

    amp, phase, bias = np.empty_like(pattern.amp), np.empty_like(pattern.phase), np.empty_like(pattern.bias)
    amp[mm.pair] = pattern.amp
    phase[mm.pair] = np.mod(pattern.phase + np.where(mm.sign < 0, 0.5, 0.0), 1.0)
    bias[mm.pair] = mm.sign * pattern.bias
    return GaitPattern(amp, phase, bias, pattern.speed)
