"""``t2r bench fidelity``: does a short PPO budget rank robots as the full one does?

Successive halving (``evolution.multi_fidelity``) keeps only the best ``keep_fraction`` of a
generation's children after a short budget. That is sound only when the short budget's ranking
agrees with the full budget's. This benchmark measures it on ``robots`` genomes of the banks
(drawn as generation 0 draws them) × ``seeds`` PPO seeds:

1. every genome at the short budget (``rung`` × the full one), then
2. every genome continued to the full budget from its short checkpoint (the evaluator's work
   folder is the same at both budgets, as in the loop),

each through the evaluation archive (a rerun computes nothing). Reported per seed and pooled:
Spearman's ρ between short- and full-budget fitness (the adoption rule: ρ ≥ ``goal_rho``), the
same ρ between the full-budget fitness of two seeds (the noise ceiling: no short budget can agree
with the full one better than two full runs agree with each other), the overlap of the top
``keep_fraction`` by short and by full fitness, and the time successive halving would save
(measured walls: every genome's short evaluation plus the kept genomes' continuations, against
every genome's short evaluation plus continuation). ``fidelity.png`` plots short vs full fitness.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np

from t2r.config import Config
from t2r.errors import InputError
from t2r.evolution.archive import Archive, full_frames
from t2r.evolution.banks import BankSet
from t2r.evolution.evaluation import Evaluator
from t2r.evolution.fitness import score
from t2r.evolution.loop import initial_population
from t2r.evolution.pool import evaluate_genomes
from t2r.robot.genome import RobotGenome
from t2r.util.atomic import write_json_atomic

GOAL_RHO = 0.7


def spearman(a: list[float], b: list[float]) -> float | None:
    """Spearman's rank correlation of two equally long samples (None when undefined)."""
    from scipy.stats import spearmanr

    if len(a) < 3 or len(a) != len(b):
        return None
    rho = spearmanr(a, b).statistic
    return float(rho) if rho is not None and math.isfinite(rho) else None


def top_overlap(short: list[float], full: list[float], fraction: float) -> float:
    """Share of the top ``fraction`` by ``full`` that the top ``fraction`` by ``short`` also holds."""
    k = max(1, math.ceil(fraction * len(full)))
    by_short = set(np.argsort(-np.asarray(short), kind="stable")[:k].tolist())
    by_full = set(np.argsort(-np.asarray(full), kind="stable")[:k].tolist())
    return len(by_short & by_full) / k


def _seed_cfg(cfg: Config, seed: int) -> Config:
    return cfg.model_copy(update={"ppo": cfg.ppo.model_copy(update={"seed": int(seed)})})


def bench_fidelity(banks: list[str | Path], cfg: Config, evaluator: Evaluator, *, robots: int = 12,
                   seeds: tuple[int, ...] = (0, 1), rung: float | None = None, out: str | Path | None = None,
                   cache: str | Path | None = None,
                   progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the benchmark (see the module docstring); returns the ``--json`` summary.

    ``rung`` defaults to ``evolution.multi_fidelity.rungs[0]``; ``cache`` is the archive folder
    (default ``<first bank>/evaluations``); ``out`` receives ``fidelity.json`` and ``fidelity.png``.
    """
    t_start = time.perf_counter()
    bankset = BankSet.load([Path(b) for b in banks])
    mf = cfg.evolution.multi_fidelity
    rung = float(mf.rungs[0] if rung is None else rung)
    if not 0 < rung < 1:
        raise InputError(f"--rung {rung}: a short budget is a fraction of the full one in (0, 1)")
    if robots < 3:
        raise InputError(f"--robots {robots}: a rank correlation needs at least 3 robots (the issue asks for 12)")
    if not seeds:
        raise InputError("--seeds: give at least one PPO seed")
    designs = tuple(d for d in bankset.designs if not bankset.problems(RobotGenome.uniform(d)))
    if not designs:
        raise InputError(f"no usable design in the banks {', '.join(map(str, bankset.banks))}; rebuild them")
    rng = np.random.default_rng(cfg.evolution.seed)
    genomes = [g for g, _ in initial_population(rng, designs, robots, cfg.evolution.initial_mix_fraction,
                                                levels=tuple(cfg.evolution.length_levels))]
    archive = Archive(Path(cache).resolve() if cache else bankset.banks[0] / "evaluations")
    full = full_frames(cfg)
    short_frames = max(1, round(full * rung))
    workers = cfg.evolution.workers

    def fit(ev) -> float:
        return score(ev, cfg.preference, cfg.evolution).value

    per_seed: dict[str, Any] = {}
    rows: list[dict[str, Any]] = []
    walls = {"short": 0.0, "continued": 0.0, "kept_continued": 0.0}
    for seed in seeds:
        scfg = _seed_cfg(cfg, seed)
        t0 = time.perf_counter()
        short = evaluate_genomes(genomes, bankset.banks, scfg, evaluator, archive, workers=workers,
                                 budget_frames=short_frames, parts=bankset.parts_digest)
        if progress is not None:
            progress(f"seed {seed}: {len(genomes)} robots at {short_frames} frames ({time.perf_counter() - t0:.0f} s)")
        t1 = time.perf_counter()
        longer = evaluate_genomes(genomes, bankset.banks, scfg, evaluator, archive, workers=workers,
                                  parts=bankset.parts_digest)
        if progress is not None:
            progress(f"seed {seed}: continued to {full} frames ({time.perf_counter() - t1:.0f} s)")
        f_short = [fit(ev) for ev, _ in short]
        f_full = [fit(ev) for ev, _ in longer]
        w_short = [float(ev.wall_s or 0.0) for ev, _ in short]
        w_cont = [float(ev.wall_s or 0.0) for ev, _ in longer]
        keep = max(1, math.ceil(mf.keep_fraction * len(genomes)))
        kept = np.argsort(-np.asarray(f_short), kind="stable")[:keep]
        walls["short"] += sum(w_short)
        walls["continued"] += sum(w_cont)
        walls["kept_continued"] += sum(w_cont[i] for i in kept)
        per_seed[str(seed)] = {
            "rho": spearman(f_short, f_full),
            "top_overlap": top_overlap(f_short, f_full, mf.keep_fraction),
            "computed": sum(not c for _, c in short) + sum(not c for _, c in longer),
            "resumed": sum(bool(ev.metrics.get("resumed_from_checkpoint") or ev.metrics.get("resumed_from_frames"))
                           for ev, _ in longer),
        }
        for g, (es, _), (ef, _), fs, ff in zip(genomes, short, longer, f_short, f_full):
            rows.append({"seed": seed, "hash": g.hash(), "name": g.name, "short_fitness": fs, "full_fitness": ff,
                         "short_wall_s": es.wall_s, "full_wall_s": ef.wall_s,
                         "failure": es.failure or ef.failure})
    rhos = [s["rho"] for s in per_seed.values() if s["rho"] is not None]
    pooled = spearman([r["short_fitness"] for r in rows], [r["full_fitness"] for r in rows])
    ceiling = None
    if len(seeds) >= 2:
        a = [r["full_fitness"] for r in rows if r["seed"] == seeds[0]]
        b = [r["full_fitness"] for r in rows if r["seed"] == seeds[1]]
        ceiling = spearman(a, b)
    everything = walls["short"] + walls["continued"]
    halving = walls["short"] + walls["kept_continued"]
    rho = float(np.mean(rhos)) if rhos else None
    summary: dict[str, Any] = {
        "robots": len(genomes), "seeds": list(seeds), "rung": rung, "short_frames": short_frames,
        "full_frames": full, "keep_fraction": mf.keep_fraction, "workers": workers,
        "rho": rho, "rho_pooled": pooled, "rho_full_seed_to_seed": ceiling, "per_seed": per_seed,
        "time_saved_fraction": round(1.0 - halving / everything, 4) if everything > 0 else None,
        "evaluation_wall_s": {k: round(v, 4) for k, v in walls.items()},
        "goal_rho": GOAL_RHO, "adopt": rho is not None and rho >= GOAL_RHO,
        "evaluator": type(evaluator).__name__, "rows": rows,
        "wall_s": round(time.perf_counter() - t_start, 2),
    }
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        from t2r.viz.evolution_plots import plot_fidelity

        summary["plot"] = str(plot_fidelity(rows, out / "fidelity.png", rho=rho))
        write_json_atomic(out / "fidelity.json", summary)
    return summary
