"""Steering a walking gait by its left/right stride amplitudes, calibrated on the robot.

The gait search finds one pattern per direction; a pattern that walks forward cannot, by itself,
hold a heading: the blend of the prior plays only the dominant pattern (``blend: dominant``), so
the small yaw command with which the forward test holds its heading is ignored, and every gait
drifts by its own slight turn (1.2–1.5 m lateral in 20 s on our frogs). Central-pattern-generator
controllers turn the way animals do, by a stride differential between the two sides (Ijspeert
2008): here the joints on the left play their amplitude × (1 + u), those on the right × (1 − u).

Which sign of ``u`` turns left, and by how much, depends on the gait, so :func:`calibrate_steering`
measures it: it plays the forward pattern open loop at ``u`` = −U, 0, +U (several envs each) and
fits the yaw rate's slope. The prior then asks ``u = yaw command / slope`` (capped at the U
measured). A gait that falls at U is measured again at U/2 (the cap halves with it); one whose
response is not monotonic, too weak, or that still falls is left unsteered (``steer_gain`` 0) and
the report says why.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np

from t2r.config import SimConfig
from t2r.sim.gait_prior import GaitPrior

#: slope (rad/s per unit of stride differential) below which a gait is not steerable
MIN_SLOPE = 0.1


def calibrate_steering(robot_urdf: str | Path, sim: SimConfig, prior: GaitPrior, *, direction: str = "x+",
                       envs_per_arm: int = 4, seconds: float | None = None,
                       tries: int = 2) -> tuple[GaitPrior, dict[str, Any]]:
    """The prior with steering calibrated on ``direction``'s pattern, and the calibration report.

    The first probe is ``sim.gait_prior.steer_max``, halved after a fall (``tries`` probes at most);
    ``seconds`` defaults to the search's ``validate_s``. The report has the yaw rate at each probed
    ``u`` (of the last probe), the slope, the gain, the cap and (when steering stays off) the reason.
    """
    gp = sim.gait_prior
    probe = float(gp.steer_max)
    report: dict[str, Any] = {"direction": direction}
    pat = prior.patterns.get(direction)
    if pat is None or probe <= 0:
        report.update(gain=0.0, reason=f"no {direction} pattern" if pat is None else "steer_max is 0")
        return prior, report
    secs = float(gp.validate_s if seconds is None else seconds)
    for _ in range(max(1, tries)):
        sides, per_arm, falls, n = _probe(robot_urdf, sim, pat, probe, envs_per_arm, secs)
        if not falls:
            break
        probe /= 2.0
    else:
        report.update(probe_u=probe * 2.0, gain=0.0, falls=falls,
                      reason=f"{falls} of {n} calibration episodes fell, down to u = ±{probe * 2.0:.2f}")
        return prior, report
    slope = float((per_arm[2] - per_arm[0]) / (2.0 * probe))
    report.update(probe_u=probe, steer_max=probe, falls=0, slope_rad_s=round(slope, 4),
                  yaw_rate={f"{a:+.2f}": round(float(r), 4) for a, r in zip((-probe, 0.0, probe), per_arm)})
    monotonic = (per_arm[2] - per_arm[1]) * slope > 0 and (per_arm[1] - per_arm[0]) * slope > 0
    if abs(slope) < MIN_SLOPE:
        report.update(gain=0.0, reason=f"the yaw rate hardly answers the stride differential ({slope:.3f} rad/s per unit)")
        return prior, report
    if not monotonic:
        report.update(gain=0.0, reason=f"the yaw rate is not monotonic in the stride differential ({report['yaw_rate']})")
        return prior, report
    gain = 1.0 / slope
    report["gain"] = round(gain, 4)
    return dataclasses.replace(prior, sides=sides, steer_gain=gain, steer_max=probe), report


def _probe(robot_urdf, sim: SimConfig, pat, probe: float, envs_per_arm: int, seconds: float):
    """Play ``pat`` open loop at u = −probe, 0, +probe → (joint sides, mean yaw rate per arm, falls, episodes)."""
    from t2r.sim.batched import BatchedLocomotionEnv
    from t2r.sim.gait_search import _play
    from t2r.sim.symmetry import env_joint_geometry, joint_sides

    arms = np.array([-probe, 0.0, probe])
    n = envs_per_arm * len(arms)
    env = BatchedLocomotionEnv(robot_urdf, sim, n, seed=sim.gait_prior.seed + 7, nthreads=sim.nthreads)
    try:
        anchors, _ = env_joint_geometry(env)
        sides = joint_sides(anchors, env.index.size_m)
        u = np.repeat(arms, envs_per_arm)
        amp = pat.amp[None, :] * (1.0 + u[:, None] * sides[None, :])
        phase = np.broadcast_to(pat.phase, amp.shape).copy()
        bias = np.broadcast_to(pat.bias, amp.shape).copy()
        dt = env.core.control_dt
        steps = max(2, int(round(seconds / dt)))
        warm = min(steps - 1, int(round(sim.gait_prior.warmup_s / dt)))
        _, dyaw, fell = _play(env, amp, phase, bias, sim, steps, warm)
    finally:
        env.close()
    rate = dyaw / ((steps - warm) * dt)
    return sides, rate.reshape(len(arms), envs_per_arm).mean(axis=1), int(fell.sum()), n
