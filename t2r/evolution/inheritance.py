"""``t2r bench inheritance``: does a child starting from its parent's policy learn faster, and does it rank differently?

Weight inheritance (``evolution.inherit_weights``, opt-in) starts a mutated child's actor from its
parent's trained policy instead of from scratch (or the behaviour clone of its gait). This
benchmark measures it on ``parents`` genomes of the banks (drawn as generation 0 draws them):

1. every parent at the full budget (through the archive: a fidelity or evolution run on the same
   cache and config has already paid for them);
2. one mutated child per parent (the loop's mutation operators and probabilities, ``none``
   excluded, redrawn until the child differs from its parent);
3. every child twice at the full budget, with validation every ``1/eval_points`` of it: from
   scratch, and from its parent's policy (both arms under the same config but for
   ``inherit_weights``).

Reported per pair and in aggregate: **frames to the parent's fitness** — the first validation
point at which the child's validation mean return reaches its parent's best validation mean return
(the validation episodes are the same seeds for every robot; ``None`` when never reached), for
each arm; each arm's final fitness (the preference score of the held-out test); Spearman's ρ
between the two arms' fitness over the children (ρ near 1: inheritance does not change the
ranking) and the share of children that inheritance made fitter; each arm's evaluation wall time.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from t2r.config import Config
from t2r.errors import InputError
from t2r.evolution.archive import Archive, full_frames, inner_hash, record_key
from t2r.evolution.banks import BankSet
from t2r.evolution.evaluation import Evaluator
from t2r.evolution.fidelity import spearman
from t2r.evolution.fitness import score
from t2r.evolution.loop import initial_population
from t2r.evolution.operators import OperatorContext, mutate
from t2r.evolution.pool import evaluate_genomes, evaluator_id
from t2r.robot.genome import RobotGenome
from t2r.util.atomic import write_json_atomic

MAX_REDRAWS = 50


def mutated_child(parent: RobotGenome, rng: np.random.Generator, ctx: OperatorContext,
                  probs: dict[str, float], valid: Callable[[RobotGenome], bool]) -> tuple[RobotGenome, str]:
    """A child of ``parent`` by one mutation (``none`` excluded) that differs from it and is valid."""
    probs = {k: v for k, v in probs.items() if k != "none" and v > 0}
    if not probs:
        raise InputError("evolution.mutation: no operator other than 'none' has a probability > 0")
    for _ in range(MAX_REDRAWS):
        child, op = mutate(parent, rng, ctx, probs)
        if child.hash() != parent.hash() and valid(child):
            return child, op
    raise InputError(f"{parent.name}: no valid mutation differing from the parent in {MAX_REDRAWS} draws; "
                     "give the banks more designs or allow more operators")


def validation_curve(work_dir: str | Path | None) -> list[tuple[int, float]]:
    """(frames, validation mean return) of a training's evaluations (``train/metrics.json``), in order."""
    if not work_dir:
        return []
    try:
        evals = json.loads((Path(work_dir) / "train" / "metrics.json").read_text()).get("evals") or []
    except (OSError, ValueError):
        return []
    return [(int(e["frames"]), float(e["mean_return"])) for e in evals
            if e.get("frames") is not None and e.get("mean_return") is not None]


def frames_to_reach(curve: list[tuple[int, float]], target: float | None) -> int | None:
    """The first frame count at which ``curve`` reaches ``target`` (None when it never does)."""
    if target is None:
        return None
    return next((f for f, r in curve if r >= target), None)


def _with(cfg: Config, *, eval_every: int | None = None, inherit: bool | None = None) -> Config:
    ppo = cfg.ppo if eval_every is None else cfg.ppo.model_copy(update={"eval_every_frames": int(eval_every)})
    evo = cfg.evolution if inherit is None else cfg.evolution.model_copy(update={"inherit_weights": bool(inherit)})
    return cfg.model_copy(update={"ppo": ppo, "evolution": evo})


def bench_inheritance(banks: list[str | Path], cfg: Config, evaluator: Evaluator, *, parents: int = 6,
                      eval_points: int = 5, out: str | Path | None = None, cache: str | Path | None = None,
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the benchmark (see the module docstring); returns the ``--json`` summary."""
    t_start = time.perf_counter()
    if parents < 3:
        raise InputError(f"--parents {parents}: a rank comparison needs at least 3 children")
    if eval_points < 1:
        raise InputError(f"--eval-points {eval_points}: validate at least once during training")
    bankset = BankSet.load([Path(b) for b in banks])
    designs = tuple(d for d in bankset.designs if not bankset.problems(RobotGenome.uniform(d)))
    if not designs:
        raise InputError(f"no usable design in the banks {', '.join(map(str, bankset.banks))}; rebuild them")
    evo = cfg.evolution
    rng = np.random.default_rng(evo.seed)
    pgen = [g for g, _ in initial_population(rng, designs, parents, evo.initial_mix_fraction,
                                             levels=tuple(evo.length_levels))]
    ctx = OperatorContext(designs=designs, length_delta=evo.length_delta, length_levels=tuple(evo.length_levels))
    kids = [mutated_child(p, rng, ctx, dict(evo.mutation), lambda g: not bankset.problems(g)) for p in pgen]
    archive = Archive(Path(cache).resolve() if cache else bankset.banks[0] / "evaluations")
    full = full_frames(cfg)
    every = max(1, full // eval_points)
    workers = evo.workers

    def note(msg: str) -> None:
        if progress is not None:
            progress(msg)

    t0 = time.perf_counter()
    par = evaluate_genomes(pgen, bankset.banks, cfg, evaluator, archive, workers=workers, parts=bankset.parts_digest)
    note(f"{len(pgen)} parents at {full} frames ({sum(not c for _, c in par)} computed, {time.perf_counter() - t0:.0f} s)")
    children = [c for c, _ in kids]
    scfg, icfg = _with(cfg, eval_every=every, inherit=False), _with(cfg, eval_every=every, inherit=True)
    t0 = time.perf_counter()
    scratch = evaluate_genomes(children, bankset.banks, scfg, evaluator, archive, workers=workers,
                               parts=bankset.parts_digest)
    note(f"{len(children)} children from scratch ({time.perf_counter() - t0:.0f} s)")
    policies = {c.hash(): ev.policy for c, (ev, _) in zip(children, par) if ev.policy}
    t0 = time.perf_counter()
    inherited = evaluate_genomes(children, bankset.banks, icfg, evaluator, archive, workers=workers,
                                 parts=bankset.parts_digest, init_policies=policies)
    note(f"{len(children)} children from their parents' policies ({time.perf_counter() - t0:.0f} s)")

    def fit(ev) -> float:
        return score(ev, cfg.preference, evo).value

    def work(g: RobotGenome, c: Config) -> Path:  # where evaluate_genomes trained it
        return archive.work_dir(record_key(g.hash(), inner_hash(c, evaluator_id(evaluator))))

    rows = []
    for p, (child, op), (pev, _), (sev, _), (iev, _) in zip(pgen, kids, par, scratch, inherited):
        target = max((r for _, r in validation_curve(work(p, cfg))), default=None)
        s_curve, i_curve = validation_curve(work(child, scfg)), validation_curve(work(child, icfg))
        rows.append({
            "parent": p.hash(), "parent_name": p.name, "child": child.hash(), "child_name": child.name, "operator": op,
            "parent_fitness": fit(pev), "parent_validation_return": target,
            "scratch_fitness": fit(sev), "inherited_fitness": fit(iev),
            "inherited_used": bool(iev.metrics.get("init_policy_used")),
            "scratch_frames_to_parent": frames_to_reach(s_curve, target),
            "inherited_frames_to_parent": frames_to_reach(i_curve, target),
            "scratch_curve": s_curve, "inherited_curve": i_curve,
            "scratch_wall_s": sev.wall_s, "inherited_wall_s": iev.wall_s,
            "failure": pev.failure or sev.failure or iev.failure,
        })
    summary = _aggregate(rows, full, every)
    summary.update({"parents": len(pgen), "eval_every_frames": every, "workers": workers,
                    "evaluator": type(evaluator).__name__, "rows": rows,
                    "wall_s": round(time.perf_counter() - t_start, 2)})
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_json_atomic(out / "inheritance.json", summary)
        summary["out"] = str(out / "inheritance.json")
    return summary


def _aggregate(rows: list[dict[str, Any]], full: int, every: int) -> dict[str, Any]:
    """The benchmark's headline figures over its rows."""
    def reached(key: str) -> list[int]:
        return [r[key] for r in rows if r[key] is not None]

    s_reach, i_reach = reached("scratch_frames_to_parent"), reached("inherited_frames_to_parent")
    s_fit, i_fit = [r["scratch_fitness"] for r in rows], [r["inherited_fitness"] for r in rows]
    s_wall = sum(float(r["scratch_wall_s"] or 0.0) for r in rows)
    i_wall = sum(float(r["inherited_wall_s"] or 0.0) for r in rows)
    return {
        "full_frames": full,
        "scratch": {"reached_parent": len(s_reach), "median_frames_to_parent": _median(s_reach),
                    "mean_fitness": float(np.mean(s_fit)) if rows else None, "wall_s": round(s_wall, 2)},
        "inherited": {"reached_parent": len(i_reach), "median_frames_to_parent": _median(i_reach),
                      "mean_fitness": float(np.mean(i_fit)) if rows else None, "wall_s": round(i_wall, 2),
                      "used": sum(r["inherited_used"] for r in rows)},
        "rho_scratch_vs_inherited": spearman(s_fit, i_fit),
        "inherited_fitter_fraction": (sum(i > s for s, i in zip(s_fit, i_fit)) / len(rows)) if rows else None,
    }


def _median(xs: list[int]) -> float | None:
    return float(np.median(xs)) if xs else None
