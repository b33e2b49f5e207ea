"""The typed state of a PPO training run: what a checkpoint saves besides the networks.

:class:`TrainState` holds the counters (frames, iterations, wall time), the actor's current lr,
the learning curve and evaluation rows, the keep-best record (:class:`BestPolicy`), the patience
counter, the per-env partial episode returns, the RNG states and — after a finished run — the
final evaluation that a continuation to a larger budget replays (:class:`FinalEval`).

:meth:`TrainState.to_dict` flattens it into the checkpoint's top-level entries (the layout that
older checkpoints have, so they still load) and :meth:`TrainState.from_dict` reads them back;
both hold only tensors, numbers, strings, lists and dicts (``torch.load(weights_only=True)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import torch

from t2r.rl.checkpoint import rng_state


@dataclass
class BestPolicy:
    """The best evaluated policy so far (``ppo.keep_best``): its score, evaluation row and actor weights."""

    score: float
    row: dict[str, Any]
    actor: dict[str, torch.Tensor]


@dataclass
class FinalEval:
    """The evaluation a finished run made at its last frame, and the RNG states right after it.

    A continuation to a larger ``total_frames`` replays it when an evaluation is due at that frame
    (``eval_every``): the longer run would have made the same evaluation there, inside its loop.
    """

    row: dict[str, Any]
    rng: dict[str, Any]


@dataclass
class TrainState:
    """Counters, lr, curve, evaluations, keep-best, patience and RNG states of one training run."""

    lr: float
    running_return: torch.Tensor  # per-env partial episode returns (float64), carried across batches
    frames: int = 0
    iteration: int = 0
    wall_s: float = 0.0
    curve: list[dict[str, Any]] = field(default_factory=list)  # one row per iteration
    evals: list[dict[str, Any]] = field(default_factory=list)  # {"frames", "wall_s", **metrics}
    best: BestPolicy | None = None
    since_best: int = 0  # evaluations since the best one (the patience counter)
    stopped_early: bool = False  # ppo.patience evaluations in a row found no better policy
    rng: dict[str, Any] | None = None  # torch/numpy/python RNG states (captured by :meth:`capture_rng`)
    final_eval: FinalEval | None = None

    @classmethod
    def fresh(cls, lr: float, n_envs: int) -> TrainState:
        """The state before the first iteration."""
        return cls(lr=float(lr), running_return=torch.zeros(n_envs, dtype=torch.float64))

    def capture_rng(self) -> None:
        """Record the process's RNG states now (where a resumed run must pick them up)."""
        self.rng = rng_state()

    def copy(self) -> TrainState:
        """A copy whose lists, dicts and tensors later iterations or evaluations do not change."""
        return replace(self, curve=[dict(r) for r in self.curve], evals=list(self.evals),
                       running_return=self.running_return.clone())

    def to_dict(self) -> dict[str, Any]:
        """The checkpoint's training-state entries (flat; keys as in checkpoint format 1)."""
        out: dict[str, Any] = {
            "frames": int(self.frames), "iteration": int(self.iteration), "lr": float(self.lr),
            "wall_s": float(self.wall_s), "curve": self.curve, "evals": self.evals,
            "since_best": int(self.since_best), "stopped_early": bool(self.stopped_early),
            "running_return": self.running_return.clone(), "rng": self.rng,
        }
        if self.best is not None:
            out.update(best_score=self.best.score, best_row=self.best.row, best_actor=self.best.actor)
        if self.final_eval is not None:
            out["final_eval"] = {"row": self.final_eval.row, "rng": self.final_eval.rng}
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainState:
        """Read :meth:`to_dict` output (a loaded checkpoint; entries it lacks take their defaults)."""
        best = None
        if d.get("best_actor") is not None:
            best = BestPolicy(float(d["best_score"]), d["best_row"], d["best_actor"])
        fe = d.get("final_eval")
        return cls(
            lr=float(d["lr"]), running_return=d["running_return"].clone(), frames=int(d.get("frames", 0)),
            iteration=int(d.get("iteration", 0)), wall_s=float(d.get("wall_s", 0.0)), curve=list(d.get("curve", [])),
            evals=list(d.get("evals", [])), best=best, since_best=int(d.get("since_best", 0)),
            stopped_early=bool(d.get("stopped_early", False)), rng=d.get("rng"),
            final_eval=FinalEval(fe["row"], fe["rng"]) if fe is not None else None,
        )
