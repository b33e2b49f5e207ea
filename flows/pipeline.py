"""The whole pipeline behind ``t2r run``: prompts → meshes → URDF banks → standing check →
evolution per preference (evaluations shared) → curriculum evaluation of the best robots.

Layout of ``<workdir>``: ``config.json``; ``robots/<prompt>/`` (:mod:`flows.text_to_robot`);
``evolve/<preference>/`` (a ``t2r evolve`` folder each); ``evaluations/`` (the archive they
share: one record + work folder per genome and inner-loop config); ``curriculum.json``;
``mlflow.db`` (default tracking store); ``run.json`` (the summary).

MLflow is written from this flow's process only, after each evolution (never in a task body: a
cache hit would skip it): a pipeline run per workdir (``t2r.tracking.mlflow_log.start_parent_run``
with the workdir as key, so a rerun reuses it) with an evolution run per preference under it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from prefect import flow
from prefect.runtime import flow_run

from t2r.config import Config, load_config
from t2r.errors import InputError
from t2r.util.atomic import write_json_atomic
from flows.common import progress, run_task
from flows.compare import preference_config
from flows.curriculum import curriculum
from flows.evolve import run_evolve
from flows.experiment import experiment
from flows.text_to_robot import STAGES as ROBOT_STAGES
from flows.text_to_robot import text_to_robot
from tasks.evaluation import DEFAULT_TIMEOUT_S, Tally
from tasks.fabrication import fabricate_task, robot_sha256
from tasks.stages import refresh_if_missing

STAGES = (*ROBOT_STAGES, "evolve", "curriculum")


class Tracker:
    """The MLflow side of one pipeline run (a no-op when tracking is off)."""

    def __init__(self, cfg: Config, workdir: Path, uri: str | None, prompts: list[str], preferences: list[str]):
        from t2r.tracking.mlflow_log import tracking_uri_for

        self.enabled = bool(cfg.tracking.enabled)
        self.uri = tracking_uri_for(workdir, uri or cfg.tracking.tracking_uri)
        self.experiment = cfg.tracking.experiment
        self.parent: str | None = None
        self.tags = {"prompts": ", ".join(prompts), "preferences": ", ".join(preferences),
                     "preference": preferences[0] if len(preferences) == 1 else "several",
                     "prefect_flow_run_id": str(flow_run.get_id() or ""), "workdir": str(workdir)}
        self.workdir = workdir
        self.cfg = cfg

    def start(self) -> None:
        if not self.enabled:
            return
        from t2r.tracking.mlflow_log import start_parent_run

        self.parent = start_parent_run(tracking_uri=self.uri, experiment=self.experiment,
                                       run_name=f"pipeline {self.tags['prompts']}", tags=self.tags,
                                       config=self.cfg.model_dump(mode="json"), key=str(self.workdir))

    def log_evolution(self, out: str, preference: str, cfg: Config) -> str | None:
        if not self.enabled:
            return None
        from t2r.tracking.mlflow_log import log_evolution_run

        res = log_evolution_run(out, tracking_uri=self.uri, experiment=self.experiment,
                                run_name=f"evolve {preference}", tags={**self.tags, "preference": preference},
                                config=cfg.model_dump(mode="json"), parent_run_id=self.parent)
        return res.get("parent_run_id")

    def finish(self, summary: dict[str, Any], status: str = "FINISHED") -> None:
        if not self.enabled or self.parent is None:
            return
        from t2r.tracking.mlflow_log import finish_parent_run

        metrics = {"wall_s": summary.get("wall_s"), "tasks_computed": summary.get("tasks_computed"),
                   "tasks_cached": summary.get("tasks_cached")}
        finish_parent_run(tracking_uri=self.uri, run_id=self.parent, status=status, metrics=metrics,
                          summary=summary, compare=len(summary.get("evolutions", {})) > 0)


def _short(summary: dict[str, Any]) -> dict[str, Any]:
    keys = ("out", "generations", "evaluated", "evaluations_computed", "evaluations_cached", "resumed_from",
            "fitness_png", "pareto_png", "best_robot", "tasks", "mlflow_run_id", "best_video")
    best = summary.get("best") or {}
    return {k: summary.get(k) for k in keys} | {
        "best": {k: best.get(k) for k in ("name", "hash", "fitness", "velocity_term", "energy_term", "urdf",
                                          "policy")}}


def fabricate(tally: Tally, urdf: str, cfg: Config, root: Path) -> dict[str, Any]:
    """The best robot's print pack (cached task), in ``root/fabricate/<robot hash>``."""
    sha = robot_sha256(urdf)
    args = (urdf, sha, cfg.geometry, cfg.fabrication, str(root / "fabricate" / sha[:12]))
    fab = run_task(tally, fabricate_task, *args)
    if refresh_if_missing(fab, "bom"):
        fab = run_task(tally, fabricate_task.with_options(refresh_cache=True), *args)
    progress(f"[fabricate] {len(fab['parts'])} printable parts, {fab.get('filament_g', 0):.0f} g PLA, "
             f"{fab['total_mass_kg']:.2f} kg with hardware → {fab.get('out', Path(fab['bom']).parent)}")
    return fab


@flow(name="pipeline", log_prints=False)
def pipeline(prompts: list[str], workdir: str = "runs/run", cfg: Config | None = None,
             preferences: list[str] | None = None, until: str = "evolve", evaluator: str = "ppo",
             evaluator_options: dict[str, Any] | None = None, tracking_uri: str | None = None,
             experiments: list[str] | None = None, eval_timeout_s: float | None = DEFAULT_TIMEOUT_S,
             plots: bool = True) -> dict[str, Any]:
    """Run every stage up to ``until`` (mesh | robot | sim | evolve | curriculum); returns the summary.

    ``preferences`` default to ``[cfg.preference.name]``; ``experiments`` (``text-vs-primitive``,
    ``diverse-vs-single``) run after the evolutions when given. The summary (also
    ``<workdir>/run.json``) has ``workdir``, ``tracking_uri``, ``experiment``, ``parent_run_id``,
    ``best_robot``, ``tasks_computed``, ``tasks_cached``, ``wall_s``, ``stages`` (the first
    prompt's stage summaries, ``evolve`` by preference), ``stages_run``, ``robots``,
    ``evolutions`` and ``description`` / ``out`` / ``seconds`` (the old ``run.json`` keys).
    """
    t0 = time.perf_counter()
    if until not in STAGES:
        raise InputError(f"--until {until!r}: choose one of {', '.join(STAGES)}")
    cfg = cfg or load_config()
    prefs = list(dict.fromkeys(preferences or [cfg.preference.name]))
    root = Path(workdir).expanduser().resolve()
    root.mkdir(parents=True, exist_ok=True)
    write_json_atomic(root / "config.json", cfg.model_dump(mode="json"))
    stop = STAGES.index(until)
    tally = Tally()
    tracker = Tracker(cfg, root, tracking_uri, prompts, prefs)
    tracker.start()
    status = "FAILED"
    summary: dict[str, Any] = {}
    try:
        made = text_to_robot(prompts, str(root), cfg, ROBOT_STAGES[min(stop, len(ROBOT_STAGES) - 1)])
        tally.merge(made["tasks"])
        stages: dict[str, Any] = dict(made["robots"][0]["stages"])
        evolutions: dict[str, Any] = {}
        best_robot = (stages.get("robot") or {}).get("urdf")
        best_fitness = None
        if stop >= STAGES.index("evolve"):
            for pref in prefs:
                pcfg = preference_config(cfg, pref)
                s = run_evolve(made["banks"], root / "evolve" / pref, pcfg, evaluator=evaluator,
                               evaluator_options=evaluator_options, cache=str(root / "evaluations"),
                               eval_timeout_s=eval_timeout_s, plots=plots)
                tally.merge(s["tasks"])
                from t2r.viz.video import best_video  # imported here: it selects MUJOCO_GL

                s["best_video"] = best_video(s["out"], pcfg)  # the best robot walking (config viz.best_video)
                s["mlflow_run_id"] = tracker.log_evolution(s["out"], pref, pcfg)
                evolutions[pref] = _short(s) | {"best_genome": s["best"]["genome"]}
                fit = s["best"]["fitness"]
                if s.get("best_robot") and (best_fitness is None or fit > best_fitness):
                    best_robot, best_fitness = s["best_robot"], fit
                progress(f"[evolve {pref}] best {s['best']['name']} fitness {fit:.4g}: {s['evaluated']} robots "
                         f"({s['evaluations_computed']} computed, {s['evaluations_cached']} cached) → {s['out']}")
            stages["evolve"] = {p: {k: v for k, v in e.items() if k != "best_genome"} for p, e in evolutions.items()}
            if cfg.fabrication.in_pipeline and best_robot:
                stages["fabricate"] = fabricate(tally, best_robot, cfg, root)
        if stop >= STAGES.index("curriculum") and evolutions:
            genomes = [e["best_genome"] for e in evolutions.values()]
            cur = curriculum(made["banks"], genomes, cfg, str(root / "evaluations"), evaluator, evaluator_options,
                             eval_timeout_s)
            tally.merge(cur["tasks"])
            write_json_atomic(root / "curriculum.json", cur)
            stages["curriculum"] = cur
        if experiments and made["banks"]:
            exp = experiment(made["banks"], str(root / "experiments"), cfg, list(experiments),
                             evaluator=evaluator, evaluator_options=evaluator_options)
            tally.merge(exp.pop("tasks"))
            stages["experiments"] = exp
        wall = round(time.perf_counter() - t0, 3)
        summary = {
            "description": prompts[0], "prompts": list(prompts), "workdir": str(root), "out": str(root),
            "preferences": prefs, "tracking_uri": tracker.uri if tracker.enabled else None,
            "experiment": tracker.experiment if tracker.enabled else None, "parent_run_id": tracker.parent,
            "best_robot": best_robot, "tasks_computed": tally.computed, "tasks_cached": tally.cached,
            "tasks_failed": tally.failed, "tasks": tally.by_task, "stages": stages,
            "stages_run": list(STAGES[: stop + 1]), "robots": made["robots"], "evolutions": evolutions,
            "wall_s": wall, "seconds": wall,
        }
        status = "FINISHED"
    finally:
        tracker.finish(summary or {"workdir": str(root)}, status)
    write_json_atomic(root / "run.json", summary)
    return summary
