"""Gait export: a trained policy played in simulation → a joint-position trajectory for bus servos.

:func:`export_gait` plays the policy (:func:`t2r.rl.export_onnx.play_policy`) at a fixed command
and keeps, every 20 ms control step (50 Hz), the servo set-point of each joint: the policy's
target clipped to the joint range and rate-limited to the servo speed, in radians and in servo
units. The :class:`GaitTrajectory` file is CSV or JSON by suffix and loads back exactly.

**Servo units** (Hiwonder / LewanSoul bus servos such as the HTD-45H: 0–1000 over 240°, 0.24° a
unit, 500 = centre)::

    units = round(500 + direction · (q − zero_rad) · 1000 / 240° )      (≈ 238.73 units/rad)

clipped to 0–1000, with ``direction`` ±1 and ``zero_rad`` per joint (defaults +1 and 0: the
servo horn is fitted at 500 with the joint at the URDF's zero pose). The joint range ±1.2 rad is
500 ± 286 units.

**Joint → servo ID**: the joints in the robot's actuator order (the URDF's joint order, which the
simulation uses) are IDs 1, 2, … N — the default leaves servo ID 0 unused and 254 is the
broadcast. Each servo is renumbered once before assembly (``ServoBus.set_id``).

CSV layout: one ``# {json}`` comment line with the metadata (format, rate, joints, servo IDs, the
mapping, limits, command, source), then a header ``frame,t_s,<joint>_rad…,id<k>_pos…`` and one row
per frame.
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from t2r.errors import InputError
from t2r.util.atomic import write_text_atomic
from t2r.fabrication.servo_bus import POS_CENTRE, POS_MAX, POS_MIN, RANGE_DEG

FORMAT = "t2r-gait-v1"
UNITS_PER_RAD = (POS_MAX - POS_MIN) / math.radians(RANGE_DEG)


@dataclass
class ServoMap:
    """Radians ↔ servo units per joint: ``units = 500 + direction·(q − zero_rad)·UNITS_PER_RAD``."""

    direction: list[int]
    zero_rad: list[float]

    @classmethod
    def default(cls, n: int) -> ServoMap:
        return cls([1] * n, [0.0] * n)

    def to_units(self, q: np.ndarray) -> np.ndarray:
        """Radians (…, J) → integer servo positions, clipped to 0–1000."""
        d, z = np.asarray(self.direction, dtype=float), np.asarray(self.zero_rad, dtype=float)
        u = np.rint(POS_CENTRE + d * (np.asarray(q, dtype=float) - z) * UNITS_PER_RAD)
        return np.clip(u, POS_MIN, POS_MAX).astype(np.int64)

    def to_rad(self, units: np.ndarray) -> np.ndarray:
        """Servo positions (…, J) → radians."""
        d, z = np.asarray(self.direction, dtype=float), np.asarray(self.zero_rad, dtype=float)
        return z + (np.asarray(units, dtype=float) - POS_CENTRE) / (d * UNITS_PER_RAD)


@dataclass
class GaitTrajectory:
    """Joint-position targets at ``rate_hz`` (T frames × J joints) with their servo mapping."""

    rate_hz: float
    joint_names: list[str]
    positions_rad: np.ndarray  # (T, J)
    servo_ids: list[int]
    limits_rad: list[tuple[float, float]]  # per joint (low, high)
    servo_map: ServoMap
    meta: dict[str, Any] = field(default_factory=dict)  # command, policy, robot, fell, …

    def __post_init__(self) -> None:
        self.positions_rad = np.asarray(self.positions_rad, dtype=float)
        j = len(self.joint_names)
        if self.positions_rad.ndim != 2 or self.positions_rad.shape[1] != j:
            raise InputError(f"gait trajectory: positions of shape {self.positions_rad.shape} for {j} joints")
        if len(self.servo_ids) != j or len(set(self.servo_ids)) != j or len(self.limits_rad) != j:
            raise InputError(f"gait trajectory: need {j} distinct servo IDs and {j} joint limits")
        if len(self.servo_map.direction) != j or len(self.servo_map.zero_rad) != j:
            raise InputError(f"gait trajectory: servo map must have {j} entries")
        if any(d not in (1, -1) for d in self.servo_map.direction):
            raise InputError("gait trajectory: servo directions must be +1 or -1")
        if not self.rate_hz > 0:
            raise InputError(f"gait trajectory: rate {self.rate_hz} Hz must be > 0")

    @property
    def frames(self) -> int:
        return int(self.positions_rad.shape[0])

    def units(self) -> np.ndarray:
        """(T, J) servo positions."""
        return self.servo_map.to_units(self.positions_rad)

    def limits_units(self) -> list[tuple[int, int]]:
        """Joint limits in servo units (low < high whatever the direction)."""
        lo = self.servo_map.to_units(np.array([a for a, _ in self.limits_rad]))
        hi = self.servo_map.to_units(np.array([b for _, b in self.limits_rad]))
        return [(int(min(a, b)), int(max(a, b))) for a, b in zip(lo, hi)]

    def header(self) -> dict[str, Any]:
        return {
            "format": FORMAT, "rate_hz": self.rate_hz, "frames": self.frames, "joints": list(self.joint_names),
            "servo_ids": [int(i) for i in self.servo_ids],
            "limits_rad": [[float(a), float(b)] for a, b in self.limits_rad],
            "servo_map": {"units_per_rad": UNITS_PER_RAD, "centre": POS_CENTRE, "range_deg": RANGE_DEG,
                          "direction": [int(d) for d in self.servo_map.direction],
                          "zero_rad": [float(z) for z in self.servo_map.zero_rad]},
            "meta": self.meta,
        }

    # ------------------------------------------------------------------ io
    def save(self, path: str | Path) -> Path:
        """Write CSV (``.csv``) or JSON (``.json``) atomically; returns the path."""
        path = Path(path)
        kind = path.suffix.lower()
        if kind == ".json":
            text = json.dumps({**self.header(), "positions_rad": self.positions_rad.tolist(),
                               "positions_units": self.units().tolist()}, indent=1)
        elif kind == ".csv":
            buf = io.StringIO()
            buf.write("# " + json.dumps(self.header()) + "\n")
            w = csv.writer(buf, lineterminator="\n")
            w.writerow(["frame", "t_s", *[f"{n}_rad" for n in self.joint_names], *[f"id{i}_pos" for i in self.servo_ids]])
            units = self.units()
            for k, (q, u) in enumerate(zip(self.positions_rad, units)):
                w.writerow([k, f"{k / self.rate_hz:.4f}", *[repr(float(v)) for v in q], *[int(v) for v in u]])
            text = buf.getvalue()
        else:
            raise InputError(f"--out {path}: give a .csv or .json file name")
        return write_text_atomic(path, text)

    @classmethod
    def load(cls, path: str | Path) -> GaitTrajectory:
        """Read a file written by :meth:`save` (CSV or JSON by suffix); :class:`InputError` otherwise."""
        path = Path(path)
        if not path.is_file():
            raise InputError(f"{path}: trajectory not found; write one with `t2r gait POLICY --out FILE`")
        try:
            text = path.read_text()
            if path.suffix.lower() == ".json":
                data = json.loads(text)
                positions = np.asarray(data["positions_rad"], dtype=float).reshape(-1, len(data["joints"]))
            else:
                first, _, body = text.partition("\n")
                if not first.startswith("# "):
                    raise ValueError("no '# {json}' metadata line")
                data = json.loads(first[2:])
                rows = list(csv.reader(io.StringIO(body)))
                j = len(data["joints"])
                if rows[0][2 : 2 + j] != [f"{n}_rad" for n in data["joints"]]:
                    raise ValueError("column header does not match the joints")
                positions = np.array([[float(v) for v in r[2 : 2 + j]] for r in rows[1:] if r], dtype=float)
                positions = positions.reshape(-1, j)
            if data.get("format") != FORMAT:
                raise ValueError(f"format {data.get('format')!r}, expected {FORMAT}")
            sm = data["servo_map"]
            return cls(float(data["rate_hz"]), list(data["joints"]), positions, [int(i) for i in data["servo_ids"]],
                       [(float(a), float(b)) for a, b in data["limits_rad"]],
                       ServoMap([int(d) for d in sm["direction"]], [float(z) for z in sm["zero_rad"]]),
                       dict(data.get("meta") or {}))
        except InputError:
            raise
        except (OSError, ValueError, KeyError, IndexError, TypeError) as exc:
            raise InputError(f"{path}: not a t2r gait trajectory ({type(exc).__name__}: {exc})") from None


def export_gait(policy: str | Path, out: str | Path, *, command: Any = (0.1, 0.0, 0.0), seconds: float = 10.0,
                robot: str | Path | None = None, first_id: int = 1, seed: int = 0, cfg=None) -> dict[str, Any]:
    """Play ``policy`` at ``command`` for ``seconds`` and write the servo trajectory to ``out`` (CSV/JSON).

    Stops early when the robot falls (``fell`` in the summary). Returns the summary: ``frames``,
    ``joints``, ``out``, ``rate_hz``, ``servo_ids`` (joint → ID), ``seconds``, ``fell``.
    """
    from t2r.fabrication.servo_ids import servo_ids_by_name
    from t2r.rl.export_onnx import load_trained, parse_command, play_policy

    out = Path(out)
    if out.suffix.lower() not in (".csv", ".json"):
        raise InputError(f"--out {out}: give a .csv or .json file name")
    if not seconds > 0:
        raise InputError(f"--seconds {seconds}: must be > 0")
    cmd = parse_command(command)
    tp = load_trained(policy, robot, cfg)
    if tp.sim.episode_s < seconds:  # a longer episode than training's: only the time limit changes
        tp.sim = tp.sim.model_copy(update={"episode_s": float(seconds) + 1.0})
    dt = tp.sim.dt * tp.sim.decimation
    steps = max(1, int(round(seconds / dt)))
    rec = play_policy(tp, cmd, steps, seed=seed)
    j = len(rec.joint_names)
    lim = float(tp.sim.joint_range)
    traj = GaitTrajectory(
        rate_hz=1.0 / rec.dt, joint_names=list(rec.joint_names), positions_rad=rec.setpoints,
        servo_ids=servo_ids_by_name(list(rec.joint_names), tp.urdf, first_id), limits_rad=[(-lim, lim)] * j, servo_map=ServoMap.default(j),
        meta={"command": [float(v) for v in cmd], "policy": str(tp.path.resolve()), "robot": str(tp.urdf),
              "fell": rec.fell, "servo_velocity_rad_s": float(tp.sim.velocity),
              "what": "servo set-points of the simulated servos (policy target, joint-range clip, speed limit)"},
    )
    traj.save(out)
    return {
        "out": str(out.resolve()),
        "frames": traj.frames,
        "joints": list(rec.joint_names),
        "servo_ids": {n: i for n, i in zip(rec.joint_names, traj.servo_ids)},
        "rate_hz": traj.rate_hz,
        "seconds": round(traj.frames / traj.rate_hz, 3),
        "command": [float(v) for v in cmd],
        "fell": rec.fell,
        "units_range": [int(traj.units().min()), int(traj.units().max())],
    }
