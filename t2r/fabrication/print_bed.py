"""Lay printed parts flat on the print bed, check them against the build volume, split those
that are too large.

All meshes here are in millimetres. A part's print orientation puts one of its largest flat
faces down: the faces of its convex hull are the planes it can rest on, and each is scored by
the part's own surface lying in that plane (the area that sticks to the bed). Among the
``orient_candidates`` best, the first whose footprint fits the bed (after a yaw search) wins,
provided its base is at least ``min_base_fraction`` of the best one; otherwise the part is cut
with planes (manifold3d, watertight pieces) across its longest over-size direction and every
piece is laid out again, up to ``max_split_depth`` rounds. A part that still does not fit is
returned with ``fits_bed`` False and a reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import trimesh

from t2r.config import FabricationConfig
from t2r.geometry import manifold_ops as mo


@dataclass
class Placement:
    """A part (or piece) ready to print: the mesh on the bed and the bed check."""

    mesh: trimesh.Trimesh
    fits_bed: bool
    base_area_mm2: float
    size_mm: tuple[float, float, float]
    reason: str = ""


def bed_limits(cfg: FabricationConfig) -> np.ndarray:
    """Usable build volume (mm): the bed minus the margin on each side; full height."""
    x, y, z = cfg.bed_mm
    return np.array([x - 2 * cfg.bed_margin_mm, y - 2 * cfg.bed_margin_mm, z])


def make_watertight(mesh: trimesh.Trimesh) -> tuple[trimesh.Trimesh, bool]:
    """The mesh as a closed 2-manifold when manifold3d accepts it (decimated visuals can carry
    duplicated edges that trimesh rejects); ``(mesh, False)`` when nothing closes it."""
    if mesh.is_watertight and mesh.is_winding_consistent:
        return mesh, True
    man = mo.to_manifold(mesh)
    if mo.is_valid(man):
        out = mo.to_trimesh(man)
        return trimesh.Trimesh(out.vertices, out.faces), True
    fixed = mesh.copy()
    fixed.merge_vertices()
    trimesh.repair.fill_holes(fixed)
    trimesh.repair.fix_normals(fixed)
    return fixed, bool(fixed.is_watertight)


def flat_bases(mesh: trimesh.Trimesh, n: int, tol_mm: float = 0.3) -> list[tuple[np.ndarray, float]]:
    """Up to ``n`` resting directions (outward unit normals of hull planes) with the area of the
    part's own faces in each plane, largest first."""
    hull = mesh.convex_hull
    normals = [np.asarray(v) for v in hull.facets_normal]
    points = [hull.vertices[hull.faces[f[0], 0]] for f in hull.facets]
    in_facet = np.zeros(len(hull.faces), bool)
    for f in hull.facets:
        in_facet[f] = True
    for i in np.flatnonzero(~in_facet):
        normals.append(np.asarray(hull.face_normals[i]))
        points.append(hull.vertices[hull.faces[i, 0]])
    if not normals:
        return [(np.array([0.0, 0.0, -1.0]), 0.0)]
    fn, area = mesh.face_normals, mesh.area_faces
    v0 = mesh.vertices[mesh.faces[:, 0]]
    scored = []
    for nrm, pt in zip(normals, points):
        on = (fn @ nrm > 0.999) & (np.abs((v0 - pt) @ nrm) < tol_mm)
        scored.append((nrm, float(area[on].sum())))
    scored.sort(key=lambda s: -s[1])
    # merge near-duplicate directions (hull noise), keep the best of each
    out: list[tuple[np.ndarray, float]] = []
    for nrm, a in scored:
        if all(float(nrm @ o) < 0.999 for o, _ in out):
            out.append((nrm, a))
        if len(out) >= n:
            break
    return out


def _down(mesh: trimesh.Trimesh, normal: np.ndarray) -> trimesh.Trimesh:
    """Rotate ``normal`` to −z and put the part on z = 0."""
    m = mesh.copy()
    m.apply_transform(trimesh.geometry.align_vectors(normal, [0.0, 0.0, -1.0]))
    m.apply_translation([0.0, 0.0, -m.bounds[0, 2]])
    return m


def best_yaw(mesh: trimesh.Trimesh, limits: np.ndarray, step_deg: float = 1.0) -> tuple[float, np.ndarray, bool]:
    """The rotation about z (degrees) whose footprint fits ``limits`` with the smallest area (or,
    when none fits, exceeds it least); returns (yaw, footprint x/y size, fits)."""
    pts = mesh.convex_hull.vertices[:, :2]
    best: tuple[float, float, np.ndarray, bool] | None = None
    for yaw in np.arange(0.0, 180.0, step_deg):
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        xy = pts @ np.array([[c, s], [-s, c]])
        size = xy.max(axis=0) - xy.min(axis=0)
        fits = bool(size[0] <= limits[0] and size[1] <= limits[1])
        excess = float(max(size[0] / limits[0], size[1] / limits[1]))
        key = float(size[0] * size[1]) if fits else 1e18 * excess
        if best is None or key < best[1]:
            best = (float(yaw), key, size, fits)
    assert best is not None
    return best[0], best[2], best[3]


def _on_bed(mesh: trimesh.Trimesh, yaw: float, cfg: FabricationConfig) -> trimesh.Trimesh:
    """Apply ``yaw`` and centre the footprint on the bed (z from 0)."""
    m = mesh.copy()
    m.apply_transform(trimesh.transformations.rotation_matrix(math.radians(yaw), [0, 0, 1]))
    lo, hi = m.bounds
    m.apply_translation([cfg.bed_mm[0] / 2 - (lo[0] + hi[0]) / 2, cfg.bed_mm[1] / 2 - (lo[1] + hi[1]) / 2, -lo[2]])
    return m


def orient_part(mesh: trimesh.Trimesh, cfg: FabricationConfig) -> Placement:
    """The print orientation of one part (see the module docstring); ``fits_bed`` says whether it fits."""
    limits = bed_limits(cfg)
    bases = flat_bases(mesh, cfg.orient_candidates)
    best_area = bases[0][1]
    first: Placement | None = None
    for normal, area in bases:
        if first is not None and area < cfg.min_base_fraction * best_area:
            break  # sorted by area: the rest are smaller still
        down = _down(mesh, normal)
        yaw, _, fits = best_yaw(down, limits)
        fits = bool(fits and float(down.extents[2]) <= float(limits[2]))
        if first is None or fits:
            placed = _on_bed(down, yaw, cfg)
            p = Placement(placed, fits, area, tuple(float(v) for v in placed.extents))
            if fits:
                return p
            first = p
    assert first is not None
    first.reason = (f"{first.size_mm[0]:.0f} × {first.size_mm[1]:.0f} × {first.size_mm[2]:.0f} mm exceeds the bed "
                    f"({limits[0]:.0f} × {limits[1]:.0f} × {limits[2]:.0f} mm usable)")
    return first


def _split_once(placed: trimesh.Trimesh, limits: np.ndarray) -> list[trimesh.Trimesh] | None:
    """Cut a laid-out part into equal slabs across its most over-size axis (None: cannot cut)."""
    man = mo.to_manifold(placed)
    if not mo.is_valid(man):
        return None
    ext = placed.extents
    ratios = ext / limits
    axis = int(np.argmax(ratios))
    k = max(2, math.ceil(ratios[axis] * 1.02))
    lo, hi = placed.bounds[:, axis]
    normal = [0.0, 0.0, 0.0]
    normal[axis] = 1.0
    pieces: list[trimesh.Trimesh] = []
    rest = man
    for i in range(1, k):
        cut = lo + (hi - lo) * i / k
        above, below = rest.split_by_plane(tuple(normal), float(cut))
        if below.volume() > 0:
            pieces.append(mo.to_trimesh(below))
        rest = above
    if rest.volume() > 0:
        pieces.append(mo.to_trimesh(rest))
    return [trimesh.Trimesh(p.vertices, p.faces) for p in pieces if len(p.faces)]


def layout(mesh: trimesh.Trimesh, cfg: FabricationConfig, depth: int | None = None) -> list[Placement]:
    """Orient ``mesh`` for printing and split it until every piece fits (or depth runs out)."""
    depth = cfg.max_split_depth if depth is None else depth
    p = orient_part(mesh, cfg)
    if p.fits_bed or depth <= 0:
        if not p.fits_bed and cfg.max_split_depth > 0:
            p.reason += f"; still too large after {cfg.max_split_depth} rounds of splitting"
        return [p]
    pieces = _split_once(p.mesh, bed_limits(cfg))
    if not pieces:
        p.reason += "; cannot split it (the mesh is not a closed manifold)"
        return [p]
    out: list[Placement] = []
    for piece in pieces:
        out += layout(piece, cfg, depth - 1)
    return out
