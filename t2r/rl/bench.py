"""Learning benchmarks: a dm-control suite task against CleanRL's published PPO, and our robots.

Benchmark 1 is ``t2r train --dmc`` itself (:func:`t2r.rl.runner.train_dmc`, run by ``t2r bench
learn --suite TASK``): the trainer on a task nobody tuned it for, batched by :func:`make_dmc_env`,
against :data:`CLEANRL_DMC`. Returns are on dm-control's 0–1000 scale; with ``frame_skip`` k each
agent frame sums k control-step rewards, so returns stay comparable; CleanRL's budget is 1 M
control steps with no action repeat.
"""

from __future__ import annotations

import math
import time
from functools import partial
from pathlib import Path
from typing import Any

import torch
from torchrl.envs import (CatTensors, Compose, DMControlEnv, DoubleToFloat, EnvBase, SerialEnv,
                          TransformedEnv)
from torchrl.envs.utils import ExplorationType, set_exploration_type

from t2r.config import PPOConfig
from t2r.errors import InputError
from t2r.rl.evaluate import FORWARD_KEYS, validation_summary
from t2r.rl.ppo import OBS_KEY, train

#: CleanRL ``ppo_continuous_action.py`` on gymnasium's ``dm_control/<task>-v0`` (CleanRL docs, PPO
#: page, dm_control table, tag v1.0.0-13-gcbd83f6): mean episodic return ± std over seeds after
#: its default 1 M environment steps, action repeat 1, [64, 64] tanh networks.
CLEANRL_DMC: dict[str, dict[str, Any]] = {
    task: {"source": "CleanRL ppo_continuous_action.py (docs, PPO page, dm_control table)", "return": r, "std": sd,
           "control_steps": 1_000_000, "action_repeat": 1}
    for task, (r, sd) in {"cartpole-swingup": (640.86, 11.44), "walker-walk": (392.51, 56.25),
                          "walker-run": (125.92, 10.01), "cheetah-run": (432.56, 82.54),
                          "quadruped-walk": (239.03, 66.17), "hopper-hop": (0.52, 0.48)}.items()
}


def make_dmc_env(domain: str, task: str, *, frame_skip: int = 1, seed: int | None = None, n_envs: int = 1,
                 threads: int = 0) -> EnvBase:
    """A batch of ``n_envs`` copies of a dm-control suite task as one torchrl env with a flat float32 ``"observation"``.

    Stepped by EnvPool's C++ threads (``threads``; 0 = one per copy, capped at the cores) where
    EnvPool is installed and has the task (:mod:`t2r.rl.envpool_dmc`); otherwise torchrl's
    ``DMControlEnv`` in a :class:`~torchrl.envs.SerialEnv` (dm-control's Python, ≈ 10× slower).
    A batch of one keeps its batch dimension. Every copy is seeded differently.
    """
    if n_envs < 1:
        raise InputError(f"dmc.n_envs {n_envs} must be ≥ 1")
    from t2r.rl.envpool_dmc import EnvPoolDMControlEnv, envpool_available, envpool_task_id

    task_id = envpool_task_id(domain, task) if envpool_available() else None
    if task_id is not None:
        env: EnvBase = EnvPoolDMControlEnv(task_id, n_envs, frame_skip=frame_skip, num_threads=threads,
                                           seed=0 if seed is None else seed)
    else:
        env = SerialEnv(n_envs, partial(_single_dmc_env, domain, task, frame_skip))
        if seed is not None:
            env.set_seed(seed)
    return env


def _single_dmc_env(domain: str, task: str, frame_skip: int) -> EnvBase:
    try:
        base = DMControlEnv(domain, task, frame_skip=frame_skip)
    except Exception as exc:  # unknown domain/task
        raise InputError(
            f"--dmc {domain}-{task}: cannot load the dm-control task ({exc}); see dm_control.suite.BENCHMARKING"
        ) from None
    keys = [k for k in base.observation_spec.keys() if k != OBS_KEY]
    flat = CatTensors(in_keys=keys, out_key=OBS_KEY, del_keys=True)
    return TransformedEnv(base, Compose(DoubleToFloat(), flat))


def parse_dmc(name: str) -> tuple[str, str]:
    """``"cartpole-swingup"`` → ``("cartpole", "swingup")``."""
    if "-" not in name:
        raise InputError(f"--dmc {name!r}: expected DOMAIN-TASK, e.g. cartpole-swingup")
    domain, task = name.split("-", 1)
    return domain, task


def episode_returns(env: EnvBase, actor, max_steps: int = 10_000) -> list[float]:
    """Returns of one deterministic episode (mean of the TanhNormal) on each copy of the batched ``env``."""
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(max_steps, actor, break_when_any_done=True)
    return [float(r) for r in td["next", "reward"].reshape(td.batch_size[0], td.batch_size[-1]).sum(-1)]


# --------------------------------------------------------------------------- benchmarks 2 and 3
#: Issue-5 goals checked by :func:`bench_learn` (name → (metric, comparison, threshold)).
LEARN_GOALS: dict[str, tuple[str, str, float]] = {
    "forward_distance_m": ("distance_m", ">=", 5.0),
    "lateral_drift_m": ("lateral_m", "<=", 0.5),
    "no_falls": ("falls", "<=", 0.0),
    "grid_vel_error_mps": ("vel_error_mps", "<=", 0.1),
    "gait_hz": ("gait_hz", "<=", 4.0),
    "speed_limit_frac": ("speed_limit_frac", "<=", 0.005),
}


def env_only_frames_per_s(env, steps: int = 60, seed: int = 0, *, policy_scale: float | None = None,
                          repeats: int = 3) -> float:
    """Frames/s of ``env`` driven by ``step_and_maybe_reset`` with no policy: best of ``repeats`` runs of ``steps``.

    What a collector would get with a free policy: the env-only ceiling of end-to-end training.
    Actions are uniform over the action spec, or with ``policy_scale`` drawn like an untrained
    policy's exploration — a TanhNormal of zero mean and that scale squashed onto the spec, as
    the actor of :mod:`t2r.rl.networks` draws it — so that the physics (how many contacts, how
    often an env falls and resets) is the training's own. The best of several runs is the
    ceiling a loaded machine still allows (the other runs lost time to it).
    """
    gen = torch.Generator().manual_seed(seed)
    low = torch.as_tensor(env.action_spec.space.low, dtype=torch.float32)
    high = torch.as_tensor(env.action_spec.space.high, dtype=torch.float32)

    def action() -> torch.Tensor:
        if policy_scale is None:
            return low + (high - low) * torch.rand(low.shape, generator=gen)
        squashed = torch.tanh(policy_scale * torch.randn(low.shape, generator=gen))  # in (−1, 1)
        return low + (high - low) * (squashed + 1.0) / 2.0

    td = env.reset()
    for _ in range(max(1, steps // 6)):  # warm-up
        td.set("action", action())
        _, td = env.step_and_maybe_reset(td)
    best = 0.0
    for _ in range(max(1, repeats)):
        acts = [action() for _ in range(steps)]
        t0 = time.perf_counter()
        for a in acts:
            td.set("action", a)
            _, td = env.step_and_maybe_reset(td)
        best = max(best, env.batch_size.numel() * steps / (time.perf_counter() - t0))
    return best


def _training_stretches(rows: list[dict[str, Any]], eval_frames: list[int]) -> dict[int, dict[str, float]]:
    """Training figures of the iterations since the previous evaluation, by evaluation frame count.

    ``train_mean_reward``: the mean reward per control step of those iterations' batches;
    ``train_zero_reward_frac``: the share of their steps whose (clipped) reward was exactly 0;
    ``train_episode_return``: the mean return of the training episodes they finished (None when
    none did); ``action_std``: the policy's exploration std after the last of them; ``train_lag_kl``:
    the largest KL(behaviour ‖ learner) of their batches (the policy lag of ``ppo.async_collection``). Beside the
    validation figures of the same evaluation they tell overfitting (the training return rises
    while the validation return falls) from a learner that does not improve.
    """
    out: dict[int, dict[str, float]] = {}
    prev = 0
    for f in sorted(set(eval_frames)):
        stretch = [r for r in rows if prev < r["frames"] <= f]
        prev = f
        if not stretch:
            continue
        rets = [r["episode_return"] for r in stretch if r["episode_return"] == r["episode_return"]]  # not NaN
        out[f] = {"train_mean_reward": sum(r["mean_reward"] for r in stretch) / len(stretch),
                  "train_zero_reward_frac": sum(r.get("zero_reward_frac", 0.0) for r in stretch) / len(stretch),
                  "train_episode_return": sum(rets) / len(rets) if rets else None,
                  "action_std": stretch[-1].get("action_std"),
                  "train_lag_kl": max(r.get("lag_kl", 0.0) for r in stretch)}
    return out


def check_goals(metrics: dict[str, Any], contact_range: tuple[float, float] = (0.2, 0.9)) -> dict[str, bool]:
    """Pass/fail of the issue-5 walking goals (:data:`LEARN_GOALS` plus every foot's duty in range)."""
    ops = {">=": lambda a, b: a >= b, "<=": lambda a, b: a <= b}
    out = {}
    for name, (key, op, thr) in LEARN_GOALS.items():
        v = metrics.get(key)
        out[name] = v is not None and ops[op](float(v), thr)
    cf = metrics.get("contact_fraction") or []
    out["contact_fraction"] = bool(cf) and all(contact_range[0] <= c <= contact_range[1] for c in cf)
    return out


def bench_learn(
    robot_urdf: str | Path,
    sim=None,
    ppo: PPOConfig | None = None,
    *,
    frames: int | None = None,
    seed: int | None = None,
    eval_every: int = 200_000,
    vx: float = 0.3,
    seconds: float = 20.0,
    env_only_steps: int = 60,
    grid_eval: bool = True,
    progress=None,
    checkpoint_dir: str | Path | None = None,
    evaluation=None,
) -> dict[str, Any]:
    """Learning benchmarks 2 and 3 of issue 5 on one robot, flat ground, all in one run.

    2. Forward distance in a ``seconds`` evaluation at command ``vx`` (heading target 0): the
       trained policy against a zero-action and a uniform-random-action baseline, plus the
       learning curve (a forward test every ``eval_every`` frames, with wall-clock seconds).
    3. Training frames/s end to end (collection + update, evaluation time excluded) against
       env-only frames/s of the same env (same N, threads), measured in the same process: the
       mean of probes taken before training, at every evaluation and after it, so that a change
       in the machine's load during the run weighs on both rates alike.

    ``sim``/``ppo`` default to the ``quick`` preset's sections; ``frames`` overrides
    ``ppo.total_frames`` and ``seed`` ``ppo.seed`` (training, baselines and envs);
    ``checkpoint_dir`` keeps ``policy.pt``/``checkpoint.pt``; ``evaluation`` (an
    :class:`~t2r.config.EvaluationConfig`, default its defaults) is what ``t2r train`` evaluates too. Returns a JSON-ready dict:
    ``baselines``, ``trained`` (the evaluation of the returned policy: with ``ppo.keep_best`` the
    kept one, on held-out test episodes of other reset noise than the validation episodes that
    chose it — ``kept.validation`` has its validation figures; the full
    :func:`~t2r.rl.evaluate.locomotion_eval` block when ``grid_eval``, else the forward test),
    ``curve``, ``throughput``, ``goals`` (pass/fail), ``first_5m`` (frames and wall-clock seconds
    at which the curve first reached 5 m, or None; a curve point's ``wall_s`` is the end of its
    evaluation, counted from the start of the gait search), ``reach`` (the legs' kinematic top speed,
    :func:`t2r.sim.reach.walk_speed_bound`, beside the gaits' speeds and the grid's largest
    command: what limits grid tracking) and the configs.
    """
    from t2r.config import SimConfig, load_config

    if sim is None or ppo is None:
        quick = load_config(presets=["quick"])
        sim = sim or quick.sim
        ppo = ppo or quick.ppo
    if not isinstance(sim, SimConfig):
        raise InputError(f"bench_learn(): sim must be a SimConfig, got {type(sim).__name__}")
    if frames is not None:
        ppo = ppo.model_copy(update={"total_frames": int(frames)})
    seed = ppo.seed if seed is None else int(seed)
    if not grid_eval and ppo.keep_best not in (None, *FORWARD_KEYS):  # no grid metrics without the grid
        ppo = ppo.model_copy(update={"keep_best": None})
    robot_urdf = Path(robot_urdf)
    if not robot_urdf.is_file():
        raise InputError(f"{robot_urdf}: robot URDF not found; pass a URDF path (e.g. the peer frog)")

    from t2r.rl.protocol import LocomotionProtocol, improvement_goals
    from t2r.rl.runner import gait_prior_for, prior_policy_meta

    t_start = time.perf_counter()
    prior = gait_prior_for(robot_urdf, sim, progress)  # None unless sim.gait_prior.enabled
    prior_s = time.perf_counter() - t_start
    proto = LocomotionProtocol(robot_urdf, sim, seed, prior, vx=vx, seconds=seconds, grid=grid_eval,
                               evaluation=evaluation)

    limit = sim.velocity
    probe = proto.make_env(1)
    from t2r.sim.reach import walk_speed_bound

    kinematic = walk_speed_bound(probe.model, probe.index, limit, sim.joint_range)
    sim_ranges = probe.core.ranges
    probe.close()
    # the baselines play the test episodes, like the trained policy's reported evaluation
    baselines = proto.baselines()
    baseline_s = time.perf_counter() - t_start - prior_s

    scale = math.exp(ppo.init_log_std)  # the untrained policy's exploration: the training's own physics

    # env-only probes on an env of their own (measuring leaves the training env untouched): one
    # before training, one at every evaluation inside it and one after, so that the ratio compares
    # training with the env-only rate of the same stretch of the machine's load
    probe_env = proto.training_env()
    env_probes: list[tuple[int, float]] = []  # (training frames so far, env-only frames/s)

    def env_only(frames_done: int) -> None:
        env_probes.append((frames_done, env_only_frames_per_s(probe_env, env_only_steps, seed, policy_scale=scale)))

    env_only(0)
    env = proto.training_env()
    eval_s = [0.0]
    eval_times: list[tuple[int, float]] = []  # (frames, s) of each evaluation, its env-only probe included

    def eval_fn(actor, frames_done):
        t0 = time.perf_counter()
        if 0 < frames_done:  # the frame-0 evaluation precedes the first probe's training stretch
            env_only(int(frames_done))
        m = proto.validate(actor)
        dt = time.perf_counter() - t0
        eval_times.append((int(frames_done), dt))
        m["eval_wall_s"] = eval_s[0]  # evaluation time inside the training clock before this one
        if frames_done > 0:  # the frame-0 evaluation runs before the training clock starts
            eval_s[0] += dt
        return m

    res = train(
        env, ppo, seed=seed, eval_fn=eval_fn, eval_every=eval_every, progress=progress, checkpoint_dir=checkpoint_dir,
        policy_extra=prior_policy_meta(prior, sim) if proto.env_prior is not None else None,
        init_actor=proto.init_actor(progress),
    )
    env_busy_s = env.busy_s  # the training env's own step/reset time (evaluations run on envs of their own)
    env.close()
    if env_probes[-1][0] < res.frames:  # no evaluation probed after the last iteration
        env_only(res.frames)
    probe_env.close()
    # the final evaluation runs after the training clock stopped; the earlier ones are inside it
    inside = sum(t for f, t in eval_times if 0 < f < res.frames)
    pre = sum(t for f, t in eval_times if f == 0)  # ppo.keep_best's frame-0 evaluation, before the clock
    train_s = res.wall_s - inside
    e2e = res.frames / train_s if train_s > 0 else float("nan")
    probe_fps = [fps for _, fps in env_probes]
    env_fps = sum(probe_fps) / len(probe_fps)
    # the returned policy's evaluation: with ppo.keep_best, the kept policy on held-out test
    # episodes (the validation episodes chose it, so their figures flatter it); else the final one
    bookkeeping = ("frames", "wall_s", "eval_wall_s")
    t_test = time.perf_counter()
    held_out = proto.test(res.actor) if res.best_eval is not None else res.evals[-1]
    test_s = time.perf_counter() - t_test
    trained = {k: v for k, v in held_out.items() if k not in bookkeeping}
    baselines = {name: {k: v for k, v in row.items() if k not in ("grid", "reachable")} for name, row in baselines.items()}
    # wall-clock of the curve counts from the start of the prior search (the robot's whole budget)
    # to the end of each evaluation, when its result is known
    took = dict(eval_times)
    train_stretch = _training_stretches(res.curve, [e["frames"] for e in res.evals])
    curve = [
        {
            "frames": e["frames"],
            "wall_s": e["wall_s"] + prior_s + (pre if e["frames"] > 0 else 0.0) + took.get(e["frames"], 0.0),
            "train_wall_s": e["wall_s"] - e.get("eval_wall_s", 0.0),
            "distance_m": e["distance_m"],
            "lateral_m": e["lateral_m"],
            "falls": e["falls"],
            "gait_hz": e["gait_hz"],
            **{k: e[k] for k in ("mean_return", "vel_error_mps", "grid_mean_return", "val_mean_return") if k in e},
            **train_stretch.get(e["frames"], {}),
        }
        for e in res.evals
    ]
    first = next((c for c in curve if c["distance_m"] >= 5.0), None)
    return {
        "robot": str(robot_urdf),
        "vx": vx,
        "seconds": seconds,
        "action_source": proto.action_source,
        "init": res.meta.get("init"),
        "baselines": baselines,
        "trained": trained,
        "curve": curve,
        "first_5m": None if first is None else {"frames": first["frames"], "wall_s": first["wall_s"]},
        "goals": {
            **check_goals(trained),
            **improvement_goals(trained, baselines),
            "within_15_min": prior_s + pre + res.wall_s <= 900.0,
            "5m_within_5_min": first is not None and first["wall_s"] <= 300.0,
            "throughput_ratio": e2e / env_fps >= 0.5,
        },
        "gait_prior": None if prior is None else {
            "wall_s": prior_s, "speeds": {d: p.speed for d, p in prior.patterns.items()},
            **{k: v for k, v in prior.to_dict().items() if k != "library"}},  # the library is in gait_prior.json
        # what limits grid tracking: the legs' no-slip top speed (servo speed limit × lever arms)
        # against the speeds the gaits reach and the grid's largest command
        "reach": {"kinematic_mps": kinematic, "grid_max_mps": [sim_ranges.lin_vel_x, sim_ranges.lin_vel_y],
                  "gait_prior_mps": None if prior is None else {d: p.speed for d, p in prior.patterns.items()
                                                                if "yaw" not in d}},
        "budget_wall_s": prior_s + pre + res.wall_s,  # prior search + training incl. evals (baselines excluded)
        "kept": None if res.best_eval is None else {
            "frames": res.best_eval["frames"], "metric": ppo.keep_best, "stopped_early": res.stopped_early,
            "test_s": test_s, "validation": validation_summary(res.best_eval)},
        "baseline_s": baseline_s,
        "throughput": {
            "frames": res.frames,
            "wall_s": res.wall_s,
            "eval_s": eval_s[0],
            "end_to_end_frames_per_s": e2e,
            "env_only_frames_per_s": env_fps,  # the mean of the probes: before, at each evaluation, after
            "env_only_probes": [{"frames": f, "frames_per_s": fps} for f, fps in env_probes],
            "ratio": e2e / env_fps,
            "ratio_to_fastest_probe": e2e / max(probe_fps),
            # the same comparison inside training, free of the machine's load changing between
            # measurements: the share of the training clock spent in the env's step and reset
            "env_share_of_training": env_busy_s / train_s if train_s > 0 else float("nan"),
        },
        "sim": sim.model_dump(mode="json"),
        "ppo": ppo.model_dump(mode="json"),
        "evaluation": proto.evaluation.model_dump(mode="json"),
    }
