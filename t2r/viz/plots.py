"""Plots people would rather see than read: learning curves."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def plot_learning_curve(
    curve: Sequence[dict[str, Any]], evals: Sequence[dict[str, Any]], path: str | Path, title: str = "",
    kept_frames: int | None = None, select_key: str | None = None, test: dict[str, Any] | None = None,
) -> Path:
    """Reward per step (and episode return) against frames, with evaluation distances if any.

    ``kept_frames`` marks the evaluation whose policy was kept (``ppo.keep_best``) with a star;
    ``select_key`` (the keep_best metric) is drawn on a second axis of the evaluation panel;
    ``test`` (the kept policy's held-out test evaluation) is drawn as a diamond at ``kept_frames``.
    """
    path = Path(path)
    frames = [row["frames"] for row in curve]
    fig, axes = plt.subplots(1, 2 if evals else 1, figsize=(11 if evals else 6, 4), squeeze=False)
    ax = axes[0][0]
    ax.plot(frames, [row["mean_reward"] for row in curve], label="mean reward / step")
    ax.set_xlabel("frames")
    ax.set_ylabel("reward per step")
    ax.grid(alpha=0.3)
    returns = [(row["frames"], row["episode_return"]) for row in curve if row.get("episode_return") == row.get("episode_return") and row.get("episode_return") is not None]
    if returns:
        ax2 = ax.twinx()
        ax2.plot(*zip(*returns), color="tab:orange", alpha=0.6, label="episode return")
        ax2.set_ylabel("episode return")
    ax.set_title(title or "training")
    if evals:
        ax = axes[0][1]
        key = "distance_m" if "distance_m" in evals[0] else next((k for k in ("mean_return",) if k in evals[0]), None)
        if key:
            ax.plot([e["frames"] for e in evals], [e[key] for e in evals], marker="o")
            kept = [e for e in evals if kept_frames is not None and e["frames"] == kept_frames]
            if kept:
                ax.plot([kept[0]["frames"]], [kept[0][key]], marker="*", markersize=16, color="tab:red",
                        linestyle="none", label="kept policy")
                if test is not None and test.get(key) is not None:
                    ax.plot([kept[0]["frames"]], [test[key]], marker="D", markersize=9, color="tab:purple",
                            linestyle="none", label="kept policy, held-out test")
                ax.legend(loc="best")
            ax.set_ylabel(key)
            if select_key and select_key != key and all(e.get(select_key) is not None for e in evals):
                ax3 = ax.twinx()
                ax3.plot([e["frames"] for e in evals], [e[select_key] for e in evals], color="tab:green",
                         marker=".", alpha=0.7)
                ax3.set_ylabel(select_key, color="tab:green")
        ax.set_xlabel("frames")
        ax.set_title("evaluation")
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
