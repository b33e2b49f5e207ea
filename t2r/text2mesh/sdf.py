"""Signed distance primitives, smooth union and meshing (marching cubes) helpers.

Units are metres. A primitive maps broadcastable coordinate arrays ``(x, y, z)`` to signed
distances (negative inside). The ellipsoid and tapered capsule are the usual bounded
approximations (Inigo Quilez' formulas): exact on the surface, good enough nearby.

:func:`evaluate_grid` evaluates a smooth union of primitives on a regular grid, each primitive
only inside its own bounding box (padded by the blend radius), and can build the grid
mirror-symmetric about the xz plane by evaluating the y ≥ 0 half only. :func:`grid_to_mesh`
runs marching cubes and returns a clean, outward-oriented, single-component trimesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
import trimesh
from skimage.measure import marching_cubes

from t2r.errors import PipelineError
from t2r.util.meshops import simplify

FAR = 1.0
"""Distance [m] assigned to grid points no primitive reaches."""

GRID_PHASE = (0.3183, 0.0, 0.2718)
"""Fractional-cell offsets of the x and z grid nodes (see :func:`make_grid`)."""


class Primitive(Protocol):
    """A signed distance function with an axis-aligned bounding box."""

    def sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray: ...

    def aabb(self) -> tuple[np.ndarray, np.ndarray]: ...


def _v(a: Sequence[float]) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


@dataclass(frozen=True)
class Ellipsoid:
    """Axis-aligned ellipsoid with ``center`` and semi-axes ``radii`` [m]."""

    center: tuple[float, float, float]
    radii: tuple[float, float, float]

    def sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        c, r = _v(self.center), np.maximum(_v(self.radii), 1e-6)
        px, py, pz = (x - c[0]), (y - c[1]), (z - c[2])
        k0 = np.sqrt((px / r[0]) ** 2 + (py / r[1]) ** 2 + (pz / r[2]) ** 2)
        k1 = np.sqrt((px / r[0] ** 2) ** 2 + (py / r[1] ** 2) ** 2 + (pz / r[2] ** 2) ** 2)
        safe = np.maximum(k1, 1e-9)
        # The bound degenerates to 0 at the very centre (k1 → 0): use −(smallest radius) there.
        return np.where(k1 > 1e-6, k0 * (k0 - 1.0) / safe, (k0 - 1.0) * r.min())

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c, r = _v(self.center), _v(self.radii)
        return c - r, c + r


@dataclass(frozen=True)
class Capsule:
    """Segment ``a``→``b`` swept by a sphere whose radius goes linearly ``ra``→``rb`` [m]."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    ra: float
    rb: float

    def sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        a, b = _v(self.a), _v(self.b)
        ba = b - a
        denom = max(float(ba @ ba), 1e-12)
        pax, pay, paz = x - a[0], y - a[1], z - a[2]
        h = np.clip((pax * ba[0] + pay * ba[1] + paz * ba[2]) / denom, 0.0, 1.0)
        dist = np.sqrt((pax - ba[0] * h) ** 2 + (pay - ba[1] * h) ** 2 + (paz - ba[2] * h) ** 2)
        return dist - (self.ra + (self.rb - self.ra) * h)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        a, b = _v(self.a), _v(self.b)
        r = max(self.ra, self.rb)
        return np.minimum(a, b) - r, np.maximum(a, b) + r


@dataclass(frozen=True)
class RoundBox:
    """Axis-aligned box with ``center``, ``half`` extents and edge ``rounding`` radius [m]."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    rounding: float

    def sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        c, hf = _v(self.center), _v(self.half)
        r = min(self.rounding, float(hf.min()))
        qx = np.abs(x - c[0]) - hf[0] + r
        qy = np.abs(y - c[1]) - hf[1] + r
        qz = np.abs(z - c[2]) - hf[2] + r
        outside = np.sqrt(np.maximum(qx, 0) ** 2 + np.maximum(qy, 0) ** 2 + np.maximum(qz, 0) ** 2)
        inside = np.minimum(np.maximum(np.maximum(qx, qy), qz), 0.0)
        return outside + inside - r

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c, hf = _v(self.center), _v(self.half)
        return c - hf, c + hf


@dataclass(frozen=True)
class Cylinder:
    """Upright (z-axis) cylinder: ``center``, ``radius``, ``half_height``, edge ``rounding`` [m]."""

    center: tuple[float, float, float]
    radius: float
    half_height: float
    rounding: float

    def sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        c = _v(self.center)
        r = min(self.rounding, self.radius, self.half_height)
        dx = np.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2) - self.radius + r
        dz = np.abs(z - c[2]) - self.half_height + r
        outside = np.sqrt(np.maximum(dx, 0) ** 2 + np.maximum(dz, 0) ** 2)
        return np.minimum(np.maximum(dx, dz), 0.0) + outside - r

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        c = _v(self.center)
        e = _v((self.radius, self.radius, self.half_height))
        return c - e, c + e


@dataclass(frozen=True)
class Mix:
    """Weighted average of several SDFs (a morph between shapes of similar size)."""

    parts: tuple[Primitive, ...]
    weights: tuple[float, ...]

    def sdf(self, x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        total = float(sum(self.weights))
        out = 0.0
        for part, w in zip(self.parts, self.weights):
            if w > 0:
                out = out + (w / total) * part.sdf(x, y, z)
        return out

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.min([p.aabb()[0] for p, w in zip(self.parts, self.weights) if w > 0], axis=0)
        hi = np.max([p.aabb()[1] for p, w in zip(self.parts, self.weights) if w > 0], axis=0)
        return lo, hi


def smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (smooth union) of two distances with blend radius ``k`` [m]."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * k * 0.25


@dataclass(frozen=True)
class Grid:
    """A regular grid: node coordinates along each axis [m] and the spacing [m]."""

    xs: np.ndarray
    ys: np.ndarray
    zs: np.ndarray
    spacing: float


def make_grid(
    lo: np.ndarray, hi: np.ndarray, resolution: int, pad_cells: int = 3, mirror_y: bool = True
) -> Grid:
    """Grid covering ``[lo, hi]`` with ``resolution`` cells along the longest axis plus padding.

    With ``mirror_y`` the y nodes are symmetric about 0 at half-cell offsets (y = ±h/2, ...).
    The x and z nodes are shifted by a fixed fraction of a cell (:data:`GRID_PHASE`) so that
    flat faces of primitives placed at round coordinates do not fall exactly on grid nodes
    (zero samples there make marching cubes leave holes).
    """
    lo, hi = _v(lo), _v(hi)
    h = float((hi - lo).max()) / resolution
    axes = []
    for i in range(3):
        if i == 1 and mirror_y:
            m = max(abs(lo[1]), abs(hi[1]))
            n = int(np.ceil(m / h)) + pad_cells
            axes.append((np.arange(-n, n, dtype=np.float64) + 0.5) * h)
        else:
            n = int(np.ceil((hi[i] - lo[i]) / h)) + 2 * pad_cells + 1
            axes.append(lo[i] - (pad_cells + GRID_PHASE[i]) * h + np.arange(n + 1, dtype=np.float64) * h)
    return Grid(axes[0], axes[1], axes[2], h)


def _index_range(axis: np.ndarray, lo: float, hi: float) -> slice:
    i0 = int(np.searchsorted(axis, lo, side="left"))
    i1 = int(np.searchsorted(axis, hi, side="right"))
    return slice(max(i0 - 1, 0), min(i1 + 1, len(axis)))


def evaluate_grid(
    primitives: Sequence[Primitive], grid: Grid, k: float, mirror_y: bool = True, floor_z: float | None = None
) -> np.ndarray:
    """Smooth union of ``primitives`` sampled on ``grid`` → array (nx, ny, nz) of distances.

    Each primitive is evaluated only inside its bounding box padded by ``k`` + 2 cells
    (elsewhere it cannot change the sign of the union). With ``mirror_y`` only the y ≥ 0 half
    is evaluated (primitives must describe the y ≥ 0 side) and mirrored, so the field is
    exactly symmetric about the xz plane. With ``floor_z`` the union is intersected with the
    half-space z ≥ ``floor_z`` (flat soles on the ground plane).
    """
    ys = grid.ys
    j0 = int(np.searchsorted(ys, 0.0)) if mirror_y else 0
    half_ys = ys[j0:]
    field = np.full((len(grid.xs), len(half_ys), len(grid.zs)), FAR, dtype=np.float64)
    pad = k + 2 * grid.spacing
    for prim in primitives:
        lo, hi = prim.aabb()
        sx = _index_range(grid.xs, lo[0] - pad, hi[0] + pad)
        sy = _index_range(half_ys, lo[1] - pad, hi[1] + pad)
        sz = _index_range(grid.zs, lo[2] - pad, hi[2] + pad)
        if sx.start >= sx.stop or sy.start >= sy.stop or sz.start >= sz.stop:
            continue
        x = grid.xs[sx][:, None, None]
        y = half_ys[sy][None, :, None]
        z = grid.zs[sz][None, None, :]
        d = np.broadcast_to(prim.sdf(x, y, z), (len(x), y.shape[1], z.shape[2]))
        field[sx, sy, sz] = smin(field[sx, sy, sz], d, k)
    if floor_z is not None:
        field = np.maximum(field, floor_z - grid.zs[None, None, :])
    if mirror_y:
        field = np.concatenate([field[:, ::-1, :], field], axis=1)
    return field


def grid_to_mesh(field: np.ndarray, grid: Grid) -> trimesh.Trimesh:
    """Marching cubes of the zero level set → the largest connected component, outward normals."""
    if field.min() >= 0 or field.max() <= 0:
        raise PipelineError(
            "procedural SDF has no surface inside the sampling grid (shape parameters out of range)"
        )
    verts, faces, _, _ = marching_cubes(field, level=0.0, spacing=(grid.spacing,) * 3)
    verts = verts + np.array([grid.xs[0], grid.ys[0], grid.zs[0]])
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=True)
    mesh = largest_component(mesh)
    mesh.fix_normals()
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def largest_component(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The connected component with the most faces (the mesh itself if it has one)."""
    labels = trimesh.graph.connected_component_labels(mesh.face_adjacency, node_count=len(mesh.faces))
    if labels.size == 0 or labels.max() == 0:
        return mesh
    keep = np.argmax(np.bincount(labels))
    sub = mesh.submesh([np.flatnonzero(labels == keep)], append=True)
    sub.remove_unreferenced_vertices()
    return sub


def decimate(mesh: trimesh.Trimesh, target_faces: int) -> tuple[trimesh.Trimesh, bool]:
    """Quadric decimation to about ``target_faces`` with fast-simplification.

    Returns ``(mesh, decimated)``; when the result would not be a watertight single component
    the input mesh is returned unchanged with ``decimated=False``.
    """
    if len(mesh.faces) <= target_faces:
        return mesh, False
    out = simplify(mesh, target_faces)  # a processed Trimesh
    if not out.is_watertight or len(out.faces) == 0:
        return mesh, False
    labels = trimesh.graph.connected_component_labels(out.face_adjacency, node_count=len(out.faces))
    if labels.max() > 0:
        return mesh, False
    out.fix_normals()
    if out.volume < 0:
        out.invert()
    return out, True
