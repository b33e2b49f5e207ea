"""An evolution run read back from its files, as the numbers and paths MLflow gets.

Inputs (written by :func:`t2r.evolution.loop.run_evolution`): ``OUT/summary.json`` (rebuilt from the
generation files while a run is still going),
``OUT/evolve.json`` (config, archive folder, inner hash), ``OUT/generations/gen_NNN.json`` and
``timing.json``, the figures, and the evaluation archive with each robot's work folder
(``robot/*.urdf`` + meshes, ``train/metrics.json`` with the PPO learning curve, the policy).
No MLflow here: plain dicts of params, metrics and stepped curves.
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from t2r.errors import InputError
from t2r.evolution.archive import Archive, record_key
from t2r.evolution.loop import MANIFEST, load_generations
from t2r.evolution.outputs import front_hashes, origins
from t2r.robot.genome import LENGTH_STEPS
from t2r.tracking.flatten import finite, numeric_leaves

# learning-curve row key → metric name (stepped by PPO iteration)
CURVE_KEYS = {"mean_reward": "train.mean_reward", "episode_return": "train.episode_return",
              "frames": "train.frames", "terrain_mean_level": "train.terrain_mean_level"}
# validation-evaluation keys logged at the iteration they were measured
VALIDATION_KEYS = ("mean_return", "distance_m", "vel_error_mps", "vel_tracking", "falls")
GENE_LEVELS = ("upper", "lower")


@dataclass
class RobotData:
    """One evaluated robot of the run: its genome, fitness record, archive evaluation and files."""

    hash: str
    name: str
    genome: dict[str, Any]
    generation: int
    origin: dict[str, Any]
    record: dict[str, Any]
    evaluation: dict[str, Any] | None = None
    urdf: Path | None = None
    policy: Path | None = None
    train_metrics: Path | None = None
    in_final_population: bool = False
    on_pareto_front: bool = False

    def params(self) -> dict[str, str]:
        """Genome fields (``genome.body``, ``genome.upper.axis``, ...) and where the robot came from."""
        g = self.genome
        out = {"genome.hash": self.hash, "genome.name": self.name, "genome.body": str(g["body"])}
        for level in GENE_LEVELS:
            for k, v in g[level].items():
                out[f"genome.{level}.{k}"] = str(v)
        out.update({"origin.generation": str(self.generation), "origin.kind": str(self.origin.get("kind")),
                    "origin.operator": str(self.origin.get("operator")),
                    "origin.parents": " ".join(self.origin.get("parents") or []) or "-"})
        return out

    def metrics(self) -> dict[str, float]:
        """Fitness terms, the evaluation's scalar metrics (``eval.*``) and terrain levels (``terrain.*``)."""
        rec = self.record
        out: dict[str, float] = {}
        for key, name in (("fitness", "fitness"), ("raw", "raw_fitness"), ("episode_return", "episode_return"),
                          ("velocity_term", "velocity_term"), ("energy_term", "energy_term"),
                          ("frames", "frames"), ("fidelity", "fidelity")):
            x = finite(rec.get(key))
            if x is not None:
                out[name] = x
        if self.evaluation:
            x = finite(self.evaluation.get("wall_s"))
            if x is not None:
                out["wall_s"] = x
            out.update(numeric_leaves(self.evaluation.get("metrics") or {}, "eval"))
        out.update(self.terrain())
        return out

    def _train(self) -> dict[str, Any]:
        if self.train_metrics is None:
            return {}
        try:
            data = json.loads(self.train_metrics.read_text())
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def terrain(self) -> dict[str, float]:
        """``terrain.mean_level`` / ``terrain.eval_level`` (and per type) after curriculum training, if any."""
        ev = self._train().get("eval")
        terrain = ev.get("terrain") if isinstance(ev, dict) else None
        if not isinstance(terrain, dict):
            return {}
        return numeric_leaves({k: v for k, v in terrain.items() if k != "eval"}, "terrain")

    def curve(self) -> dict[str, list[tuple[int, float]]]:
        """The PPO learning curve as metric name → [(iteration, value)] (empty without ``metrics.json``)."""
        rows = self._train().get("curve")
        out: dict[str, list[tuple[int, float]]] = {}
        if not isinstance(rows, list):
            return out
        for i, row in enumerate(rows):
            if not isinstance(row, dict):
                continue
            step = int(row.get("iteration", i + 1))
            for key, name in CURVE_KEYS.items():
                x = finite(row.get(key))
                if x is not None:
                    out.setdefault(name, []).append((step, x))
            ev = row.get("eval")
            if isinstance(ev, dict):
                for key in VALIDATION_KEYS:
                    x = finite(ev.get(key))
                    if x is not None:
                        out.setdefault(f"validation.{key}", []).append((step, x))
        return out

    def tags(self) -> dict[str, str]:
        """Per-robot tags that a later (resumed) generation can change, plus failure reasons."""
        out = {"t2r.in_final_population": str(self.in_final_population).lower(),
               "t2r.on_pareto_front": str(self.on_pareto_front).lower()}
        if self.record.get("reason"):
            out["t2r.penalty_reason"] = str(self.record["reason"])
        if self.evaluation and self.evaluation.get("failure"):
            out["t2r.failure"] = str(self.evaluation["failure"])
        return out


@dataclass
class EvolutionData:
    """A finished evolution run (see the module docstring)."""

    out: Path
    summary: dict[str, Any]
    manifest: dict[str, Any]
    states: list[dict[str, Any]]
    timing: dict[str, Any]
    robots: list[RobotData] = field(default_factory=list)

    @property
    def config(self) -> dict[str, Any]:
        """The run's full config (from ``evolve.json``)."""
        return self.manifest.get("config") or {}

    @property
    def preference(self) -> str:
        return str(self.summary.get("preference") or (self.config.get("preference") or {}).get("name") or "")

    @property
    def final_generation(self) -> int:
        return int(self.states[-1]["generation"])

    def figures(self) -> list[Path]:
        """The PNGs the run wrote (fitness per generation, Pareto front)."""
        return [p for p in (self.out / "fitness.png", self.out / "pareto.png") if p.exists()]

    def files(self) -> list[Path]:
        """The run's summary files logged beside the figures."""
        return [p for p in (self.out / "summary.json", self.out / "evaluations.csv", self.out / MANIFEST)
                if p.exists()]

    def generation_metrics(self, g: int) -> dict[str, float]:
        """Population statistics of generation ``g``: fitness, diversity, reward terms, operators, timing."""
        st = self.states[g]
        recs, genomes, pop = st["evaluations"], st["genomes"], st["population"]
        s = st["stats"]
        out = {"best_fitness": s["best"], "mean_fitness": s["mean"], "q1_fitness": s["q1"],
               "median_fitness": s["median"], "q3_fitness": s["q3"], "population": s["n"],
               "new_evaluations": st.get("new_evaluations", 0), "evaluated_total": len(recs),
               "penalised": sum(1 for h in pop if recs[h].get("reason"))}
        out.update(diversity([genomes[h] for h in pop]))
        for term in ("velocity_term", "energy_term", "episode_return"):
            vals = [x for x in (finite(recs[h].get(term)) for h in pop) if x is not None]
            if vals:
                out[f"mean_{term}"] = float(np.mean(vals))
            x = finite(recs[pop[0]].get(term))
            if x is not None:
                out[f"best_{term}"] = x
        for kind in ("mutation", "crossover", "initial"):
            out[f"children_{kind}"] = sum(1 for c in st["children"] if c["kind"] == kind)
        t = self.timing.get(str(g)) or {}
        for k in ("wall_s", "computed", "cached"):
            x = finite(t.get(k))
            if x is not None:
                out[f"timing_{k}"] = x
        return {k: float(v) for k, v in out.items() if finite(v) is not None}

    def final_metrics(self) -> dict[str, float]:
        """The run's result: best robot's terms, the final population's mean terms, sizes."""
        final = self.states[-1]
        recs, pop = final["evaluations"], final["population"]
        b = self.summary.get("best") or {}
        out: dict[str, Any] = {"final.best_fitness": b.get("fitness"), "final.best_velocity_term": b.get("velocity_term"),
                               "final.best_energy_term": b.get("energy_term"),
                               "final.best_episode_return": b.get("episode_return"),
                               "final.evaluated": self.summary.get("evaluated"),
                               "final.penalised": self.summary.get("penalised"),
                               "final.pareto_size": len(self.summary.get("pareto") or []),
                               "final.generations": self.final_generation}
        for term in ("velocity_term", "energy_term"):
            vals = [x for x in (finite(recs[h].get(term)) for h in pop if not recs[h].get("reason")) if x is not None]
            if vals:
                out[f"final.population_mean_{term}"] = float(np.mean(vals))
        for k in ("evaluations_computed", "evaluations_cached", "wall_s"):
            out[f"final.{k}"] = self.summary.get(k)
        return {k: float(v) for k, v in out.items() if finite(v) is not None}


def genome_distance(a: dict[str, Any], b: dict[str, Any], steps: int = LENGTH_STEPS) -> float:
    """Distance in [0, 1] between two genomes: the mean over the 7 genes (body; per limb level:
    source, length step as |Δ|/(steps − 1), axis) of how much they differ."""
    parts = [float(a["body"] != b["body"])]
    for level in GENE_LEVELS:
        x, y = a[level], b[level]
        parts += [float(x["source"] != y["source"]), abs(int(x["length_step"]) - int(y["length_step"])) / max(1, steps - 1),
                  float(x["axis"] != y["axis"])]
    return float(np.mean(parts))


def diversity(genomes: list[dict[str, Any]]) -> dict[str, float]:
    """Diversity of a population: distinct genomes, body designs and part designs, and the mean
    pairwise :func:`genome_distance`."""
    pairs = list(itertools.combinations(genomes, 2))
    designs = {g["body"] for g in genomes} | {g[lv]["source"] for g in genomes for lv in GENE_LEVELS}
    return {"diversity_distinct_genomes": len({json.dumps(g, sort_keys=True) for g in genomes}),
            "diversity_distinct_bodies": len({g["body"] for g in genomes}),
            "diversity_distinct_designs": len(designs),
            "diversity_mean_pairwise_distance": float(np.mean([genome_distance(a, b) for a, b in pairs])) if pairs else 0.0}


def _first(paths) -> Path | None:
    return next(iter(sorted(paths)), None)


def _existing(path: Any) -> Path | None:
    return Path(path) if path and Path(path).exists() else None


def _summary(out: Path, states: list[dict[str, Any]], manifest: dict[str, Any]) -> dict[str, Any]:
    """``summary.json`` when it describes the last generation file, else the same keys rebuilt from
    the generation files (a run still going: its files so far)."""
    final = states[-1]
    try:
        summary = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError):
        summary = {}
    if isinstance(summary, dict) and summary.get("generations") == final["generation"]:
        return summary
    recs, best = final["evaluations"], final["population"][0]
    b = recs[best]
    return {"generations": final["generation"], "evaluated": len(recs),
            "best": {"hash": best, "name": _genome_name(final["genomes"][best]), "genome": final["genomes"][best],
                     "fitness": b["fitness"], "velocity_term": b.get("velocity_term"),
                     "energy_term": b.get("energy_term"), "episode_return": b.get("episode_return")},
            "pareto": front_hashes(final), "penalised": sum(1 for r in recs.values() if r.get("reason")),
            "preference": (manifest.get("config") or {}).get("preference", {}).get("name"),
            "cache": manifest.get("cache"), "inner_hash": (manifest.get("fingerprint_parts") or {}).get("inner")}


def load_evolution(out: str | Path) -> EvolutionData:
    """Read an evolution output folder: a finished run, or one still going (its completed
    generations); ``InputError`` when it is neither."""
    out = Path(out).resolve()
    try:
        manifest = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        raise InputError(f"{out}: not an evolution run (no {MANIFEST}); run `t2r evolve` there first") from None
    states = load_generations(out)
    if not states:
        raise InputError(f"{out}: has no completed generation yet (generations/gen_000.json)")
    summary = _summary(out, states, manifest)
    try:
        timing = json.loads((out / "generations" / "timing.json").read_text())
    except (OSError, ValueError):
        timing = {}
    data = EvolutionData(out, summary, manifest, states, timing if isinstance(timing, dict) else {})
    cache = summary.get("cache") or manifest.get("cache")
    archive = Archive(cache) if cache else None
    inner = summary.get("inner_hash") or (manifest.get("fingerprint_parts") or {}).get("inner")
    final = states[-1]
    born = origins(states)
    kept, front = set(final["population"]), set(front_hashes(final))
    for h, rec in final["evaluations"].items():
        genome = final["genomes"][h]
        ev = archive.get(rec["key"]) if archive is not None else None
        work = archive.root / "work" / record_key(h, inner) if archive is not None and inner else None
        robot = RobotData(h, _genome_name(genome), genome, int(born.get(h, {}).get("generation", 0)),
                          born.get(h, {}), rec, ev.to_dict() if ev is not None else None,
                          in_final_population=h in kept, on_pareto_front=h in front)
        robot.urdf = _existing(ev.urdf if ev else None) or (_first((work / "robot").glob("*.urdf")) if work else None)
        robot.policy = _existing(ev.policy if ev else None)
        if work is not None:
            robot.train_metrics = _existing(work / "train" / "metrics.json") or _existing(work / "metrics.json")
        data.robots.append(robot)
    data.robots.sort(key=lambda r: (r.generation, r.hash))
    return data


def _genome_name(genome: dict[str, Any]) -> str:
    from t2r.robot.genome import RobotGenome

    return RobotGenome.model_validate(genome).name
