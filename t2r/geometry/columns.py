"""Leg columns of an upright creature: the four ground-reaching columns under its body.

Used by the ``upright`` slicing strategy (:func:`t2r.geometry.slicing.split_upright`). Works on
horizontal cross-sections (manifold3d slices, split into connected regions), z up:

1. **Feet.** The section a little above the ground, its regions clustered across gaps under
   ``FOOT_GAP_M`` (a cloven hoof is one foot). Regions much smaller than the fourth largest (a
   tail tip, a teat) are not feet. One foot is chosen per corner of the footprint (front/rear ×
   left/right) by how far it sits out towards that corner; regions on the mid line (a head or
   a tail reaching the ground) lose to the legs. A region spanning both sides of the mid line
   where a corner has no foot (legs touching at the ground) is split across its long axis.
   Several probe heights are tried, so a foot a little above the ground is still found.
2. **Columns.** Marching up in ``slice_step_m`` steps, every region of the next section is
   matched to the regions of the previous one that it overlaps. A leg's column goes on while
   its regions overlap no other leg and no other part; other parts (an udder, a belly, a tail,
   a head) are tracked too. Two legs sharing a region whose area is not much more than their
   own (legs touching) stay two columns, the shared region split between them (Voronoi on
   their centres); a region that is much more (the body), or a leg meeting another part, ends
   the columns. The top is the last level at which all four are still legs.

Everything here is pure geometry (no config object): lengths in metres, areas in m².
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from manifold3d import CrossSection, Manifold

LEGS = ("FL", "FR", "RL", "RR")
CORNERS = {"FL": (1, 1), "FR": (1, -1), "RL": (-1, 1), "RR": (-1, -1)}
FOOT_GAP_M = 0.006  # regions of the ground section closer than this are one foot
FOOT_MIN_AREA = 0.15  # a foot has at least this fraction of the 4th largest ground region's area
TOUCH_FACTOR = 1.6  # legs sharing a region up to this × their own areas are touching, not the body
WAIST_RATIO = 0.75  # a ground region is two touching feet when its middle is narrower than this × its halves
ABSORB_FACTOR = 1.3  # a leg may absorb a small part (a dewclaw) growing its area up to this ×
_BIG = 100.0  # half-size (m) of the half-planes used to cut sections


class ColumnsFailed(Exception):
    """No four leg columns; the message says what the mesh lacks."""


@dataclass
class Region:
    """A connected region of a horizontal section: its shape, area (m²) and centroid (x, y)."""

    shape: CrossSection
    area: float
    centroid: np.ndarray


@dataclass
class Columns:
    """The four leg columns: foot regions (at ``foot_z``), the top level, and what was seen."""

    feet: dict[str, CrossSection]
    foot_z: float
    top_z: float
    centres: dict[str, np.ndarray]  # mean (x, y) of each column's sections
    stop: str  # why the columns end at top_z
    touching: list[tuple[str, str]] = field(default_factory=list)
    rejected_ground_parts: int = 0  # ground-reaching regions that are not feet (head, tail, …)
    split_feet: int = 0  # feet found by splitting a region shared by two touching legs
    curves: dict = field(default_factory=dict)


def region(shape: CrossSection) -> Region:
    """Area and centroid of a cross-section (outer contours counter-clockwise, holes clockwise)."""
    a = cx = cy = 0.0
    for poly in shape.to_polygons():
        p = np.asarray(poly, dtype=float)
        if len(p) < 3:
            continue
        q = np.roll(p, -1, axis=0)
        cr = p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]
        a += 0.5 * cr.sum()
        cx += ((p[:, 0] + q[:, 0]) * cr).sum() / 6.0
        cy += ((p[:, 1] + q[:, 1]) * cr).sum() / 6.0
    if abs(a) < 1e-14:
        if shape.is_empty():
            return Region(shape, 0.0, np.zeros(2))
        b = np.asarray(shape.bounds(), dtype=float)
        return Region(shape, 0.0, np.array([(b[0] + b[2]) / 2, (b[1] + b[3]) / 2]))
    return Region(shape, float(a), np.array([cx / a, cy / a]))


def regions_at(man: Manifold, z: float) -> list[Region]:
    """The connected regions of the section of ``man`` by the plane at height ``z``."""
    cs = man.slice(float(z))
    if cs.is_empty():
        return []
    return [r for r in (region(p) for p in cs.decompose()) if r.area > 0]


def half_plane(point: np.ndarray, normal: np.ndarray) -> CrossSection:
    """The (large) half-plane ``normal · (x − point) ≥ 0``."""
    n = np.asarray(normal, dtype=float)
    n = n / np.linalg.norm(n)
    t = np.array([-n[1], n[0]])
    p = np.asarray(point, dtype=float)
    pts = [p + _BIG * t, p - _BIG * t, p - _BIG * t + _BIG * n, p + _BIG * t + _BIG * n]  # counter-clockwise
    return CrossSection([np.array(pts)])


def _overlaps(a: CrossSection, b: CrossSection) -> bool:
    return (a ^ b).area() > 1e-10


def chord(shape: CrossSection, point: np.ndarray, direction: np.ndarray, width: float = 1e-3) -> float:
    """Length of the section of ``shape`` by the line through ``point`` along ``direction``."""
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    n = np.array([-d[1], d[0]])
    p = np.asarray(point, dtype=float)
    strip = half_plane(p - 0.5 * width * n, n) ^ half_plane(p + 0.5 * width * n, -n)
    return (shape ^ strip).area() / width


def split_touching(r: Region, max_waist: float = WAIST_RATIO) -> list[Region]:
    """Two touching feet → two regions, split across the region's long axis through its centroid;
    [] when the region has no waist there (narrower than ``max_waist`` × the halves' widths): one
    wide foot or a fin is not two legs."""
    pts = np.concatenate([np.asarray(p, dtype=float) for p in r.shape.to_polygons()])
    _, vecs = np.linalg.eigh(np.cov((pts - r.centroid).T))
    axis = vecs[:, -1]
    across = np.array([-axis[1], axis[0]])
    halves = [region(r.shape ^ half_plane(r.centroid, s * axis)) for s in (1.0, -1.0)]
    if any(h.area <= 0 for h in halves):
        return []
    waist = chord(r.shape, r.centroid, across)
    if waist > max_waist * min(chord(r.shape, h.centroid, across) for h in halves):
        return []
    return halves


# --------------------------------------------------------------------------- feet
def ground_regions(man: Manifold, z: float, gap: float = FOOT_GAP_M) -> list[Region]:
    """Regions of the section at ``z``, those closer than ``gap`` merged (a cloven hoof is one)."""
    cs = man.slice(float(z))
    if cs.is_empty():
        return []
    out = []
    for cluster in cs.offset(gap / 2).decompose():
        r = region(cs ^ cluster)
        if r.area > 0:
            out.append(r)
    return out


def _quadrant_pick(cands: list[Region]) -> dict[str, int]:
    """Index of the candidate nearest each corner: for corner (sx, sy), the candidate in that
    quadrant maximising min(sx·x̂, sy·ŷ) (x̂, ŷ normalised by the candidates' spread). The mid
    line is y = 0 (the sagittal plane); the front/rear divide is the middle of the candidates
    that sit off the mid line."""
    c = np.array([r.centroid for r in cands])
    ey = max(float(np.abs(c[:, 1]).max()), 1e-9)
    off = np.abs(c[:, 1]) > 0.25 * ey
    xs = c[off, 0]
    if len(xs) < 2 or np.ptp(xs) < 0.3 * np.ptp(c[:, 0]):  # off the mid line only at one end
        xs = c[:, 0]
    cx = 0.5 * (float(xs.min()) + float(xs.max()))
    ex = max(float(np.abs(c[:, 0] - cx).max()), 1e-9)
    picks: dict[str, int] = {}
    for name, (sx, sy) in CORNERS.items():
        best, score = -1, -np.inf
        for i, (x, y) in enumerate(c):
            u, v = sx * (x - cx) / ex, sy * y / ey
            if u <= 0 or v <= 0:
                continue
            s = min(u, v)
            if s > score:
                best, score = i, s
        if best >= 0:
            picks[name] = best
    return picks


def select_feet(cands: list[Region], allow_split: bool) -> tuple[dict[str, Region], int, int]:
    """One foot per corner from the ground regions → (feet by leg name, rejected regions, splits).
    Raises :class:`ColumnsFailed` when a corner has no foot."""
    if not cands:
        raise ColumnsFailed("nothing reaches the ground")
    n_ground = len(cands)
    by_area = sorted((r.area for r in cands), reverse=True)
    ref = by_area[min(3, len(by_area) - 1)]  # the 4th largest: a foot, even beside a big head on the ground
    cands = [r for r in cands if r.area >= FOOT_MIN_AREA * ref]
    splits = 0
    for _ in range(2):
        picks = _quadrant_pick(cands)
        missing = [n for n in LEGS if n not in picks]
        if not missing or not allow_split:
            break
        # a region over the mid line on the side of a missing corner: two touching legs
        sx = CORNERS[missing[0]][0]
        cx = float(np.mean([r.centroid[0] for r in cands]))
        spanning = [
            i for i, r in enumerate(cands)
            if r.shape.bounds()[1] < 0 < r.shape.bounds()[3] and sx * (r.centroid[0] - cx) > 0
        ] or [int(np.argmax([r.area for r in cands]))]
        i = max(spanning, key=lambda k: cands[k].area)
        halves = split_touching(cands[i])
        if len(halves) != 2:
            break
        cands = cands[:i] + halves + cands[i + 1 :]
        splits += 1
    picks = _quadrant_pick(cands)
    missing = [n for n in LEGS if n not in picks]
    if missing or len(set(picks.values())) != 4:
        raise ColumnsFailed(
            f"{len(cands)} part(s) reach the ground but none stands at the {', '.join(missing) or 'other'} "
            "corner(s) of the footprint"
        )
    return {n: cands[i] for n, i in picks.items()}, n_ground + splits - 4, splits


# --------------------------------------------------------------------------- columns
def _voronoi_part(shape: CrossSection, me: np.ndarray, others: list[np.ndarray]) -> CrossSection:
    out = shape
    for o in others:
        if np.linalg.norm(me - o) > 1e-9:
            out = out ^ half_plane(0.5 * (me + o), me - o)
    return out


def track_columns(
    man: Manifold, feet: dict[str, Region], z_start: float, z_end: float, step: float
) -> Columns:
    """March up from the foot regions at ``z_start`` until the columns join the body (see the
    module docstring); raises :class:`ColumnsFailed` when a column is lost or never ends."""
    legs = {n: feet[n].shape for n in LEGS}
    own = {n: feet[n].area for n in LEGS}
    last_c = {n: feet[n].centroid.copy() for n in LEGS}
    hist: dict[str, list] = {n: [feet[n].centroid.copy()] for n in LEGS}
    areas: dict[str, list[float]] = {n: [feet[n].area] for n in LEGS}
    others: list[CrossSection] = [  # parts of the section that are not legs (a head, a tail tip)
        r.shape for r in regions_at(man, z_start) if not any(_overlaps(r.shape, s) for s in legs.values())
    ]
    touching: set[tuple[str, str]] = set()
    zs = [z_start]
    top, stop = None, ""
    z = z_start
    while top is None:
        z += step
        if z >= z_end:
            raise ColumnsFailed("the four columns never join a body above them")
        regs = regions_at(man, z)
        owners = [[n for n in LEGS if _overlaps(r.shape, legs[n])] for r in regs]
        touches_other = [any(_overlaps(r.shape, o) for o in others) for r in regs]
        new: dict[str, list[CrossSection]] = {n: [] for n in LEGS}
        shared: set[str] = set()
        new_others = []
        for r, ow, to in zip(regs, owners, touches_other):
            if not ow:
                new_others.append(r.shape)
                continue
            mine = sum(own[n] for n in ow)
            if to and r.area > ABSORB_FACTOR * mine:
                legs_s = f"legs {', '.join(ow)} join" if len(ow) > 1 else f"leg {ow[0]} meets"
                top, stop = z - step, f"{legs_s} another part of the body at z={z:.3f} m"
                break
            if len(ow) == 1:
                new[ow[0]].append(r.shape)
                continue
            if r.area > TOUCH_FACTOR * mine:
                top, stop = z - step, f"legs {', '.join(ow)} join the body at z={z:.3f} m"
                break
            touching.update((a, b) for a in ow for b in ow if a < b)
            shared.update(ow)
            for n in ow:
                new[n].append(_voronoi_part(r.shape, last_c[n], [last_c[m] for m in ow if m != n]))
        if top is not None:
            break
        lost = [n for n in LEGS if not new[n]]
        if lost:
            raise ColumnsFailed(f"leg {lost[0]} ends at z={z:.3f} m without joining a body")
        for n in LEGS:
            shape = new[n][0]
            for s in new[n][1:]:
                shape = shape + s
            reg = region(shape)
            legs[n], own[n] = shape, reg.area
            areas[n].append(reg.area)
            hist[n].append(reg.centroid)
            if n not in shared:  # a leg sharing a region keeps the centre it had on its own
                last_c[n] = reg.centroid
        others = new_others
        zs.append(z)
    if top <= z_start:
        raise ColumnsFailed(f"the columns join the body just above the ground ({stop})")
    return Columns(
        feet={n: feet[n].shape for n in LEGS},
        foot_z=z_start,
        top_z=float(top),
        centres={n: np.mean(hist[n], axis=0) for n in LEGS},
        stop=stop,
        touching=sorted(touching),
        curves={"z_m": zs, "leg_area_m2": areas},
    )


def find_columns(man: Manifold, step: float, probes: tuple[float, ...] = (0.03, 0.06, 0.1)) -> Columns:
    """Feet (tried at ``probes`` × the height above the ground, without and then with splitting
    touching feet) and their columns; the first probe that gives four columns wins."""
    lo, hi = np.asarray(man.bounding_box()[:3]), np.asarray(man.bounding_box()[3:])
    z0, height = float(lo[2]), float(hi[2] - lo[2])
    errors = []
    for allow_split in (False, True):
        for p in probes:
            zf = z0 + max(p * height, step / 2)
            try:
                feet, rejected, splits = select_feet(ground_regions(man, zf), allow_split)
                cols = track_columns(man, feet, zf, float(hi[2]), step)
            except ColumnsFailed as exc:
                errors.append(f"{100 * (zf - z0):.1f} cm above the ground: {exc}")
                continue
            cols.rejected_ground_parts, cols.split_feet = rejected, splits
            return cols
    raise ColumnsFailed("; ".join(dict.fromkeys(errors[-2:])))
