"""Crafted test creatures built from capsules and boxes with manifold3d (for tests, the
benchmark and adversarial checks). Units: metres; z up, x forward, legs along ±y."""

from __future__ import annotations

import numpy as np
import trimesh
from manifold3d import Manifold

from t2r.geometry import manifold_ops as mo


def capsule(p0, p1, radius: float, segments: int = 24) -> Manifold:
    """Convex hull of two spheres."""
    s = Manifold.sphere(radius, segments)
    return Manifold.batch_hull([s.translate(tuple(map(float, p0))), s.translate(tuple(map(float, p1)))])


def sprawled(
    body=(0.32, 0.16, 0.10), leg_radius: float = 0.022, reach: float = 0.10, height: float = 0.16, asym: float = 0.0
) -> trimesh.Trimesh:
    """Insect/frog-like: a rounded body and four legs going out sideways then down.
    ``asym`` shifts the right legs forward (m) to break the symmetry a little."""
    bx, by, bz = body
    parts = [capsule((-bx / 2 + by / 2, 0, 0), (bx / 2 - by / 2, 0, 0), by / 2)]
    parts.append(mo.box((-bx / 2, -by / 2 + 0.01, -bz / 2), (bx / 2, by / 2 - 0.01, bz / 2)))
    for sx in (1, -1):
        for sy in (1, -1):
            x = sx * bx * 0.32 + (asym if sy < 0 else 0.0)
            hip = (x, sy * by * 0.3, 0.0)
            knee = (x, sy * (by / 2 + reach), 0.0)
            foot = (x, sy * (by / 2 + reach + 0.01), -height)
            parts += [capsule(hip, knee, leg_radius), capsule(knee, foot, leg_radius)]
    return mo.to_trimesh(mo.union_all(parts))


def upright(body=(0.36, 0.16, 0.12), leg_radius: float = 0.024, leg_height: float = 0.20) -> trimesh.Trimesh:
    """Dog/horse-like: a body on four vertical legs under it (no area minimum along y)."""
    bx, by, bz = body
    parts = [capsule((-bx / 2 + bz / 2, 0, 0), (bx / 2 - bz / 2, 0, 0), bz / 2)]
    parts.append(mo.box((-bx / 2, -by / 2, -bz / 3), (bx / 2, by / 2, bz / 3)))
    for sx in (1, -1):
        for sy in (1, -1):
            top = (sx * bx * 0.36, sy * by * 0.3, 0.0)
            foot = (sx * bx * 0.36, sy * by * 0.3, -leg_height)
            parts.append(capsule(top, foot, leg_radius))
    return mo.to_trimesh(mo.union_all(parts))


def _ellipsoid(center, radii, segments: int = 32) -> Manifold:
    """An ellipsoid (a scaled sphere) centred at ``center``."""
    return Manifold.sphere(1.0, segments).scale(tuple(map(float, radii))).translate(tuple(map(float, center)))


def cow(
    body=(0.42, 0.18, 0.18),
    leg_radius: float = 0.015,
    leg_height: float = 0.24,
    udder: bool = True,
    tail: bool = True,
    low_head: bool = False,
) -> trimesh.Trimesh:
    """Cow-like: a deep body on four thin legs with cloven hooves, an udder hanging between the hind legs (about
    halfway to the ground), a tail hanging behind to a third of the leg height, and a neck and
    head in front; ``low_head`` lowers the head to graze the ground (a fifth ground-reaching part
    in front, between the front legs' line)."""
    bx, by, bz = body
    parts = [_ellipsoid((0, 0, 0), (bx / 2, by / 2, bz / 2))]
    for sx in (1, -1):
        for sy in (1, -1):
            x, y = sx * bx * 0.36, sy * by * 0.3
            parts.append(capsule((x, y, -0.2 * bz), (x, y, -leg_height), leg_radius))
            for toe in (1, -1):  # a cloven hoof: two toes with a narrow cleft
                toe_c = (x + 0.3 * leg_radius, y + toe * 0.68 * leg_radius, -leg_height + 0.6 * leg_radius)
                parts.append(_ellipsoid(toe_c, (1.3 * leg_radius, 0.55 * leg_radius, 0.75 * leg_radius), 16))
    if udder:
        parts.append(_ellipsoid((-bx * 0.16, 0, -bz / 2 - 0.02), (0.05, 0.045, 0.06)))
        for sx in (1, -1):
            for sy in (1, -1):
                xx, yy = -bx * 0.16 + sx * 0.02, sy * 0.02
                parts.append(capsule((xx, yy, -bz / 2 - 0.05), (xx, yy, -bz / 2 - 0.095), 0.008, 12))
    if tail:
        parts.append(capsule((-bx / 2 + 0.01, 0, 0.03), (-bx / 2 - 0.02, 0, -leg_height * 0.65), 0.008, 12))
        parts.append(_ellipsoid((-bx / 2 - 0.02, 0, -leg_height * 0.68), (0.015, 0.015, 0.03), 12))
    neck = (bx / 2 + 0.05, 0, (-leg_height + 0.03) if low_head else 0.12)
    parts.append(capsule((bx * 0.35, 0, 0.02), neck, 0.045))
    parts.append(_ellipsoid((neck[0] + 0.03, 0, neck[2] - 0.005), (0.07, 0.045, 0.045)))
    return mo.to_trimesh(mo.union_all(parts))


def knock_kneed(body=(0.36, 0.16, 0.12), leg_radius: float = 0.022, leg_height: float = 0.22) -> trimesh.Trimesh:
    """Dog-like with touching legs: the front legs bend inward so that their knees touch, and the
    hind legs stand close together, touching along their length."""
    bx, by, bz = body
    parts = [capsule((-bx / 2 + bz / 2, 0, 0), (bx / 2 - bz / 2, 0, 0), bz / 2)]
    parts.append(mo.box((-bx / 2, -by / 2, -bz / 3), (bx / 2, by / 2, bz / 3)))
    knee_z = -0.55 * leg_height
    for sy in (1, -1):
        xf, yf = bx * 0.36, sy * by * 0.3
        knee = (xf, sy * 0.95 * leg_radius, knee_z)
        parts += [capsule((xf, yf, 0.0), knee, leg_radius), capsule(knee, (xf, yf, -leg_height), leg_radius)]
        xr, yr = -bx * 0.36, sy * 0.9 * leg_radius
        parts.append(capsule((xr, sy * by * 0.2, 0.0), (xr, yr, -0.3 * leg_height), leg_radius))
        parts.append(capsule((xr, yr, -0.3 * leg_height), (xr, yr, -leg_height), leg_radius))
    return mo.to_trimesh(mo.union_all(parts))


def stubby(body=(0.34, 0.24, 0.2), leg_radius: float = 0.034, leg_height: float = 0.05) -> trimesh.Trimesh:
    """Cartoon animal: a round body on four short stubby legs (``leg_height`` below the belly),
    a round head in front."""
    bx, by, bz = body
    parts = [_ellipsoid((0, 0, 0), (bx / 2, by / 2, bz / 2))]
    parts.append(Manifold.sphere(0.085, 32).translate((bx / 2 + 0.03, 0.0, 0.07)))
    for sx in (1, -1):
        for sy in (1, -1):
            x, y = sx * bx * 0.28, sy * by * 0.26
            # the belly at this (x, y) is at -bz/2 * sqrt(1 - (2x/bx)^2 - (2y/by)^2)
            belly = -bz / 2 * float(np.sqrt(max(1 - (2 * x / bx) ** 2 - (2 * y / by) ** 2, 0.0)))
            parts.append(capsule((x, y, belly + leg_radius), (x, y, -bz / 2 - leg_height + leg_radius), leg_radius))
    return mo.to_trimesh(mo.union_all(parts))


def y_up(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """The same creature in a y-up frame (many exporters' convention): z → y, y → −z."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    return out


def blob(radii=(0.2, 0.12, 0.1)) -> trimesh.Trimesh:
    """A legless ellipsoid (must be rejected by slicing)."""
    s = trimesh.creation.icosphere(subdivisions=3)
    s.apply_scale(np.asarray(radii))
    return s
