"""Search open-loop gait patterns per direction on the batched env → a :class:`GaitPrior`.

One batched env holds ``population`` candidates for every direction at once; each candidate
plays ``offset_j(t) = bias_j + amp_j·sin(2π(f·t + phase_j))`` open loop for ``episode_s``
seconds and is scored on what it did after ``warmup_s``:

- linear direction e: ``progress − drift_weight·(sideways speed + L·|yaw rate|)`` with
  progress the mean speed along e in the robot's heading frame (the commands' frame, m/s)
  and L = ``drift_lever_m`` (heading drift as the sideways error it causes over a test);
- yaw direction: ``±yaw rate·l − drift_weight·|speed|`` with l half the robot's size;
- a candidate whose base touches the ground scores −10.

Round 0 samples uniformly; each later round keeps the elite fraction (re-evaluated, so a
lucky episode does not survive on luck) and fills the rest with Gaussian mutations of
elites whose step size shrinks by ``0.7`` per round — the elite-mutation flavour of the
cross-entropy method. A last validation round replays the ``validate_top`` best candidates of
each direction in several envs each (other reset noise) for ``validate_s``; the best mean
score wins and its mean speed becomes the pattern's speed (patterns that fell get speed 0 and
are never played). Cost: ``len(directions) × population × (rounds × episode_s + validate_s) /
control_dt`` env steps (default 6 × 96 × (5 × 3 + 6) / 0.02 ≈ 0.60 M, ≈ 75 s on one core).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from t2r.config import SimConfig
from t2r.sim.gait_prior import DIRECTIONS, GaitPattern, GaitPrior

#: step sizes of the round-1 mutations: (amplitude, bias) as fractions of their bounds, phase in cycles
_MUTATION = (0.12, 0.12, 0.06)
_SHRINK = 0.7
_FELL = -10.0


@dataclass
class SearchRound:
    """Best score and speed per direction after one round (for progress and the report)."""

    round: int
    best_score: dict[str, float]
    best_speed: dict[str, float]
    env_steps: int
    wall_s: float


def direction_scores(
    name: str, disp_xy: np.ndarray, dyaw: np.ndarray, seconds: float, lever_m: float, drift_weight: float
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


def search_gait_prior(
    robot_urdf: str | Path,
    sim: SimConfig,
    *,
    progress: Callable[[SearchRound], None] | None = None,
) -> tuple[GaitPrior, list[SearchRound]]:
    """Search one pattern per ``sim.gait_prior.directions`` at ``sim.gait_clock_hz``; returns (prior, rounds)."""
    from t2r.sim.batched import BatchedLocomotionEnv

    gp = sim.gait_prior
    dirs = list(dict.fromkeys(gp.directions))
    if sim.gait_clock_hz <= 0:
        raise ValueError("gait search needs sim.gait_clock_hz > 0")
    k_pop = gp.population
    n = k_pop * len(dirs)
    env = BatchedLocomotionEnv(robot_urdf, sim, n, seed=gp.seed, nthreads=sim.nthreads)
    nu = env.model.nu
    lever_yaw = 0.5 * env.index.size_m  # a yaw direction's turning rate as a speed
    lever_lin = gp.drift_lever_m  # a linear direction's heading drift as sideways error
    dt = env.core.control_dt
    rng = np.random.default_rng(gp.seed)

    amp = rng.uniform(0.0, gp.amp_max, (n, nu))
    phase = rng.uniform(0.0, 1.0, (n, nu))
    bias = rng.uniform(-gp.bias_max, gp.bias_max, (n, nu))
    history: list[SearchRound] = []
    t0 = time.perf_counter()
    n_elite = max(2, int(round(gp.elite_frac * k_pop)))
    env_steps = 0

    def play(seconds_total: float) -> tuple[np.ndarray, np.ndarray]:
        """Play every env's pattern open loop → (score, speed) per env."""
        nonlocal env_steps
        steps = max(2, int(round(seconds_total / dt)))
        warm = min(steps - 1, int(round(gp.warmup_s / dt)))
        disp, dyaw, fell = _play(env, amp, phase, bias, sim, steps, warm)
        env_steps += n * steps
        score, speed = np.empty(n), np.empty(n)
        for k, name in enumerate(dirs):
            sl = slice(k * k_pop, (k + 1) * k_pop)
            lever = lever_yaw if DIRECTIONS[name][2] else lever_lin
            score[sl], speed[sl] = direction_scores(name, disp[sl], dyaw[sl], (steps - warm) * dt, lever,
                                                    gp.drift_weight)
        score[fell] = _FELL
        return score, speed

    def record(rnd: int, score: np.ndarray, speed: np.ndarray, best: dict[str, int]) -> None:
        history.append(SearchRound(rnd, {d: float(score[i]) for d, i in best.items()},
                                   {d: float(speed[i]) for d, i in best.items()}, env_steps,
                                   time.perf_counter() - t0))
        if progress is not None:
            progress(history[-1])

    for rnd in range(gp.rounds):
        score, speed = play(gp.episode_s)
        record(rnd, score, speed, {name: int(k * k_pop + np.argmax(score[k * k_pop : (k + 1) * k_pop]))
                                   for k, name in enumerate(dirs)})
        if rnd == gp.rounds - 1:
            break
        # next round: elites kept, the rest mutated from random elites
        step = _SHRINK**rnd
        for k in range(len(dirs)):
            base = k * k_pop
            elite = base + np.argsort(-score[base : base + k_pop])[:n_elite]
            parents = elite[rng.integers(0, n_elite, k_pop - n_elite)]
            kids = slice(base + n_elite, base + k_pop)
            m = k_pop - n_elite
            new_amp = amp[parents] + rng.normal(0, _MUTATION[0] * gp.amp_max * step, (m, nu))
            new_bias = bias[parents] + rng.normal(0, _MUTATION[1] * max(gp.bias_max, 1e-9) * step, (m, nu))
            new_phase = phase[parents] + rng.normal(0, _MUTATION[2] * step, (m, nu))
            head = slice(base, base + n_elite)
            amp[head], bias[head], phase[head] = amp[elite].copy(), bias[elite].copy(), phase[elite].copy()
            amp[kids] = np.clip(new_amp, 0.0, gp.amp_max)
            bias[kids] = np.clip(new_bias, -gp.bias_max, gp.bias_max)
            phase[kids] = np.mod(new_phase, 1.0)

    # validation: the top candidates of each direction, each replayed by several envs (other reset
    # noise) for validate_s; the best mean score wins and its mean speed is the pattern's speed
    n_val = max(1, min(gp.validate_top, k_pop))
    reps = k_pop // n_val
    owner = np.empty(n, dtype=np.int64)
    for k in range(len(dirs)):
        base = k * k_pop
        top = base + np.argsort(-score[base : base + k_pop])[:n_val]
        rows = base + np.arange(k_pop)
        owner[rows] = np.concatenate([np.repeat(top, reps), np.full(k_pop - n_val * reps, top[0])])
    amp, phase, bias = amp[owner].copy(), phase[owner].copy(), bias[owner].copy()
    score, speed = play(gp.validate_s)
    patterns = {}
    best_rows = {}
    for k, name in enumerate(dirs):
        rows = np.arange(k * k_pop, (k + 1) * k_pop)
        cands = np.unique(owner[rows])
        means = [(score[rows[owner[rows] == c]].mean(), c) for c in cands]
        _, winner = max(means)
        sel = rows[owner[rows] == winner]
        i = int(sel[0])
        best_rows[name] = i
        fell_any = (score[sel] <= _FELL).any()
        v = float(speed[sel].mean()) if not fell_any else 0.0
        patterns[name] = GaitPattern(amp[i].copy(), phase[i].copy(), bias[i].copy(), v)
    history.append(SearchRound(gp.rounds, {d: float(score[owner == owner[i]].mean()) for d, i in best_rows.items()},
                               {d: patterns[d].speed for d in dirs}, env_steps, time.perf_counter() - t0))
    if progress is not None:
        progress(history[-1])
    env.close()
    meta = {"robot": str(robot_urdf), "env_steps": int(env_steps),
            "wall_s": round(time.perf_counter() - t0, 2), "config": gp.model_dump(mode="json")}
    return GaitPrior(float(sim.gait_clock_hz), patterns, full_at=gp.full_at, blend=gp.blend, meta=meta), history
