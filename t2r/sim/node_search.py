"""Gaits searched for the lattice nodes that the gait library serves poorly.

The gait library (:mod:`t2r.sim.gait_library`) measures combinations of the searched patterns,
and the lattice teacher plays, at each node of ``sim.gait_prior.library_lattice``, the entry of
least expected error (:meth:`~t2r.sim.gait_prior.GaitPrior.library_index`). Where no combination
reaches a node's command, the node gets an entry that walks some other command. On the peer frog
the nodes (0.3, 0, −0.2), (0.3, 0, 0) and (0.3, 0, +0.2) m/s, m/s, rad/s all play one gait that
turns at −0.06 rad/s. The teacher's yaw rate is then about −0.07 rad/s for every yaw command
between −0.2 and +0.2 rad/s. Heading mode cannot steer such a teacher: its heading error grows
until the command passes the 0.2 rad/s node, and the forward test drifts 2 m sideways.

:func:`search_lattice_nodes` searches a gait for each such node (elite mutation, as
:mod:`t2r.sim.gait_search`, but local). Each node's population starts from the library entries
nearest its command, mutated at the search's second-round step. A candidate scores
−‖(v − c) ⊙ (1, 1, L)‖: v is its mean velocity (vx, vy, yaw rate) after the warm-up, c the
node's command, and L = ``node_search_lever_m`` weighs yaw. The library's own L of 0.25 m counts
0.26 rad/s of yaw error as 6.5 cm/s. With L = 1 m, 0.05 rad/s of yaw error counts as 5 cm/s:
the drift such an error causes through heading mode. A final round replays the best candidates
of each node on several envs for ``validate_s``. The winner joins the library as a measured entry,
labelled ``node (vx, vy, yaw)``, unless any of its envs fell. The library then picks each node's
entry as before, so a found gait that is no nearer than the old entry changes nothing.

Cost: ``nodes × node_search_population × (node_search_rounds × episode_s + validate_s) /
control_dt`` env steps. With the defaults of 24 nodes, 32 candidates and 4 × 3 + 6 s, that is
≈ 0.7 M steps, about as much as the gait search.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path
from typing import Any

import numpy as np

from t2r.config import SimConfig
from t2r.sim.gait_library import velocity_spread
from t2r.sim.gait_prior import GaitEntry, GaitPattern, GaitPrior
# the search's mutation steps (started at its second round's size because this search is local), shrink and fall score
from t2r.sim.gait_search import _FELL, _MUTATION, _SHRINK, mean_velocities

#: library entries nearest a node that seed its population
SEEDS = 4


def lattice_nodes(prior: GaitPrior) -> np.ndarray:
    """(M, 3) commands of every node of ``prior.lattice`` (vx, vy, yaw rate)."""
    axes = [np.asarray(a, np.float64) for a in prior.lattice]
    return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)


def node_errors(prior: GaitPrior, nodes: np.ndarray, lever_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(error (M,), entry index (M,), −1 = stand) of the entry ``prior`` plays at each node.

    The error is √(‖(v − c) ⊙ (1, 1, lever_m)‖² + spread²), with v the entry's measured velocity (0 for the
    stand) and c the node's command.
    """
    idx = prior.library_index(nodes)
    vel = np.array([prior.library[i].velocity if i >= 0 else np.zeros(3) for i in idx])
    spread = np.array([prior.library[i].spread if i >= 0 else 0.0 for i in idx])
    scale = np.array([1.0, 1.0, lever_m])
    return np.sqrt(np.sum(((vel - nodes) * scale) ** 2, axis=1) + spread**2), idx


def nearest_entries(prior: GaitPrior, command: np.ndarray, lever_m: float, k: int = SEEDS) -> list[int]:
    """Indices of the ``k`` library entries whose measured velocity is nearest ``command`` (yaw × ``lever_m``)."""
    vel = np.array([e.velocity for e in prior.library])
    d = np.sum(((vel - command) * np.array([1.0, 1.0, lever_m])) ** 2, axis=1)
    return [int(i) for i in np.argsort(d)[:k]]


def velocity_scores(vel: np.ndarray, target: np.ndarray, lever_m: float, fell: np.ndarray) -> np.ndarray:
    """−‖(vel − target) ⊙ (1, 1, lever_m)‖ per row of (N, 3) velocities; ``_FELL`` where the base touched down."""
    score = -np.sqrt(np.sum(((vel - target) * np.array([1.0, 1.0, lever_m])) ** 2, axis=1))
    return np.where(fell, _FELL, score)


def search_lattice_nodes(robot_urdf: str | Path, sim: SimConfig, prior: GaitPrior) -> tuple[GaitPrior, dict[str, Any]]:
    """``prior`` with an entry searched for each poorly served lattice node, and the report (module doc).

    The nodes searched are those whose entry's error (:func:`node_errors`, yaw × ``node_search_lever_m``)
    exceeds ``node_search_tol``, the worst ``node_search_nodes`` of them. ``prior`` must have a library and
    a lattice; it is returned unchanged, with the reason in the report, when no node needs a search.
    """
    from t2r.sim.batched import BatchedLocomotionEnv

    gp = sim.gait_prior
    if prior.lattice is None or not prior.library:
        return prior, {"nodes": 0, "reason": "no lattice library"}
    t0 = time.perf_counter()
    lever = float(gp.node_search_lever_m)
    all_nodes = lattice_nodes(prior)
    err, _ = node_errors(prior, all_nodes, lever)
    poor = np.where(err > gp.node_search_tol)[0]
    order = poor[np.argsort(-err[poor])][: gp.node_search_nodes]
    if order.size == 0:
        return prior, {"nodes": 0, "reason": f"every node's entry is within {gp.node_search_tol} of its command"}
    nodes = all_nodes[order]
    k_pop, m = int(gp.node_search_population), len(order)
    n, nu = k_pop * m, prior.n_joints
    rng = np.random.default_rng([gp.seed, 7])
    target = np.repeat(nodes, k_pop, axis=0)

    # round 0: each node's nearest entries, and mutations of them
    amp, phase, bias = np.empty((n, nu)), np.empty((n, nu)), np.empty((n, nu))
    for j, c in enumerate(nodes):
        seeds = [prior.library[i].pattern for i in nearest_entries(prior, c, lever)]
        for r in range(k_pop):
            p = seeds[r % len(seeds)]
            amp[j * k_pop + r], phase[j * k_pop + r], bias[j * k_pop + r] = p.amp, p.phase, p.bias
    # the first rows of each node are its seeds as they are (nearest_entries gives at most len(library) of them)
    first = np.arange(n) % k_pop >= min(SEEDS, len(prior.library), k_pop)

    def mutate(rows: np.ndarray, step: float) -> None:
        amp[rows] = np.clip(amp[rows] + rng.normal(0, _MUTATION[0] * gp.amp_max * step, (rows.size, nu)), 0, gp.amp_max)
        bias[rows] = np.clip(bias[rows] + rng.normal(0, _MUTATION[1] * max(gp.bias_max, 1e-9) * step, (rows.size, nu)),
                             -gp.bias_max, gp.bias_max)
        phase[rows] = np.mod(phase[rows] + rng.normal(0, _MUTATION[2] * step, (rows.size, nu)), 1.0)

    mutate(np.where(first)[0], _SHRINK)
    n_elite = max(2, int(round(gp.elite_frac * k_pop)))
    env = BatchedLocomotionEnv(robot_urdf, sim, n, seed=gp.seed + 23, nthreads=sim.nthreads)
    dt = env.core.control_dt
    try:
        for rnd in range(gp.node_search_rounds):
            vel, fell = mean_velocities(env, amp, phase, bias, sim, gp.episode_s)
            score = velocity_scores(vel, target, lever, fell)
            if rnd == gp.node_search_rounds - 1:
                break
            for j in range(m):  # elites kept, the rest mutated from random elites
                base = j * k_pop
                elite = base + np.argsort(-score[base : base + k_pop])[:n_elite]
                kids = base + np.arange(n_elite, k_pop)
                parents = elite[rng.integers(0, n_elite, kids.size)]
                head = base + np.arange(n_elite)
                for arr in (amp, phase, bias):
                    arr[head], arr[kids] = arr[elite], arr[parents]  # both read before either is written
                mutate(kids, _SHRINK ** (rnd + 2))
        # validation: each node's best candidates, each replayed by several envs for validate_s
        n_val = max(1, min(gp.validate_top, k_pop))
        reps = k_pop // n_val
        owner = np.empty(n, dtype=np.int64)
        for j in range(m):
            base = j * k_pop
            top = base + np.argsort(-score[base : base + k_pop])[:n_val]
            owner[base : base + k_pop] = np.concatenate([np.repeat(top, reps), np.full(k_pop - n_val * reps, top[0])])
        amp, phase, bias = amp[owner], phase[owner], bias[owner]
        vel, fell = mean_velocities(env, amp, phase, bias, sim, gp.validate_s)
    finally:
        env.close()
    score = velocity_scores(vel, target, lever, fell)
    found: list[GaitEntry] = []
    rows: list[dict[str, Any]] = []
    for j, c in enumerate(nodes):
        block = np.arange(j * k_pop, (j + 1) * k_pop)
        best = max((float(score[block[owner[block] == o]].mean()), int(o)) for o in np.unique(owner[block]))
        sel = block[owner[block] == best[1]]
        row = {"command": c.round(4).tolist(), "before_error": round(float(err[order[j]]), 4)}
        if fell[sel].any():
            rows.append({**row, "found": None, "reason": "fell"})
            continue
        v = vel[sel].mean(axis=0)
        spread = float(velocity_spread(vel[sel], prior.lever_m))  # as the library measures an entry's
        i = int(sel[0])
        label = "node ({:+.2f}, {:+.2f}, {:+.2f})".format(*c)
        found.append(GaitEntry(GaitPattern(amp[i].copy(), phase[i].copy(), bias[i].copy(), float(np.hypot(*v[:2]))),
                               v, label, spread))
        rows.append({**row, "found": v.round(4).tolist(), "spread": round(spread, 4)})
    out = dataclasses.replace(prior, library=prior.library + tuple(found))
    after, _ = node_errors(out, nodes, lever)
    for row, e in zip(rows, after):
        row["after_error"] = round(float(e), 4)
    report = {"nodes": m, "found": len(found), "lever_m": lever, "by_node": rows,
              "env_steps": int(n * (gp.node_search_rounds * round(gp.episode_s / dt) + round(gp.validate_s / dt))),
              "wall_s": round(time.perf_counter() - t0, 2)}
    return out, report
