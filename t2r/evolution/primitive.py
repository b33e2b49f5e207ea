"""The primitive-geometry baseline (the paper's RoboGrammar comparison): quadrupeds of boxes and
capsules drawn from a small graph grammar, mass-matched to our robots and exported through the
same URDF path and part bank as the text robots.

The grammar follows the spirit of RoboGrammar's published rule set (Zhao et al., SIGGRAPH Asia
2020: a body chain of segments, symmetric limb pairs mounted on body segments, limbs as chains of
capsule links joined by hinges, limb links of a few discrete lengths and mount orientations),
restricted the way the paper restricted it: quadrupeds with two joints per leg and body lengths
similar to ours. A derivation applies these rules in order, each a seeded discrete choice::

    R1 body chain      S → segment (segment (segment))      1–3 body segments, joined rigidly
    R2 body segment    segment → box | capsule              length from SEGMENT_LENGTHS
    R3 cross-section   width × height of the chain          WIDTHS × HEIGHTS (capsules: radius h/2)
    R4 mount pair      front pair on the head segment, rear pair on the tail segment, each at a
                       position along it (front | middle | rear end); one mount height on the
                       side for all legs (top | middle | bottom)
    R5 upper link      capsule: length, radius, orientation (down angle 0/30/60/90°, sweep
                       −30/0/30° forward or back), per pair
    R6 joints          a hinge at the mount (shoulder) and one at the end of the upper link
                       (knee); axes are the genome's axis letters of the paper's joint frames
    R7 lower link      capsule from the knee to the ground: radius, outward tilt 0/15/30°; its
                       length is what reaches the ground from the body's clearance
    R8 clearance       body bottom above the ground, from CLEARANCES

A derivation is kept only when it passes the filter (the paper's "filtered ... to quadrupeds with
two joints per leg and similar body lengths"): body length within BODY_LENGTH_M, lower links
within LOWER_LENGTH_M, and at rest no link within MIN_GAP_M of the body or of another leg's links
(MuJoCo would otherwise start in contact: a base contact ends the episode). Everything else the
grammar allows is kept — legs on one side close together, links along a joint axis — because that
is what the baseline is.

Geometry is built in metres, z up, x forward, legs along ±y, feet at z = 0, then shifted so the
robot's origin is the centroid of its volume (the convention of our exporter, where the base
link's frame is the normalised mesh's centre of mass; ``ground_z_m`` in the report says where the
floor is). Joint frames follow :mod:`t2r.geometry.joints` (paper vertical-plane shoulders,
horizontal knees), so a genome's axis letters mean the same for primitive and text robots.

Masses: the hardware of our robots (the bill of materials ``t2r/data/bom.yaml`` placed as the mesh
pipeline places it: servos on each joint's parent link, horns on its child, electronics in the
base) plus the printed primitives. The printed density of
the body and the upper limbs is scaled so that the robot's total mass equals the target (the
mean mass of the text robots it is compared with, or any given mass); the lower limbs keep the
printed PLA density because length augmentation (:func:`t2r.geometry.augment.stretch_limb`)
recomputes their mass at that density. No servo pockets are cut (the primitives stay convex, so
each is its own collision hull and no CoACD is needed).

Output of :func:`generate_primitive_designs` (written atomically)::

    <out>/report.json                 seed, target mass, one row per design
    <out>/partbank/                   ONE shared part bank holding every design (pass it as --bank)
    <out>/<source>/robot.urdf         a `t2r robot`-like folder per design:
    <out>/<source>/meshes/step0/…     visual + collision STL
    <out>/<source>/variants/…         optional length/axis variants
    <out>/<source>/partbank/          this design alone
    <out>/<source>/report.json        grammar derivation, masses, density scale, joints
"""

from __future__ import annotations

import json
import math
import time
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np
import trimesh

from t2r.config import GeometryConfig
from t2r.errors import InputError
from t2r.geometry import manifold_ops as mo
from t2r.geometry.joints import JointFrame, horizontal_rotation, shoulder_rotation_side
from t2r.geometry.bom import bom_total_kg, load_bom
from t2r.geometry.mass import mass_properties, printed_mass_kg, robot_hardware
from t2r.geometry.partbank import PartBank
from t2r.geometry.slicing import LEGS, lower_name, upper_name
from t2r.geometry.pipeline import write_urdfs
from t2r.geometry.urdf import LinkData, RobotModel
from t2r.util.atomic import atomic_dir

# ----------------------------------------------------------------------------- the rule set's choices
N_SEGMENTS = (1, 2, 3)
SEGMENT_SHAPES = ("box", "capsule")
SEGMENT_LENGTHS = (0.10, 0.12, 0.14, 0.16, 0.20, 0.24)
WIDTHS = (0.10, 0.12, 0.14, 0.16)
HEIGHTS = (0.06, 0.08, 0.10)
MOUNT_POSITIONS = {"front": 0.85, "middle": 0.5, "rear": 0.15}  # fraction along the segment (rear end = 0)
MOUNT_HEIGHTS = {"top": 0.3, "middle": 0.0, "bottom": -0.3}  # × segment height, from its axis
UPPER_LENGTHS = (0.05, 0.07, 0.09, 0.11)
RADII = (0.015, 0.02, 0.025)
DOWN_ANGLES_DEG = (0, 30, 60, 90)
SWEEP_DEG = (-30, 0, 30)
LOWER_TILT_DEG = (0, 15, 30)
CLEARANCES = (0.06, 0.08, 0.10, 0.12)
# ----------------------------------------------------------------------------- the filter
BODY_LENGTH_M = (0.22, 0.42)
LOWER_LENGTH_M = (0.05, 0.22)
MIN_GAP_M = 0.01
STATIC_MARGIN_M = 0.02  # the centre of mass at least this far inside the feet's support polygon
SEGMENT_OVERLAP_M = 0.01
MAX_TRIES = 2000
CAPSULE_COUNT = (16, 16)
#: default target mass when neither a reference robot nor a mass is given (DESIGN §4: robot ≈ 2.2 kg)
DEFAULT_TARGET_MASS_KG = 2.2


@dataclass(frozen=True)
class Segment:
    """One body segment: ``box`` (length × width × height) or ``capsule`` (length incl. caps, radius h/2)."""

    shape: Literal["box", "capsule"]
    length: float


@dataclass(frozen=True)
class LimbPair:
    """A symmetric pair of legs: where it is mounted and its upper link."""

    segment: int
    position: str  # key of MOUNT_POSITIONS
    upper_length: float
    upper_radius: float
    down_deg: float
    sweep_deg: float


@dataclass(frozen=True)
class PrimitiveSpec:
    """One derivation of the grammar (every choice it made); JSON-ready through :meth:`to_dict`."""

    segments: tuple[Segment, ...]
    width: float
    height: float
    mount_height: str  # key of MOUNT_HEIGHTS
    front: LimbPair
    rear: LimbPair
    lower_radius: float
    lower_tilt_deg: float
    clearance: float
    tries: int = 1

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["segments"] = [asdict(s) for s in self.segments]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> PrimitiveSpec:
        return cls(
            segments=tuple(Segment(**s) for s in d["segments"]), width=d["width"], height=d["height"],
            mount_height=d["mount_height"], front=LimbPair(**d["front"]), rear=LimbPair(**d["rear"]),
            lower_radius=d["lower_radius"], lower_tilt_deg=d["lower_tilt_deg"], clearance=d["clearance"],
            tries=d.get("tries", 1),
        )


@dataclass
class Layout:
    """The derivation placed in space (feet at z = 0): body primitives and per-leg joint points."""

    boxes: list[tuple[np.ndarray, np.ndarray]]  # (lo, hi) of box segments
    capsules: list[tuple[np.ndarray, np.ndarray, float]]  # (p0, p1, radius) of capsule segments
    legs: dict[str, dict[str, Any]] = field(default_factory=dict)  # leg -> shoulder, knee, foot, radii
    body_length: float = 0.0


# ----------------------------------------------------------------------------- derivation
def _pick(rng: np.random.Generator, options):
    options = tuple(options)
    return options[int(rng.integers(len(options)))]


def _draw(rng: np.random.Generator) -> PrimitiveSpec:
    """One unfiltered derivation (rules R1–R8)."""
    n = int(_pick(rng, N_SEGMENTS))
    segments = tuple(Segment(_pick(rng, SEGMENT_SHAPES), float(_pick(rng, SEGMENT_LENGTHS))) for _ in range(n))
    width, height = float(_pick(rng, WIDTHS)), float(_pick(rng, HEIGHTS))
    mount_height = _pick(rng, MOUNT_HEIGHTS)
    if n == 1:  # both pairs on the one segment: the front pair ahead of the rear pair
        fpos, rpos = _pick(rng, [("front", "middle"), ("front", "rear"), ("middle", "rear")])
    else:
        fpos, rpos = _pick(rng, MOUNT_POSITIONS), _pick(rng, MOUNT_POSITIONS)

    def pair(seg: int, pos: str) -> LimbPair:
        return LimbPair(seg, pos, float(_pick(rng, UPPER_LENGTHS)), float(_pick(rng, RADII)),
                        float(_pick(rng, DOWN_ANGLES_DEG)), float(_pick(rng, SWEEP_DEG)))

    front, rear = pair(0, fpos), pair(n - 1, rpos)
    return PrimitiveSpec(segments, width, height, mount_height, front, rear, float(_pick(rng, RADII)),
                         float(_pick(rng, LOWER_TILT_DEG)), float(_pick(rng, CLEARANCES)))


def _seg_point_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distances of points ``p`` (K, 3) to the segment a–b."""
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _box_point_dist(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    d = np.maximum(np.maximum(lo - p, p - hi), 0.0)
    return np.linalg.norm(d, axis=1)


def _samples(a: np.ndarray, b: np.ndarray, k: int = 64) -> np.ndarray:
    return a + np.linspace(0.0, 1.0, k)[:, None] * (b - a)


def layout(spec: PrimitiveSpec) -> Layout:
    """Place the derivation: body chain along x (centred), shoulders on its sides, feet at z = 0."""
    h, w = spec.height, spec.width
    total = sum(s.length for s in spec.segments) - SEGMENT_OVERLAP_M * (len(spec.segments) - 1)
    z_axis = spec.clearance + h / 2
    x = total / 2
    spans = []  # (x_rear, x_front) per segment, head first
    for s in spec.segments:
        spans.append((x - s.length, x))
        x -= s.length - SEGMENT_OVERLAP_M
    boxes, caps = [], []
    for s, (x0, x1) in zip(spec.segments, spans):
        if s.shape == "box":
            boxes.append((np.array([x0, -w / 2, spec.clearance]), np.array([x1, w / 2, spec.clearance + h])))
        else:
            r = h / 2
            caps.append((np.array([x0 + r, 0.0, z_axis]), np.array([x1 - r, 0.0, z_axis]), r))
    out = Layout(boxes, caps, body_length=total)
    dz = MOUNT_HEIGHTS[spec.mount_height] * h
    for pair, legs in ((spec.front, ("FL", "FR")), (spec.rear, ("RL", "RR"))):
        seg = spec.segments[pair.segment]
        x0, x1 = spans[pair.segment]
        if seg.shape == "box":
            xm = x0 + MOUNT_POSITIONS[pair.position] * (x1 - x0)
            half = w / 2
        else:
            r = h / 2
            xm = (x0 + r) + MOUNT_POSITIONS[pair.position] * max(x1 - x0 - 2 * r, 0.0)
            half = math.sqrt(max(r * r - dz * dz, 0.0))
        down, sweep = math.radians(pair.down_deg), math.radians(pair.sweep_deg)
        tilt = math.radians(spec.lower_tilt_deg)
        for leg in legs:
            side = 1.0 if leg.endswith("L") else -1.0
            # the shoulder sits beside the body: the upper link's cap touches the side surface
            shoulder = np.array([xm, side * (half + pair.upper_radius), z_axis + dz])
            d_up = np.array([math.cos(down) * math.sin(sweep), side * math.cos(down) * math.cos(sweep), -math.sin(down)])
            knee = shoulder + pair.upper_length * d_up
            d_lo = np.array([0.0, side * math.sin(tilt), -math.cos(tilt)])
            lower_len = (knee[2] - spec.lower_radius) / math.cos(tilt)
            foot = knee + lower_len * d_lo  # the capsule's end centre: its bottom touches z = 0
            out.legs[leg] = {"shoulder": shoulder, "knee": knee, "foot": foot, "upper_r": pair.upper_radius,
                             "lower_r": spec.lower_radius, "lower_length": float(lower_len)}
    return out


def filter_reasons(spec: PrimitiveSpec, lay: Layout | None = None) -> list[str]:
    """Why a derivation fails the filter (empty when it is kept)."""
    lay = lay or layout(spec)
    why = []
    if not BODY_LENGTH_M[0] <= lay.body_length <= BODY_LENGTH_M[1]:
        why.append(f"body length {lay.body_length:.3f} m outside {BODY_LENGTH_M}")
    for s in spec.segments:
        if s.shape == "capsule" and s.length < spec.height + 0.02:
            why.append("capsule segment shorter than its diameter")
    for leg, g in lay.legs.items():
        if not LOWER_LENGTH_M[0] <= g["lower_length"] <= LOWER_LENGTH_M[1]:
            why.append(f"{leg} lower link {g['lower_length']:.3f} m outside {LOWER_LENGTH_M}")
        pts = _samples(g["knee"], g["foot"])
        body = [_box_point_dist(pts, lo, hi) for lo, hi in lay.boxes] + [
            _seg_point_dist(pts, a, b) - r for a, b, r in lay.capsules]
        if min(float(d.min()) for d in body) - g["lower_r"] < MIN_GAP_M:
            why.append(f"{leg} lower link within {MIN_GAP_M} m of the body")
    for side in "LR":  # links of the front and rear leg of one side must not touch at rest
        f, r = lay.legs[f"F{side}"], lay.legs[f"R{side}"]
        for a0, a1, ra in ((f["shoulder"], f["knee"], f["upper_r"]), (f["knee"], f["foot"], f["lower_r"])):
            for b0, b1, rb in ((r["shoulder"], r["knee"], r["upper_r"]), (r["knee"], r["foot"], r["lower_r"])):
                if float(_seg_point_dist(_samples(a0, a1), b0, b1).min()) - ra - rb < MIN_GAP_M:
                    why.append(f"front and rear {side} legs touch")
        if f["foot"][0] - r["foot"][0] < 2 * spec.lower_radius + MIN_GAP_M:
            why.append(f"{side} feet not ahead of each other")
    return sorted(set(why))


def derive(rng: np.random.Generator, max_tries: int = MAX_TRIES) -> PrimitiveSpec:
    """Draw derivations until one passes the geometric filter (the number drawn is kept in ``tries``)."""
    for i in range(1, max_tries + 1):
        spec = _draw(rng)
        if not filter_reasons(spec):
            return replace(spec, tries=i)
    raise RuntimeError(f"no primitive derivation passed the filter in {max_tries} tries")  # pragma: no cover


# ----------------------------------------------------------------------------- geometry and masses
def _capsule(p0: np.ndarray, p1: np.ndarray, r: float) -> trimesh.Trimesh:
    axis = np.asarray(p1, dtype=float) - np.asarray(p0, dtype=float)
    length = float(np.linalg.norm(axis))
    mesh = trimesh.creation.capsule(height=length, radius=r, count=list(CAPSULE_COUNT))
    mesh.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], axis / length))
    mesh.apply_translation((np.asarray(p0) + np.asarray(p1)) / 2)
    return mesh


def _box(lo: np.ndarray, hi: np.ndarray) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=hi - lo)
    mesh.apply_translation((lo + hi) / 2)
    return mesh


def _union(meshes: list[trimesh.Trimesh]) -> trimesh.Trimesh:
    return mo.to_trimesh(mo.union_all([mo.to_manifold(m) for m in meshes]))


def hardware_mass_kg(cfg: GeometryConfig | None = None) -> float:
    """The bill of materials' hardware (servos, horns, fasteners, electronics): what every robot
    carries besides its print, the same as the mesh pipeline's robots (``cfg`` is unused)."""
    return bom_total_kg(load_bom())


def primitive_model(
    spec: PrimitiveSpec, cfg: GeometryConfig, target_mass_kg: float, name: str = "robot"
) -> tuple[RobotModel, dict[str, Any]]:
    """The derivation as a nine-link, eight-joint :class:`RobotModel` of ``target_mass_kg``, + a report."""
    lay = layout(spec)
    body_parts = [_box(lo, hi) for lo, hi in lay.boxes] + [_capsule(a, b, r) for a, b, r in lay.capsules]
    meshes: dict[str, list[trimesh.Trimesh]] = {"base_link": body_parts}
    for leg in LEGS:
        g = lay.legs[leg]
        meshes[upper_name(leg)] = [_capsule(g["shoulder"], g["knee"], g["upper_r"])]
        meshes[lower_name(leg)] = [_capsule(g["knee"], g["foot"], g["lower_r"])]
    # origin = centroid of the robot's volume (our exporter's convention); the floor is then at ground_z
    centre = np.asarray(_union([m for ms in meshes.values() for m in ms]).center_mass, dtype=float)
    for ms in meshes.values():
        for m in ms:
            m.apply_translation(-centre)
    visuals = {n: (_union(ms) if len(ms) > 1 else ms[0].copy()) for n, ms in meshes.items()}
    ground_z = float(-centre[2])
    joints: list[JointFrame] = []
    for leg in LEGS:
        g = lay.legs[leg]
        side = 1.0 if leg.endswith("L") else -1.0
        sh, kn = g["shoulder"] - centre, g["knee"] - centre
        joints.append(JointFrame(
            name=f"{leg}_shoulder", kind="shoulder", leg=leg, parent="base_link", child=upper_name(leg), origin=sh,
            rotation=shoulder_rotation_side(side), plane_axis=1, plane_value=float(sh[1]),
            child_dir=np.array([0.0, side, 0.0]), profile_area_m2=math.pi * g["upper_r"] ** 2,
        ))
        joints.append(JointFrame(
            name=f"{leg}_knee", kind="knee", leg=leg, parent=upper_name(leg), child=lower_name(leg), origin=kn,
            rotation=horizontal_rotation(down=False), plane_axis=2, plane_value=float(kn[2]),
            child_dir=np.array([0.0, 0.0, -1.0]), profile_area_m2=math.pi * g["lower_r"] ** 2,
        ))
    # mass matching: scale the printed density of the body and upper limbs
    scaled = [n for n in visuals if not n.endswith("_lower")]
    lower_kg = sum(printed_mass_kg(visuals[n], cfg) for n in visuals if n.endswith("_lower"))
    scaled_kg = sum(printed_mass_kg(visuals[n], cfg) for n in scaled)  # linear in the PLA density
    printed_target = target_mass_kg - hardware_mass_kg(cfg) - lower_kg
    if printed_target <= 0:
        raise InputError(
            f"target mass {target_mass_kg:.3f} kg is below the hardware ({hardware_mass_kg(cfg):.3f} kg) plus the "
            f"lower limbs ({lower_kg:.3f} kg) of a primitive robot; give a larger target mass"
        )
    scale = printed_target / scaled_kg
    cfg_scaled = cfg.model_copy(update={"pla_density_g_cm3": cfg.pla_density_g_cm3 * scale})
    base_com = np.asarray(visuals["base_link"].center_mass, dtype=float)
    comps: dict[str, list] = {n: [] for n in visuals}  # the mesh pipeline's hardware, from the BOM
    for link, parts in robot_hardware(joints, np.array([0.0, 0.0, base_com[2]])).items():
        comps[link] += parts
    masses = {n: mass_properties(visuals[n], comps[n], cfg_scaled if n in scaled else cfg) for n in visuals}
    origins = {"base_link": np.zeros(3)}
    origins.update({j.child: np.asarray(j.origin, dtype=float) for j in joints})
    links = {
        n: LinkData(n, visuals[n], [m.copy() for m in meshes[n]], masses[n], origins[n])
        for n in ["base_link"] + [f(l) for l in LEGS for f in (upper_name, lower_name)]
    }
    model = RobotModel(name=name, links=links, joints=joints)
    total = float(sum(l.mass.mass for l in links.values()))
    report = {
        "generator": "primitive",
        "grammar": spec.to_dict(),
        "body_length_m": lay.body_length,
        "lower_length_m": {leg: g["lower_length"] for leg, g in lay.legs.items()},
        "target_mass_kg": float(target_mass_kg),
        "total_mass_kg": total,
        "hardware_mass_kg": hardware_mass_kg(cfg),
        "printed_mass_kg": float(sum(l.mass.printed_kg for l in links.values())),
        "density_scale": float(scale),
        "pla_density_g_cm3": {"body_and_upper": cfg.pla_density_g_cm3 * scale,  # before infill and shell
                              "lower": cfg.pla_density_g_cm3},
        "volume_cm3": float(sum(abs(v.volume) for v in visuals.values()) * 1e6),
        "ground_z_m": ground_z,
        "joints": [j.to_dict() for j in joints],
        "links": {n: {"volume_cm3": float(abs(visuals[n].volume) * 1e6), "hulls": len(meshes[n]),
                      **masses[n].to_dict()} for n in links},
        "warnings": [],
    }
    return model, report


def static_margin_m(model: RobotModel) -> float:
    """Distance of the centre of mass (x, y) inside the support polygon of the four feet (< 0: outside)."""
    total = sum(l.mass.mass for l in model.links.values())
    com = sum(l.mass.mass * np.asarray(l.mass.com) for l in model.links.values()) / total
    feet = {}
    for leg in LEGS:
        v = np.asarray(model.links[lower_name(leg)].visual.vertices)
        feet[leg] = v[v[:, 2] <= v[:, 2].min() + 1e-3, :2].mean(axis=0)
    poly = [feet["FL"], feet["RL"], feet["RR"], feet["FR"]]  # counter-clockwise seen from above
    margins = []
    for a, b in zip(poly, poly[1:] + poly[:1]):
        edge = b - a
        normal = np.array([-edge[1], edge[0]]) / max(float(np.linalg.norm(edge)), 1e-12)  # inward (CCW)
        margins.append(float((com[:2] - a) @ normal))
    return min(margins)


def design(
    rng: np.random.Generator, cfg: GeometryConfig, target_mass_kg: float, name: str = "robot",
    max_tries: int = MAX_TRIES,
) -> tuple[PrimitiveSpec, RobotModel, dict[str, Any]]:
    """Derive (filter included) and build until the robot also stands statically: its centre of mass at
    least :data:`STATIC_MARGIN_M` inside its feet. ``tries`` counts every derivation drawn."""
    tries = 0
    while tries < max_tries:
        spec = derive(rng, max_tries)
        tries += spec.tries
        model, report = primitive_model(replace(spec, tries=tries), cfg, target_mass_kg, name)
        margin = static_margin_m(model)
        if margin >= STATIC_MARGIN_M:
            report["static_margin_m"] = margin
            return replace(spec, tries=tries), model, report
    raise RuntimeError(f"no primitive robot stood statically in {max_tries} derivations")  # pragma: no cover


# ----------------------------------------------------------------------------- export
def urdf_mass_kg(urdf: str | Path) -> float:
    """Total mass of a URDF (sum of its links' inertial masses); InputError when unreadable."""
    path = Path(urdf)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise InputError(f"{path}: cannot read the reference robot ({exc})") from None
    masses = [float(m.get("value", 0.0)) for m in root.iter("mass")]
    if not masses or sum(masses) <= 0:
        raise InputError(f"{path}: the reference robot has no link masses")
    return float(sum(masses))


def bank_design_mass_kg(bank: str | Path, source: str) -> float:
    """Total mass of a part-bank design at length step 0 (its base, four uppers and four lowers)."""
    bank = PartBank(Path(bank))
    ids = json.loads((bank.root / "designs" / f"{source}.json").read_text())
    total = 0.0
    for kind in ("base", "upper", "lower"):
        meta = bank.load_part(ids[kind])
        total += sum(float(l["mass"]["mass_kg"]) for l in meta["links"].values())
    return total


def primitive_source(seed: int, index: int) -> str:
    """The part-bank design id of primitive design ``index`` of ``seed``."""
    return f"primitive-s{int(seed)}-{int(index):03d}"


def _write_design(model: RobotModel, report: dict, cfg: GeometryConfig, dest: Path, out_dest: Path,
                  source: str, variants: int) -> dict:
    rows = write_urdfs(model, dest, out_dest, "robot.urdf", variants, cfg)
    ids = PartBank(dest / "partbank").add_design(model, source)
    report = {**report, "urdf": str(out_dest / "robot.urdf"), "source": source, "variants": [r["urdf"] for r in rows],
              "variant_details": rows, "part_bank": {"dir": str(out_dest / "partbank"), **ids}}
    (dest / "report.json").write_text(json.dumps(report, indent=1))
    return report


def resolve_target_mass(target_mass_kg: float | None = None, reference_urdf: str | Path | None = None) -> float:
    """The mass to match: ``target_mass_kg``, else the reference URDF's total, else the paper's ≈ 2.2 kg."""
    if target_mass_kg is not None:
        if not (math.isfinite(target_mass_kg) and target_mass_kg > 0):
            raise InputError(f"target mass {target_mass_kg}: must be a positive number of kg")
        return float(target_mass_kg)
    if reference_urdf is not None:
        return urdf_mass_kg(reference_urdf)
    return DEFAULT_TARGET_MASS_KG


def generate_primitive_designs(
    n: int,
    seed: int,
    out_dir: str | Path,
    cfg: GeometryConfig | None = None,
    target_mass_kg: float | None = None,
    *,
    reference_urdf: str | Path | None = None,
    variants: int = 0,
) -> list[tuple[str, Path]]:
    """Generate ``n`` primitive quadrupeds into ``out_dir``; returns [(source id, robot.urdf path)].

    Design ``i`` is derived from ``numpy.random.default_rng([seed, i])`` alone, so the designs of a
    seed are the same whatever ``n`` is. The mass to match is ``target_mass_kg``, else the total
    mass of ``reference_urdf``, else :data:`DEFAULT_TARGET_MASS_KG`. Every design goes into the
    shared bank ``out_dir/partbank`` (and its own folder's ``partbank/``). ``variants`` URDF
    variants (length step × axis, as ``t2r robot --variants``) per design, default none.
    """
    cfg = cfg or GeometryConfig()
    if n < 1:
        raise InputError(f"--n {n}: generate at least one primitive robot")
    if not 0 <= variants <= 3 * cfg.leg_length_steps:
        raise InputError(f"--variants {variants}: must be between 0 and {3 * cfg.leg_length_steps}")
    target = resolve_target_mass(target_mass_kg, reference_urdf)
    out_dir = Path(out_dir)
    t0 = time.perf_counter()
    rows, result = [], []
    with atomic_dir(out_dir) as tmp:
        shared = PartBank(tmp / "partbank")
        for i in range(n):
            t1 = time.perf_counter()
            source = primitive_source(seed, i)
            spec, model, report = design(np.random.default_rng([int(seed), i]), cfg, target, name=source.replace("-", "_"))
            report = _write_design(model, report, cfg, tmp / source, out_dir / source, source, variants)
            shared.merge_from(PartBank(tmp / source / "partbank"))
            seconds = round(time.perf_counter() - t1, 4)
            rows.append({"source": source, "urdf": report["urdf"], "total_mass_kg": report["total_mass_kg"],
                         "density_scale": report["density_scale"], "body_length_m": report["body_length_m"],
                         "tries": spec.tries, "seconds": seconds})
            result.append((source, out_dir / source / "robot.urdf"))
        summary = {"generator": "primitive", "seed": int(seed), "n": int(n), "target_mass_kg": target,
                   "reference_urdf": str(reference_urdf) if reference_urdf else None,
                   "part_bank": str(out_dir / "partbank"), "designs": rows,
                   "seconds": round(time.perf_counter() - t0, 4)}
        (tmp / "report.json").write_text(json.dumps(summary, indent=1))
    return result
