"""The evolutionary outer loop: initial population, generations, selection, resumable state.

* Generation 0 evaluates ``evolution.initial_population`` genomes: the banks' variant genomes
  (every design × length step 0–9 × axis x|y|z, as augmentation makes them; drawn without
  replacement) and, for ``initial_mix_fraction`` of them or once the variants run out, random
  part mixes. The top ``top_k`` are kept.
* Generation g ≥ 1 makes ``children`` new genomes from the kept population — the first
  ``round(children × mutation_fraction)`` by mutation of a random member, the rest by crossover
  of two random members (:mod:`t2r.evolution.operators`) — evaluates those not yet evaluated,
  and keeps the top ``top_k`` of population ∪ children (μ + λ; survivors are not re-evaluated).
  A child equal to an evaluated genome is drawn again up to ``dedupe_retries`` times.
* Ranking: higher fidelity first (a genome stopped early by successive halving ranks below
  every full-budget one), then fitness, then hash (a deterministic tie-break).
* One ``numpy.random.Generator`` (``evolution.seed``) makes every random choice, in the main
  process only; evaluations do not touch it. Its state is saved in each generation's file.

State: ``OUT/generations/gen_NNN.json`` per completed generation (population, the children with
their operator and parents, every evaluation of the run so far as hash → fitness record, the
generator's state, the population's fitness statistics). Nothing in it depends on time or on
the number of workers, so a run resumed from its last completed generation writes the same
files as an uninterrupted run (with a deterministic evaluator). Timings go to
``OUT/generations/timing.json``. Evaluations themselves live in the shared
:class:`~t2r.evolution.archive.Archive`.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from t2r.config import Config
from t2r.errors import InputError, PipelineError
from t2r.evolution.archive import Archive, full_frames, inner_hash, record_key
from t2r.evolution.banks import BankSet
from t2r.evolution.evaluation import Evaluation, Evaluator
from t2r.evolution.fitness import score
from t2r.evolution.operators import (
    AXES,
    CROSSOVERS,
    MUTATIONS,
    OperatorContext,
    check_probabilities,
    crossover,
    mutate,
)
from t2r.evolution.pool import EvaluationPool, Job, evaluator_id
from t2r.robot.genome import LENGTH_STEPS, LimbGene, RobotGenome
from t2r.util.atomic import check_output_dir, write_json_atomic

FORMAT = "t2r-evolution-generation/1"
MANIFEST = "evolve.json"


# ----------------------------------------------------------------------------- progress events
@dataclass(frozen=True)
class GenerationReport:
    """One completed (or, with ``resumed``, reloaded) generation, for a progress table."""

    generation: int
    generations: int
    stats: dict[str, float]
    best_hash: str
    best_name: str
    new: int  # genomes first evaluated in this generation of the run
    computed: int  # evaluator calls this invocation made for it
    cached: int  # evaluations this invocation found in the archive for it
    wall_s: float | None
    resumed: bool = False


@dataclass(frozen=True)
class EvaluationDone:
    """One evaluation finished (``cached``: found in the archive)."""

    generation: int
    done: int
    total: int
    genome_hash: str
    fitness: float
    cached: bool
    frames: int | None = None


Progress = Callable[[Any], None]


# ----------------------------------------------------------------------------- run context
@dataclass
class _Run:
    """Everything one invocation of the loop needs (built once by :func:`run_evolution`)."""

    banks: BankSet
    cfg: Config
    out: Path
    archive: Archive
    evaluator: Evaluator
    inner: str
    pool: EvaluationPool
    progress: Progress | None
    ctx: OperatorContext
    computed: int = 0
    cached: int = 0
    gen_computed: int = 0
    gen_cached: int = 0


def genome_of(data: dict[str, Any]) -> RobotGenome:
    """A genome from its JSON dict (as stored in generation files)."""
    return RobotGenome.model_validate(data)


def _fixed(step: int, level: str, levels: tuple[str, ...]) -> int:
    """A limb level's length step, 0 where the level is not one that lengthens (``length_levels``)."""
    return step if level in levels else 0


def variant_genomes(designs: tuple[str, ...], steps: int = LENGTH_STEPS,
                    levels: tuple[str, ...] = ("upper", "lower")) -> list[RobotGenome]:
    """Every design's augmentation variants: one design's parts over length steps × axes.

    A level not in ``levels`` keeps length step 0: the assembly lengthens the lower limbs only, so
    with ``levels = ("lower",)`` (the loop's default) no two genomes build the same robot."""
    return [RobotGenome(body=d, upper=LimbGene(source=d, length_step=_fixed(s, "upper", levels), axis=a),
                        lower=LimbGene(source=d, length_step=_fixed(s, "lower", levels), axis=a))
            for d in designs for s in range(steps) for a in AXES]


def random_mix(rng: np.random.Generator, designs: tuple[str, ...], steps: int = LENGTH_STEPS,
               levels: tuple[str, ...] = ("upper", "lower")) -> RobotGenome:
    """A genome with every gene drawn uniformly (body, and each level's part, length and axis; a level
    not in ``levels`` keeps length step 0)."""
    def pick(seq):
        return seq[int(rng.integers(len(seq)))]

    def limb(level: str) -> LimbGene:
        return LimbGene(source=pick(designs), length_step=_fixed(int(rng.integers(steps)), level, levels),
                        axis=pick(AXES))

    body = pick(designs)
    return RobotGenome(body=body, upper=limb("upper"), lower=limb("lower"))


def initial_population(rng: np.random.Generator, designs: tuple[str, ...], n: int, mix_fraction: float = 0.0,
                       steps: int = LENGTH_STEPS,
                       levels: tuple[str, ...] = ("upper", "lower")) -> list[tuple[RobotGenome, str]]:
    """``n`` distinct genomes of generation 0 with their origin (``initial:variant`` or ``initial:mix``);
    ``levels``: the limb levels whose length step varies (see :func:`variant_genomes`)."""
    variants = variant_genomes(designs, steps, levels)
    n_mix = max(round(n * mix_fraction), n - len(variants))
    order = rng.permutation(len(variants))[: n - n_mix]
    out = [(variants[int(i)], "initial:variant") for i in order]
    seen = {g.hash() for g, _ in out}
    tries = 0
    while len(out) < n and tries < 100 * n:
        tries += 1
        g = random_mix(rng, designs, steps, levels)
        if g.hash() not in seen:
            seen.add(g.hash())
            out.append((g, "initial:mix"))
    if len(out) < n:
        raise InputError(f"evolution.initial_population {n}: found only {len(out)} distinct genomes in the "
                         "banks' designs; lower it or add designs")
    return out


def rank(hashes: list[str], records: dict[str, dict[str, Any]]) -> list[str]:
    """Hashes best first: higher fidelity, then higher fitness, then hash."""
    return sorted(dict.fromkeys(hashes), key=lambda h: (-records[h]["fidelity"], -records[h]["fitness"], h))


def population_stats(values: list[float]) -> dict[str, float]:
    """best, mean and quartiles of the population's fitness."""
    v = np.asarray(values, dtype=float)
    q1, med, q3 = (float(x) for x in np.percentile(v, [25, 50, 75]))
    return {"best": float(v.max()), "mean": float(v.mean()), "q1": q1, "median": med, "q3": q3, "n": int(v.size)}


def _finite(x: float) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


def _record(ev: Evaluation, run: _Run, key: str, frames: int) -> dict[str, Any]:
    fit = score(ev, run.cfg.preference, run.cfg.evolution)
    full = full_frames(run.cfg)
    return {"fitness": fit.value, "raw": fit.raw, "reason": fit.reason, "key": key, "frames": frames,
            "fidelity": round(min(1.0, frames / full), 6), "episode_return": _finite(ev.episode_return),
            "velocity_term": _finite(ev.velocity_term), "energy_term": _finite(ev.energy_term)}


# ----------------------------------------------------------------------------- fingerprint
def fingerprint_parts(cfg: Config, banks: BankSet, inner: str) -> dict[str, str]:
    """Hashes of what makes a run: evolution settings (not generations/workers), preference,
    inner loop (+ evaluator) and the banks' designs."""
    def h(obj: Any) -> str:
        return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:12]

    evo = cfg.evolution.model_dump(mode="json")
    for k in ("generations", "workers", "population"):
        evo.pop(k, None)
    return {"evolution": h(evo), "preference": h(cfg.preference.model_dump(mode="json")), "inner": inner,
            "banks": h(sorted((d, banks.parts[d]) for d in banks.designs))}


def _fingerprint(parts: dict[str, str]) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------- evaluation
def _evaluate_new(run: _Run, generation: int, new: list[str], genomes: dict[str, dict],
                  parent_of: dict[str, str], records: dict[str, dict]) -> None:
    """Evaluate the genomes ``new`` (hashes) into ``records`` (archive first; successive halving
    when ``evolution.multi_fidelity.enabled``)."""
    cfg, archive, mf = run.cfg, run.archive, run.cfg.evolution.multi_fidelity
    full = full_frames(cfg)
    digests = {h: run.banks.parts_digest(genome_of(genomes[h])) for h in new}
    total = len(new)
    done = [0]

    def note(h: str, rec: dict, cached: bool) -> None:
        done[0] += 1
        if run.progress is not None:
            run.progress(EvaluationDone(generation, done[0], total, h, rec["fitness"], cached, rec["frames"]))

    def init_policy(h: str) -> str | None:
        if not cfg.evolution.inherit_weights or h not in parent_of:
            return None
        parent = records.get(parent_of[h])
        ev = archive.get(parent["key"]) if parent else None
        return ev.policy if ev is not None and ev.policy else None

    def evaluate(hashes: list[str], frames: int, final: bool) -> dict[str, dict]:
        """One rung: each genome at ``frames`` (cached or computed); returns hash -> record."""
        got: dict[str, dict] = {}
        jobs: list[Job] = []
        for h in hashes:
            key = record_key(h, run.inner, None if frames >= full else frames)
            hit = archive.get(key, digests[h])
            if hit is not None:
                run.cached += 1
                run.gen_cached += 1
                got[h] = _record(hit, run, key, frames)
                if final:
                    note(h, got[h], True)
            else:
                jobs.append(Job(key, genome_of(genomes[h]), str(archive.work_dir(record_key(h, run.inner))),
                                None if frames >= full else frames, init_policy(h)))

        def store(job: Job, ev: Evaluation) -> None:
            archive.put(job.key, job.genome, ev, parts=digests[job.genome.hash()], frames=job.budget_frames)
            run.computed += 1
            run.gen_computed += 1
            rec = _record(ev, run, job.key, frames)
            got[job.genome.hash()] = rec
            if final:
                note(job.genome.hash(), rec, False)

        run.pool.map(jobs, store)
        return got

    if not mf.enabled:
        got = evaluate(new, full, True)
        for h in new:  # in the order of ``new``, whatever order the workers finished in
            records[h] = got[h]
        return
    final: dict[str, dict] = {}
    alive = []
    for h in new:  # a genome evaluated at the full budget before needs no short one
        hit = archive.get(record_key(h, run.inner), digests[h])
        if hit is not None:
            run.cached += 1
            run.gen_cached += 1
            final[h] = _record(hit, run, record_key(h, run.inner), full)
            note(h, final[h], True)
        else:
            alive.append(h)
    for frac in mf.rungs:
        if not alive:
            break
        frames = max(1, round(full * frac))
        got = evaluate(alive, frames, False)
        order = sorted(alive, key=lambda h: (-got[h]["fitness"], h))
        keep = max(1, math.ceil(mf.keep_fraction * len(order)))
        for h in order[keep:]:
            final[h] = got[h]
            note(h, got[h], False)
        alive = order[:keep]
    final.update(evaluate(alive, full, True))
    for h in new:
        records[h] = final[h]


# ----------------------------------------------------------------------------- generations
def _gen_path(out: Path, g: int) -> Path:
    return out / "generations" / f"gen_{g:03d}.json"


def load_generations(out: Path) -> list[dict[str, Any]]:
    """The completed generation files of ``out``, in order (stops at the first missing/unreadable one)."""
    gens = []
    g = 0
    while True:
        try:
            gens.append(json.loads(_gen_path(out, g).read_text()))
        except (OSError, ValueError):
            return gens
        g += 1


def _write_generation(run: _Run, state: dict[str, Any]) -> None:
    path = _gen_path(run.out, state["generation"])
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, state)


def _state(run: _Run, g: int, fp: str, population: list[str], children: list[dict], genomes: dict,
           records: dict, new: int, rng: np.random.Generator) -> dict[str, Any]:
    return {"format": FORMAT, "generation": g, "fingerprint": fp, "population": population,
            "stats": population_stats([records[h]["fitness"] for h in population]),
            "children": children, "new_evaluations": new, "genomes": genomes, "evaluations": records,
            "rng_state": rng.bit_generator.state}


def _make_children(run: _Run, rng: np.random.Generator, population: list[str], genomes: dict,
                   records: dict) -> list[dict[str, Any]]:
    evo = run.cfg.evolution
    n_mut = round(evo.children * evo.mutation_fraction)
    seen = set(records)
    members = [genome_of(genomes[h]) for h in population]
    children = []
    for i in range(evo.children):
        kind = "mutation" if i < n_mut else "crossover"
        for attempt in range(evo.dedupe_retries + 1):
            a = int(rng.integers(len(members)))
            if kind == "mutation":
                child, op = mutate(members[a], rng, run.ctx, evo.mutation)
                parents = [population[a]]
            else:
                b = int(rng.integers(len(members) - 1)) if len(members) > 1 else 0
                b = b + 1 if len(members) > 1 and b >= a else b
                child, op = crossover(members[a], members[b], rng, evo.crossover_swap, evo.crossover)
                parents = [population[a], population[b]]
            if child.hash() not in seen:
                break
        child = RobotGenome.model_validate(child.model_dump())  # every child is a valid genome ...
        problems = run.banks.problems(child)
        if problems:  # ... whose parts the banks hold (the operators only pick bank designs)
            raise PipelineError(f"operator {op} made an unbuildable child {child.name}: {'; '.join(problems)}")
        h = child.hash()
        seen.add(h)
        genomes.setdefault(h, child.model_dump(mode="json"))
        children.append({"hash": h, "kind": kind, "operator": op, "parents": parents})
    return children


def _generation(run: _Run, g: int, fp: str, prev: dict[str, Any] | None) -> dict[str, Any]:
    """Make, evaluate and select generation ``g`` from ``prev`` (None: generation 0)."""
    evo = run.cfg.evolution
    rng = np.random.default_rng(evo.seed)
    if prev is None:
        genomes: dict[str, dict] = {}
        records: dict[str, dict] = {}
        children = []
        for genome, origin in initial_population(rng, run.ctx.designs, evo.initial_population,
                                                 evo.initial_mix_fraction, run.ctx.length_steps,
                                                 run.ctx.length_levels):
            h = genome.hash()
            genomes[h] = genome.model_dump(mode="json")
            children.append({"hash": h, "kind": "initial", "operator": origin, "parents": []})
        population: list[str] = []
    else:
        rng.bit_generator.state = prev["rng_state"]
        genomes, records, population = dict(prev["genomes"]), dict(prev["evaluations"]), list(prev["population"])
        children = _make_children(run, rng, population, genomes, records)
    new = list(dict.fromkeys(c["hash"] for c in children if c["hash"] not in records))
    parent_of = {}
    for c in children:
        if c["parents"]:
            parent_of.setdefault(c["hash"], c["parents"][0])
    _evaluate_new(run, g, new, genomes, parent_of, records)
    population = rank(population + [c["hash"] for c in children], records)[: evo.top_k]
    return _state(run, g, fp, population, children, genomes, records, len(new), rng)


def _report(run: _Run, state: dict, generations: int, wall: float | None, resumed: bool,
            computed: int = 0, cached: int = 0) -> None:
    if run.progress is None:
        return
    best = state["population"][0]
    run.progress(GenerationReport(state["generation"], generations, state["stats"], best,
                                  genome_of(state["genomes"][best]).name, state["new_evaluations"],
                                  computed, cached, wall, resumed))


def run_evolution(banks: BankSet | list[str | Path], cfg: Config, out: str | Path, evaluator: Evaluator, *,
                  cache: str | Path | None = None, progress: Progress | None = None,
                  plots: bool = True, pool: EvaluationPool | None = None,
                  step: Callable[[int, Callable[[], dict[str, Any]]], dict[str, Any]] | None = None) -> dict[str, Any]:
    """Evolve robots from ``banks`` into ``out`` (resuming what is there); returns the summary.

    ``cache`` is the archive folder (default ``<first bank>/evaluations``); ``plots`` False skips
    ``fitness.png`` and ``pareto.png`` (about a second of matplotlib); ``pool`` is an open
    :class:`EvaluationPool` to use (its evaluator, banks and config must be this run's; default:
    one of ``evolution.workers`` processes, opened and closed here; anything with its ``map(jobs,
    on_done)`` and ``close()``, e.g. an orchestrator's task pool); ``step`` wraps the making of
    each new generation: ``step(g, compute)`` must return ``compute()`` (an orchestrator runs it
    as one subflow per generation). See the module
    docstring for the algorithm and :func:`t2r.evolution.outputs.write_outputs` for the files.
    """
    from t2r.evolution.outputs import write_outputs

    t0 = time.perf_counter()
    bankset = banks if isinstance(banks, BankSet) else BankSet.load(list(banks))
    evo = cfg.evolution
    check_probabilities(evo.mutation, MUTATIONS, "mutation")
    check_probabilities(evo.crossover, CROSSOVERS, "crossover")
    designs = tuple(d for d in bankset.designs if not bankset.problems(RobotGenome.uniform(d)))
    if not designs:
        raise InputError(f"no usable design in the banks {', '.join(map(str, bankset.banks))} "
                         "(every design misses a part); rebuild them with `t2r robot`")
    out = check_output_dir(out, marker=MANIFEST, what="t2r evolve")
    archive = Archive(Path(cache).resolve() if cache else bankset.banks[0] / "evaluations")
    inner = inner_hash(cfg, evaluator_id(evaluator))
    parts = fingerprint_parts(cfg, bankset, inner)
    fp = _fingerprint(parts)
    manifest_path = out / MANIFEST
    if manifest_path.exists():
        old = json.loads(manifest_path.read_text()).get("fingerprint_parts", {})
        differ = [k for k in parts if old.get(k) != parts[k]]
        if differ and load_generations(out):
            raise InputError(f"{out}: holds an evolution run with other {', '.join(differ)} settings; "
                             "choose another --out (or delete it to start over)")
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(manifest_path, {"fingerprint": fp, "fingerprint_parts": parts,
                                      "banks": [str(b) for b in bankset.banks], "cache": str(archive.root),
                                      "evaluator": evaluator_id(evaluator), "config": cfg.model_dump(mode="json")})
    ctx = OperatorContext(designs=designs, length_delta=evo.length_delta, length_levels=tuple(evo.length_levels))
    timing_path = out / "generations" / "timing.json"
    try:
        timing = json.loads(timing_path.read_text())
    except (OSError, ValueError):
        timing = {}
    states = load_generations(out)
    if states and states[0].get("fingerprint") != fp:
        raise InputError(f"{out}: its generation files belong to another run; choose another --out")
    resumed_from = len(states) - 1 if states else None
    own = pool is None
    pool = pool or EvaluationPool(evaluator, list(bankset.banks), cfg, evo.workers)
    try:
        run = _Run(bankset, cfg, out, archive, evaluator, inner, pool, progress, ctx)
        for st in states[: evo.generations + 1]:
            _report(run, st, evo.generations, (timing.get(str(st["generation"])) or {}).get("wall_s"), True)
        for g in range(len(states), evo.generations + 1):
            tg = time.perf_counter()
            run.gen_computed = run.gen_cached = 0
            prev = states[-1] if states else None
            compute = lambda g=g, prev=prev: _generation(run, g, fp, prev)  # noqa: E731
            state = compute() if step is None else step(g, compute)
            _write_generation(run, state)
            states.append(state)
            wall = round(time.perf_counter() - tg, 3)
            timing[str(g)] = {"wall_s": wall, "computed": run.gen_computed, "cached": run.gen_cached}
            write_json_atomic(timing_path, timing)
            _report(run, state, evo.generations, wall, False, run.gen_computed, run.gen_cached)
    finally:
        if own:
            pool.close()
    final = states[min(evo.generations, len(states) - 1)]
    summary = write_outputs(out, states[: final["generation"] + 1], archive, bankset, plots=plots)
    summary.update({"evaluations_computed": run.computed, "evaluations_cached": run.cached,
                    "resumed_from": resumed_from, "preference": cfg.preference.name, "cache": str(archive.root),
                    "inner_hash": inner, "wall_s": round(time.perf_counter() - t0, 3)})
    write_json_atomic(out / "summary.json", summary)
    return summary
