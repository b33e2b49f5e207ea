"""The product evaluator: assemble the genome's robot, train it with PPO, map the test to an Evaluation.

Steps: the genome's URDF is assembled from the banks (:func:`t2r.robot.assembly.assemble_urdf`;
designs spread over several banks are first copied into a small bank in ``work_dir/bank``) and
copied into ``work_dir/robot/``; :func:`t2r.rl.runner.train_robot` trains it for
``budget_frames`` (or ``evolution.inner_frames``, else ``ppo.total_frames``) into
``work_dir/train/`` and evaluates it on the held-out test episodes. Mapping of its summary:

* ``episode_return`` = ``eval.mean_return`` (the test episodes' mean return);
* ``velocity_term`` = 1 − ``eval.reachable_vel_error_mps`` / the error of a robot that does not move
  (:func:`~t2r.rl.evaluate.standing_reachable_error`, 0.252 m/s; the zero-action baseline measures
  the same up to its drift, so it need not be played), clipped to [0, 1]: 1 = perfect tracking,
  0 = no better than standing (the exp kernel of ``vel_tracking`` pays a robot that stands ≈ 0.75,
  so it is used only when the reachable grid is missing, then ``grid_vel_tracking``);
* ``energy_term`` = −``eval.mean_joint_power_w`` / (``sim.effort`` × ``sim.velocity`` × 8 joints):
  the negative mean joint power as a fraction of what eight servos at stall torque and full
  speed would draw, so it lies in [−1, 0];
* ``metrics`` = the scalar test metrics (gait_hz, speed_limit_frac, falls, distance_m, …).

Any exception becomes ``failure`` (the evaluator never raises). Weight inheritance: a parent's
policy is passed as ``train_robot(init_policy=...)``; when the parent's networks do not fit the
child (``InputError``), the child trains from scratch and ``metrics`` says so
(``init_policy_used: false``, ``init_policy_error``).

Multi-fidelity continuation: the loop gives a genome the same ``work_dir`` at every rung of
successive halving, so when ``work_dir/train/`` holds the checkpoint of a training of this genome
for a smaller budget, ``train_robot(resume_from=...)`` continues it to ``budget_frames`` — the
frames already trained are not trained again, and the result equals a straight run of the full
budget — and ``metrics`` records ``resumed_from_checkpoint: true`` and ``resumed_from_frames``.
Without such a checkpoint (or when it does not fit this config: ``resume_error``) the genome trains
from scratch and ``resumed_from_checkpoint`` is false.
"""

from __future__ import annotations

import json
import math
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from t2r.config import Config
from t2r.errors import InputError
from t2r.evolution.archive import full_frames
from t2r.evolution.banks import BankSet
from t2r.evolution.evaluation import Evaluation
from t2r.rl.evaluate import standing_reachable_error
from t2r.robot.genome import RobotGenome

N_JOINTS = 8


def minimal_bank(genome: RobotGenome, banks: BankSet, dest: Path) -> Path:
    """A bank in ``dest`` holding just the genome's designs (copied from wherever they are)."""
    for source in sorted(genome.sources()):
        src_bank = banks.where[source]
        ids = banks.parts[source]
        for pid in sorted(set(ids.values())):
            target = dest / "parts" / pid
            if not target.exists():
                shutil.copytree(src_bank / "parts" / pid, target)
        (dest / "designs").mkdir(parents=True, exist_ok=True)
        (dest / "designs" / f"{source}.json").write_text(json.dumps(ids, indent=1))
    return dest


def summary_to_evaluation(genome_hash: str, summary: dict[str, Any], cfg: Config, *, urdf: str | None,
                          wall_s: float, extra: dict[str, Any] | None = None) -> Evaluation:
    """Map a ``train_robot`` summary to an :class:`Evaluation` (see the module docstring)."""
    ev = summary.get("eval") or {}
    ret = ev.get("mean_return")
    metrics: dict[str, Any] = {k: v for k, v in ev.items()
                               if isinstance(v, (int, float, bool)) or (isinstance(v, list) and len(v) <= 8
                                                                        and all(isinstance(x, (int, float)) for x in v))}
    metrics.update(extra or {})
    if isinstance(summary.get("kept"), dict):
        metrics["kept_frames"] = summary["kept"].get("frames")
        metrics["stopped_early"] = summary["kept"].get("stopped_early")
    metrics["frames_per_s"] = summary.get("frames_per_s")
    for name, base in (summary.get("baselines") or {}).items():  # e.g. zero action: does standing still pay?
        for key in ("mean_return", "vel_tracking"):
            if isinstance(base, dict) and isinstance(base.get(key), (int, float)):
                metrics[f"baseline_{name}_{key}"] = base[key]
    if summary.get("action_source") is not None:
        metrics["action_source"] = summary["action_source"]
    frames = int(summary.get("frames") or 0)
    policy = summary.get("policy")
    policy = policy if policy and Path(policy).exists() else None
    if not isinstance(ret, (int, float)):
        return Evaluation(genome_hash, float("nan"), metrics=metrics, wall_s=wall_s, urdf=urdf, policy=policy,
                          frames=frames, failure="training summary has no test mean_return")
    reach = ev.get("reachable_vel_error_mps")
    if isinstance(reach, (int, float)):
        vel = 1.0 - float(reach) / standing_reachable_error()
        metrics["velocity_term_source"] = "reachable_grid_vs_standing"
    else:
        vel = ev.get("vel_tracking")
        if not isinstance(vel, (int, float)):
            vel = ev.get("grid_vel_tracking")
    power = ev.get("mean_joint_power_w")
    scale = cfg.sim.effort * cfg.sim.velocity * N_JOINTS
    velocity_term = min(1.0, max(0.0, float(vel))) if isinstance(vel, (int, float)) and math.isfinite(vel) else 0.0
    energy_term = -float(power) / scale if isinstance(power, (int, float)) else 0.0
    if not isinstance(vel, (int, float)):
        metrics["velocity_term_missing"] = True
    if not isinstance(power, (int, float)):
        metrics["energy_term_missing"] = True
    return Evaluation(genome_hash, float(ret), velocity_term, energy_term, metrics=metrics, wall_s=wall_s,
                      urdf=urdf, policy=policy, frames=frames)


@dataclass(frozen=True)
class PPOEvaluator:
    """Genome → assembled URDF → PPO (``train_robot``) → :class:`Evaluation` (picklable)."""

    cache_id: str = "ppo-v1"

    def __call__(self, genome: RobotGenome, banks: list[Path], cfg: Config, work_dir: Path, *,
                 budget_frames: int | None = None, init_policy: Path | None = None) -> Evaluation:
        import torch

        t0 = time.perf_counter()
        h = genome.hash()
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # one compute thread per evaluation, as in the pool's workers: the outer
        try:  # loop parallelises over robots (2 threads of small matmuls beside other work ran 18x slower)
            return self._evaluate(genome, banks, cfg, Path(work_dir), budget_frames, init_policy, t0)
        except Exception as exc:  # noqa: BLE001 - the contract: a bad robot is a failure, not a crash
            msg = f"{type(exc).__name__}: {exc}".replace("\n", " ")[:400]
            return Evaluation(h, float("nan"), failure=msg, wall_s=time.perf_counter() - t0)
        finally:
            torch.set_num_threads(threads)

    def _evaluate(self, genome: RobotGenome, banks: list[Path], cfg: Config, work_dir: Path,
                  budget_frames: int | None, init_policy: Path | None, t0: float) -> Evaluation:
        from t2r.rl import runner
        from t2r.robot.assembly import assemble_urdf

        bankset = BankSet.load(list(banks))
        problems = bankset.problems(genome)
        if problems:
            return Evaluation(genome.hash(), float("nan"), failure="; ".join(problems), wall_s=time.perf_counter() - t0)
        bank = bankset.bank_for(genome) or minimal_bank(genome, bankset, work_dir / "bank")
        built = assemble_urdf(genome, bank, cfg.geometry)
        robot_dir = work_dir / "robot"
        if not (robot_dir / built.name).exists():
            tmp = work_dir / ".robot.tmp"
            shutil.rmtree(tmp, ignore_errors=True)
            shutil.copytree(built.parent, tmp)
            shutil.rmtree(robot_dir, ignore_errors=True)
            tmp.rename(robot_dir)
        urdf = robot_dir / built.name
        frames = int(budget_frames or full_frames(cfg))
        # one core per evaluation (the outer loop runs evaluations side by side): no collection thread
        ppo = cfg.ppo.model_copy(update={"total_frames": frames, "async_collection": False})
        run_cfg = cfg.model_copy(update={"ppo": ppo, "evaluation": cfg.evolution.evaluation})  # what fitness needs
        train_dir = work_dir / "train"
        extra: dict[str, Any] = {"budget_frames": frames, "resumed_from_checkpoint": False}
        earlier = shorter_training(train_dir, frames)
        summary = None
        if earlier is not None:  # a lower rung of successive halving trained this genome: continue it
            try:
                summary = runner.train_robot(urdf, run_cfg, train_dir, resume_from=train_dir)
                extra.update({"resumed_from_checkpoint": True, "resumed_from_frames": earlier["frames"]})
                if init_policy is not None:  # the lower rung started from the parent's weights, or did not
                    extra["init_policy_used"] = earlier["inherited"]
            except InputError as exc:  # the checkpoint does not fit this config: train from scratch
                extra["resume_error"] = str(exc)[:300]
        if summary is None:
            summary = self._train_fresh(runner, urdf, run_cfg, train_dir, init_policy, extra)
        return summary_to_evaluation(genome.hash(), summary, cfg, urdf=str(urdf), wall_s=time.perf_counter() - t0,
                                     extra=extra)

    @staticmethod
    def _train_fresh(runner, urdf: Path, run_cfg: Config, train_dir: Path, init_policy: Path | None,
                     extra: dict[str, Any]) -> dict[str, Any]:
        """``train_robot`` from scratch, from the parent's weights when they fit (else ``init_policy_error``)."""
        if init_policy is None:
            return runner.train_robot(urdf, run_cfg, train_dir)
        extra["init_policy_used"] = True
        try:
            return runner.train_robot(urdf, run_cfg, train_dir, init_policy=Path(init_policy))
        except InputError as exc:  # e.g. the parent's networks do not fit this child: train from scratch
            extra.update({"init_policy_used": False, "init_policy_error": str(exc)[:300]})
            return runner.train_robot(urdf, run_cfg, train_dir)


def shorter_training(train_dir: Path, frames: int) -> dict[str, Any] | None:
    """The finished training in ``train_dir`` when it was for fewer than ``frames`` frames, else None.

    Returns ``{"frames", "budget", "inherited"}`` (frames trained, the ``ppo.total_frames`` it trained
    for, whether it started from a parent's policy), read from its ``config.json`` and
    ``metrics.json``; None without ``checkpoint.pt`` or when a file is unreadable.
    """
    from t2r.rl.checkpoint import CHECKPOINT_NAME

    if not (train_dir / CHECKPOINT_NAME).is_file():
        return None
    try:
        budget = int(json.loads((train_dir / "config.json").read_text())["ppo"]["total_frames"])
        metrics = json.loads((train_dir / "metrics.json").read_text())
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if budget >= frames:
        return None
    inherited = bool((metrics.get("init") or {}).get("inherited_from"))
    return {"frames": int(metrics.get("frames") or 0), "budget": budget, "inherited": inherited}
