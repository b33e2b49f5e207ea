"""Search open-loop gait patterns per direction on the batched env → a :class:`GaitPrior`.

One batched env holds ``population`` candidates for every direction at once; each candidate
plays ``offset_j(t) = bias_j + amp_j·sin(2π(f·t + phase_j))`` open loop for ``episode_s``
seconds and is scored on what it did after ``warmup_s``:

- linear direction e: ``progress − drift_weight·(sideways speed + L·|yaw rate|)`` with
  progress the mean speed along e in the robot's heading frame (the commands' frame, m/s)
  and L = ``drift_lever_m`` (heading drift as the sideways error it causes over a test);
- yaw direction: ``±yaw rate·l − drift_weight·|speed|`` with l half the robot's size;
- a candidate whose base touches the ground scores −10.

Each direction of ``mirror`` (default ``x+``, ``x-``) gets a second population of
mirror-symmetric candidates (:mod:`t2r.sim.symmetry`: the right legs play the left legs'
motion mirrored, at once or half a cycle later, and mutation keeps the lag). Such a gait cannot
crab or turn on average and has half the free parameters; the free and the symmetric winner
compete on the validation, so the robot's own physics picks (a robot whose build is not quite
symmetric may walk better asymmetrically). A robot without a left/right joint mirror map
skips the symmetric populations (the reason is in ``meta["mirror"]``).

Round 0 samples uniformly; each later round keeps the elite fraction (re-evaluated, so a
lucky episode does not survive on luck) and fills the rest with Gaussian mutations of
elites whose step size shrinks by ``0.7`` per round — the elite-mutation flavour of the
cross-entropy method. A last validation round replays the ``validate_top`` best candidates of
each direction in several envs each (other reset noise) for ``validate_s``; the best mean
score wins and its mean speed becomes the pattern's speed (patterns that fell get speed 0 and
are never played). Cost: ``populations × population × (rounds × episode_s + validate_s) /
control_dt`` env steps (default (6 + 2) × 96 × (5 × 3 + 6) / 0.02 ≈ 0.81 M, ≈ 95 s on one core),
and as much again, with longer episodes, when the search restarts (:func:`search_gait_prior`).
``mirror_transfer`` adds one ``validate_s`` round of all directions (:func:`transfer_mirror_images`, ≈ 20 s).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from t2r.config import SimConfig
from t2r.sim.gait_prior import DIRECTIONS, GaitPattern, GaitPrior
from t2r.sim.symmetry import env_joint_geometry, find_mirror_map, mirror_pattern, symmetrize_patterns

#: step sizes of the round-1 mutations: (amplitude, bias) as fractions of their bounds, phase in cycles
_MUTATION = (0.12, 0.12, 0.06)
_SHRINK = 0.7
_FELL = -10.0
#: the direction a gait's left/right mirror image walks (the mirror flips sideways speed and yaw rate)
MIRROR_PARTNER = {"y+": "y-", "y-": "y+", "yaw+": "yaw-", "yaw-": "yaw+"}


@dataclass
class SearchRound:
    """Best score and speed per direction after one round (for progress and the report)."""

    round: int
    best_score: dict[str, float]
    best_speed: dict[str, float]
    env_steps: int
    wall_s: float
    restart: bool = False  # a round of the restarted search (see search_gait_prior)


def direction_scores(
    name: str, disp_xy: np.ndarray, dyaw: np.ndarray, seconds: float, lever_m: float, drift_weight: float,
) -> tuple[np.ndarray, np.ndarray]:
    """(score, speed along the direction) of (K,) candidates from the distance walked (K, 2) m in the heading frame and yaw change (K,) rad.

    ``speed`` is m/s for linear directions and rad/s for yaw directions (see module doc).
    """
    vx, vy, vyaw = DIRECTIONS[name]
    v = disp_xy / seconds
    yaw_rate = dyaw / seconds
    if vyaw == 0.0:
        e = np.array([vx, vy])
        along = v @ e
        side = np.abs(v @ np.array([-e[1], e[0]]))
        return along - drift_weight * (side + lever_m * np.abs(yaw_rate)), along
    turn = np.sign(vyaw) * yaw_rate
    return turn * lever_m - drift_weight * np.linalg.norm(v, axis=1), turn


def _unwrap_step(prev: np.ndarray, now: np.ndarray) -> np.ndarray:
    return (now - prev + np.pi) % (2.0 * np.pi) - np.pi


def _play(env, amp: np.ndarray, phase: np.ndarray, bias: np.ndarray, sim: SimConfig, steps: int, warm: int):
    """Play open-loop patterns (N, nu) for ``steps`` control steps → (heading-frame distance (N, 2) m,
    yaw change (N,) rad) after ``warm`` steps, and whether the base touched the ground.

    The distance integrates the base velocity in the robot's own heading frame — the frame
    of the commands — so a gait that walks sideways while turning counts as sideways."""
    from torchrl.envs.utils import step_mdp

    from t2r.sim.observations import yaw_from_quat

    n, b, bv = env.n, env.index.base_qpos, env.index.base_qvel
    default, dt = env.index.default_joint_pos, env.core.control_dt
    td = env.reset()
    td.set("observation", env.set_commands(np.zeros(3)))
    fell = np.zeros(n, dtype=bool)
    qpos, _ = env.qpos_qvel()
    yaw_prev = yaw_from_quat(qpos[:, b + 3 : b + 7])
    dyaw = np.zeros(n)
    vel_sum = np.zeros((n, 2))  # heading-frame base velocity, summed over the measured steps
    for t in range(steps):
        offs = bias + amp * np.sin(2.0 * np.pi * (sim.gait_clock_hz * t * dt + phase))
        target = np.clip(default + offs, -sim.joint_range, sim.joint_range)
        act = np.clip((target - default) / sim.action_scale, -sim.action_clip, sim.action_clip)
        td.set("action", torch.as_tensor(act, dtype=torch.float32))
        td = env.step(td)
        fell |= td["next", "terminated"].reshape(-1).numpy()
        td = step_mdp(td)
        qpos, qvel = env.qpos_qvel()
        yaw_now = yaw_from_quat(qpos[:, b + 3 : b + 7])
        if t + 1 > warm:
            dyaw += _unwrap_step(yaw_prev, yaw_now)
            c, s_ = np.cos(yaw_now), np.sin(yaw_now)
            vx_w, vy_w = qvel[:, bv], qvel[:, bv + 1]
            vel_sum += np.stack([c * vx_w + s_ * vy_w, -s_ * vx_w + c * vy_w], axis=1)
        yaw_prev = yaw_now
    return vel_sum * dt, dyaw, fell


def mean_velocities(env, amp: np.ndarray, phase: np.ndarray, bias: np.ndarray, sim: SimConfig,
                    seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Play every env's pattern (N, nu) open loop for ``seconds`` → (mean heading-frame (vx, vy, yaw rate) after
    ``sim.gait_prior.warmup_s`` (N, 3), whether the base touched the ground (N,))."""
    dt = env.core.control_dt
    steps = max(2, int(round(seconds / dt)))
    warm = min(steps - 1, int(round(sim.gait_prior.warmup_s / dt)))
    disp, dyaw, fell = _play(env, amp, phase, bias, sim, steps, warm)
    span = (steps - warm) * dt
    return np.column_stack([disp / span, dyaw / span]), fell


def _play_scored(env, amp: np.ndarray, phase: np.ndarray, bias: np.ndarray, sim: SimConfig, seconds: float,
                 row_dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """:func:`_play` every env's pattern for ``seconds`` and score env i for direction ``row_dirs[i]``
    (:func:`direction_scores`; a base that touched the ground scores ``_FELL``) → (score, speed, steps)."""
    gp, dt = sim.gait_prior, env.core.control_dt
    steps = max(2, int(round(seconds / dt)))
    warm = min(steps - 1, int(round(gp.warmup_s / dt)))
    disp, dyaw, fell = _play(env, amp, phase, bias, sim, steps, warm)
    score, speed = np.empty(env.n), np.empty(env.n)
    for name in dict.fromkeys(row_dirs.tolist()):
        rows = row_dirs == name
        lever = 0.5 * env.index.size_m if DIRECTIONS[name][2] else gp.drift_lever_m  # yaw as a speed at half the size
        score[rows], speed[rows] = direction_scores(name, disp[rows], dyaw[rows], (steps - warm) * dt, lever,
                                                    gp.drift_weight)
    score[fell] = _FELL
    return score, speed, steps


def search_gait_prior(
    robot_urdf: str | Path,
    sim: SimConfig,
    *,
    progress: Callable[[SearchRound], None] | None = None,
) -> tuple[GaitPrior, list[SearchRound]]:
    """Search one pattern per ``sim.gait_prior.directions`` at ``sim.gait_clock_hz``; returns (prior, rounds).

    With ``sim.gait_prior.restart_below_score`` > 0, a search whose ``restart_on`` pattern scores
    less than that on its validation (m/s: its speed less the drift price of
    :func:`direction_scores`, so a fast gait that drifts away counts as failed) runs once more
    with ``restart_episode_s`` candidate episodes (a restart, as in restart strategies of CMA-ES:
    the short episodes were too noisy for this robot), and each
    direction keeps the pattern of the two with the better validation score (both validated
    alike, so the scores compare). ``meta["restart"]`` says why and which search each kept
    pattern comes from; the rounds of both searches are returned, the restart's after the first's.
    With ``sim.gait_prior.mirror_transfer``, :func:`transfer_mirror_images` runs last (one more round).
    """
    prior, history = _search_with_restart(robot_urdf, sim, progress)
    if sim.gait_prior.mirror_transfer:
        prior, rnd = transfer_mirror_images(robot_urdf, sim, prior, sim.gait_prior.rounds + 1)
        if rnd is not None:
            history.append(rnd)
            if progress is not None:
                progress(rnd)
    return prior, history


def _search_with_restart(
    robot_urdf: str | Path, sim: SimConfig, progress: Callable[[SearchRound], None] | None
) -> tuple[GaitPrior, list[SearchRound]]:
    """One search, and the restart of :func:`search_gait_prior`'s doc when it is asked for and due."""
    gp = sim.gait_prior
    prior, history = _search_once(robot_urdf, sim, progress)
    score = history[-1].best_score.get(gp.restart_on)  # the validation round's score per direction
    if gp.restart_below_score <= 0 or score is None or score >= gp.restart_below_score:
        return prior, history
    longer = sim.model_copy(update={"gait_prior": gp.model_copy(update={"episode_s": gp.restart_episode_s})})

    def tagged(r: SearchRound) -> None:
        if progress is not None:
            progress(dataclasses.replace(r, restart=True))

    again, history2 = _search_once(robot_urdf, longer, tagged)
    history2 = [dataclasses.replace(r, restart=True) for r in history2]
    first_score, again_score = history[-1].best_score, history2[-1].best_score
    kept = {d: "restart" if again_score[d] > first_score[d] else "first" for d in prior.patterns}
    patterns = {d: (again if kept[d] == "restart" else prior).patterns[d] for d in prior.patterns}
    meta = dict(prior.meta)
    meta["env_steps"] = prior.meta["env_steps"] + again.meta["env_steps"]
    meta["wall_s"] = round(prior.meta["wall_s"] + again.meta["wall_s"], 2)
    meta["restart"] = {
        "reason": f"{gp.restart_on} validated a score of {score:.3f} m/s (speed {prior.patterns[gp.restart_on].speed:.3f}) "
                  f"< restart_below_score {gp.restart_below_score}",
        "episode_s": gp.restart_episode_s, "kept": kept,
        "validation_score": {d: {"first": round(first_score[d], 4), "restart": round(again_score[d], 4)}
                             for d in prior.patterns},
        "mirror": again.meta["mirror"],  # the restart's mirror report (meta["mirror"] is the first search's)
    }
    merged = dataclasses.replace(prior, patterns=patterns, meta=meta)
    return merged, history + history2


def transfer_mirror_images(
    robot_urdf: str | Path, sim: SimConfig, prior: GaitPrior, round_index: int
) -> tuple[GaitPrior, SearchRound | None]:
    """Give each of y+/y-/yaw+/yaw- the mirror image of its opposite's pattern where that walks better.

    A left/right symmetric robot walks both ways alike, but the search often finds a good gait on one side
    only (procedural frog: y+ 0.08 m/s, y- 0.02). One batched env plays every pattern of ``prior`` in
    ``population`` envs for ``validate_s``: for a direction with its mirror partner in the prior, half the
    envs play its own pattern and half the partner's mirror image (:func:`~t2r.sim.symmetry.mirror_pattern`);
    the image replaces the pattern when its mean score is higher and none of its envs fell (its speed is
    the one measured here). Returns the prior (``meta["mirror"]["transfer"]``: per direction the two mean
    scores and which was kept) and the round (None, prior unchanged, when the robot has no mirror map).
    """
    from t2r.sim.batched import BatchedLocomotionEnv

    gp = sim.gait_prior
    dirs = list(prior.patterns)
    pairs = [d for d in dirs if MIRROR_PARTNER.get(d) in prior.patterns]
    if not pairs:
        return prior, None
    k_pop = max(2, gp.population)
    n = k_pop * len(dirs)
    t0 = time.perf_counter()
    env = BatchedLocomotionEnv(robot_urdf, sim, n, seed=gp.seed, nthreads=sim.nthreads)
    anchors, axes = env_joint_geometry(env)
    mirror_map, note = find_mirror_map(anchors, axes, env.index.size_m, gp.mirror_tol)
    if mirror_map is None:
        env.close()
        meta = {**prior.meta, "mirror": {**prior.meta.get("mirror", {}), "transfer": {"note": note}}}
        return dataclasses.replace(prior, meta=meta), None
    nu = env.model.nu
    amp, phase, bias = np.empty((n, nu)), np.empty((n, nu)), np.empty((n, nu))
    mine = np.ones(n, dtype=bool)  # the env plays its direction's own pattern (else the partner's image)
    images = {d: mirror_pattern(prior.patterns[MIRROR_PARTNER[d]], mirror_map) for d in pairs}
    for k, d in enumerate(dirs):
        rows = slice(k * k_pop, (k + 1) * k_pop)
        p = prior.patterns[d]
        amp[rows], phase[rows], bias[rows] = p.amp, p.phase, p.bias
        if d in images:
            half = slice(k * k_pop + k_pop // 2, (k + 1) * k_pop)
            mine[half] = False
            img = images[d]
            amp[half], phase[half], bias[half] = img.amp, img.phase, img.bias
    row_dirs = np.repeat(dirs, k_pop)
    score, speed, steps = _play_scored(env, amp, phase, bias, sim, gp.validate_s, row_dirs)
    env.close()
    patterns, report, kept_score = dict(prior.patterns), {}, {}
    for d in dirs:
        own, theirs = (row_dirs == d) & mine, (row_dirs == d) & ~mine
        kept_score[d] = float(score[own].mean())
        if d not in images:
            continue
        img_mean = float(score[theirs].mean())
        take = img_mean > kept_score[d] and not (score[theirs] <= _FELL).any()
        report[d] = {"own": round(kept_score[d], 4), "mirrored": round(img_mean, 4),
                     "kept": "mirrored" if take else "own"}
        if take:
            patterns[d] = dataclasses.replace(images[d], speed=float(speed[theirs].mean()))
            kept_score[d] = img_mean
    env_steps = int(prior.meta.get("env_steps", 0)) + n * steps
    mirror = {**prior.meta.get("mirror", {}), "transfer": report}
    mirror["map"] = mirror.get("map") or mirror_map.to_dict()
    meta = {**prior.meta, "env_steps": env_steps, "mirror": mirror,
            "wall_s": round(float(prior.meta.get("wall_s", 0.0)) + time.perf_counter() - t0, 2)}
    rnd = SearchRound(round_index, kept_score, {d: patterns[d].speed for d in dirs}, env_steps,
                      time.perf_counter() - t0)
    return dataclasses.replace(prior, patterns=patterns, meta=meta), rnd


def _search_once(
    robot_urdf: str | Path, sim: SimConfig, progress: Callable[[SearchRound], None] | None
) -> tuple[GaitPrior, list[SearchRound]]:
    """One elite-mutation search (the module doc) → (prior, rounds)."""
    from t2r.sim.batched import BatchedLocomotionEnv

    gp = sim.gait_prior
    dirs = list(dict.fromkeys(gp.directions))
    if sim.gait_clock_hz <= 0:
        raise ValueError("gait search needs sim.gait_clock_hz > 0")
    # the robot's joint geometry at its default pose (one small env): its mirror map
    probe = BatchedLocomotionEnv(robot_urdf, sim, 1, seed=gp.seed, nthreads=1)
    anchors, axes = env_joint_geometry(probe)
    size_m = probe.index.size_m
    probe.close()
    mirror_map, mirror_note = None, "not asked"
    if set(gp.mirror) & set(dirs):
        mirror_map, mirror_note = find_mirror_map(anchors, axes, size_m, gp.mirror_tol)
    # one slot of k_pop candidates per direction, and a second, mirror-symmetric one per mirrored direction
    slots = [(d, False) for d in dirs] + [(d, True) for d in dirs if mirror_map is not None and d in gp.mirror]
    k_pop = gp.population
    n = k_pop * len(slots)
    env = BatchedLocomotionEnv(robot_urdf, sim, n, seed=gp.seed, nthreads=sim.nthreads)
    nu = env.model.nu
    # the symmetric populations draw from a stream of their own: the free ones search as without them
    rng, rng_sym = np.random.default_rng(gp.seed), np.random.default_rng([gp.seed, 1])
    slot_rng = [rng_sym if sym else rng for _, sym in slots]
    n_free = k_pop * len(dirs)

    def draw(shape_tail: tuple, lo: float, hi: float) -> np.ndarray:
        return np.concatenate([rng.uniform(lo, hi, (n_free, *shape_tail)),
                               rng_sym.uniform(lo, hi, (n - n_free, *shape_tail))])

    amp, phase, bias = draw((nu,), 0.0, gp.amp_max), draw((nu,), 0.0, 1.0), draw((nu,), -gp.bias_max, gp.bias_max)
    # symmetric slots: the right legs follow the left ones at a lag of 0 or ½ cycle (kept by mutation)
    sym_rows = np.repeat([sym for _, sym in slots], k_pop).astype(bool)
    lag = np.where(sym_rows, rng_sym.choice([0.0, 0.5], n), 0.0)

    def symmetrize(rows: np.ndarray) -> None:
        rows = rows[sym_rows[rows]]
        if rows.size:
            a, p, b = amp[rows], phase[rows], bias[rows]
            symmetrize_patterns(a, p, b, lag[rows], mirror_map)
            amp[rows], phase[rows], bias[rows] = a, p, b

    symmetrize(np.arange(n))
    history: list[SearchRound] = []
    t0 = time.perf_counter()
    n_elite = max(2, int(round(gp.elite_frac * k_pop)))
    env_steps = 0

    row_dirs = np.repeat([name for name, _ in slots], k_pop)

    def play(seconds_total: float) -> tuple[np.ndarray, np.ndarray]:
        """Play every env's pattern open loop → (score, speed) per env."""
        nonlocal env_steps
        score, speed, steps = _play_scored(env, amp, phase, bias, sim, seconds_total, row_dirs)
        env_steps += n * steps
        return score, speed

    def best_per_direction(score: np.ndarray) -> dict[str, int]:
        best: dict[str, int] = {}
        for k, (name, _) in enumerate(slots):
            i = int(k * k_pop + np.argmax(score[k * k_pop : (k + 1) * k_pop]))
            if name not in best or score[i] > score[best[name]]:
                best[name] = i
        return best

    def record(rnd: int, score: np.ndarray, speed: np.ndarray, best: dict[str, int]) -> None:
        history.append(SearchRound(rnd, {d: float(score[i]) for d, i in best.items()},
                                   {d: float(speed[i]) for d, i in best.items()}, env_steps,
                                   time.perf_counter() - t0))
        if progress is not None:
            progress(history[-1])

    for rnd in range(gp.rounds):
        score, speed = play(gp.episode_s)
        record(rnd, score, speed, best_per_direction(score))
        if rnd == gp.rounds - 1:
            break
        # next round: elites kept, the rest mutated from random elites
        step = _SHRINK**rnd
        for k in range(len(slots)):
            base, r = k * k_pop, slot_rng[k]
            elite = base + np.argsort(-score[base : base + k_pop])[:n_elite]
            parents = elite[r.integers(0, n_elite, k_pop - n_elite)]
            m = k_pop - n_elite
            new_amp = amp[parents] + r.normal(0, _MUTATION[0] * gp.amp_max * step, (m, nu))
            new_bias = bias[parents] + r.normal(0, _MUTATION[1] * max(gp.bias_max, 1e-9) * step, (m, nu))
            new_phase = phase[parents] + r.normal(0, _MUTATION[2] * step, (m, nu))
            # elites first, then the mutated kids
            head, kids = slice(base, base + n_elite), slice(base + n_elite, base + k_pop)
            new_lag = lag[parents]
            amp[head], bias[head], phase[head] = amp[elite].copy(), bias[elite].copy(), phase[elite].copy()
            lag[head] = lag[elite]
            amp[kids] = np.clip(new_amp, 0.0, gp.amp_max)
            bias[kids] = np.clip(new_bias, -gp.bias_max, gp.bias_max)
            phase[kids] = np.mod(new_phase, 1.0)
            lag[kids] = new_lag
            symmetrize(np.arange(base + n_elite, base + k_pop))

    # validation: the top candidates of each direction, each replayed by several envs (other reset
    # noise) for validate_s; the best mean score wins and its mean speed is the pattern's speed
    n_val = max(1, min(gp.validate_top, k_pop))
    reps = k_pop // n_val
    owner = np.empty(n, dtype=np.int64)
    for k in range(len(slots)):
        base = k * k_pop
        top = base + np.argsort(-score[base : base + k_pop])[:n_val]
        rows = base + np.arange(k_pop)
        owner[rows] = np.concatenate([np.repeat(top, reps), np.full(k_pop - n_val * reps, top[0])])
    amp, phase, bias, lag = amp[owner].copy(), phase[owner].copy(), bias[owner].copy(), lag[owner].copy()
    score, speed = play(gp.validate_s)
    patterns = {}
    best_rows: dict[str, int] = {}
    best_mean: dict[str, float] = {}
    slot_scores: dict[str, dict[str, float]] = {}
    for k, (name, _) in enumerate(slots):  # a mirrored direction's two slots compete on their validation
        rows = np.arange(k * k_pop, (k + 1) * k_pop)
        cands = np.unique(owner[rows])
        means = [(score[rows[owner[rows] == c]].mean(), c) for c in cands]
        mean, winner = max(means)
        slot_scores.setdefault(name, {})["symmetric" if slots[k][1] else "free"] = round(float(mean), 4)
        if name in best_mean and mean <= best_mean[name]:
            continue
        sel = rows[owner[rows] == winner]
        i = int(sel[0])
        best_rows[name], best_mean[name] = i, float(mean)
        fell_any = (score[sel] <= _FELL).any()
        v = float(speed[sel].mean()) if not fell_any else 0.0
        patterns[name] = GaitPattern(amp[i].copy(), phase[i].copy(), bias[i].copy(), v)
    patterns = {d: patterns[d] for d in dirs}
    history.append(SearchRound(gp.rounds, dict(best_mean),
                               {d: patterns[d].speed for d in dirs}, env_steps, time.perf_counter() - t0))
    if progress is not None:
        progress(history[-1])
    env.close()
    mirrored = [d for d in dirs if sym_rows[best_rows[d]]]
    meta = {"robot": str(robot_urdf), "env_steps": int(env_steps),
            "wall_s": round(time.perf_counter() - t0, 2), "config": gp.model_dump(mode="json"),
            "mirror": {"symmetric": mirrored, "lag_cycles": {d: float(lag[best_rows[d]]) for d in mirrored},
                       "validation_score": {d: v for d, v in slot_scores.items() if len(v) > 1},
                       "map": mirror_map.to_dict() if mirror_map is not None else None, "note": mirror_note}}
    return GaitPrior(float(sim.gait_clock_hz), patterns, full_at=gp.full_at, blend=gp.blend, meta=meta), history
