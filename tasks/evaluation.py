"""Evaluate robots as Prefect tasks: one task per genome, run in its own killable process.

:func:`evaluate_robot_task` calls the evaluator (``t2r.evolution``: PPO train + evaluate, or the
synthetic stand-in) through :func:`tasks.common.run_isolated`, so its time limit really stops
blocking torch/MuJoCo code. A robot that fails (unstable, timed out, the evaluator raised) is an
``Evaluation`` with a reason (the outer loop gives it the worst fitness); a lost evaluation process
is transient and retried with backoff. Its work folder is the archive's ``work/<genome hash>_<inner
hash>/``, so a retried or restarted evaluation finds its checkpoints there.

:class:`PrefectEvaluationPool` is the outer loop's ``EvaluationPool`` seam
(``pool.map(jobs, on_done)``) routed through this task: the jobs of a rung go out with
``.map`` to the flow's task runner and each result is handed to ``on_done`` (which stores it in
the archive) as soon as it finishes, so a killed run keeps every finished robot. The evaluations
of a generation are never wrapped in one transaction.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

from prefect import task, unmapped
from prefect.futures import as_completed

from t2r.config import Config
from t2r.evolution.evaluation import Evaluation, Evaluator
from t2r.evolution.pool import Job, run_job
from t2r.robot.genome import RobotGenome
from tasks.common import RETRY, IsolatedTimeout, TransientError, cache_policy, run_isolated

EVAL_CODE = ("evolution", "rl", "sim", "robot", "geometry")
DEFAULT_TIMEOUT_S = 6 * 3600.0


def _evaluate(evaluator: Evaluator, job: Job, banks: list[Path], cfg: Config) -> Evaluation:
    """In the evaluation process: one compute thread (the pool uses the cores), then the evaluator."""
    from t2r.evolution.pool import worker_init

    worker_init()
    return run_job(evaluator, job, banks, cfg)


@task(name="evaluate-robot", task_run_name="evaluate-{key}",
      cache_policy=cache_policy(*EVAL_CODE, exclude=("cfg", "evaluator", "timeout_s")),
      cache_result_in_memory=False, **RETRY)
def evaluate_robot_task(key: str, genome: dict[str, Any], work_dir: str, budget_frames: int | None,
                        init_policy: str | None, parts: str | None, banks: list[str], cfg: Config,
                        evaluator: Evaluator, timeout_s: float | None = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """One robot's :class:`Evaluation` (as a dict), computed in a separate process.

    The cache key is the archive key (genome hash + inner-loop config hash + budget), the parts
    digest, the work folder, the parent policy, the bank paths and the code version of the
    evaluation code; not the whole config (the preference does not change an evaluation).
    """
    g = RobotGenome.model_validate(genome)
    job = Job(key, g, work_dir, budget_frames, init_policy)
    try:
        ev = run_isolated(_evaluate, evaluator, job, [Path(b) for b in banks], cfg, timeout_s=timeout_s)
    except IsolatedTimeout as exc:
        ev = Evaluation(g.hash(), float("nan"), failure=f"timed out: {exc}")
    except TransientError:
        raise
    except RuntimeError as exc:  # run_job turns evaluator errors into failures; this is the unpickling etc.
        ev = Evaluation(g.hash(), float("nan"), failure=f"evaluation process failed: {exc}"[:400])
    return ev.to_dict()


@dataclass
class Tally:
    """Task runs a flow made: computed (the body ran), cached, failed; by task name too."""

    computed: int = 0
    cached: int = 0
    failed: int = 0
    by_task: dict[str, dict[str, int]] = field(default_factory=dict)

    def add(self, name: str, state: Any) -> None:
        """Count one finished task run from its final state."""
        kind = "cached" if state.name == "Cached" else "failed" if state.is_failed() else "computed"
        setattr(self, kind, getattr(self, kind) + 1)
        row = self.by_task.setdefault(name, {"computed": 0, "cached": 0, "failed": 0})
        row[kind] += 1

    def merge(self, other: "Tally | dict[str, Any]") -> None:
        """Add another tally (or its :meth:`as_dict`)."""
        d = other.as_dict() if isinstance(other, Tally) else other
        self.computed += d["computed"]
        self.cached += d["cached"]
        self.failed += d["failed"]
        for name, row in d["by_task"].items():
            mine = self.by_task.setdefault(name, {"computed": 0, "cached": 0, "failed": 0})
            for k, v in row.items():
                mine[k] += v

    def as_dict(self) -> dict[str, Any]:
        return {"computed": self.computed, "cached": self.cached, "failed": self.failed,
                "by_task": {k: dict(v) for k, v in self.by_task.items()}}


class PrefectEvaluationPool:
    """``EvaluationPool`` seam of :func:`t2r.evolution.loop.run_evolution` over :func:`evaluate_robot_task`.

    ``parts`` gives a genome's parts digest (the archive's staleness check); ``hints`` wraps the
    ``.map`` call (per-evaluation resources on Ray/Dask, ``flows.runners.resource_hints``).
    """

    def __init__(self, evaluator: Evaluator, banks: Sequence[str | Path], cfg: Config, *,
                 parts: Callable[[RobotGenome], str] | None = None, tally: Tally | None = None,
                 timeout_s: float | None = DEFAULT_TIMEOUT_S, hints: Callable[[], Any] | None = None,
                 task_name: str = "evaluate-robot"):
        self.evaluator = evaluator
        self.banks = [str(Path(b)) for b in banks]
        self.cfg = cfg
        self.parts = parts
        self.tally = tally if tally is not None else Tally()
        self.timeout_s = timeout_s
        self.hints = hints
        self.task = evaluate_robot_task if task_name == "evaluate-robot" else evaluate_robot_task.with_options(
            name=task_name)

    def close(self) -> None:
        """Nothing to close: the flow owns the task runner."""

    def map(self, jobs: Sequence[Job], on_done: Callable[[Job, Evaluation], None] | None = None) -> list[Evaluation]:
        """Evaluations of ``jobs`` in job order; ``on_done`` runs here (the flow process) as each finishes."""
        if not jobs:
            return []
        args = dict(key=[j.key for j in jobs], genome=[j.genome.model_dump(mode="json") for j in jobs],
                    work_dir=[j.work_dir for j in jobs], budget_frames=[j.budget_frames for j in jobs],
                    init_policy=[j.init_policy for j in jobs],
                    parts=[self.parts(j.genome) if self.parts else None for j in jobs],
                    banks=unmapped(self.banks), cfg=unmapped(self.cfg), evaluator=unmapped(self.evaluator),
                    timeout_s=unmapped(self.timeout_s))
        if self.hints is not None:
            with self.hints():
                futures = self.task.map(**args)
        else:
            futures = self.task.map(**args)
        index = {f.task_run_id: i for i, f in enumerate(futures)}
        results: dict[int, Evaluation] = {}
        for fut in as_completed(list(futures)):
            i = index[fut.task_run_id]
            try:
                ev = Evaluation.from_dict(fut.result())
            except Exception as exc:  # noqa: BLE001 - retries are spent: a failed robot, the generation goes on
                ev = Evaluation(jobs[i].genome.hash(), math.nan,
                                failure=f"evaluation task failed: {type(exc).__name__}: {exc}"[:400])
            self.tally.add(self.task.name, fut.state)
            results[i] = ev
            if on_done is not None:
                on_done(jobs[i], ev)
        return [results[i] for i in range(len(jobs))]
