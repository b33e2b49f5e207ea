"""Orientation normalisation of creature meshes, plus the solid-voxel shape probes it uses.

Target frame (the one every later stage assumes): **z up**, **x forward** (body along x),
legs out along **±y**, the sagittal symmetry plane is the xz plane, xy centred on the centre
of mass, the feet at z = 0. All lengths are in the mesh's units (metres after import).

How the frame is found, for a mesh in arbitrary rotation:

1. principal axes of inertia give a rotation-equivariant frame (the normal of a symmetry plane
   is always a principal axis);
2. the mesh is voxelised once (solid, ray parity) in that frame;
3. candidate "up" directions are the six signed principal axes, each levelled on the
   largest convex-hull facet facing down within ``level_max_tilt_deg`` (so a slightly tilted
   mesh stands on its feet), and the normals of the ``up_candidates_from_hull`` largest hull
   facets (a heavy head can tilt the principal axes further). For each, legs are counted as
   ground-reaching blobs in a thin band above its stance plane. The up axis is the one with
   the wanted number of legs; ties go to the direction along which the centre of mass sits
   highest above the mid-height (a body held up by thin legs);
4. of the two horizontal axes (the most horizontal principal axis and its perpendicular),
   the sagittal normal (y) is the one whose mirror plane is more symmetric; near-ties keep
   the input's y axis when the input is z-up and its y is within ``input_axes_prior_deg``,
   else go to "body along x"
   (the upper body's longer horizontal extent); the plane is refined by a small yaw search;
5. the forward sign: when the input already is z-up with legs along ±y (within
   ``input_axes_prior_deg``; a provider's convention) its x sign is kept. Otherwise the head
   goes to +x, scored as (centre of mass − feet midpoint) + (mean x of the top-most
   ``head_top_fraction`` of the height − centre of mass), over the length: bodies overhang
   their feet towards the head, and heads, ears and antennae stick up. Below
   ``forward_ambiguity`` the input's x sign is kept. Known blind spot: a tail raised higher
   than the head (a cat) puts the tail forward on a rotated input.

The voxel probes (:func:`voxelize_solid`, :func:`mirror_score`, :func:`count_legs`) are also
used by :mod:`t2r.text2mesh.screening`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh
from scipy import ndimage

from t2r.config import ScreeningConfig


# --------------------------------------------------------------------------- voxel probes
@dataclass(frozen=True)
class SolidGrid:
    """A solid occupancy grid: ``occ[i, j, k]`` is true when the voxel centre
    ``origin + pitch * (i, j, k)`` lies inside the mesh (lengths in mesh units)."""

    occ: np.ndarray
    origin: np.ndarray
    pitch: float

    def occupied_centres(self) -> np.ndarray:
        """(M, 3) centres of the occupied voxels."""
        return self.origin + self.pitch * np.argwhere(self.occ)

    def lookup(self, points: np.ndarray, grid: np.ndarray | None = None) -> np.ndarray:
        """Occupancy (of ``grid``, default ``occ``) at the voxels nearest to ``points``;
        points outside the grid read as empty."""
        grid = self.occ if grid is None else grid
        idx = np.rint((points - self.origin) / self.pitch).astype(np.int64)
        shape = np.array(grid.shape)
        inside = np.all((idx >= 0) & (idx < shape), axis=1)
        flat = (idx[:, 0] * shape[1] + idx[:, 1]) * shape[2] + idx[:, 2]
        return np.where(inside, grid.ravel()[np.where(inside, flat, 0)], False)


def voxelize_solid(mesh: trimesh.Trimesh, resolution: int = 80) -> SolidGrid:
    """Solid-voxelise a closed mesh by ray parity along z (vectorised, no ray library).

    ``resolution`` voxels span the longest bounding-box side; one empty voxel pads each side.
    Columns with an odd number of surface crossings (open meshes) are left empty.
    """
    lo, hi = mesh.bounds
    pitch = float((hi - lo).max()) / resolution
    if not np.isfinite(pitch) or pitch <= 0:
        raise ValueError("cannot voxelise a mesh with zero extent")
    # a tiny irrational offset keeps voxel centres off shared triangle edges
    origin = lo - pitch * np.array([1.0 - 1.234567e-3, 1.0 - 2.345678e-3, 1.0])
    shape = np.ceil((hi - origin) / pitch).astype(np.int64) + 2
    nx, ny, nz = (int(s) for s in shape)

    tri = mesh.triangles  # (F, 3, 3)
    xy = (tri[:, :, :2] - origin[:2]) / pitch  # column units: column i has centre at i
    a, b, c = xy[:, 0], xy[:, 1], xy[:, 2]
    det = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    keep = np.abs(det) > 1e-12
    tri, xy, det = tri[keep], xy[keep], det[keep]
    imin = np.ceil(xy[:, :, 0].min(axis=1)).astype(np.int64)
    imax = np.floor(xy[:, :, 0].max(axis=1)).astype(np.int64)
    jmin = np.ceil(xy[:, :, 1].min(axis=1)).astype(np.int64)
    jmax = np.floor(xy[:, :, 1].max(axis=1)).astype(np.int64)
    ni = np.maximum(imax - imin + 1, 0)
    nj = np.maximum(jmax - jmin + 1, 0)
    counts = ni * nj
    total = int(counts.sum())
    occ = np.zeros((nx, ny, nz), dtype=bool)
    if total == 0:
        return SolidGrid(occ, origin, pitch)
    t = np.repeat(np.arange(len(counts)), counts)
    local = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    ii = imin[t] + local % ni[t]
    jj = jmin[t] + local // ni[t]
    p = np.stack([ii, jj], axis=1).astype(np.float64)
    a, b, c = xy[t, 0], xy[t, 1], xy[t, 2]
    d = det[t]
    wb = ((p[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (p[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])) / d
    wc = ((b[:, 0] - a[:, 0]) * (p[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (p[:, 0] - a[:, 0])) / d
    wa = 1.0 - wb - wc
    hit = (wa >= 0) & (wb >= 0) & (wc >= 0)
    z = wa * tri[t, 0, 2] + wb * tri[t, 1, 2] + wc * tri[t, 2, 2]
    ii, jj, z = ii[hit], jj[hit], z[hit]
    k = np.clip(np.ceil((z - origin[2]) / pitch).astype(np.int64), 0, nz)
    flat = (ii * ny + jj) * (nz + 1) + k
    toggles = np.bincount(flat, minlength=nx * ny * (nz + 1)).reshape(nx, ny, nz + 1)
    parity = np.cumsum(toggles, axis=2) % 2
    occ = parity[:, :, :nz].astype(bool)
    odd = (toggles.sum(axis=2) % 2) == 1
    occ[odd] = False
    return SolidGrid(occ, origin, pitch)


def subsample(points: np.ndarray, max_points: int) -> np.ndarray:
    """Every k-th point, so that at most ``max_points`` remain (deterministic)."""
    if len(points) <= max_points:
        return points
    step = int(np.ceil(len(points) / max_points))
    return points[::step]


def mirror_score(
    grid: SolidGrid,
    normal: np.ndarray,
    point: np.ndarray,
    *,
    dilated: np.ndarray | None = None,
    points: np.ndarray | None = None,
) -> float:
    """Bilateral symmetry score in [0, 1] about the plane (``point``, ``normal``).

    The fraction of the solid whose mirror image lands inside the solid dilated by one voxel
    (a one-voxel tolerance). 1 = perfectly symmetric; a mesh with a lump on one side scores
    about 1 − (lump volume / total volume).
    """
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    if dilated is None:
        dilated = ndimage.binary_dilation(grid.occ, structure=np.ones((3, 3, 3), bool))
    if points is None:
        points = subsample(grid.occupied_centres(), 30000)
    if len(points) == 0:
        return 0.0
    mirrored = points - 2.0 * ((points - point) @ n)[:, None] * n[None, :]
    return float(grid.lookup(mirrored, dilated).mean())


@dataclass
class LegProbe:
    """Ground-reaching blobs found in the band above a stance plane."""

    count: int
    centroids: list[list[float]] = field(default_factory=list)  # in the grid's frame
    areas: list[float] = field(default_factory=list)  # footprint areas, mesh units²
    band_height: float = 0.0


def _plane_basis(up: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.array([1.0, 0.0, 0.0]) if abs(up[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(up, helper)
    u /= np.linalg.norm(u)
    return u, np.cross(up, u)


def count_legs(
    grid: SolidGrid,
    up: np.ndarray,
    ground: float,
    *,
    band_fraction: float,
    min_area_fraction: float,
    scales: tuple[float, ...] = (0.5, 0.75, 1.0),
) -> LegProbe:
    """Count legs: 3-D connected blobs of the solid in the band ``ground ≤ h < ground + band``
    (h = height along ``up``; band = ``band_fraction`` × total height) that reach within a
    third of the band of the ground and whose footprint is at least ``min_area_fraction`` of
    the whole body's footprint. Bands of ``scales`` × the given height (default ½, ¾, 1) are
    tried and the largest count is kept, so a low belly that merges the legs high in the band
    does not hide them."""
    up = np.asarray(up, dtype=float)
    up = up / np.linalg.norm(up)
    idx = np.argwhere(grid.occ)
    if len(idx) == 0:
        return LegProbe(0)
    centres = grid.origin + grid.pitch * idx
    h = centres @ up - ground
    height = float(h.max() - min(h.min(), 0.0))
    u, v = _plane_basis(up)
    cu = np.rint(centres @ u / grid.pitch).astype(np.int64)
    cv = np.rint(centres @ v / grid.pitch).astype(np.int64)
    cu -= cu.min()
    cv -= cv.min()
    cell = cu * (int(cv.max()) + 1) + cv  # one integer per footprint cell
    body_area_cells = len(np.unique(cell))
    best = LegProbe(0)
    for scale in scales:
        band = max(band_fraction * scale * height, 2.0 * grid.pitch)
        sel = h < band
        if not sel.any():
            continue
        si = idx[sel]
        base = si.min(axis=0)
        si = si - base  # label only the band's bounding box
        mask = np.zeros(tuple(si.max(axis=0) + 1), dtype=bool)
        mask[si[:, 0], si[:, 1], si[:, 2]] = True
        labels, n = ndimage.label(mask, structure=np.ones((3, 3, 3), bool))
        if n == 0:
            continue
        lab = labels[si[:, 0], si[:, 1], si[:, 2]]
        hs = h[sel]
        low = np.full(n + 1, np.inf)
        np.minimum.at(low, lab, hs)
        tol = max(band / 3.0, 1.5 * grid.pitch)
        centroids, areas = [], []
        pairs = np.unique(lab.astype(np.int64) * (int(cell.max()) + 1) + cell[sel])
        cells_per_label = np.bincount(pairs // (int(cell.max()) + 1), minlength=n + 1)
        sel_centres = centres[sel]
        for lbl in range(1, n + 1):
            cells = int(cells_per_label[lbl])
            if low[lbl] > tol or cells < min_area_fraction * body_area_cells:
                continue
            centroids.append(sel_centres[lab == lbl].mean(axis=0).tolist())
            areas.append(cells * grid.pitch**2)
        if len(centroids) > best.count:
            best = LegProbe(len(centroids), centroids, areas, band)
    return best


def stance_plane(
    hull: trimesh.Trimesh, up: np.ndarray, max_tilt_deg: float = 25.0, merge_deg: float = 8.0
) -> tuple[np.ndarray, float]:
    """The plane the mesh would stand on with ``up`` roughly up: the largest convex-hull
    facet whose outward normal is within ``max_tilt_deg`` of −up, averaged (area-weighted)
    with the hull faces within ``merge_deg`` of it (four feet are rarely exactly coplanar, so
    the support is two slightly folded triangles). Returns the levelled up vector and the
    ground height along it; falls back to ``up`` and the lowest hull vertex when no facet
    qualifies."""
    up = np.asarray(up, dtype=float)
    up = up / np.linalg.norm(up)
    best_up = up
    if len(hull.facets):
        normals = np.asarray(hull.facets_normal)
        areas = np.asarray(hull.facets_area)
    else:
        normals, areas = np.zeros((0, 3)), np.zeros(0)
    # single triangles that are not part of a multi-face facet count too
    in_facet = np.zeros(len(hull.faces), bool)
    for f in hull.facets:
        in_facet[f] = True
    normals = np.vstack([normals, hull.face_normals[~in_facet]])
    areas = np.concatenate([areas, hull.area_faces[~in_facet]])
    ok = normals @ (-up) >= np.cos(np.radians(max_tilt_deg))
    if ok.any():
        i = np.flatnonzero(ok)[np.argmax(areas[ok])]
        near = normals @ normals[i] >= np.cos(np.radians(merge_deg))
        mean = (normals[near] * areas[near, None]).sum(axis=0)
        best_up = -mean / np.linalg.norm(mean)
    ground = float((hull.vertices @ best_up).min())
    return best_up, ground


def _largest_facet_normals(hull: trimesh.Trimesh, k: int) -> list[np.ndarray]:
    """Outward normals of the ``k`` largest facets (coplanar face groups or lone faces) of a
    convex hull."""
    if k <= 0:
        return []
    in_facet = np.zeros(len(hull.faces), bool)
    for f in hull.facets:
        in_facet[f] = True
    normals = np.vstack([np.asarray(hull.facets_normal).reshape(-1, 3), hull.face_normals[~in_facet]])
    areas = np.concatenate([np.asarray(hull.facets_area), hull.area_faces[~in_facet]])
    order = np.argsort(-areas)[:k]
    return [normals[i] for i in order]


# --------------------------------------------------------------------------- normalisation
def _proper(rot: np.ndarray) -> np.ndarray:
    if np.linalg.det(rot) < 0:
        rot = rot.copy()
        rot[2] *= -1
    return rot


def _orthonormal_frame(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    z = z / np.linalg.norm(z)
    x = x - (x @ z) * z
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z])  # rows: new axes expressed in the old frame


def _rot_about(axis: np.ndarray, angle: float) -> np.ndarray:
    return trimesh.transformations.rotation_matrix(angle, axis)[:3, :3]


def analyse_orientation(mesh: trimesh.Trimesh, cfg: ScreeningConfig) -> dict[str, Any]:
    """Find the creature frame of ``mesh`` (see the module docstring). Returns a dict with
    ``rotation`` (3×3, rows = new x, y, z in the input frame, det +1), the cues used and how
    the forward sign was decided. Does not modify the mesh."""
    centroid = _centre(mesh)
    pca = np.asarray(mesh.principal_inertia_vectors, dtype=float)
    if not np.all(np.isfinite(pca)) or not np.all(np.isfinite(centroid)):
        raise ValueError("no finite principal axes (the mesh encloses no usable volume)")
    pca = _proper(pca)
    local = trimesh.Trimesh((mesh.vertices - centroid) @ pca.T, mesh.faces, process=False)
    grid = voxelize_solid(local, cfg.voxel_resolution)
    hull = local.convex_hull
    dilated = ndimage.binary_dilation(grid.occ, structure=np.ones((3, 3, 3), bool))
    pts = subsample(grid.occupied_centres(), 30000)
    vol_centre = pts.mean(axis=0) if len(pts) else np.zeros(3)

    # up candidates: the six signed principal axes, levelled on their stance facet, and the
    # largest hull facets themselves (a heavy head can tilt the principal axes past the
    # levelling range)
    ups: list[tuple[np.ndarray, float, str]] = []
    for axis in range(3):
        for sign in (1.0, -1.0):
            up0 = np.zeros(3)
            up0[axis] = sign
            up, ground = stance_plane(hull, up0, cfg.level_max_tilt_deg)
            ups.append((up, ground, f"{'+' if sign > 0 else '-'}{'xyz'[axis]} principal axis"))
    for normal in _largest_facet_normals(hull, cfg.up_candidates_from_hull):
        up, ground = stance_plane(hull, -normal, 1.0)
        ups.append((up, ground, "hull facet"))
    candidates = []
    hull_h = hull.vertices
    for up, ground, source in ups:
        if any(float(up @ c["up"]) > np.cos(np.radians(3.0)) for c in candidates):
            continue  # already tried (within 3°)
        legs = count_legs(
            grid,
            up,
            ground,
            band_fraction=cfg.leg_slice_fraction,
            min_area_fraction=cfg.min_leg_area_fraction,
            scales=(1.0,),
        )
        proj = hull_h @ up
        extent = float(np.ptp(proj))
        mid = (float(proj.min()) + float(proj.max())) / 2.0
        lift = (float(vol_centre @ up) - mid) / max(extent, 1e-12)
        score = (2.0 if legs.count == cfg.leg_count else 0.0) + (0.5 if legs.count >= 2 else 0.0) + lift
        candidates.append(
            {"up": up, "legs": legs.count, "feet": legs.centroids, "lift": lift, "score": score,
             "source": source}
        )
    best = max(candidates, key=lambda c: c["score"])
    up = best["up"]

    # sagittal plane: the most horizontal principal axis and its horizontal perpendicular are
    # the two candidate mirror normals
    proj = np.eye(3) - np.outer(up, up)
    a1 = proj @ np.eye(3)[int(np.argmax(np.linalg.norm(proj, axis=0)))]
    a1 /= np.linalg.norm(a1)
    horiz = [a1, np.cross(up, a1)]
    sym = [mirror_score(grid, n, vol_centre, dilated=dilated, points=pts) for n in horiz]
    h = pts @ up
    top = pts[h >= np.quantile(h, 0.5)] if len(pts) else pts
    spans = [float(np.ptp(top @ e)) if len(top) else 0.0 for e in horiz]
    input_y = pca[:, 1]  # the input's y axis, in the local (principal) frame
    near = np.cos(np.radians(cfg.input_axes_prior_deg))
    align = [abs(float(input_y @ e)) for e in horiz]
    if abs(sym[0] - sym[1]) > cfg.sagittal_tie:
        y_axis = horiz[int(np.argmax(sym))]
        sagittal_by = "symmetry"
    elif max(align) >= near and float((pca.T @ up)[2]) >= near:
        y_axis = horiz[int(np.argmax(align))]  # a tie, input already z-up: keep its legs-along-y
        sagittal_by = "input axes kept"
    else:
        y_axis = horiz[int(np.argmin(spans))]  # the body is longer along x
        sagittal_by = "body elongation"
    # yaw refinement of the sagittal plane about up
    max_yaw = np.radians(cfg.symmetry_max_angle_deg)
    angles = np.linspace(-max_yaw, max_yaw, 2 * cfg.symmetry_steps + 1)
    scores = [
        mirror_score(grid, _rot_about(up, t) @ y_axis, vol_centre, dilated=dilated, points=pts)
        for t in angles
    ]
    yaw = float(angles[int(np.argmax(scores))])
    y_axis = _rot_about(up, yaw) @ y_axis
    x_axis = np.cross(y_axis, up)

    # forward sign: the body overhangs the feet towards the head, and the head (ears,
    # antennae, a raised neck) is the top-most part
    xs = pts @ x_axis
    length = float(np.ptp(xs)) if len(xs) else 1.0
    feet_x = np.array(best["feet"]) @ x_axis if len(best["feet"]) >= 2 else xs
    overhang = (float(xs.mean()) - (feet_x.min() + feet_x.max()) / 2.0) / max(length, 1e-12)
    hs = pts @ up
    top = xs[hs >= hs.max() - cfg.head_top_fraction * float(np.ptp(hs))] if len(hs) else xs
    raised = (float(top.mean()) - float(xs.mean())) / max(length, 1e-12) if len(top) else 0.0
    overhang, raised = float(overhang), float(raised)
    imbalance = overhang + raised
    rot_local = _orthonormal_frame(x_axis, up)
    rotation = rot_local @ pca  # input → local (pca) → creature frame
    if rotation[2, 2] >= near and abs(rotation[1, 1]) >= near:
        # the input already is z-up with legs along ±y (a provider's convention): trust its
        # forward sign over the head heuristic (a raised tail or a chair back fools it)
        forward_by = "input frame kept"
        flip = rotation[0, 0] < 0
    elif abs(imbalance) >= cfg.forward_ambiguity:
        forward_by = "head overhang and height"
        flip = imbalance < 0
    else:
        forward_by = "input sign kept"
        flip = rotation[0, 0] < 0
    if flip:
        rotation = np.diag([-1.0, -1.0, 1.0]) @ rotation
    rotation = snap_to_axes(rotation)
    return {
        "rotation": rotation,
        "centroid": centroid,
        "up_axis_legs": best["legs"],
        "up_lift": best["lift"],
        "up_source": best["source"],
        "sagittal_by": sagittal_by,
        "sagittal_scores": sym,
        "yaw_refine_deg": float(np.degrees(yaw)),
        "forward_by": forward_by,
        "forward_imbalance": imbalance,
        "forward_overhang": overhang,
        "forward_raised": raised,
    }


#: a rotation this close (largest entry difference, ≈ rad) to a signed axis permutation is that permutation
AXIS_SNAP = 1e-3


def snap_to_axes(rotation: np.ndarray, tol: float = AXIS_SNAP) -> np.ndarray:
    """The proper rotation ``rotation`` rounded to the signed axis permutation (identity, a quarter or half
    turn about the axes) it is within ``tol`` of, else unchanged. (Entries in {−1, 0, 1} that close to a
    rotation can only form a rotation: orthogonality and det = +1 need no separate check.)

    A mesh already in the creature frame (a candidate this module wrote) comes back with a rotation of
    numerical noise (≈ 1e-8 rad from the principal axes and the yaw refinement); snapped, it is the exact
    identity, and :func:`t2r.geometry.normalise.orient` leaves such a mesh as it is (``t2r robot CANDIDATE``
    then builds the robot the pipeline builds from it, file for file).
    """
    rot = np.asarray(rotation, dtype=float)
    axes = np.round(rot)
    return axes if np.abs(rot - axes).max() <= tol else rot


def _centre(mesh: trimesh.Trimesh) -> np.ndarray:
    """Centre of mass of a closed mesh, else the bounding-box centre."""
    return np.asarray(mesh.center_mass if mesh.is_watertight else mesh.bounds.mean(axis=0), dtype=float)


def apply_frame(
    mesh: trimesh.Trimesh, rotation: np.ndarray, centre: np.ndarray | None = None
) -> trimesh.Trimesh:
    """Rotate ``mesh`` by ``rotation`` (rows = new axes) about ``centre`` (default: its
    centre of mass), centre xy on that point and put the lowest point at z = 0. Returns a
    new mesh (metadata copied)."""
    centre = _centre(mesh) if centre is None else np.asarray(centre, dtype=float)
    vertices = (np.asarray(mesh.vertices) - centre) @ np.asarray(rotation).T
    vertices[:, 2] -= vertices[:, 2].min()
    out = trimesh.Trimesh(vertices, np.asarray(mesh.faces), process=False)
    out.metadata.update(mesh.metadata)
    return out


def normalise_orientation(mesh: trimesh.Trimesh, cfg: ScreeningConfig) -> tuple[trimesh.Trimesh, np.ndarray]:
    """Rotate ``mesh`` into the creature frame (z up, x forward, legs along ±y), centred with
    its feet at z = 0. Returns the new mesh and the 3×3 proper rotation applied
    (``new = R @ (old − c) + t``). The decision cues are stored in
    ``new_mesh.metadata["orientation"]``."""
    info = analyse_orientation(mesh, cfg)
    out = apply_frame(mesh, info["rotation"], info["centroid"])
    out.metadata["orientation"] = {
        k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in info.items()
    }
    return out, info["rotation"]
