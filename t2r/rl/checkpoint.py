"""Training checkpoints and policy files.

Two kinds of file, both plain ``torch.save`` dicts of tensors, numbers, strings and lists, so
both load with ``torch.load(path, weights_only=True)``:

- a **policy file** (:func:`save_policy`): actor state dict (the observation normaliser's
  mean/var/count are buffers inside it) + the network config needed to rebuild it;
- a **training checkpoint** (:func:`save_checkpoint`): actor and critic state, optimizer state,
  the train state (:class:`t2r.rl.state.TrainState`, flattened: lr, counters, learning curve,
  evaluations, keep-best, patience, torch/numpy/python RNG states and, after a finished run, its
  final evaluation), the network meta, the seed, the PPO config it was trained with (a resume
  checks it) and, when the env supports the snapshot protocol, the env's state — enough for
  resume to reproduce the uninterrupted run, and for a finished run to continue to a larger budget.

Writes go to a temporary sibling and are renamed into place.
"""

from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from t2r.errors import InputError

CHECKPOINT_NAME = "checkpoint.pt"
POLICY_NAME = "policy.pt"
FORMAT_VERSION = 1


def _atomic_save(obj: Any, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    torch.save(obj, tmp)
    os.replace(tmp, path)
    return path


def rng_state() -> dict[str, Any]:
    """Torch, numpy and python RNG states as weights_only-loadable objects."""
    np_state = np.random.get_state()
    py_state = random.getstate()
    return {
        "torch": torch.get_rng_state(),
        "numpy": {
            "name": np_state[0],
            "keys": torch.from_numpy(np_state[1].astype(np.int64)),
            "pos": int(np_state[2]),
            "has_gauss": int(np_state[3]),
            "cached_gaussian": float(np_state[4]),
        },
        "python": [py_state[0], list(py_state[1]), py_state[2]],
    }


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore what :func:`rng_state` captured."""
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    keys = n["keys"].numpy().astype(np.uint32)
    np.random.set_state((n["name"], keys, n["pos"], n["has_gauss"], n["cached_gaussian"]))
    p = state["python"]
    random.setstate((p[0], tuple(p[1]), p[2]))


def save_checkpoint(path: str | Path, state: dict[str, Any]) -> Path:
    """Write a training checkpoint dict (see the module docstring) atomically."""
    return _atomic_save({"format": FORMAT_VERSION, "kind": "t2r-ppo-checkpoint", **state}, Path(path))


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a training checkpoint (``weights_only=True``); a folder means ``folder/checkpoint.pt``."""
    path = Path(path)
    if path.is_dir():
        path = path / CHECKPOINT_NAME
    state = _load(path)
    if state.get("kind") != "t2r-ppo-checkpoint":
        raise InputError(f"{path}: not a t2r PPO training checkpoint (kind={state.get('kind')!r})")
    return state


def save_policy(path: str | Path, actor_state: dict[str, torch.Tensor], meta: dict[str, Any]) -> Path:
    """Write a policy file: ``{"actor": state_dict, "meta": {...}}`` (normaliser buffers included)."""
    obj = {"format": FORMAT_VERSION, "kind": "t2r-ppo-policy", "actor": dict(actor_state), "meta": meta}
    return _atomic_save(obj, Path(path))


def load_policy(path: str | Path) -> dict[str, Any]:
    """Read a policy file written by :func:`save_policy` (``weights_only=True``)."""
    state = _load(Path(path))
    if state.get("kind") != "t2r-ppo-policy":
        raise InputError(f"{path}: not a t2r policy file (kind={state.get('kind')!r})")
    return state


def _load(path: Path) -> dict[str, Any]:
    if not path.is_file():
        raise InputError(f"{path}: checkpoint not found; pass the file (or folder) written by `t2r train`")
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as exc:  # corrupt or foreign file
        why = f"{type(exc).__name__}: {exc}"
        raise InputError(f"{path}: cannot read checkpoint ({why}); re-run training") from None
    if not isinstance(state, dict):
        raise InputError(f"{path}: not a t2r checkpoint (top level is {type(state).__name__})")
    return state
