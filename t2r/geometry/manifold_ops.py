"""Thin conversions between trimesh and manifold3d, plus the few booleans the stage needs.

manifold3d gives robust, always-manifold booleans; every split, trim and pocket cut of the
geometry stage goes through here. Units are whatever the meshes carry (metres in the stage).
"""

from __future__ import annotations

import numpy as np
import trimesh
import manifold3d
from manifold3d import Error, Manifold, Mesh

# manifold3d ≥ 4 raises on a mesh that is not a closed 2-manifold; 3.x returns an empty Manifold
_NOT_MANIFOLD: tuple[type[BaseException], ...] = (
    (manifold3d.ManifoldError,) if hasattr(manifold3d, "ManifoldError") else ()
)


def to_manifold(mesh: trimesh.Trimesh) -> Manifold:
    """Convert a trimesh to a Manifold (empty Manifold when the mesh is not a closed 2-manifold)."""
    data = Mesh(
        vert_properties=np.ascontiguousarray(mesh.vertices, dtype=np.float32),
        tri_verts=np.ascontiguousarray(mesh.faces, dtype=np.uint32),
    )
    try:
        return Manifold(data)
    except _NOT_MANIFOLD:
        return Manifold()


def is_valid(man: Manifold) -> bool:
    """True when the manifold is non-empty and its status is OK."""
    return (not man.is_empty()) and man.status() == Error.NoError  # (str() of it changed in manifold3d 4)


def to_trimesh(man: Manifold) -> trimesh.Trimesh:
    """Convert a Manifold back to a trimesh (no processing; it is already watertight)."""
    out = man.to_mesh()
    verts = np.asarray(out.vert_properties, dtype=np.float64)[:, :3]
    faces = np.asarray(out.tri_verts, dtype=np.int64)
    return trimesh.Trimesh(verts, faces, process=False)


def keep_halfspace(man: Manifold, normal: np.ndarray, offset: float) -> Manifold:
    """Keep the part of ``man`` where ``normal · x >= offset`` (``normal`` need not be unit)."""
    n = np.asarray(normal, dtype=float)
    norm = float(np.linalg.norm(n))
    return man.trim_by_plane(tuple(float(v) for v in n / norm), float(offset) / norm)


def box(lo: np.ndarray, hi: np.ndarray) -> Manifold:
    """Axis-aligned box from corner ``lo`` to corner ``hi``."""
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    return Manifold.cube(tuple(float(v) for v in hi - lo)).translate(tuple(float(v) for v in lo))


def oriented_box(center: np.ndarray, rotation: np.ndarray, size: np.ndarray) -> Manifold:
    """Box of ``size`` (along the columns of ``rotation``) centred at ``center``."""
    size = np.asarray(size, dtype=float)
    cube = Manifold.cube(tuple(float(v) for v in size), center=True)
    mat = np.zeros((3, 4))
    mat[:, :3] = np.asarray(rotation, dtype=float)
    mat[:, 3] = np.asarray(center, dtype=float)
    return cube.transform(mat.tolist())


def components(man: Manifold) -> list[Manifold]:
    """Connected components, largest volume first."""
    parts = [p for p in man.decompose() if p.volume() > 0]
    return sorted(parts, key=lambda p: -p.volume())


def union_all(parts: list[Manifold]) -> Manifold:
    """Boolean union of several manifolds."""
    if not parts:
        return Manifold()
    if len(parts) == 1:
        return parts[0]
    return Manifold.batch_boolean(parts, _add_op())


def _add_op():
    from manifold3d import OpType

    return OpType.Add
