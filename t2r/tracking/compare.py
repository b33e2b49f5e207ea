"""Preferences (and experiments) compared from the evolution runs in a tracking store.

:func:`comparison_of` reads every evolution run (``t2r.kind=evolution``, see
:mod:`t2r.tracking.mlflow_log`) with ``MlflowClient.search_runs``; :func:`summarize` groups them
by experiment and ``preference`` tag. Per group: ``runs``, ``best_fitness`` (the best final
fitness of its runs), ``best_robot`` (that robot's readable genome name; ``best_robot_hash``,
``best_urdf``, ``best_run_id`` beside it), and ``mean_velocity_term`` / ``mean_energy_term``: the
mean terms of the group's best robots — the final (kept, unpenalised) population of each run —
with ``best_velocity_term`` / ``best_energy_term`` of the single best robot. Fitness includes
the preference's own bonus, so fitness is comparable within a preference; the two terms are
comparable across preferences. :func:`write_comparison` adds the plot (best fitness per
generation of every run, and each preference's robots in velocity-term × energy-term).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from t2r.errors import InputError
from t2r.tracking.mlflow_log import KIND, PARENT_TAG, _search, client_for, quiet, sqlite_path
from t2r.util.atomic import write_json_atomic

PREFERENCE_ORDER = ("general", "velocity", "energy")


@dataclass
class EvolutionRow:
    """One evolution run's result, as logged."""

    run_id: str
    experiment: str
    preference: str
    run_name: str
    best_fitness: float | None
    best_name: str | None
    best_hash: str | None
    best_urdf: str | None
    best_velocity_term: float | None
    best_energy_term: float | None
    population_velocity_term: float | None
    population_energy_term: float | None
    history: list[tuple[int, float]] = field(default_factory=list)


@dataclass
class Comparison:
    """The evolution runs found, and the experiments searched."""

    runs: list[EvolutionRow]
    experiments: list[str]


def _num(metrics: dict[str, float], key: str) -> float | None:
    v = metrics.get(key)
    return float(v) if isinstance(v, (int, float)) and math.isfinite(v) else None


def comparison_of(client, experiments: list[str] | None = None, parent_run_id: str | None = None,
                  history: bool = True) -> Comparison:
    """The evolution runs of ``experiments`` (names; None: every active experiment), or those under
    the pipeline run ``parent_run_id`` (``InputError`` for an unknown experiment)."""
    if parent_run_id is not None:
        exps = [client.get_experiment(client.get_run(parent_run_id).info.experiment_id)]
    elif experiments:
        exps = []
        for name in experiments:
            exp = client.get_experiment_by_name(name)
            if exp is None or exp.lifecycle_stage == "deleted":
                known = sorted(e.name for e in client.search_experiments())
                raise InputError(f"--experiment {name!r}: not in the tracking store (it has: "
                                 f"{', '.join(known) or 'none'})")
            exps.append(exp)
    else:
        exps = list(client.search_experiments())
    names = {e.experiment_id: e.name for e in exps}
    filt = f"tags.`{KIND}` = 'evolution'" + (f" and tags.`{PARENT_TAG}` = '{parent_run_id}'" if parent_run_id else "")
    rows = []
    for eid in names:
        for run in _search(client, eid, filt):
            m, t = run.data.metrics, run.data.tags
            hist = []
            if history:
                hist = sorted((h.step, h.value) for h in client.get_metric_history(run.info.run_id, "best_fitness"))
            rows.append(EvolutionRow(run.info.run_id, names[eid], t.get("preference") or "?", run.info.run_name or "",
                                     _num(m, "final.best_fitness"), t.get("t2r.best_name"), t.get("t2r.best_hash"),
                                     t.get("t2r.best_urdf"), _num(m, "final.best_velocity_term"),
                                     _num(m, "final.best_energy_term"),
                                     _num(m, "final.population_mean_velocity_term"),
                                     _num(m, "final.population_mean_energy_term"), hist))
    return Comparison(rows, sorted(names.values()))


def _pref_key(p: str) -> tuple[int, str]:
    return (PREFERENCE_ORDER.index(p) if p in PREFERENCE_ORDER else len(PREFERENCE_ORDER), p)


def _mean(values: list[float | None]) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.mean(vals)) if vals else None


def summarize(comp: Comparison) -> list[dict[str, Any]]:
    """One entry per (experiment, preference) (see the module docstring)."""
    groups: dict[tuple[str, str], list[EvolutionRow]] = {}
    for r in comp.runs:
        groups.setdefault((r.experiment, r.preference), []).append(r)
    out = []
    for (exp, pref), rows in sorted(groups.items(), key=lambda kv: (kv[0][0], _pref_key(kv[0][1]))):
        scored = [r for r in rows if r.best_fitness is not None]
        best = max(scored, key=lambda r: r.best_fitness) if scored else None
        out.append({
            "experiment": exp, "preference": pref, "runs": len(rows),
            "best_fitness": best.best_fitness if best else None,
            "best_robot": best.best_name if best else None,
            "best_robot_hash": best.best_hash if best else None,
            "best_urdf": best.best_urdf if best else None,
            "best_run_id": best.run_id if best else None,
            "mean_velocity_term": _mean([r.population_velocity_term if r.population_velocity_term is not None
                                         else r.best_velocity_term for r in rows]),
            "mean_energy_term": _mean([r.population_energy_term if r.population_energy_term is not None
                                       else r.best_energy_term for r in rows]),
            "best_velocity_term": best.best_velocity_term if best else None,
            "best_energy_term": best.best_energy_term if best else None,
        })
    return out


def plot_comparison(comp: Comparison, summary: list[dict[str, Any]], path: str | Path) -> Path:
    """Left: best fitness per generation of every evolution run, coloured by preference. Right: each
    group's mean (velocity term, energy term) of its best robots, and its single best robot (★)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    prefs = sorted({r.preference for r in comp.runs}, key=_pref_key)
    colour = {p: f"C{i}" for i, p in enumerate(prefs)}
    several = len({r.experiment for r in comp.runs}) > 1
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    seen: set[str] = set()
    for r in comp.runs:
        if r.history:
            steps, vals = zip(*r.history)
            label = r.preference if r.preference not in seen else None
            seen.add(r.preference)
            ax.plot(steps, vals, marker="o", ms=3, color=colour[r.preference], label=label, alpha=0.85)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness (includes the preference's bonus)")
    ax.set_title("best fitness per generation")
    ax.grid(alpha=0.3)
    if seen:
        ax.legend(fontsize=8)
    for s in summary:
        c = colour[s["preference"]]
        name = f"{s['experiment']}: {s['preference']}" if several else s["preference"]
        if s["mean_velocity_term"] is not None and s["mean_energy_term"] is not None:
            bx.scatter([s["mean_velocity_term"]], [s["mean_energy_term"]], s=70, color=c,
                       label=f"{name} (best robots' mean)")
        if s["best_velocity_term"] is not None and s["best_energy_term"] is not None:
            bx.scatter([s["best_velocity_term"]], [s["best_energy_term"]], s=160, marker="*", color=c,
                       edgecolor="k", zorder=5)
    bx.set_xlabel("velocity-tracking term (1 = perfect)")
    bx.set_ylabel("energy term (−normalised joint power)")
    bx.set_title("preferences: velocity vs energy (★ best robot)")
    bx.grid(alpha=0.3)
    if summary:
        bx.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_comparison(comp: Comparison, out_dir: str | Path) -> dict[str, Any]:
    """Write ``compare.png`` and ``compare.json`` into ``out_dir``; returns the JSON summary."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(comp)
    plot = plot_comparison(comp, summary, out_dir / "compare.png")
    result = {"preferences": summary, "experiments": sorted({r.experiment for r in comp.runs}),
              "evolution_runs": len(comp.runs),
              "plot": str(plot)}
    write_json_atomic(out_dir / "compare.json", result)
    return result


def compare(tracking_uri: str, out_dir: str | Path, experiments: list[str] | None = None) -> dict[str, Any]:
    """Compare the evolution runs of a tracking store (see the module docstring); writes the plot and
    ``compare.json`` into ``out_dir`` and returns the summary (with ``tracking_uri``)."""
    db = sqlite_path(tracking_uri)
    if db is not None and not db.exists():
        raise InputError(f"{db}: no tracking database there; give the --workdir of a `t2r run` "
                         "(or --tracking-uri of a server)")
    with quiet():
        client = client_for(tracking_uri)
        comp = comparison_of(client, experiments)
    if not comp.runs:
        where = ", ".join(comp.experiments) or "no experiment"
        raise InputError(f"{tracking_uri}: no evolution runs logged ({where}); run `t2r run` first")
    result = write_comparison(comp, out_dir)
    result["tracking_uri"] = tracking_uri
    write_json_atomic(Path(out_dir) / "compare.json", result)
    return result


def table(result: dict[str, Any]):
    """A ``rich`` table of :func:`compare`'s summary."""
    from rich.table import Table

    def f(x: Any, fmt: str = ".4g") -> str:
        return "-" if x is None else format(x, fmt)

    several = len({p["experiment"] for p in result["preferences"]}) > 1
    t = Table(title=f"preferences compared ({result['evolution_runs']} evolution runs; terms: mean of the best robots)")
    if several:
        t.add_column("experiment")
    for col, kw in (("preference", {}), ("runs", {"justify": "right"}), ("best fitness", {"justify": "right"}),
                    ("best robot", {"overflow": "fold"}), ("velocity term", {"justify": "right"}),
                    ("energy term", {"justify": "right"})):
        t.add_column(col, **kw)
    for p in result["preferences"]:
        cells = [p["preference"], str(p["runs"]), f(p["best_fitness"]), p["best_robot"] or "-",
                 f(p["mean_velocity_term"], ".3f"), f(p["mean_energy_term"], ".3f")]
        t.add_row(*([p["experiment"]] if several else []), *cells)
    return t

