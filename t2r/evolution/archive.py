"""Every evaluation ever made, on disk: one JSON file per (genome, inner-loop config, budget).

The key is ``<genome hash>_<inner hash>`` (``_f<frames>`` appended for a short multi-fidelity
budget). The inner hash covers what changes an evaluation — the ``sim``, ``ppo`` (with the
evolution's frame budget in ``total_frames``) and ``terrain`` sections, what the evaluation plays
(``evolution.evaluation``), the evaluator's identity and whether weights are inherited — and not
the preference: the PPO reward is the same under
every preference (energy and velocity enter through selection), so runs with different
preferences share their evaluations. A record also holds the part ids the genome used; when a
design was rebuilt since, the record is stale and :meth:`Archive.get` misses.

Layout: ``<root>/records/<key>.json`` (written atomically) and ``<root>/work/<key>/`` (the
evaluator's folder: checkpoints, URDF, policy).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Iterator

from t2r.config import Config
from t2r.evolution.evaluation import Evaluation
from t2r.robot.genome import RobotGenome
from t2r.util.atomic import write_json_atomic


def full_frames(cfg: Config) -> int:
    """PPO frames per robot in evolution: ``evolution.inner_frames`` or ``ppo.total_frames``."""
    return int(cfg.evolution.inner_frames or cfg.ppo.total_frames)


def inner_config(cfg: Config, evaluator_id: str) -> dict[str, Any]:
    """What an evaluation depends on besides the genome (the basis of :func:`inner_hash`)."""
    ppo = cfg.ppo.model_dump(mode="json")
    ppo["total_frames"] = full_frames(cfg)
    return {
        "sim": cfg.sim.model_dump(mode="json"),
        "ppo": ppo,
        "terrain": cfg.terrain.model_dump(mode="json"),
        "evaluation": cfg.evolution.evaluation.model_dump(mode="json"),
        "evaluator": evaluator_id,
        "inherit_weights": bool(cfg.evolution.inherit_weights),
    }


def inner_hash(cfg: Config, evaluator_id: str, length: int = 12) -> str:
    """Stable hash of :func:`inner_config`."""
    text = json.dumps(inner_config(cfg, evaluator_id), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:length]


def record_key(genome_hash: str, inner: str, frames: int | None = None) -> str:
    """Archive key of one evaluation; ``frames`` set for a short (multi-fidelity) budget only."""
    return f"{genome_hash}_{inner}" + (f"_f{int(frames)}" if frames is not None else "")


class Archive:
    """A folder of evaluation records (see the module docstring)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def _path(self, key: str) -> Path:
        return self.root / "records" / f"{key}.json"

    def work_dir(self, key: str) -> Path:
        """The evaluator's folder for ``key`` (created)."""
        path = self.root / "work" / key
        path.mkdir(parents=True, exist_ok=True)
        return path

    def get(self, key: str, parts: str | None = None) -> Evaluation | None:
        """The stored evaluation, or None (absent, unreadable, or made from other parts than ``parts``)."""
        rec = self.record(key)
        if rec is None or (parts is not None and rec.get("parts") not in (None, parts)):
            return None
        return Evaluation.from_dict(rec["evaluation"])

    def record(self, key: str) -> dict[str, Any] | None:
        """The raw record of ``key`` (None when absent or unreadable)."""
        try:
            rec = json.loads(self._path(key).read_text())
        except (OSError, ValueError):
            return None
        return rec if isinstance(rec, dict) and isinstance(rec.get("evaluation"), dict) else None

    def put(self, key: str, genome: RobotGenome, ev: Evaluation, *, parts: str | None = None,
            frames: int | None = None) -> Path:
        """Store ``ev`` under ``key`` (atomic replace)."""
        path = self._path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        # NaN/inf stay as JSON's NaN/Infinity extension: a failed evaluation round-trips exactly
        rec = {"key": key, "genome": genome.model_dump(mode="json"), "parts": parts, "frames": frames,
               "evaluation": ev.to_dict()}
        return write_json_atomic(path, rec)

    def keys(self) -> Iterator[str]:
        """Every stored key, sorted."""
        folder = self.root / "records"
        if folder.is_dir():
            yield from sorted(p.stem for p in folder.glob("*.json"))

    def __contains__(self, key: str) -> bool:
        return self.record(key) is not None
