"""The evolution flow: :func:`t2r.evolution.loop.run_evolution` with its generations as subflows and
its robots evaluated in parallel as Prefect tasks.

The algorithm is the library's (one implementation): this flow only routes its ``EvaluationPool``
seam through :class:`tasks.evaluation.PrefectEvaluationPool` (``evaluate_robot_task.map`` on the
flow's task runner, :func:`flows.runners.make_task_runner`) and its ``step`` hook through one
``generation-NNN`` subflow per generation, which share the evolve flow's pool. Every finished
evaluation is stored in the archive as soon as it comes back and is also a cached task run, so a
run killed in a generation and started again takes its finished robots from the cache and ends
with the same generation files as an uninterrupted run.

    python -m flows.evolve --bank runs/flow/robots/frog/robot --out runs/evolve --preset smoke
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from prefect import flow
from prefect.flows import Flow

from t2r.config import Config, load_config
from t2r.errors import InputError
from flows.common import SharedTaskRunner, current_runner, hints, make_runner, progress
from tasks.evaluation import DEFAULT_TIMEOUT_S, PrefectEvaluationPool, Tally


def make_evaluator(name: str, options: dict[str, Any] | None = None):
    """The evaluator registered as ``name`` (``t2r.evolution.evaluators``), built with ``options``."""
    from t2r.evolution.evaluators import EVALUATORS

    if name not in EVALUATORS:
        raise InputError(f"evaluator {name!r}: unknown; choose from {', '.join(EVALUATORS)}")
    try:
        return EVALUATORS[name](**(options or {}))
    except TypeError as exc:
        raise InputError(f"evaluator {name!r}: bad options {options}: {exc}") from None


def _progress(label: str):
    def report(p: Any) -> None:
        from t2r.evolution.loop import EvaluationDone, GenerationReport

        if isinstance(p, EvaluationDone):
            progress(f"{label} gen {p.generation}: {p.done}/{p.total} {'cached' if p.cached else 'done'} "
                     f"{p.genome_hash} fitness {p.fitness:.4g}")
        elif isinstance(p, GenerationReport):
            s = p.stats
            how = "resumed" if p.resumed else f"{p.computed} computed / {p.cached} cached"
            progress(f"{label} generation {p.generation}/{p.generations}: best {s['best']:.4g} mean {s['mean']:.4g} "
                     f"({how}) best genome {p.best_name}")

    return report


def best_urdf(summary: dict[str, Any], cfg: Config) -> str | None:
    """The best robot's URDF: the evaluator's, else the genome assembled from its bank (None if neither)."""
    best = summary.get("best") or {}
    if best.get("urdf"):
        return best["urdf"]
    from t2r.evolution.banks import BankSet
    from t2r.robot.assembly import assemble_urdf
    from t2r.robot.genome import RobotGenome

    try:
        genome = RobotGenome.model_validate(best["genome"])
        bank = BankSet.load(summary["banks"]).bank_for(genome)
        return str(assemble_urdf(genome, bank, cfg.geometry)) if bank is not None else None
    except Exception:  # noqa: BLE001 - stub banks (tests) have no meshes to assemble
        return None


@flow(name="evolve", log_prints=False)
def evolve(banks: list[str], out: str, cfg: Config, evaluator: str = "ppo",
           evaluator_options: dict[str, Any] | None = None, cache: str | None = None,
           eval_timeout_s: float | None = DEFAULT_TIMEOUT_S, plots: bool = True) -> dict[str, Any]:
    """Evolve robots from ``banks`` into ``out`` (resuming what is there); the loop's summary plus
    ``best_robot`` (URDF path) and ``tasks`` (evaluation task runs computed / cached)."""
    from t2r.evolution.banks import BankSet
    from t2r.evolution.loop import run_evolution

    bankset = BankSet.load(list(banks))
    ev = make_evaluator(evaluator, evaluator_options)
    tally = Tally()
    shared = SharedTaskRunner(current_runner())
    pool = PrefectEvaluationPool(ev, bankset.banks, cfg, parts=bankset.parts_digest, tally=tally,
                                 timeout_s=eval_timeout_s, hints=hints(cfg.executor))

    def step(g: int, compute) -> dict[str, Any]:
        def generation() -> dict[str, Any]:
            return compute()

        sub = Flow(fn=generation, name="generation", flow_run_name=f"generation-{g:03d}", task_runner=shared,
                   validate_parameters=False, log_prints=False)
        return sub()

    label = f"[evolve {cfg.preference.name}]"
    e = cfg.evolution
    progress(f"{label} {len(bankset.designs)} design(s), {e.initial_population} initial, top {e.top_k}, "
             f"{e.children} children × {e.generations} generations, {evaluator} evaluator → {out}")
    summary = run_evolution(bankset, cfg, out, ev, cache=cache, pool=pool, step=step, plots=plots,
                            progress=_progress(label))
    summary["best_robot"] = best_urdf(summary, cfg)
    summary["tasks"] = tally.as_dict()
    return summary


def run_evolve(banks: list[str], out: str | Path, cfg: Config, **kwargs: Any) -> dict[str, Any]:
    """:func:`evolve` on the task runner of ``cfg.executor`` (a local process pool by default)."""
    return evolve.with_options(task_runner=make_runner(cfg.executor))(list(map(str, banks)), str(out), cfg, **kwargs)


@flow(name="evolve-on-executor", log_prints=False)
def evolve_on_executor(banks: list[str], out: str, cfg: Config, evaluator: str = "ppo",
                       evaluator_options: dict[str, Any] | None = None, cache: str | None = None,
                       eval_timeout_s: float | None = DEFAULT_TIMEOUT_S, plots: bool = True) -> dict[str, Any]:
    """:func:`evolve` as a deployment (``t2r serve``'s ``flow: evolve``): a flow's task runner is fixed
    where the flow is defined, so this one runs :func:`evolve` as a subflow on the runner of
    ``cfg.executor`` (:func:`run_evolve`), as ``t2r run`` does."""
    return run_evolve(banks, out, cfg, evaluator=evaluator, evaluator_options=evaluator_options, cache=cache,
                      eval_timeout_s=eval_timeout_s, plots=plots)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bank", action="append", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--cache")
    parser.add_argument("--preset", action="append", default=[])
    parser.add_argument("--set", action="append", default=[])
    parser.add_argument("--evaluator", default="ppo")
    parser.add_argument("--cost-s", type=float, default=None, help="synthetic evaluator: seconds per evaluation")
    parser.add_argument("--no-plots", action="store_true")
    args = parser.parse_args()
    cfg = load_config(args.preset, None, args.set)
    opts = {"cost_s": args.cost_s} if args.cost_s is not None else None
    summary = run_evolve(args.bank, args.out, cfg, evaluator=args.evaluator, evaluator_options=opts,
                         cache=args.cache, plots=not args.no_plots)
    print(json.dumps({k: summary[k] for k in ("best", "evaluated", "evaluations_computed", "evaluations_cached",
                                              "tasks", "out")}, default=str))


if __name__ == "__main__":
    main()
