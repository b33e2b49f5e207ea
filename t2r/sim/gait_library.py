"""A library of measured open-loop gaits: the gait prior that follows any command (``blend: library``).

The gait search (:mod:`t2r.sim.gait_search`) finds one pattern per direction (x±, y±, yaw±) and
the ``dominant`` blend plays one of them by the command, scaled down linearly below its speed.
Such a prior cannot follow most of a command grid: a scaled-down walking pattern does not walk
slower, it stumbles (the procedural frog at vx 0.15 m/s: 0.22 m/s of error, worse than standing),
and no single pattern walks forward *and* turns, or forward *and* sideways.

:func:`measure_library` builds the prior a command-following teacher needs from the searched
patterns themselves: it forms candidates — every combination of at most one walking, one sideways
and one turning pattern at a few amplitudes, the walking one steered by a left/right stride
differential (sines of one clock add to one sine per joint, so every candidate is again one
pattern, :func:`~t2r.sim.gait_prior.phasor_sum`) — plays every candidate open loop on several
envs, and keeps those that did not fall, each with the mean velocity (vx, vy, yaw rate) it reached
and the spread of that velocity over the envs. The prior then plays, for each command, the entry
of least expected error (:meth:`~t2r.sim.gait_prior.GaitPrior.library_index`), or stands. It is
still open loop; the network cloned from it (:mod:`t2r.rl.imitation`) sees the command and learns
the same map — as far as it can: measured in docs/experiments.md (v0.13), the open loop's
reachable-grid error halves, the network's falls by much less.
"""

from __future__ import annotations

import dataclasses
import itertools
import time
from pathlib import Path
from typing import Any

import numpy as np

from t2r.config import SimConfig
from t2r.sim.gait_prior import GaitEntry, GaitPattern, GaitPrior, phasor_sum


#: the candidate grid: amplitude of a walking (x±), a sideways (y±) and a turning (yaw±) pattern (0 = absent),
#: and the walking pattern's stride differential u (its left joints × (1 + u), its right × (1 − u))
WALK_AMPS = (0.25, 0.5, 0.75, 1.0)
SIDE_AMPS = (0.5, 1.0)
TURN_AMPS = (0.5, 1.0)
STEER = (-1.0, 0.0, 1.0)  # × sim.gait_prior.steer_max


def library_candidates(prior: GaitPrior, sides: np.ndarray, *, steer_max: float = 0.4) -> list[tuple[str, GaitPattern]]:
    """(label, pattern) for every combination of at most one walking, one sideways and one turning
    pattern of ``prior`` (those at least ``min_speed`` fast) at the grid's amplitudes, the walking one
    steered by each ``STEER × steer_max``; the stand (nothing) excluded."""
    usable = {d: p for d, p in prior.patterns.items() if p.speed >= prior.min_speed}

    def choices(names: tuple[str, ...], amps: tuple[float, ...]) -> list[tuple[str, float] | None]:
        return [None] + [(d, a) for d in names if d in usable for a in amps]

    steers = sorted({round(s * steer_max, 6) for s in STEER})
    out: list[tuple[str, GaitPattern]] = []
    for walk, side, turn in itertools.product(choices(("x+", "x-"), WALK_AMPS), choices(("y+", "y-"), SIDE_AMPS),
                                              choices(("yaw+", "yaw-"), TURN_AMPS)):
        parts = [c for c in (walk, side, turn) if c is not None]
        if not parts:
            continue
        for u in steers if walk is not None else [0.0]:
            pats = [usable[d] for d, _ in parts]
            pats[0] = phasor_sum([pats[0]], [1.0], 1.0 + u * sides) if walk is not None and u else pats[0]
            label = " + ".join(f"{d} {a:g}" for d, a in parts) + (f" u{u:+g}" if u else "")
            out.append((label, phasor_sum(pats, [a for _, a in parts])))
    return out


def velocity_spread(vel: np.ndarray, lever_m: float) -> np.ndarray:
    """(…,) rms distance of each episode's velocity (…, reps, 3) from their mean, yaw rate × ``lever_m``: how far
    one measured episode of a gait lands from the gait's mean velocity (an entry's ``spread``)."""
    vel = np.asarray(vel, float)
    dev = (vel - vel.mean(axis=-2, keepdims=True)) * np.array([1.0, 1.0, lever_m])
    return np.sqrt((dev**2).sum(axis=-1).mean(axis=-1))


def measure_library(robot_urdf: str | Path, sim: SimConfig, prior: GaitPrior, *, reps: int = 4,
                    seconds: float | None = None, chunk: int = 512) -> tuple[GaitPrior, dict[str, Any]]:
    """``prior`` with ``blend: library`` over the candidates that did not fall, and the measurement report.

    Every candidate plays ``reps`` envs for ``seconds`` (default ``sim.gait_prior.validate_s``); its
    velocity is the mean over them after ``sim.gait_prior.warmup_s``, its ``spread`` how far one episode's
    lands from that mean (rms, yaw weighed by the lever). A candidate that falls in any env is dropped.
    """
    from t2r.sim.batched import BatchedLocomotionEnv
    from t2r.sim.gait_search import mean_velocities
    from t2r.sim.symmetry import env_joint_geometry, joint_sides

    gp = sim.gait_prior
    t0 = time.perf_counter()
    secs = float(gp.validate_s if seconds is None else seconds)
    sides = prior.sides  # set when the steering calibration ran; else measured on one env here
    if sides is None:
        probe = BatchedLocomotionEnv(robot_urdf, sim, 1, seed=gp.seed + 11, nthreads=sim.nthreads)
        try:
            anchors, _ = env_joint_geometry(probe)
            sides = joint_sides(anchors, probe.index.size_m)
        finally:
            probe.close()
    cands = library_candidates(prior, sides, steer_max=float(gp.steer_max))
    if not cands:
        return prior, {"entries": 0, "candidates": 0, "reason": "no usable pattern"}
    jobs = [k for k in range(len(cands)) for _ in range(reps)]
    vel, fell = np.zeros((len(jobs), 3)), np.zeros(len(jobs), dtype=bool)
    for lo in range(0, len(jobs), chunk):  # bounded memory: a few hundred envs at a time
        part = jobs[lo : lo + chunk]
        env = BatchedLocomotionEnv(robot_urdf, sim, len(part), seed=gp.seed + 11 + lo, nthreads=sim.nthreads)
        try:
            rows = [cands[k][1] for k in part]
            vel[lo : lo + len(part)], fell[lo : lo + len(part)] = mean_velocities(
                env, np.stack([r.amp for r in rows]), np.stack([r.phase for r in rows]),
                np.stack([r.bias for r in rows]), sim, secs)
        finally:
            env.close()
    vel = vel.reshape(len(cands), reps, 3)
    fell = fell.reshape(len(cands), reps).any(axis=1)
    spread = velocity_spread(vel, prior.lever_m)
    entries = tuple(GaitEntry(pat, vel[k].mean(axis=0), label, float(spread[k]))
                    for k, (label, pat) in enumerate(cands) if not fell[k])
    report = {"candidates": len(cands), "entries": len(entries), "fell": [c[0] for k, c in enumerate(cands) if fell[k]],
              "wall_s": round(time.perf_counter() - t0, 2)}
    if not entries:
        report["reason"] = "every candidate fell"
        return prior, report
    lattice = tuple(tuple(map(float, a)) for a in gp.library_lattice) if gp.library_lookup == "lattice" else None
    return dataclasses.replace(prior, blend="library", library=entries, sides=sides, lattice=lattice), report

