"""`t2r train`: train a robot (URDF) or a dm-control suite task, evaluate, write the outputs.

Outputs in ``out_dir`` (atomic: built in a temporary sibling, renamed on success):
``policy.pt`` (actor state dict with the observation normaliser; ``torch.load(weights_only=True)``),
``checkpoint.pt`` (resumable; ``train_robot(resume_from=...)`` continues it to a larger budget),
``metrics.json`` (learning curve + evaluation), ``reward_curve.png``, ``config.json`` (the full
resolved config) and, with ``sim.gait_prior.enabled``, ``gait_prior.json``.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from t2r.config import Config
from t2r.errors import InputError
from t2r.rl.evaluate import validation_summary
from t2r.util.atomic import atomic_dir, write_json_atomic

ROBOT_EVAL_KEYS = ("mean_return", "distance_m", "lateral_m", "vel_error_mps", "vel_tracking", "mean_joint_power_w",
                   "cost_of_transport", "falls", "gait_hz", "contact_fraction", "speed_limit_frac")


def json_safe(obj: Any) -> Any:
    """Replace NaN/inf by None (strict JSON), recursively."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def resolve_robot(robot: str | Path, bank: str | Path | None = None, cfg: Config | None = None) -> Path:
    """The URDF to train: a URDF path, a `t2r robot` output folder, or a genome JSON.

    A genome is assembled from the part bank ``bank`` (default: ``partbank/`` beside the
    genome file) into ``<bank>/robots/<genome hash>/robot.urdf``.
    """
    path = Path(robot)
    if path.is_dir():
        if (path / "robot.urdf").exists():
            return path / "robot.urdf"
        urdfs = sorted(path.glob("*.urdf"))
        if len(urdfs) == 1:
            return urdfs[0]
        raise InputError(f"{path}: folder holds {len(urdfs)} URDF files; pass one of them")
    if not path.exists():
        raise InputError(f"{path}: robot not found; pass a URDF file (e.g. from `t2r robot`) or a genome JSON")
    if path.suffix.lower() == ".json":
        from t2r.robot.assembly import assemble_urdf
        from t2r.robot.genome import RobotGenome

        genome = RobotGenome.from_json(path.read_text(), source=str(path))
        bank_dir = Path(bank) if bank else path.parent / "partbank"
        if not (bank_dir / "designs").is_dir():
            raise InputError(f"{bank_dir}: no part bank there; pass --bank DIR (the partbank/ folder of `t2r robot`)")
        return assemble_urdf(genome, bank_dir, cfg.geometry if cfg else None)
    if path.suffix.lower() != ".urdf":
        raise InputError(f"{path}: expected a .urdf file or a genome .json")
    return path


def train_robot(
    robot: str | Path, cfg: Config, out_dir: str | Path, progress: Callable | None = None,
    bank: str | Path | None = None, init_policy: str | Path | None = None,
    resume_from: str | Path | None = None,
) -> dict[str, Any]:
    """Train PPO on the batched locomotion env of ``robot``; evaluate; write outputs; return the summary.

    The summary has ``action_source`` (``"policy"`` when the network alone acts), ``eval`` (the kept
    policy on held-out test episodes) and ``baselines`` (``zero_action``, ``random_action`` and, when
    the gait search ran, ``open_loop``) on the same test episodes (:mod:`t2r.rl.protocol`).
    ``init_policy`` is a ``policy.pt`` whose weights start the actor (weight inheritance; its
    observation and action sizes must match, else :class:`InputError`).

    ``resume_from`` (a ``checkpoint.pt``, or the output folder of an earlier ``train_robot``; it may be
    ``out_dir`` itself) continues that training of the same robot and config to this config's
    ``ppo.total_frames``: a finished run of a smaller budget trains on (successive halving's
    continuation), an interrupted one resumes; the frames already trained are not trained again,
    and with the env's snapshot the result equals a straight run of the full budget. The earlier
    run's gait prior (``gait_prior.json``) is reused instead of searched again. The summary then
    has ``resumed_from`` {``checkpoint``, ``frames``}.
    """
    from t2r.rl.protocol import LocomotionProtocol

    urdf = resolve_robot(robot, bank, cfg)
    previous = continuation_of(resume_from, urdf, cfg) if resume_from is not None else None
    if previous is not None and init_policy is not None:
        raise InputError("train_robot: pass init_policy (a fresh start) or resume_from (a continuation), not both")
    sim = cfg.sim
    t0 = time.perf_counter()
    prior_file = previous["dir"] / "gait_prior.json" if previous is not None else None
    if prior_file is not None and sim.gait_prior.enabled and prior_file.is_file():
        from t2r.sim.gait_prior import GaitPrior

        prior = GaitPrior.load(prior_file)  # the continued run's env and baselines need the same prior
    else:
        prior = gait_prior_for(urdf, sim, progress)
    proto = LocomotionProtocol(urdf, sim, cfg.ppo.seed, prior, terrain=cfg.terrain, evaluation=cfg.evaluation)
    extra: dict[str, Any] = {"robot": str(urdf), "action_source": proto.action_source}
    files: dict[str, Callable[[Path], Any]] = {}
    if prior is not None:
        extra["gait_prior"] = {"wall_s": round(time.perf_counter() - t0, 2), "use": sim.gait_prior.use,
                               "speeds": {k: round(p.speed, 4) for k, p in prior.patterns.items()},
                               "steering": prior.meta.get("steering"), "library": prior.meta.get("library")}
        files["gait_prior.json"] = prior.save
    if previous is not None:
        extra["resumed_from"] = {"checkpoint": str(previous["checkpoint"]), "frames": previous["frames"]}
        init = None  # the checkpoint holds the networks (cloned or inherited when that run started)
    else:
        init = proto.init_actor(progress) if init_policy is None else inherit_weights(init_policy)
    meta = prior_policy_meta(prior, sim) if proto.env_prior is not None else None
    return _train_and_write(proto.training_env, cfg, out_dir, proto.validate, progress, extra, robot_keys=True,
                            files=files, policy_extra=meta, t0=t0, test_fn=proto.test,
                            baselines_fn=proto.baselines, init_actor=init, after_fn=proto.terrain_summary,
                            resume_from=None if previous is None else previous["checkpoint"])


def continuation_of(resume_from: str | Path, urdf: Path, cfg: Config) -> dict[str, Any]:
    """Check that ``resume_from`` (a checkpoint or a training folder) continues ``urdf`` under ``cfg``.

    Returns ``{"checkpoint", "dir", "frames"}``. :class:`InputError` when there is no checkpoint, when
    it was trained for a larger ``ppo.total_frames`` than this config's, or when the folder's
    ``config.json``/``metrics.json`` say it trained another robot or another sim/terrain config (the
    PPO config is checked by the trainer: only ``total_frames`` and logging may change).
    """
    from t2r.rl.checkpoint import CHECKPOINT_NAME, load_checkpoint

    path = Path(resume_from)
    ckpt_path = path / CHECKPOINT_NAME if path.is_dir() else path
    ckpt = load_checkpoint(ckpt_path)
    frames = int(ckpt.get("frames", 0))
    budget = int((ckpt.get("ppo_config") or {}).get("total_frames", frames))
    if budget > cfg.ppo.total_frames:
        raise InputError(f"{ckpt_path}: trained for ppo.total_frames {budget}, more than this config's "
                         f"{cfg.ppo.total_frames}; a continuation only grows the budget")
    folder = ckpt_path.parent
    config_file, metrics_file = folder / "config.json", folder / "metrics.json"
    if config_file.is_file():
        saved = json.loads(config_file.read_text())
        mine = cfg.model_dump(mode="json")
        diff = [k for k in ("sim", "terrain") if saved.get(k) != mine.get(k)]
        if diff:
            raise InputError(f"{ckpt_path}: trained with another {' and '.join(diff)} config than this one; "
                             "continue with the config it was trained with")
    if metrics_file.is_file():
        trained = json.loads(metrics_file.read_text()).get("robot")
        if trained is not None and Path(trained).resolve() != Path(urdf).resolve():
            raise InputError(f"{ckpt_path}: trained robot {trained}, not {urdf}; continue the same robot")
    return {"checkpoint": ckpt_path, "dir": folder, "frames": frames}


def inherit_weights(policy: str | Path) -> Callable:
    """An ``init_actor`` hook loading a parent's ``policy.pt`` into the actor (shapes must match)."""
    from t2r.rl.checkpoint import load_policy

    state = load_policy(policy)["actor"]

    def init(ac) -> dict[str, Any]:
        mine = ac.actor.state_dict()
        bad = [k for k, v in state.items() if k not in mine or mine[k].shape != v.shape]
        if bad or set(mine) - set(state):
            raise InputError(f"{policy}: its networks do not fit this robot's (observation/action sizes differ); "
                             "train the child from scratch")
        ac.actor.load_state_dict(state)
        return {"inherited_from": str(policy)}

    return init


def _steering_stage(urdf, sim, prior):
    from t2r.sim.steering import calibrate_steering

    prior, rep = calibrate_steering(urdf, sim, prior)
    return prior, rep, ("steering: " + (f"gain {rep['gain']:.2f} per rad/s (yaw rate {rep['yaw_rate']})"
                                        if rep["gain"] else f"off ({rep['reason']})"))


def _library_stage(urdf, sim, prior):
    from t2r.sim.gait_library import measure_library

    prior, rep = measure_library(urdf, sim, prior)
    return prior, rep, (f"gait library: {rep['entries']} of {rep['candidates']} candidate gaits kept (the others "
                        f"fell), {rep['wall_s']:.0f} s" if rep["entries"] else f"gait library: none ({rep['reason']})")


def _node_search_stage(urdf, sim, prior):
    from t2r.sim.node_search import search_lattice_nodes

    prior, rep = search_lattice_nodes(urdf, sim, prior)
    return prior, rep, (f"lattice node search: {rep['found']} of {rep['nodes']} nodes got a gait, {rep['wall_s']:.0f} s"
                        if rep["nodes"] else f"lattice node search: none ({rep['reason']})")


#: the stages after the search, in order: (``sim.gait_prior`` switch, meta key of the report, stage
#: ``(urdf, sim, prior) -> (prior, report, progress line)``); the node search reports "no lattice library"
#: without the library
PRIOR_STAGES = (("steer", "steering", _steering_stage), ("library", "library", _library_stage),
                ("node_search", "node_search", _node_search_stage))


def gait_prior_for(urdf: str | Path, sim, progress: Callable | None = None):
    """The gait prior of ``sim.gait_prior`` for ``urdf``: searched now, then each stage of :data:`PRIOR_STAGES` whose
    switch is on (steering calibrated, library measured, lattice nodes searched), its report in ``meta[key]``;
    None when disabled."""
    if not sim.gait_prior.enabled:
        return None
    import dataclasses

    # open-loop measurements do not depend on the training-command mix: without this the yaw-rate/lattice draws would
    # shift the envs' random streams and the search would find other patterns for the same robot and seed
    sim = sim.model_copy(update={"cmd_yaw_rate_fraction": 0.0, "cmd_lattice_fraction": 0.0})

    from t2r.sim.gait_search import search_gait_prior

    def report(r):
        if progress is not None:
            progress(GaitSearchProgress(r.round + 1, sim.gait_prior.rounds, r.best_speed, r.wall_s, r.restart))

    prior, _ = search_gait_prior(urdf, sim, progress=report)
    for switch, key, stage in PRIOR_STAGES:
        if not getattr(sim.gait_prior, switch):
            continue
        prior, rep, line = stage(urdf, sim, prior)
        prior = dataclasses.replace(prior, meta={**prior.meta, key: rep})
        if progress is not None:
            progress(line)
    return prior


def prior_policy_meta(prior, sim) -> dict[str, Any] | None:
    """Entries for ``policy.pt`` meta: what the policy's actions and last observation columns mean
    (the gait prior and whether its blend weights are observed), so the env can be rebuilt the same way."""
    if prior is None:
        return None
    return {"gait_prior": prior.to_dict(), "observe_weights": bool(sim.gait_prior.observe_weights)}


@dataclass(frozen=True)
class GaitSearchProgress:
    """Progress of the gait-prior search (rendered by the CLI like training progress)."""

    round: int  # 1-based; rounds + 1 is the validation replay
    rounds: int
    best_speed: dict[str, float]
    wall_s: float
    restart: bool = False  # a round of the restarted (longer-episode) search

    def __str__(self) -> str:
        speeds = " ".join(f"{k} {v:.2f}" for k, v in self.best_speed.items())
        step = (f"round {self.round}/{self.rounds}" if self.round <= self.rounds else
                "validation" if self.round == self.rounds + 1 else "mirror transfer")
        what = "gait search restart" if self.restart else "gait search"
        return f"{what} {step} ({self.wall_s:.0f} s): best {speeds}"


def train_dmc(name: str, frames: int, cfg: Config, out_dir: str | Path, frame_skip: int | None = None,
              progress: Callable | None = None) -> dict[str, Any]:
    """Train PPO on a dm-control suite task (``DOMAIN-TASK``), batched by :func:`~t2r.rl.bench.make_dmc_env`.

    Collects from ``dmc.n_envs`` copies with ``dmc.frame_skip`` (or ``frame_skip``); evaluates on two
    deterministic episodes of a batch of its own. The summary adds control steps (frames ×
    frame skip), both rates, the evaluation curve and CleanRL's published return for the task
    where :data:`~t2r.rl.bench.CLEANRL_DMC` has it.
    """
    from t2r.rl.bench import CLEANRL_DMC, episode_returns, make_dmc_env, parse_dmc

    domain, task = parse_dmc(name)
    skip = cfg.dmc.frame_skip if frame_skip is None else int(frame_skip)
    # a dm-control eval reports mean_return only: any other keep_best metric is a robot metric
    keep = cfg.ppo.keep_best if cfg.ppo.keep_best == "mean_return" else None
    ppo = cfg.ppo.model_copy(update={"total_frames": int(frames), "keep_best": keep})
    cfg = cfg.model_copy(update={"ppo": ppo})
    eval_env = make_dmc_env(domain, task, frame_skip=skip, seed=10_000, n_envs=2)  # fails fast on a bad name
    curve: list[dict[str, Any]] = []

    def eval_fn(actor, frames):
        eval_env.set_seed(10_000)  # the same two episodes at every evaluation
        rets = episode_returns(eval_env, actor)
        curve.append({"frames": int(frames), "control_steps": int(frames) * skip, "return": sum(rets) / len(rets)})
        return {"mean_return": curve[-1]["return"]}

    d = cfg.dmc
    try:
        summary = _train_and_write(lambda: make_dmc_env(domain, task, frame_skip=skip, seed=cfg.ppo.seed,
                                                        n_envs=d.n_envs, threads=d.threads),
                                   cfg, out_dir, eval_fn, progress,
                                   {"dmc": name, "frame_skip": skip, "n_envs": d.n_envs, "threads": d.threads,
                                    "stepper": type(eval_env).__name__},
                                   robot_keys=False)
    finally:
        eval_env.close()
    summary["control_steps"] = summary["frames"] * skip
    summary["control_steps_per_s"] = round(summary["frames_per_s"] * skip, 1)
    summary["eval_curve"] = curve
    if name in CLEANRL_DMC:
        summary["reference"] = CLEANRL_DMC[name]
    return summary


def _train_and_write(env_fn, cfg: Config, out_dir, eval_fn, progress, extra: dict, robot_keys: bool,
                     files: dict[str, Callable[[Path], Any]] | None = None, policy_extra: dict | None = None,
                     t0: float | None = None, test_fn: Callable[[Any], dict] | None = None,
                     baselines_fn: Callable[[], dict] | None = None, init_actor: Callable | None = None,
                     after_fn: Callable[[Any], dict] | None = None, resume_from: Path | None = None) -> dict:
    """Train, then write the policy, metrics.json, config.json and the curve plot atomically into ``out_dir``.

    With ``test_fn``, the summary's ``eval`` is ``test_fn(returned actor)``: held-out test episodes (with
    ``ppo.keep_best`` the validation episodes chose the policy; ``kept.validation`` has their figures).
    ``checkpoint.pt`` (written at the end) is what a later ``train_robot(resume_from=...)`` continues.
    """
    from t2r.rl.ppo import train
    from t2r.viz.plots import plot_learning_curve

    out_dir = Path(out_dir)
    t0 = time.perf_counter() if t0 is None else t0
    with atomic_dir(out_dir, marker="metrics.json") as tmp:
        for name, write in (files or {}).items():
            write(tmp / name)
        result = train(env_fn, cfg.ppo, progress=progress, checkpoint_dir=tmp, eval_fn=eval_fn,
                       policy_extra=policy_extra, init_actor=init_actor, resume_from=resume_from)
        held_out = test_fn is not None  # the returned policy on test episodes, where the baselines play
        if held_out:
            final = dict(test_fn(result.actor))
        else:
            final = result.best_eval or (result.evals[-1] if result.evals else {})
        if robot_keys:
            evaluation = {k: final.get(k) for k in ROBOT_EVAL_KEYS}
            skip = ("frames", "wall_s", "grid", "reachable")  # the per-command rows stay in metrics.json
            evaluation.update({k: v for k, v in final.items() if k not in evaluation and k not in skip})
        else:
            evaluation = {k: None for k in ROBOT_EVAL_KEYS}
            evaluation["mean_return"] = final.get("mean_return")
        baselines = None
        if baselines_fn is not None:
            baselines = {name: {k: v for k, v in row.items() if k not in ("grid", "reachable")}
                         for name, row in baselines_fn().items()}
        summary = {
            **extra,
            "out": str(out_dir.resolve()),
            "frames": int(result.frames),
            "iterations": int(result.iterations),
            "wall_s": round(result.wall_s, 2),
            "frames_per_s": round(result.frames_per_s, 1),
            "eval": evaluation,
            "kept": None if result.best_eval is None else {
                "frames": result.best_eval["frames"], "metric": cfg.ppo.keep_best,
                "stopped_early": result.stopped_early, "held_out_test": held_out,
                "validation": validation_summary(result.best_eval)},
            "policy": str(out_dir.resolve() / "policy.pt"),
        }
        if baselines is not None:
            summary["baselines"] = baselines
        if result.meta.get("init"):
            summary["init"] = result.meta["init"]
        if after_fn is not None:
            summary.update(after_fn(result.actor))
        metrics = {**summary, "curve": result.curve, "evals": result.evals,
                   "test": final if held_out else None}
        write_json_atomic(tmp / "metrics.json", json_safe(metrics))
        (tmp / "config.json").write_text(json.dumps(cfg.model_dump(mode="json"), indent=2))
        title = extra.get("dmc") or Path(extra.get("robot", "robot")).stem
        plot_learning_curve(result.curve, result.evals, tmp / "reward_curve.png", title=f"PPO on {title}",
                            kept_frames=None if result.best_eval is None else result.best_eval["frames"],
                            select_key=cfg.ppo.keep_best,
                            test=final if held_out else None)
    summary["seconds"] = round(time.perf_counter() - t0, 2)
    return json_safe(summary)
