"""Augmentation: leg length steps (paper: +0.5 cm per step, steps 0–9) × joint axis (x, y, z
of the joint frames) = 30 variants per design, sharing meshes across the three axis choices.

A length step stretches each lower limb along its own axis (knee origin → foot): only the
middle of the shaft is stretched (a piecewise-linear map), so the knee end (servo horn) and
the foot keep their shape and the foot moves by exactly ``step × leg_length_step_m``. Collision
hulls are mapped with the same function and re-hulled, so CoACD runs once per design.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import trimesh

from t2r.config import GeometryConfig
from t2r.geometry.mass import with_printed
from t2r.geometry.urdf import LinkData, RobotModel

AXES = ("x", "y", "z")


def limb_direction(mesh: trimesh.Trimesh, origin: np.ndarray) -> np.ndarray:
    """Unit vector from ``origin`` to the limb's tip (mean of the lowest 5 mm of vertices)."""
    v = np.asarray(mesh.vertices)
    tip = v[v[:, 2] <= v[:, 2].min() + 0.005].mean(axis=0)
    d = tip - np.asarray(origin)
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([0.0, 0.0, -1.0])


def stretch_points(
    points: np.ndarray, origin: np.ndarray, direction: np.ndarray, length: float, delta: float
) -> np.ndarray:
    """Move points by ``delta`` along ``direction`` with a ramp over the middle half of ``length``."""
    p = np.asarray(points, dtype=float)
    t = (p - origin) @ direction
    a, b = 0.25 * length, 0.75 * length
    w = np.clip((t - a) / max(b - a, 1e-9), 0.0, 1.0)
    return p + np.outer(w * delta, direction)


def stretch_limb(link: LinkData, delta: float, cfg: GeometryConfig) -> LinkData:
    """A copy of ``link`` lengthened by ``delta`` metres along its axis; mass recomputed."""
    if delta == 0:
        return link
    d = limb_direction(link.visual, link.origin)
    length = float(np.max((np.asarray(link.visual.vertices) - link.origin) @ d))
    vis = link.visual.copy()
    vis.vertices = stretch_points(vis.vertices, link.origin, d, length, delta)
    hulls = [trimesh.convex.convex_hull(stretch_points(h.vertices, link.origin, d, length, delta)) for h in link.hulls]
    mass = with_printed(link.mass, vis, cfg)  # same hardware (at the joint), longer print
    return replace(link, visual=vis, hulls=hulls, mass=mass)


def length_variant(model: RobotModel, step: int, cfg: GeometryConfig) -> RobotModel:
    """``model`` with every lower limb ``step × cfg.leg_length_step_m`` longer."""
    delta = step * cfg.leg_length_step_m
    links = {n: (stretch_limb(l, delta, cfg) if n.endswith("_lower") else l) for n, l in model.links.items()}
    return RobotModel(name=model.name, links=links, joints=model.joints)


def variant_plan(n: int, steps: int = 10) -> list[tuple[int, str]]:
    """The first ``n`` (length step, axis) pairs, step-major: (0,x) (0,y) (0,z) (1,x) …"""
    plan = [(s, a) for s in range(steps) for a in AXES]
    return plan[:n]
