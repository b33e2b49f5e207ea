"""Curriculum evaluation: robots (genomes) trained and tested on the terrain curriculum.

The genomes (e.g. each preference's best) are evaluated like the evolution's robots — the same
:func:`tasks.evaluation.evaluate_robot_task`, one killable process each, in parallel with
``.map`` — under the config with ``terrain.kind: curriculum`` (its own inner-loop hash, so its
evaluations are archived apart from the flat-ground ones, in the same archive).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from prefect import flow

from t2r.config import Config
from flows.common import hints, make_runner, progress
from tasks.evaluation import DEFAULT_TIMEOUT_S, PrefectEvaluationPool, Tally


def curriculum_config(cfg: Config) -> Config:
    """``cfg`` with the terrain curriculum switched on."""
    return cfg.model_copy(update={"terrain": cfg.terrain.model_copy(update={"kind": "curriculum"})})


@flow(name="curriculum", log_prints=False)
def curriculum(banks: list[str], genomes: list[dict[str, Any]], cfg: Config, cache: str,
               evaluator: str = "ppo", evaluator_options: dict[str, Any] | None = None,
               eval_timeout_s: float | None = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """Each genome's curriculum evaluation (fitness under ``cfg.preference``, metrics, terrain level)."""
    from t2r.evolution.archive import Archive, inner_hash, record_key
    from t2r.evolution.banks import BankSet
    from t2r.evolution.fitness import score
    from t2r.evolution.pool import Job, evaluator_id
    from t2r.robot.genome import RobotGenome
    from flows.evolve import make_evaluator

    ccfg = curriculum_config(cfg)
    bankset = BankSet.load(list(banks))
    ev = make_evaluator(evaluator, evaluator_options)
    archive = Archive(Path(cache))
    inner = inner_hash(ccfg, evaluator_id(ev))
    gs = [RobotGenome.model_validate(g) for g in genomes]
    results: dict[str, tuple[Any, bool]] = {}
    jobs = []
    for g in gs:
        key = record_key(g.hash(), inner)
        hit = archive.get(key, bankset.parts_digest(g))
        if hit is not None:
            results[g.hash()] = (hit, True)
        elif all(j.genome.hash() != g.hash() for j in jobs):
            jobs.append(Job(key, g, str(archive.work_dir(key))))

    def store(job, evaluation) -> None:
        archive.put(job.key, job.genome, evaluation, parts=bankset.parts_digest(job.genome))
        results[job.genome.hash()] = (evaluation, False)

    tally = Tally()
    pool = PrefectEvaluationPool(ev, bankset.banks, ccfg, parts=bankset.parts_digest, tally=tally,
                                 timeout_s=eval_timeout_s, hints=hints(cfg.executor),
                                 task_name="curriculum-evaluation")
    progress(f"[curriculum] {len(gs)} robot(s), {len(jobs)} to evaluate on the terrain curriculum")
    pool.map(jobs, store)
    rows = []
    for g in gs:
        evaluation, cached = results[g.hash()]
        fit = score(evaluation, ccfg.preference, ccfg.evolution)
        rows.append({"hash": g.hash(), "name": g.name, "fitness": fit.value, "reason": fit.reason,
                     "cached": cached, "metrics": evaluation.metrics, "failure": evaluation.failure})
    return {"robots": rows, "inner_hash": inner, "tasks": tally.as_dict()}


@flow(name="curriculum-on-executor", log_prints=False)
def curriculum_on_executor(banks: list[str], genomes: list[dict[str, Any]], cfg: Config, cache: str,
                           evaluator: str = "ppo", evaluator_options: dict[str, Any] | None = None,
                           eval_timeout_s: float | None = DEFAULT_TIMEOUT_S) -> dict[str, Any]:
    """:func:`curriculum` as a deployment (``t2r serve``'s ``flow: curriculum``): run as a subflow on
    the task runner of ``cfg.executor`` (a flow's own runner is fixed where it is defined), as
    ``t2r run`` runs it."""
    return curriculum.with_options(task_runner=make_runner(cfg.executor))(
        banks, genomes, cfg, cache, evaluator, evaluator_options, eval_timeout_s)

