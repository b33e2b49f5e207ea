"""A command-conditioned periodic gait prior (a trajectory generator) for residual policies.

A :class:`GaitPattern` is an open-loop joint oscillation about the default pose,
``offset_j(φ) = bias_j + amp_j · sin(2π(φ + phase_j))`` with φ the gait-clock phase in cycles,
that moves the robot along one *direction* (``x+``, ``x-``, ``y+``, ``y-``, ``yaw+``, ``yaw-``)
at a measured ``speed`` (m/s or rad/s). A :class:`GaitPrior` holds one pattern per direction
at a shared clock frequency and blends them by the command:

    prior(φ, cmd) = Σ_d  w_d(cmd) · offset_d(φ),   w_d = clip((cmd · e_d) / (full_at · speed_d), 0, 1)

with the linear directions' weights scaled to Σ ≤ 1 and the yaw weights added on top
(:meth:`GaitPrior.weights`): a zero command gives the default pose (stand), vx ≥ speed_x+
plays the ``x+`` pattern in full, a diagonal command mixes two gaits at half amplitude each,
and a turning command adds a little of a turning gait to the walking one. With ``sim.gait_prior.enabled`` the
env adds the prior to the policy's joint targets (``target = default + prior + scale·a``),
and PPO learns the residual: balance, speed tracking, the rest of the turning. This is the
trajectory-generator idea of PMTG (Iscen et al. 2018) and of Lee et al. 2020 — the policy
starts from a gait the servo can play instead of exploring one out of 50 Hz white noise,
which the soft servo filters away. Patterns come from :mod:`t2r.sim.gait_search`.

With ``blend: library`` the prior instead holds a library of measured gaits (:class:`GaitEntry`,
made by :mod:`t2r.sim.gait_library` from the patterns) and each command plays the one whose
measured velocity is expected to be nearest to it. That map is piecewise constant and irregular
(neighbouring commands pick unrelated gaits), which a network cloned from it cannot fit. With a
``lattice`` (three command axes) the library is only consulted at the lattice's nodes and a
command plays the trilinear blend of its eight surrounding nodes' gaits in phasor space — a
teacher continuous in the command (:meth:`GaitPrior.lattice_offsets`).
"""

from __future__ import annotations

import itertools
import json
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from t2r.errors import InputError

#: direction name → unit command vector (vx, vy, yaw)
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "x+": (1.0, 0.0, 0.0),
    "x-": (-1.0, 0.0, 0.0),
    "y+": (0.0, 1.0, 0.0),
    "y-": (0.0, -1.0, 0.0),
    "yaw+": (0.0, 0.0, 1.0),
    "yaw-": (0.0, 0.0, -1.0),
}


@dataclass(frozen=True)
class GaitPattern:
    """One open-loop joint oscillation (rad, cycles) and the speed it reached along its direction."""

    amp: np.ndarray  # (nu,) rad
    phase: np.ndarray  # (nu,) cycles
    bias: np.ndarray  # (nu,) rad, relative to the default pose
    speed: float  # m/s (linear directions) or rad/s (yaw) measured by the search

    def offsets(self, phase: np.ndarray) -> np.ndarray:
        """Joint offsets (N, nu) at clock phases ``phase`` (N,) in cycles."""
        ph = np.asarray(phase, dtype=np.float64)[:, None]
        return self.bias[None, :] + self.amp[None, :] * np.sin(2.0 * np.pi * (ph + self.phase[None, :]))

    def to_dict(self) -> dict:
        return {"amp": self.amp.tolist(), "phase": self.phase.tolist(), "bias": self.bias.tolist(),
                "speed": float(self.speed)}

    @classmethod
    def from_dict(cls, d: dict) -> GaitPattern:
        """Read :meth:`to_dict`'s output; keys it does not write (those of older files) are ignored."""
        return cls(np.asarray(d["amp"], float), np.asarray(d["phase"], float), np.asarray(d["bias"], float),
                   float(d["speed"]))


def phasor_sum(patterns: list[GaitPattern], weights: list[float], factors: np.ndarray | None = None) -> GaitPattern:
    """The one pattern equal to Σ_k w_k · pattern_k (same clock: sines of one frequency add to one sine per
    joint), each pattern's oscillation scaled per joint by ``factors`` (nu,) when given; its speed is 0."""
    z = np.zeros(patterns[0].amp.size, dtype=complex)
    bias = np.zeros(patterns[0].amp.size)
    for pat, w in zip(patterns, weights):
        amp = pat.amp * (1.0 if factors is None else factors)
        z += w * amp * np.exp(2j * np.pi * pat.phase)
        bias += w * pat.bias
    return GaitPattern(np.abs(z), np.angle(z) / (2.0 * np.pi), bias, 0.0)


@dataclass(frozen=True)
class GaitEntry:
    """One open-loop gait of a prior's library and the mean velocity it was measured to reach."""

    pattern: GaitPattern
    velocity: np.ndarray  # (3,) vx, vy m/s in the heading frame, yaw rate rad/s
    label: str = ""  # how it was made, e.g. "x+ 0.5" or "x+ 1 + yaw- 0.5 u+0.4"
    spread: float = 0.0  # rms distance (m/s, yaw × lever) of one measured episode's velocity from ``velocity``

    def to_dict(self) -> dict:
        return {**self.pattern.to_dict(), "velocity": np.asarray(self.velocity, float).tolist(), "label": self.label,
                "spread": float(self.spread)}

    @classmethod
    def from_dict(cls, d: dict) -> GaitEntry:
        return cls(GaitPattern.from_dict(d), np.asarray(d["velocity"], float), str(d.get("label", "")),
                   float(d.get("spread", 0.0)))


@dataclass(frozen=True)
class GaitPrior:
    """Patterns per direction at one clock frequency, blended by the command (see module doc)."""

    freq_hz: float
    patterns: dict[str, GaitPattern]
    min_speed: float = 0.02  # patterns slower than this are too weak to use and get weight 0
    full_at: float = 1.0  # a pattern plays at full amplitude from this fraction of its speed up
    blend: str = "sum"  # "sum" (module doc), "dominant" (only the largest weight plays) or "library" (below)
    meta: dict = field(default_factory=dict)
    #: steering (:mod:`t2r.sim.steering`): joint sides (+1 left, −1 right, 0 on the midplane) and the
    #: stride differential per rad/s of yaw command (0 = no steering), capped at ± ``steer_max``
    sides: np.ndarray | None = None
    steer_gain: float = 0.0
    steer_max: float = 0.5
    #: ``blend: library``: measured gaits (:mod:`t2r.sim.gait_library`); each command plays the entry of least
    #: expected error (:meth:`library_index`; yaw weighed by ``lever_m``) or stands
    library: tuple[GaitEntry, ...] = ()
    lever_m: float = 0.25
    #: ``blend: library`` with a lattice: increasing node values of the vx, vy (m/s) and yaw-rate (rad/s) axes;
    #: each node plays the entry :meth:`library_index` picks for it, commands in between blend their nodes
    lattice: tuple[tuple[float, ...], ...] | None = None

    def __post_init__(self) -> None:
        unknown = set(self.patterns) - set(DIRECTIONS)
        if unknown:
            raise InputError(f"gait prior: unknown direction(s) {sorted(unknown)}; use {list(DIRECTIONS)}")
        if self.blend not in ("sum", "dominant", "library"):
            raise InputError(f"gait prior: blend {self.blend!r}; use 'sum', 'dominant' or 'library'")
        if self.blend == "library" and not self.library:
            raise InputError("gait prior: blend 'library' without a measured library (t2r.sim.gait_library)")
        sizes = {p.amp.size for p in self.patterns.values()}
        if len(sizes) > 1:
            raise InputError(f"gait prior: patterns disagree on the joint count {sorted(sizes)}")
        if self.lattice is not None:
            if self.blend != "library" or len(self.lattice) != 3:
                raise InputError("gait prior: a lattice needs blend 'library' and three axes (vx, vy, yaw)")
            for axis in self.lattice:
                if len(axis) < 2 or np.any(np.diff(axis) <= 0):
                    raise InputError(f"gait prior: lattice axis {list(axis)} must have ≥ 2 increasing values")
        if self.sides is not None and sizes and np.asarray(self.sides).size not in sizes:
            raise InputError(f"gait prior: {np.asarray(self.sides).size} joint sides for {sizes.pop()} joints")

    @property
    def n_joints(self) -> int:
        return next(iter(self.patterns.values())).amp.size if self.patterns else 0

    def reach_xy(self) -> list[list[float]]:
        """Velocities (vx, vy) m/s the linear patterns were measured to reach (for the grid's error floor)."""
        return [[p.speed * DIRECTIONS[d][0], p.speed * DIRECTIONS[d][1]]
                for d, p in self.patterns.items() if DIRECTIONS[d][2] == 0.0]

    def weights(self, commands: np.ndarray) -> np.ndarray:
        """Blend weights (N, D) in [0, 1] for commands (N, 3), D = len(patterns) in dict order.

        A pattern plays in full from ``full_at`` × its speed up (below, its amplitude scales
        down linearly). The linear directions share one full pattern (their weights are scaled
        to Σ ≤ 1: superposed full gaits ask for joint motions no gait was tested with, and
        fall); the yaw patterns add on top, so a small turning command leaves the gait intact.
        """
        cmd = np.asarray(commands, dtype=np.float64)[:, :3]
        w = np.zeros((cmd.shape[0], len(self.patterns)))
        linear = np.zeros(len(self.patterns), dtype=bool)
        for k, (name, pat) in enumerate(self.patterns.items()):
            linear[k] = DIRECTIONS[name][2] == 0.0
            if pat.speed < self.min_speed:
                continue
            along = cmd @ np.asarray(DIRECTIONS[name])
            w[:, k] = np.clip(along / (self.full_at * pat.speed), 0.0, 1.0)
        if self.blend == "dominant":  # play only the best-matching tested gait (or stand)
            keep = np.zeros_like(w, dtype=bool)
            keep[np.arange(w.shape[0]), np.argmax(w, axis=1)] = True
            return np.where(keep, w, 0.0)
        total = w[:, linear].sum(axis=1, keepdims=True)
        w[:, linear] /= np.maximum(total, 1.0)
        return w

    def steering(self, commands: np.ndarray) -> np.ndarray | None:
        """Per-joint amplitude factors (N, nu) of the linear gaits for commands (N, 3), or None without steering.

        The yaw command asks for a stride differential ``u = clip(steer_gain · yaw, ±steer_max)``:
        joints on the left play their amplitude × (1 + u), on the right × (1 − u).
        """
        if not self.steer_gain or self.sides is None:
            return None
        yaw = np.asarray(commands, dtype=np.float64)[:, 2]
        u = np.clip(self.steer_gain * yaw, -self.steer_max, self.steer_max)
        return 1.0 + u[:, None] * np.asarray(self.sides, dtype=np.float64)[None, :]

    @cached_property
    def _library_table(self) -> dict[str, np.ndarray]:
        """The library's entries stacked once (the env asks every control step), the stand as the last row:
        velocities as (vx, vy, lever·yaw), spreads, and the patterns' amp/phase/bias."""
        rows = [(e.velocity, e.spread, e.pattern) for e in self.library]
        none = np.zeros(self.n_joints)
        return {"vel": np.stack([r[0] for r in rows] + [np.zeros(3)]) * np.array([1.0, 1.0, self.lever_m]),
                "spread": np.array([r[1] for r in rows] + [0.0]),
                **{k: np.stack([getattr(r[2], k) for r in rows] + [none]) for k in ("amp", "phase", "bias")}}

    def library_index(self, commands: np.ndarray) -> np.ndarray:
        """Index (N,) of the library entry of least expected error for each command (N, 3), or −1 where
        standing still is better: the error √(‖mean velocity − command‖² + spread²), velocities as
        (vx, vy, lever·yaw) — an entry whose episodes disagree is trusted less than its mean says."""
        t = self._library_table
        cmd = np.asarray(commands, dtype=np.float64)[:, :3] * np.array([1.0, 1.0, self.lever_m])
        err = np.sum((cmd[:, None, :] - t["vel"][None, :, :]) ** 2, axis=2) + t["spread"][None, :] ** 2
        best = np.argmin(err, axis=1)
        return np.where(best == len(self.library), -1, best)

    @cached_property
    def _lattice_nodes(self) -> tuple[np.ndarray, np.ndarray]:
        """Per lattice node (nx, ny, nyaw, nu): the chosen entry's complex amplitude amp·e^{2πi·phase} and bias."""
        axes = [np.asarray(a, np.float64) for a in self.lattice]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
        t, idx = self._library_table, self.library_index(nodes.reshape(-1, 3))
        z = t["amp"][idx] * np.exp(2j * np.pi * t["phase"][idx])
        shape = nodes.shape[:-1] + (self.n_joints,)
        return z.reshape(shape), t["bias"][idx].reshape(shape)

    def lattice_offsets(self, phase: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """Joint offsets (N, nu) of the lattice: the trilinear blend, in phasor space, of the gaits of the eight
        nodes around each command (commands outside the lattice are clamped to it). Sines of one clock blend
        into one sine, so the result is again one pattern per command, continuous in the command."""
        z, bias = self._lattice_nodes
        cmd = np.asarray(commands, dtype=np.float64)[:, :3]
        lo, frac = [], []
        for k, axis in enumerate(self.lattice):
            ax = np.asarray(axis, np.float64)
            c = np.clip(cmd[:, k], ax[0], ax[-1])
            i = np.clip(np.searchsorted(ax, c, side="right") - 1, 0, ax.size - 2)
            lo.append(i)
            frac.append((c - ax[i]) / (ax[i + 1] - ax[i]))
        zz = np.zeros((cmd.shape[0], self.n_joints), dtype=complex)
        bb = np.zeros((cmd.shape[0], self.n_joints))
        for corner in itertools.product((0, 1), repeat=3):
            w = np.prod([f if c else 1.0 - f for f, c in zip(frac, corner)], axis=0)[:, None]
            at = tuple(i + c for i, c in zip(lo, corner))
            zz += w * z[at]
            bb += w * bias[at]
        return bb + np.imag(zz * np.exp(2j * np.pi * np.asarray(phase, np.float64))[:, None])

    def offsets(self, phase: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """Prior joint offsets (N, nu) for clock phases (N,) in cycles and commands (N, 3), steered when set."""
        if self.lattice is not None:
            return self.lattice_offsets(phase, commands)
        if self.blend == "library":  # the chosen entry's pattern; index −1 is the stand (all zeros)
            t, idx = self._library_table, self.library_index(commands)
            ph = np.asarray(phase, np.float64)[:, None] + t["phase"][idx]
            return t["bias"][idx] + t["amp"][idx] * np.sin(2.0 * np.pi * ph)
        w = self.weights(commands)
        factors = self.steering(commands)
        out = np.zeros((w.shape[0], self.n_joints))
        for k, (name, pat) in enumerate(self.patterns.items()):
            if not w[:, k].any():
                continue
            off = pat.offsets(phase)
            if factors is not None and DIRECTIONS[name][2] == 0.0:  # a walking gait turns by its strides
                off = pat.bias[None, :] + (off - pat.bias[None, :]) * factors
            out += w[:, k : k + 1] * off
        return out

    # ------------------------------------------------------------------ io
    def to_dict(self) -> dict:
        return {"freq_hz": float(self.freq_hz), "min_speed": float(self.min_speed), "full_at": float(self.full_at),
                "blend": self.blend,
                "patterns": {k: p.to_dict() for k, p in self.patterns.items()}, "meta": self.meta,
                "sides": None if self.sides is None else np.asarray(self.sides, float).tolist(),
                "steer_gain": float(self.steer_gain), "steer_max": float(self.steer_max),
                "library": [e.to_dict() for e in self.library], "lever_m": float(self.lever_m),
                "lattice": None if self.lattice is None else [list(map(float, a)) for a in self.lattice]}

    @classmethod
    def from_dict(cls, d: dict, source: str = "gait prior") -> GaitPrior:
        """Read :meth:`to_dict`'s output; keys it does not write (those of older files) are ignored."""
        try:
            sides = d.get("sides")
            return cls(float(d["freq_hz"]), {k: GaitPattern.from_dict(v) for k, v in d["patterns"].items()},
                       float(d.get("min_speed", 0.02)), float(d.get("full_at", 1.0)), str(d.get("blend", "sum")),
                       dict(d.get("meta", {})), None if sides is None else np.asarray(sides, float),
                       float(d.get("steer_gain", 0.0)), float(d.get("steer_max", 0.5)),
                       tuple(GaitEntry.from_dict(e) for e in d.get("library", [])), float(d.get("lever_m", 0.25)),
                       None if d.get("lattice") is None else tuple(tuple(map(float, a)) for a in d["lattice"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{source}: not a gait prior ({exc.__class__.__name__}: {exc})") from None

    def save(self, path: str | Path) -> Path:
        """Write the prior as JSON (atomically) and return the path."""
        from t2r.util.atomic import write_json_atomic

        return write_json_atomic(Path(path), self.to_dict())

    @classmethod
    def load(cls, path: str | Path) -> GaitPrior:
        """Read a prior written by :meth:`save`."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InputError(f"{path}: cannot read the gait prior ({exc})") from None
        return cls.from_dict(data, source=str(path))
