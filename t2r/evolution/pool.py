"""Evaluate many genomes: in this process (1 worker) or in a pool of spawned processes.

The evaluator, banks and config travel to the workers by pickling (the evaluator must be a
module-level, picklable object such as :class:`~t2r.evolution.ppo_evaluator.PPOEvaluator`).
Results come back in job order whatever order the workers finish in. A job whose evaluator
raises (against the contract) or whose worker process dies becomes a failed
:class:`Evaluation`; a dead worker's jobs are retried once each in a fresh pool first, so one
crashing robot does not fail the others that shared its pool.
"""

from __future__ import annotations

import multiprocessing
import os
import sys
from concurrent.futures import Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

from t2r.config import Config
from t2r.evolution.archive import Archive, full_frames, inner_hash, record_key
from t2r.evolution.evaluation import Evaluation, Evaluator
from t2r.robot.genome import RobotGenome


@dataclass(frozen=True)
class Job:
    """One evaluation to make."""

    key: str
    genome: RobotGenome
    work_dir: str
    budget_frames: int | None = None
    init_policy: str | None = None


def evaluator_id(evaluator: Evaluator) -> str:
    """The evaluator's identity in archive keys (``cache_id`` attribute, else its class path)."""
    ident = getattr(evaluator, "cache_id", None)
    return str(ident) if ident else f"{type(evaluator).__module__}.{type(evaluator).__qualname__}"


def run_job(evaluator: Evaluator, job: Job, banks: list[Path], cfg: Config) -> Evaluation:
    """Call the evaluator on one job; an exception becomes a failed :class:`Evaluation`."""
    try:
        return evaluator(job.genome, banks, cfg, Path(job.work_dir), budget_frames=job.budget_frames,
                         init_policy=Path(job.init_policy) if job.init_policy else None)
    except Exception as exc:  # noqa: BLE001 - an evaluator should not raise; the generation goes on anyway
        msg = f"evaluator raised {type(exc).__name__}: {exc}".replace("\n", " ")[:400]
        return Evaluation(job.genome.hash(), float("nan"), failure=msg)


def worker_init() -> None:
    """Initializer of an evaluation process: one compute thread, since the pool, not the libraries,
    uses the cores (also the initializer of ``flows.runners``' local process pool)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


class EvaluationPool:
    """Evaluates batches of :class:`Job` with ``workers`` processes (a context manager)."""

    def __init__(self, evaluator: Evaluator, banks: Sequence[Path], cfg: Config, workers: int = 1):
        self.evaluator = evaluator
        self.banks = [Path(b) for b in banks]
        self.cfg = cfg
        self.workers = max(1, int(workers))
        self._executor: ProcessPoolExecutor | None = None

    def __enter__(self) -> "EvaluationPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Shut the worker processes down."""
        if self._executor is not None:
            self._executor.shutdown(wait=True, cancel_futures=True)
            self._executor = None

    def _pool(self, workers: int | None = None) -> ProcessPoolExecutor:
        if self._executor is None:
            ctx = multiprocessing.get_context("spawn")
            self._executor = ProcessPoolExecutor(workers or self.workers, mp_context=ctx, initializer=worker_init)
        return self._executor

    def warm(self) -> None:
        """Start the worker processes now (so that timing a batch excludes their start-up)."""
        if self.workers > 1:
            pool = self._pool()
            wait([pool.submit(os.getpid) for _ in range(self.workers)])

    def map(self, jobs: Sequence[Job], on_done: Callable[[Job, Evaluation], None] | None = None) -> list[Evaluation]:
        """Evaluations of ``jobs``, in job order; ``on_done`` is called as each one finishes."""
        if not jobs:
            return []
        results: dict[int, Evaluation] = {}

        def finish(i: int, ev: Evaluation) -> None:
            results[i] = ev
            if on_done is not None:
                on_done(jobs[i], ev)

        if self.workers == 1:
            for i, job in enumerate(jobs):
                finish(i, run_job(self.evaluator, job, self.banks, self.cfg))
            return [results[i] for i in range(len(jobs))]
        futures: dict[Future, int] = {self._pool().submit(run_job, self.evaluator, job, self.banks, self.cfg): i
                                      for i, job in enumerate(jobs)}
        broken = self._collect(futures, finish)
        for i in broken:  # a worker died: retry each of its jobs alone, so a crashing robot fails only itself
            self.close()
            fut = self._pool(1).submit(run_job, self.evaluator, jobs[i], self.banks, self.cfg)
            if self._collect({fut: i}, finish):
                finish(i, Evaluation(jobs[i].genome.hash(), float("nan"), failure="evaluation process died"))
            self.close()
        return [results[i] for i in range(len(jobs))]

    @staticmethod
    def _collect(futures: dict[Future, int], finish: Callable[[int, Evaluation], None]) -> list[int]:
        """Wait for ``futures`` and finish each; returns the job indices whose worker died."""
        pending, broken = set(futures), []
        while pending:
            done, pending = wait(pending, return_when="FIRST_COMPLETED")
            for fut in sorted(done, key=futures.get):
                try:
                    finish(futures[fut], fut.result())
                except BrokenProcessPool:
                    broken.append(futures[fut])
        return sorted(broken)


def evaluate_genomes(genomes: Sequence[RobotGenome], banks: Sequence[Path], cfg: Config, evaluator: Evaluator,
                     archive: Archive, *, workers: int = 1, budget_frames: int | None = None,
                     parts: Callable[[RobotGenome], str] | None = None,
                     on_done: Callable[[Job, Evaluation], None] | None = None,
                     init_policies: Mapping[str, str] | None = None) -> list[tuple[Evaluation, bool]]:
    """Each genome's evaluation (from the archive when it is there) and whether it was cached.

    The entry point for experiments that evaluate fixed sets of genomes at one budget (e.g.
    text vs primitive initialisation); duplicates are evaluated once. ``init_policies`` maps a
    genome hash to the policy its training starts from (weight inheritance).
    """
    inner = inner_hash(cfg, evaluator_id(evaluator))
    short = budget_frames if budget_frames is not None and budget_frames < full_frames(cfg) else None
    out: dict[str, tuple[Evaluation, bool]] = {}
    jobs: list[Job] = []
    for g in genomes:
        h = g.hash()
        if h in out or any(j.genome.hash() == h for j in jobs):
            continue
        key = record_key(h, inner, short)
        hit = archive.get(key, parts(g) if parts else None)
        if hit is not None:
            out[h] = (hit, True)
        else:
            jobs.append(Job(key, g, str(archive.work_dir(record_key(h, inner))), short,
                            (init_policies or {}).get(h)))

    def store(job: Job, ev: Evaluation) -> None:
        archive.put(job.key, job.genome, ev, parts=parts(job.genome) if parts else None, frames=job.budget_frames)
        if on_done is not None:
            on_done(job, ev)

    with EvaluationPool(evaluator, banks, cfg, workers) as pool:
        for job, ev in zip(jobs, pool.map(jobs, store)):
            out[job.genome.hash()] = (ev, False)
    return [out[g.hash()] for g in genomes]
