"""Normalise a repaired mesh: optional orientation, scale to the target volume (paper:
6300 cm³), and move the uniform-density centre of mass to the origin. Lengths are metres.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import trimesh

from t2r.config import GeometryConfig
from t2r.errors import PipelineError


@dataclass
class NormaliseReport:
    """Scale and translation applied (new = scale · R · old + translation)."""

    scale: float
    translation: list[float]
    rotation: list[list[float]]
    volume_cm3: float
    ground_z_m: float
    extents_m: list[float]

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def orient(mesh: trimesh.Trimesh, orient_cfg=None) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Orient z-up / x-forward / legs along ±y with :func:`t2r.text2mesh.orient.normalise_orientation`;
    returns ``(mesh, R)``.

    A mesh already in that frame (R the identity, e.g. a ``t2r mesh`` candidate) comes back unchanged:
    :func:`normalise_mesh` places it, so ``t2r robot CANDIDATE`` builds the robot the pipeline builds.
    """
    from t2r.config import ScreeningConfig
    from t2r.text2mesh.orient import normalise_orientation

    out, rot = normalise_orientation(mesh, orient_cfg or ScreeningConfig())
    rot = np.asarray(rot, dtype=float)[:3, :3]
    return (mesh, rot) if np.array_equal(rot, np.eye(3)) else (out, rot)


def normalise_mesh(
    mesh: trimesh.Trimesh, cfg: GeometryConfig, *, rotation: np.ndarray | None = None
) -> tuple[trimesh.Trimesh, NormaliseReport]:
    """Scale ``mesh`` to ``cfg.target_volume_cm3`` and put its centre of mass at the origin."""
    vol = float(mesh.volume)
    if not np.isfinite(vol) or vol <= 0:
        raise PipelineError("normalise: the mesh has no positive volume; run repair first")
    target_m3 = cfg.target_volume_cm3 * 1e-6
    scale = (target_m3 / vol) ** (1.0 / 3.0)
    out = mesh.copy()
    out.apply_scale(scale)
    com = np.asarray(out.center_mass, dtype=float)
    out.apply_translation(-com)
    rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    return out, NormaliseReport(
        scale=float(scale),
        translation=(-com).tolist(),
        rotation=rot.tolist(),
        volume_cm3=float(out.volume * 1e6),
        ground_z_m=float(out.bounds[0, 2]),
        extents_m=out.extents.tolist(),
    )
