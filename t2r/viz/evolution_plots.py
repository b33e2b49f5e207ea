"""Plots of evolution runs: fitness per generation, the velocity/energy Pareto front, and the
comparisons' box plot and per-generation curves."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import matplotlib
import matplotlib.ticker
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt


def _save(fig, ax, path: Path, title: str, legend_size: float | None = None) -> Path:
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if legend_size is not None:
        ax.legend(fontsize=legend_size)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_fitness(by_generation: Sequence[dict[str, Any]], path: str | Path, title: str = "") -> Path:
    """Best and mean fitness of the kept population per generation, with its interquartile band."""
    path = Path(path)
    gens = [row["generation"] for row in by_generation]
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.fill_between(gens, [r["q1"] for r in by_generation], [r["q3"] for r in by_generation], alpha=0.2,
                    label="population q1–q3")
    ax.plot(gens, [r["best"] for r in by_generation], marker="o", label="best")
    ax.plot(gens, [r["mean"] for r in by_generation], marker=".", label="mean")
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(matplotlib.ticker.MaxNLocator(integer=True))
    ax.set_ylabel("fitness")
    ax.legend()
    return _save(fig, ax, path, title or "fitness per generation")


def plot_pareto(velocity: Sequence[float], energy: Sequence[float], on_front: Sequence[bool], path: str | Path,
                best: tuple[float, float] | None = None, title: str = "") -> Path:
    """Every evaluated robot in (velocity term, energy term); the non-dominated ones joined."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(6, 4.5))
    ax.scatter(velocity, energy, s=14, alpha=0.5, label="evaluated robots")
    front = sorted((v, e) for v, e, f in zip(velocity, energy, on_front) if f)
    if front:
        ax.plot(*zip(*front), color="tab:red", marker="o", label="Pareto front")
    if best is not None:
        ax.scatter([best[0]], [best[1]], marker="*", s=160, color="gold", edgecolor="k", zorder=5, label="best fitness")
    ax.set_xlabel("velocity-tracking term (1 = perfect)")
    ax.set_ylabel("energy term (−normalised joint power)")
    return _save(fig, ax, path, title or "velocity vs energy", legend_size=8)


def plot_box(groups: dict[str, Sequence[float]], path: str | Path, title: str = "") -> Path:
    """Box plot of each group's fitness with the robots as jittered points (non-finite values left out)."""
    path = Path(path)
    names = list(groups)
    data = [[x for x in groups[n] if np.isfinite(x)] for n in names]
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    ax.boxplot(data, showmeans=True)
    ax.set_xticks(range(1, len(names) + 1), [f"{n}\n(n = {len(d)})" for n, d in zip(names, data)])
    jitter = np.random.default_rng(0)
    for i, d in enumerate(data, start=1):
        ax.scatter(i + jitter.uniform(-0.12, 0.12, len(d)), d, s=10, alpha=0.5, zorder=3)
    ax.set_ylabel("fitness")
    return _save(fig, ax, path, title or "fitness by initialisation")


def plot_generations(runs: dict[str, Sequence[dict[str, Any]]], path: str | Path, title: str = "") -> Path:
    """Best (solid) and mean (dashed) fitness per generation of each run."""
    from matplotlib.ticker import MaxNLocator

    path = Path(path)
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for i, (name, rows) in enumerate(runs.items()):
        color = f"C{i}"
        gens = [r["generation"] for r in rows]
        ax.plot(gens, [r["best"] for r in rows], color=color, marker="o", label=f"{name}: best")
        ax.plot(gens, [r["mean"] for r in rows], color=color, ls="--", marker=".", label=f"{name}: mean")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("generation")
    ax.set_ylabel("fitness")
    return _save(fig, ax, path, title or "fitness per generation", legend_size=8)


def plot_fidelity(rows: Sequence[dict[str, Any]], path: str | Path, rho: float | None = None) -> Path:
    """Short- vs full-budget fitness of each robot, one colour per PPO seed (``t2r bench fidelity``)."""
    path = Path(path)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for seed in sorted({r["seed"] for r in rows}):
        mine = [r for r in rows if r["seed"] == seed]
        ax.scatter([r["short_fitness"] for r in mine], [r["full_fitness"] for r in mine], s=22, alpha=0.7,
                   label=f"seed {seed}")
    ax.set_xlabel("fitness at the short budget")
    ax.set_ylabel("fitness at the full budget")
    title = "short vs full budget" + (f" (Spearman ρ {rho:.2f})" if rho is not None else "")
    return _save(fig, ax, path, title, legend_size=8)
