"""Mesh repair: weld, clean, decimate, close holes, fix normals, drop fragments, union
overlapping parts, and remesh robustly (voxel fill + marching cubes) when nothing else
gives a valid closed volume.

``repair_mesh(mesh, cfg) -> (mesh, RepairReport)``: the result is always a watertight,
consistently oriented, positive-volume mesh, or an :class:`~t2r.errors.InputError` says why
the input cannot be one.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
import trimesh

from t2r.config import GeometryConfig
from t2r.errors import InputError
from t2r.geometry import manifold_ops as mo
from t2r.util.meshops import simplify


@dataclass
class RepairReport:
    """What :func:`repair_mesh` did to the input."""

    input_faces: int
    output_faces: int = 0
    watertight_input: bool = False
    remeshed: bool = False
    fragments_dropped: int = 0
    parts_unioned: int = 0
    actions: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return asdict(self)


def _validate(mesh: trimesh.Trimesh, source: str) -> None:
    if not isinstance(mesh, trimesh.Trimesh):
        raise InputError(f"{source}: expected a triangle mesh, got {type(mesh).__name__}")
    if len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise InputError(f"{source}: the mesh is empty; give a mesh with triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise InputError(f"{source}: the mesh has NaN/inf vertex coordinates; re-export it")
    ext = float(np.max(mesh.extents))
    if ext <= 0 or float(np.min(mesh.extents)) <= ext * 1e-6:
        raise InputError(f"{source}: the mesh is flat (zero extent along one axis); a creature needs a volume")


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    mesh = mesh.copy()
    mesh.merge_vertices()
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    return mesh


def _component_volume(part: trimesh.Trimesh) -> float:
    if part.is_watertight:
        return abs(float(part.volume))
    try:
        return float(part.convex_hull.volume)
    except Exception:  # noqa: BLE001 - degenerate sliver: treat as no volume
        return 0.0


def _parity_slices(mesh: trimesh.Trimesh, axes: list[np.ndarray], k: int) -> np.ndarray:
    """Inside/outside by ray parity within each grid slice perpendicular to axis ``k``."""
    from t2r.geometry.sections import _UV, section_segments

    iu, iv = _UV[k]
    shape = tuple(len(a) for a in axes)
    out = np.zeros(shape, dtype=bool)
    for i, value in enumerate(axes[k]):
        seg = section_segments(mesh, k, float(value))
        if len(seg) == 0:
            continue
        u0, v0, u1, v1 = seg[:, 0, iu], seg[:, 0, iv], seg[:, 1, iu], seg[:, 1, iv]
        sl = [slice(None)] * 3
        sl[k] = i
        plane = np.zeros((shape[iu], shape[iv]), dtype=bool)
        for j, v in enumerate(axes[iv]):
            straddle = (v0 > v) != (v1 > v)
            if not np.any(straddle):
                continue
            t = (v - v0[straddle]) / (v1[straddle] - v0[straddle])
            ux = np.sort(u0[straddle] + t * (u1[straddle] - u0[straddle]))
            right = len(ux) - np.searchsorted(ux, axes[iu])
            plane[:, j] = right % 2 == 1
        # plane is indexed (u, v); place it into the (x, y, z) grid
        out[tuple(sl)] = plane if iu < iv else plane.T
    return out


def remesh_parity(mesh: trimesh.Trimesh, resolution: int) -> trimesh.Trimesh:
    """Robust remesh: inside/outside on a grid (``resolution`` cells along the longest axis) by
    majority vote of ray parity along x, y and z (per connected part, then united), then
    marching cubes. Holes only flip the rays that pass through them, so the vote closes them;
    overlapping parts are united; the largest enclosed body is kept."""
    from scipy import ndimage
    from skimage import measure

    lo, hi = mesh.bounds
    pitch = float(np.max(hi - lo)) / resolution
    lo = lo - 2 * pitch
    shape = np.ceil((hi + 2 * pitch - lo) / pitch).astype(int) + 1
    axes = [lo[i] + pitch * (np.arange(shape[i]) + 1e-3 * (i + 1)) for i in range(3)]
    # parity per connected part (overlapping shells would cancel), then the union of parts
    inside = np.zeros(tuple(int(v) for v in shape), dtype=bool)
    for part in mesh.split(only_watertight=False):
        votes = sum(_parity_slices(part, axes, k).astype(np.int8) for k in range(3))
        inside |= votes >= 2
    labels, n = ndimage.label(inside)
    if n == 0:
        raise InputError("repair: the mesh encloses no volume; it is too open or too thin to repair")
    sizes = ndimage.sum(inside, labels, range(1, n + 1))
    keep = labels == (int(np.argmax(sizes)) + 1)
    field = ndimage.gaussian_filter(keep.astype(np.float32), 0.7)
    verts, faces, _, _ = measure.marching_cubes(field, 0.5, spacing=(pitch, pitch, pitch))
    out = _clean(trimesh.Trimesh(verts + np.array([a[0] for a in axes]), faces))
    if out.volume < 0:
        out.invert()
    return out


def repair_mesh(
    mesh: trimesh.Trimesh, cfg: GeometryConfig, source: str = "mesh"
) -> tuple[trimesh.Trimesh, RepairReport]:
    """Return a watertight, outward-oriented, single-volume version of ``mesh`` and a report."""
    _validate(mesh, source)
    report = RepairReport(input_faces=len(mesh.faces), watertight_input=bool(mesh.is_watertight))
    work = _clean(mesh)
    if len(work.vertices) < len(mesh.vertices) or len(work.faces) < len(mesh.faces):
        report.actions.append(
            f"welded/cleaned: {len(mesh.vertices)}→{len(work.vertices)} vertices, {len(mesh.faces)}→{len(work.faces)} faces"
        )
    if len(work.faces) > cfg.max_faces:
        n0 = len(work.faces)
        work = _clean(simplify(work, cfg.max_faces))
        report.actions.append(f"decimated {n0}→{len(work.faces)} faces")
    if not work.is_watertight:
        trimesh.repair.fill_holes(work)
        report.actions.append("filled holes")
    winding_ok = bool(work.is_winding_consistent)
    inverted = winding_ok and work.is_watertight and work.volume < 0
    trimesh.repair.fix_normals(work, multibody=True)
    if not winding_ok:
        report.actions.append("fixed inconsistent face winding")
    elif inverted:
        report.actions.append("flipped inside-out normals")

    parts = work.split(only_watertight=False)
    if len(parts) > 1:
        vols = np.array([_component_volume(p) for p in parts])
        keep = vols >= cfg.fragment_volume_fraction * vols.sum()
        dropped = int((~keep).sum())
        if dropped:
            report.fragments_dropped = dropped
            report.actions.append(f"dropped {dropped} floating fragment(s) < {cfg.fragment_volume_fraction:.1%} of the volume")
        parts = [p for p, k in zip(parts, keep) if k]
    else:
        parts = [work]

    manifolds = [mo.to_manifold(p) for p in parts] if all(p.is_watertight for p in parts) else []
    if manifolds and all(mo.is_valid(m) for m in manifolds):
        united = mo.union_all(manifolds)
        pieces = mo.components(united)
        if len(parts) > 1:
            report.parts_unioned = len(parts)
            report.actions.append(f"unioned {len(parts)} parts with manifold3d → {len(pieces)} body(ies)")
        if len(pieces) > 1:
            total = sum(p.volume() for p in pieces)
            big = [p for p in pieces if p.volume() >= cfg.fragment_volume_fraction * total]
            if len(big) > 1:
                raise InputError(
                    f"{source}: the mesh has {len(big)} disjoint bodies after repair; a creature must be one "
                    "connected body (screening should reject it)"
                )
            report.fragments_dropped += len(pieces) - 1
            pieces = big
        out = mo.to_trimesh(pieces[0])
        out.merge_vertices()
    else:
        out = remesh_parity(trimesh.util.concatenate(parts), cfg.remesh_resolution)
        report.remeshed = True
        report.actions.append(f"remeshed (3-axis ray-parity vote on a grid + marching cubes, {cfg.remesh_resolution} cells)")
        man = mo.to_manifold(out)
        if len(out.faces) > cfg.max_faces and mo.is_valid(man):
            small = mo.to_manifold(_clean(simplify(out, cfg.max_faces)))
            if mo.is_valid(small):  # quadric decimation can pinch the surface; keep it only if still manifold
                man = small
        if not mo.is_valid(man):
            raise InputError(f"{source}: repair failed: remeshed surface is still not a closed volume")
        out = mo.to_trimesh(mo.components(man)[0])
    if not out.is_volume or out.volume <= 0:
        raise InputError(f"{source}: repair failed: no positive closed volume could be made from the mesh")
    report.output_faces = len(out.faces)
    return out, report
