"""Split a normalised creature mesh into a base link and four legs, find the knee planes, and
cut the nine links with the joint clearance.

Strategies (a registry; ``cfg.strategy = "auto"`` tries them in :data:`AUTO_ORDER`):

* ``paper``   – the paper's method: planes parallel to xz marching from the origin along +y
  and −y; the section nearest the origin at a local minimum of the (smoothed) area curve is
  mirrored to the other side. Needs legs that spread sideways (insects, frogs, lizards).
* ``official`` – the official code's variant: the first of ``official_steps`` offsets at which
  the cut leaves exactly base + two legs per side.
* ``upright`` – beyond the paper, for legs that stand under the body (dog, horse, cow): the four
  ground-reaching columns under the body (:mod:`t2r.geometry.columns`; parts hanging between
  them stay with the body, touching legs are separated), cut by the highest horizontal plane at
  which all four are still legs; legs too short for two joints are lengthened.

Each strategy returns a :class:`LegSplit` or raises :class:`SplitFailed` with the reason.
Knees (all strategies): horizontal slices of each leg from the bottom of the base link down to
``knee_ground_margin_m`` (+ half the clearance, so the lower limb keeps that much height) above
the ground; the one with maximum area; origin at that profile's centroid.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import trimesh
from manifold3d import Manifold

from t2r.config import GeometryConfig
from t2r.errors import PipelineError
from t2r.geometry import manifold_ops as mo
from t2r.geometry.joints import JointFrame, horizontal_rotation, shoulder_rotation_side
from t2r.geometry.sections import area_curve, local_minima, profile, smooth

LEGS = ("FL", "FR", "RL", "RR")
AUTO_ORDER = ("paper", "official", "upright")
MAX_LEG_STRETCH = 4.0  # the upright strategy lengthens short legs at most this many times


class SplitFailed(Exception):
    """A strategy could not split the mesh; the message says what the mesh lacks."""


class SplitRefused(PipelineError):
    """No strategy splits the mesh into a body and four legs: the mesh's shape is the problem
    (like bad input, the CLI exits with code 2); the message gives every strategy's reason."""

    exit_code = 2


@dataclass
class LegSplit:
    """Base link + four legs (uncut by the clearance) with their shoulder frames."""

    strategy: str
    reason: str
    base: Manifold
    legs: dict[str, Manifold]
    shoulders: dict[str, JointFrame]
    planes: list[dict]
    knee_top_z: float
    curves: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    mesh: trimesh.Trimesh | None = None  # the mesh split, when the strategy changed it (legs lengthened)
    stretch: dict | None = None  # {factor, added_m, …} when the strategy may lengthen legs


@dataclass
class Segmented:
    """The nine links (trimesh, robot frame, clearance applied) and the eight joints."""

    links: dict[str, trimesh.Trimesh]
    joints: list[JointFrame]
    split: LegSplit
    knee_curves: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


def upper_name(leg: str) -> str:
    """Link name of a leg's upper limb."""
    return f"{leg}_upper"


def lower_name(leg: str) -> str:
    """Link name of a leg's lower limb."""
    return f"{leg}_lower"


# --------------------------------------------------------------------------- helpers
def _significant(parts: list[Manifold], total: float, frac: float) -> tuple[list[Manifold], int]:
    keep = [p for p in parts if p.volume() >= frac * total]
    return keep, len(parts) - len(keep)


def _side_legs(man: Manifold, side: float, d: float, total: float, cfg: GeometryConfig) -> tuple[list[Manifold], int]:
    half = mo.keep_halfspace(man, np.array([0.0, side, 0.0]), d)
    return _significant(mo.components(half), total, cfg.min_leg_volume_fraction)


def _centroid(man: Manifold) -> np.ndarray:
    return np.asarray(mo.to_trimesh(man).center_mass, dtype=float)


def _name_side(legs: list[Manifold], side: float) -> dict[str, Manifold]:
    """Two legs on one side → {'FL': …, 'RL': …} (front = larger x)."""
    cs = [_centroid(m) for m in legs]
    order = np.argsort([-c[0] for c in cs])
    lr = "L" if side > 0 else "R"
    return {f"F{lr}": legs[order[0]], f"R{lr}": legs[order[1]]}


def _shoulder_vertical(name: str, leg: Manifold, side: float, d: float) -> JointFrame:
    tm = mo.to_trimesh(leg)
    prof = profile(tm, 1, side * (d + 1e-4))
    origin = prof.centroid.copy()
    origin[1] = side * d
    return JointFrame(
        name=f"{name}_shoulder",
        kind="shoulder",
        leg=name,
        parent="base_link",
        child=upper_name(name),
        origin=origin,
        rotation=shoulder_rotation_side(side),
        plane_axis=1,
        plane_value=side * d,
        child_dir=np.array([0.0, side, 0.0]),
        profile_area_m2=prof.area,
    )


def _try_vertical_cut(man: Manifold, d: float, cfg: GeometryConfig) -> tuple[Manifold, dict[str, Manifold], int]:
    total = man.volume()
    legs: dict[str, Manifold] = {}
    dropped = 0
    for side in (1.0, -1.0):
        parts, n_small = _side_legs(man, side, d, total, cfg)
        if len(parts) != 2:
            raise SplitFailed(f"the cut at y={side * d:+.3f} m leaves {len(parts)} leg piece(s) on that side, not 2")
        dropped += n_small
        legs.update(_name_side(parts, side))
    mid = mo.keep_halfspace(mo.keep_halfspace(man, np.array([0.0, 1.0, 0.0]), -d), np.array([0.0, -1.0, 0.0]), -d)
    base_parts, n_small = _significant(mo.components(mid), total, cfg.min_leg_volume_fraction)
    if len(base_parts) != 1:
        raise SplitFailed(f"the body between y=±{d:.3f} m falls into {len(base_parts)} pieces, not 1")
    return base_parts[0], legs, dropped + n_small


def _vertical_split(
    man: Manifold, d: float, strategy: str, reason: str, cfg: GeometryConfig, curves: dict
) -> LegSplit:
    base, legs, dropped = _try_vertical_cut(man, d, cfg)
    bmin = np.asarray(base.bounding_box()[:3])
    lo = np.asarray(man.bounding_box()[:3])
    hi = np.asarray(man.bounding_box()[3:])
    ground = float(lo[2])
    if bmin[2] < ground + cfg.knee_ground_margin_m:
        raise SplitFailed(
            f"the body between y=±{d:.3f} m reaches the ground (z={bmin[2]:.3f} m): the legs stand under the body"
        )
    for name, leg in legs.items():
        zmin = float(leg.bounding_box()[2])
        if zmin > ground + 0.25 * (hi[2] - lo[2]):
            raise SplitFailed(f"leg {name} cut at y=±{d:.3f} m does not reach the ground (lowest z={zmin:.3f} m)")
    shoulders = {n: _shoulder_vertical(n, legs[n], 1.0 if n.endswith("L") else -1.0, d) for n in LEGS}
    warnings = [f"{dropped} small piece(s) left by the shoulder cut were dropped"] if dropped else []
    base_tm = mo.to_trimesh(base)
    return LegSplit(
        strategy=strategy,
        reason=reason,
        base=base,
        legs=legs,
        shoulders=shoulders,
        planes=[{"kind": "shoulder", "axis": "y", "value_m": s * d} for s in (1.0, -1.0)],
        knee_top_z=float(base_tm.bounds[0, 2]),
        curves=curves,
        warnings=warnings,
    )


# --------------------------------------------------------------------------- strategies
def split_paper(mesh: trimesh.Trimesh, man: Manifold, cfg: GeometryConfig) -> LegSplit:
    """The paper's shoulder planes: nearest local minimum of the smoothed area curve along ±y."""
    step = cfg.slice_step_m
    sigma = cfg.smoothing_sigma_m / step
    curves: dict = {}
    candidates: list[tuple[float, str]] = []
    for side, key in ((1.0, "+y"), (-1.0, "-y")):
        extent = mesh.bounds[1, 1] if side > 0 else -mesh.bounds[0, 1]
        pos = np.arange(0.0, max(extent, step), step)
        areas, _ = area_curve(mesh, 1, side * pos)
        sm = smooth(areas, sigma)
        mins = [i for i in local_minima(sm, cfg.min_prominence) if pos[i] >= cfg.min_shoulder_offset_m]
        curves[key] = {"offset_m": pos.tolist(), "area_m2": areas.tolist(), "smoothed_m2": sm.tolist(), "minima": mins}
        candidates += [(float(pos[i]), key) for i in mins]
    if not candidates:
        raise SplitFailed("no local minimum of the cross-section area along ±y (legs do not spread sideways)")
    errors = []
    for d, key in sorted(candidates):
        try:
            other = "-y" if key == "+y" else "+y"
            reason = f"nearest area minimum at {key} {d:.3f} m, mirrored to {other}"
            return _vertical_split(man, d, "paper", reason, cfg, curves)
        except SplitFailed as exc:
            errors.append(f"{d:.3f} m: {exc}")
    raise SplitFailed("no area minimum gives base + 4 legs (" + "; ".join(errors[:3]) + ")")


def split_official(mesh: trimesh.Trimesh, man: Manifold, cfg: GeometryConfig) -> LegSplit:
    """The official code's variant: the first of ``official_steps`` offsets along y that cuts
    exactly base + two legs on each side."""
    extent = float(min(mesh.bounds[1, 1], -mesh.bounds[0, 1]))
    offsets = np.linspace(0.0, extent, cfg.official_steps + 2)[1:-1]
    errors = []
    for d in offsets:
        if d < cfg.min_shoulder_offset_m:
            continue
        try:
            reason = f"first of {cfg.official_steps} offsets that cuts 3 pieces per side: {d:.3f} m"
            return _vertical_split(man, float(d), "official", reason, cfg, {})
        except SplitFailed as exc:
            errors.append(str(exc))
    last = f" (last: {errors[-1]})" if errors else ""
    raise SplitFailed(f"none of {cfg.official_steps} offsets along ±y cuts two legs per side{last}")


def min_leg_height(cfg: GeometryConfig) -> float:
    """The shortest leg (shoulder plane to ground) that fits two joints with their clearances:
    the knee's ground margin, half a clearance under the knee, a full clearance plus 1 cm of
    upper limb above it, half a clearance under the shoulder, and one slicing step of knee search."""
    return cfg.knee_ground_margin_m + 1.5 * cfg.clearance_m + 0.01 + cfg.slice_step_m


def stretch_legs(mesh: trimesh.Trimesh, top_z: float, target: float) -> trimesh.Trimesh:
    """``mesh`` with everything below ``top_z`` lengthened downwards so that the lowest point is
    ``target`` below ``top_z`` (the augmentation's stretch: only the middle half of the height
    is stretched, so shoulders and feet keep their shape)."""
    from t2r.geometry.augment import stretch_points

    length = top_z - float(mesh.bounds[0, 2])
    out = mesh.copy()
    out.vertices = stretch_points(
        np.asarray(mesh.vertices), np.array([0.0, 0.0, top_z]), np.array([0.0, 0.0, -1.0]), length, target - length
    )
    return out


def _columns(man: Manifold, cfg: GeometryConfig):
    from t2r.geometry.columns import ColumnsFailed, find_columns

    try:
        return find_columns(man, cfg.slice_step_m)
    except ColumnsFailed as exc:
        raise SplitFailed(f"no four ground-reaching legs under the body ({exc})") from None


def _column_legs(man: Manifold, cols, h: float, cfg: GeometryConfig) -> tuple[dict[str, Manifold], Manifold, int]:
    """The four legs below the plane z=h (each the piece below h standing on its foot; a piece on
    two feet, legs touching, is split by the vertical plane half-way between their columns) and
    the body (everything else, including parts hanging below h)."""
    total = man.volume()
    below = mo.keep_halfspace(man, np.array([0.0, 0.0, -1.0]), -h)
    pieces = mo.components(below)
    owner: dict[str, int] = {}
    for name in LEGS:
        hits = [i for i, p in enumerate(pieces) if (p.slice(cols.foot_z) ^ cols.feet[name]).area() > 1e-10]
        if not hits:
            raise SplitFailed(f"leg {name}'s foot is not under the plane z={h:.3f} m")
        owner[name] = max(hits, key=lambda i: pieces[i].volume())
    legs: dict[str, Manifold] = {}
    for name in LEGS:
        piece = pieces[owner[name]]
        mates = [m for m in LEGS if m != name and owner[m] == owner[name]]
        me = cols.centres[name]
        for m in mates:
            other = cols.centres[m]
            normal = np.array([me[0] - other[0], me[1] - other[1], 0.0])
            mid = 0.5 * (me + other)
            piece = mo.keep_halfspace(piece, normal, float(normal[:2] @ mid))
        if mates:
            parts = [p for p in mo.components(piece) if (p.slice(cols.foot_z) ^ cols.feet[name]).area() > 1e-10]
            if not parts:
                raise SplitFailed(f"legs {name} and {', '.join(mates)} touch and cannot be separated")
            piece = max(parts, key=lambda p: p.volume())
        if piece.volume() < cfg.min_leg_volume_fraction * total * 0.2:
            raise SplitFailed(f"leg {name} below z={h:.3f} m holds only {piece.volume() * 1e6:.0f} cm³")
        legs[name] = piece
    above = man - mo.union_all(list(legs.values()))  # the body plus any piece below h that is not a leg
    base_parts, n_small = _significant(mo.components(above), total, cfg.min_leg_volume_fraction)
    if len(base_parts) != 1:
        raise SplitFailed(f"the body above z={h:.3f} m falls into {len(base_parts)} pieces")
    return legs, base_parts[0], n_small


def split_upright(mesh: trimesh.Trimesh, man: Manifold, cfg: GeometryConfig) -> LegSplit:
    """Legs standing under the body: the four ground-reaching columns (see
    :mod:`t2r.geometry.columns`), cut by the highest horizontal plane at which all four are
    still legs. Parts that hang between the legs or reach the ground off the corners (an udder,
    a tail, a low head) are not legs: they stay with the body, and what of them lies below the
    shoulder plane goes with its clearance cut (a warning gives the volume). Legs shorter than :func:`min_leg_height` are lengthened to
    it with the augmentation's stretch (at most ``MAX_LEG_STRETCH`` ×); the split then carries
    the stretched mesh and ``stretch`` says by how much."""
    z0 = float(mesh.bounds[0, 2])
    cols = _columns(man, cfg)
    h = cols.top_z
    need = min_leg_height(cfg)
    stretch = {"factor": 1.0, "added_m": 0.0}
    warnings = []
    if h - z0 < need - 1e-6:
        factor = need / max(h - z0, 1e-9)
        if factor > MAX_LEG_STRETCH:
            raise SplitFailed(
                f"the legs under the body are only {100 * (h - z0):.1f} cm tall; two joints with "
                f"{100 * cfg.clearance_m:.0f} cm clearances need {100 * need:.1f} cm, more than "
                f"{MAX_LEG_STRETCH:g}× longer"
            )
        stretched = stretch_legs(mesh, h, need + 1e-4)
        man2 = mo.to_manifold(stretched)
        if not mo.is_valid(man2):
            raise SplitFailed(f"lengthening the {100 * (h - z0):.1f} cm legs to {100 * need:.1f} cm broke the mesh")
        cols2 = _columns(man2, cfg)
        if abs(cols2.top_z - h) > 2 * cfg.slice_step_m:
            raise SplitFailed(
                f"the legs under the body are only {100 * (h - z0):.1f} cm tall and lengthening them moved "
                f"the shoulder plane (z={h:.3f} → {cols2.top_z:.3f} m)"
            )
        stretch = {
            "factor": round(factor, 4),
            "added_m": round(need + 1e-4 - (h - z0), 5),
            "leg_height_m": round(h - z0, 5),
            "min_leg_height_m": round(need, 5),
            "volume_added_cm3": round((man2.volume() - man.volume()) * 1e6, 2),
            "ground_z_m": float(stretched.bounds[0, 2]),
        }
        warnings.append(
            f"legs lengthened ×{factor:.2f} (+{100 * stretch['added_m']:.1f} cm) to fit two joints with "
            f"{100 * cfg.clearance_m:.0f} cm clearances"
        )
        mesh, man, cols = stretched, man2, cols2
    legs, base, n_small = _column_legs(man, cols, h, cfg)
    shoulders = {}
    for name, leg in legs.items():
        prof = profile(mo.to_trimesh(leg), 2, h - 1e-4)
        origin = prof.centroid.copy()
        origin[2] = h
        shoulders[name] = JointFrame(
            name=f"{name}_shoulder",
            kind="shoulder",
            leg=name,
            parent="base_link",
            child=upper_name(name),
            origin=origin,
            rotation=horizontal_rotation(down=True),
            plane_axis=2,
            plane_value=h,
            child_dir=np.array([0.0, 0.0, -1.0]),
            profile_area_m2=prof.area,
        )
    if n_small:
        warnings.append(f"{n_small} small piece(s) left by the shoulder cut were dropped")
    if cols.touching:
        warnings.append("touching legs separated: " + ", ".join(f"{a}/{b}" for a, b in cols.touching))
    if cols.rejected_ground_parts:
        warnings.append(f"{cols.rejected_ground_parts} ground-reaching part(s) that are not legs stay with the body")
    hanging = base.volume() - mo.keep_halfspace(base, np.array([0.0, 0.0, 1.0]), h + cfg.clearance_m / 2).volume()
    if hanging > cfg.min_leg_volume_fraction * man.volume():
        warnings.append(
            f"{hanging * 1e6:.0f} cm³ of the body below the shoulder plane (belly, udder, tail, head) "
            "are cut off with the shoulder clearance"
        )
    curves = {**cols.curves, "stop": cols.stop}
    return LegSplit(
        strategy="upright",
        reason=f"legs under the body: four ground-reaching columns cut at z={h:.3f} m ({cols.stop})",
        base=base,
        legs=legs,
        shoulders=shoulders,
        planes=[{"kind": "shoulder", "axis": "z", "value_m": h}],
        knee_top_z=h - cfg.clearance_m - 0.01,
        curves=curves,
        warnings=warnings,
        mesh=mesh if stretch["added_m"] else None,
        stretch=stretch,
    )


STRATEGIES: dict[str, Callable[[trimesh.Trimesh, Manifold, GeometryConfig], LegSplit]] = {
    "paper": split_paper,
    "official": split_official,
    "upright": split_upright,
}


def split_legs(mesh: trimesh.Trimesh, cfg: GeometryConfig) -> tuple[LegSplit, list[dict]]:
    """Split ``mesh`` (normalised, closed) with ``cfg.strategy``; returns the split and the log
    of every strategy tried. Raises PipelineError naming the step when nothing works."""
    man = mo.to_manifold(mesh)
    if not mo.is_valid(man):
        raise PipelineError("slicing: the mesh is not a closed manifold volume; run repair first")
    order = AUTO_ORDER if cfg.strategy == "auto" else (cfg.strategy,)
    attempts: list[dict] = []
    for name in order:
        try:
            split = STRATEGIES[name](mesh, man, cfg)
        except SplitFailed as exc:
            attempts.append({"strategy": name, "ok": False, "reason": str(exc)})
            continue
        attempts.append({"strategy": name, "ok": True, "reason": split.reason})
        return split, attempts
    detail = "; ".join(f"{a['strategy']}: {a['reason']}" for a in attempts)
    raise SplitRefused(f"slicing: could not separate four legs from the body ({detail})")


# --------------------------------------------------------------------------- knees + links
def find_knee(
    leg_mesh: trimesh.Trimesh, name: str, top_z: float, ground_z: float, cfg: GeometryConfig
) -> tuple[JointFrame, dict, list[str]]:
    """Knee of one leg: the horizontal section of maximum area between ``top_z`` and
    ``ground + margin + clearance/2``."""
    warnings = []
    lo = ground_z + cfg.knee_ground_margin_m + cfg.clearance_m / 2
    leg_top = float(leg_mesh.bounds[1, 2])
    hi = min(top_z, leg_top - cfg.clearance_m / 2 - 0.005)
    if hi - lo < cfg.slice_step_m:
        lo2 = max(float(leg_mesh.bounds[0, 2]) + cfg.clearance_m / 2 + 0.005, ground_z + cfg.clearance_m / 2 + 0.002)
        if hi - lo2 < 0:
            raise PipelineError(
                f"knee: leg {name} is {100 * (leg_top - ground_z):.1f} cm tall, too short for a knee with "
                f"{100 * cfg.clearance_m:.0f} cm clearance"
            )
        warnings.append(
            f"knee {name}: no room between the base bottom and {100 * cfg.knee_ground_margin_m:.0f} cm "
            "above ground; searched the leg's own height"
        )
        lo = lo2
    zs = np.arange(lo, hi + 1e-9, cfg.slice_step_m) if hi > lo else np.array([0.5 * (lo + hi)])
    areas, cents = area_curve(leg_mesh, 2, zs)
    sm = smooth(areas, cfg.smoothing_sigma_m / cfg.slice_step_m)
    # maximum area; near-ties (within 2 %, e.g. a straight leg) resolve to the middle of the tie
    tied = np.flatnonzero(sm >= sm.max() * 0.98)
    i = int(tied[np.argmin(np.abs(tied - tied.mean()))])
    if areas[i] <= 0:
        raise PipelineError(f"knee: leg {name} has no cross-section between z={lo:.3f} and {hi:.3f} m")
    frame = JointFrame(
        name=f"{name}_knee",
        kind="knee",
        leg=name,
        parent=upper_name(name),
        child=lower_name(name),
        origin=cents[i].copy(),
        rotation=horizontal_rotation(down=False),
        plane_axis=2,
        plane_value=float(zs[i]),
        child_dir=np.array([0.0, 0.0, -1.0]),
        profile_area_m2=float(areas[i]),
    )
    return frame, {"z_m": zs.tolist(), "area_m2": areas.tolist()}, warnings


def _clear(man: Manifold, joint: JointFrame, side: str, clearance: float) -> Manifold:
    """Keep the child (``side='child'``) or parent side of a joint plane, minus half the clearance."""
    d = joint.child_dir
    v = float(d[joint.plane_axis]) * joint.plane_value
    if side == "child":
        return mo.keep_halfspace(man, d, v + clearance / 2)
    return mo.keep_halfspace(man, -d, -v + clearance / 2)


def _link(man: Manifold, name: str, warnings: list[str], cfg: GeometryConfig) -> trimesh.Trimesh:
    parts = mo.components(man)
    if not parts:
        raise PipelineError(f"slicing: link {name} is empty after the {100 * cfg.clearance_m:.0f} cm joint clearance")
    total = sum(p.volume() for p in parts)
    keep = [p for p in parts if p.volume() >= 0.02 * total]
    if len(keep) < len(parts):
        warnings.append(f"{name}: dropped {len(parts) - len(keep)} sliver(s) left by the clearance cut")
    if len(keep) > 1:
        warnings.append(f"{name}: link is {len(keep)} separate pieces")
    tm = mo.to_trimesh(mo.union_all(keep))
    tm.merge_vertices()
    return tm


def segment(mesh: trimesh.Trimesh, split: LegSplit, cfg: GeometryConfig) -> Segmented:
    """Knees + clearance cuts → nine links (base_link, XX_upper, XX_lower) and eight joints,
    ordered per leg shoulder then knee. ``split.mesh``, when set (legs lengthened), replaces ``mesh``."""
    mesh = split.mesh if split.mesh is not None else mesh
    ground = float(mesh.bounds[0, 2])
    warnings = list(split.warnings)
    links: dict[str, trimesh.Trimesh] = {}
    joints: list[JointFrame] = []
    knee_curves = {}
    base = split.base
    planes = {}
    for sh in split.shoulders.values():  # one clearance cut per distinct shoulder plane
        planes.setdefault((sh.plane_axis, round(sh.plane_value, 9), tuple(sh.child_dir)), sh)
    for sh in planes.values():
        base = _clear(base, sh, "parent", cfg.clearance_m)
    links["base_link"] = _link(base, "base_link", warnings, cfg)
    for name in LEGS:
        sh = split.shoulders[name]
        leg = _clear(split.legs[name], sh, "child", cfg.clearance_m)
        leg_tm = mo.to_trimesh(split.legs[name])
        knee, curve, w = find_knee(leg_tm, name, split.knee_top_z, ground, cfg)
        warnings += w
        knee_curves[name] = curve
        links[upper_name(name)] = _link(_clear(leg, knee, "parent", cfg.clearance_m), upper_name(name), warnings, cfg)
        lower = _clear(split.legs[name], knee, "child", cfg.clearance_m)
        links[lower_name(name)] = _link(lower, lower_name(name), warnings, cfg)
        joints += [sh, knee]
    return Segmented(links=links, joints=joints, split=split, knee_curves=knee_curves, warnings=warnings)
