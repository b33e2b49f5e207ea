"""Genome → robot: compose part-bank parts into a URDF and a PyMJCF model.

A :class:`~t2r.robot.genome.RobotGenome` names three designs of a :class:`PartBank`: the base
link (with its four shoulder joint frames), the upper limbs (with their knee frames) and the
lower limbs. Parts are stored in their own link frames, so composing them is a rigid shift:

* each upper limb is placed at the body's shoulder origin of its leg;
* each knee frame moves with its upper limb;
* each lower limb is placed at its (moved) knee origin, then lengthened by the genome's
  length step (``t2r.geometry.augment.stretch_limb``: +0.5 cm per step);
* joint axes are the genome's axis letter of each joint frame (shoulders: upper gene,
  knees: lower gene).

:func:`assemble_urdf` materialises the URDF once per genome hash under ``<bank>/robots/``;
:func:`assemble` returns the dm-control :class:`~t2r.robot.model.Robot` entity (PyMJCF) of it,
which the locomotion task and the batched env use like any URDF robot.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import trimesh

from t2r.config import GeometryConfig, SimConfig
from t2r.errors import InputError
from t2r.geometry.augment import stretch_limb
from t2r.geometry.joints import JointFrame
from t2r.geometry.mass import MassProperties
from t2r.geometry.partbank import PartBank
from t2r.geometry.slicing import LEGS, lower_name, upper_name
from t2r.geometry.urdf import LinkData, RobotModel, urdf_xml, write_meshes
from t2r.robot.genome import RobotGenome


def _design_parts(bank: PartBank, source: str) -> dict[str, str]:
    path = bank.root / "designs" / f"{source}.json"
    if not path.exists():
        known = sorted(p.stem for p in (bank.root / "designs").glob("*.json"))
        raise InputError(
            f"genome references design {source!r}, which is not in the part bank {bank.root} "
            f"(designs: {', '.join(known) or 'none'}); build it with `t2r robot`"
        )
    return json.loads(path.read_text())


def _load_part(bank: PartBank, part_id: str, source: str) -> dict:
    try:
        return bank.load_part(part_id)
    except FileNotFoundError:
        raise InputError(f"part {part_id} of design {source!r} is missing from {bank.root}/parts; rebuild the design") from None


def _link(meta: dict, part_dir: Path, name: str, origin: np.ndarray) -> LinkData:
    """A stored link placed with its frame origin at ``origin`` (robot coordinates)."""
    entry = meta["links"][name]
    try:
        visual = trimesh.load(part_dir / entry["visual"], force="mesh")
        hulls = [trimesh.load(part_dir / fn, force="mesh") for fn in entry["collision"]]
    except (OSError, ValueError) as exc:
        raise InputError(f"{part_dir}: cannot read the meshes of link {name} ({exc}); rebuild the design") from None
    visual.apply_translation(origin)
    for h in hulls:
        h.apply_translation(origin)
    m = entry["mass"]
    mass = MassProperties.from_dict(m, com=origin + np.asarray(m["com_m"], dtype=float))
    return LinkData(name=name, visual=visual, hulls=hulls, mass=mass, origin=np.asarray(origin, dtype=float))


def _frame(d: dict, shift: np.ndarray) -> JointFrame:
    return JointFrame(
        name=d["name"], kind=d["kind"], leg=d["leg"], parent=d["parent"], child=d["child"],
        origin=np.asarray(d["origin_m"], dtype=float) + shift, rotation=np.asarray(d["rotation"], dtype=float),
        plane_axis="xyz".index(d["plane"]["axis"]), plane_value=float(d["plane"]["value_m"]),
        child_dir=np.asarray(d["child_dir"], dtype=float), profile_area_m2=float(d.get("profile_area_cm2", 0.0)) / 1e4,
    )


def genome_model(genome: RobotGenome, bank: PartBank, cfg: GeometryConfig) -> RobotModel:
    """Compose the genome's parts into a nine-link, eight-joint :class:`RobotModel`."""
    parts = {}
    for kind, source in (("base", genome.body), ("upper", genome.upper.source), ("lower", genome.lower.source)):
        ids = _design_parts(bank, source)
        meta = _load_part(bank, ids[kind], source)
        parts[kind] = (meta, Path(meta["dir"]))
    base_meta, base_dir = parts["base"]
    upper_meta, upper_dir = parts["upper"]
    lower_meta, lower_dir = parts["lower"]
    shoulders = {d["leg"]: _frame(d, np.zeros(3)) for d in base_meta["joints"]}
    base_origin = np.asarray(base_meta["links"]["base_link"]["origin_m"], dtype=float)
    links = {"base_link": _link(base_meta, base_dir, "base_link", base_origin)}
    joints: list[JointFrame] = []
    for leg in LEGS:
        shoulder = shoulders[leg]
        up_name = upper_name(leg)
        up_origin_src = np.asarray(upper_meta["links"][up_name]["origin_m"], dtype=float)
        shift = shoulder.origin - up_origin_src
        links[up_name] = _link(upper_meta, upper_dir, up_name, shoulder.origin)
        knee_d = next(d for d in upper_meta["joints"] if d["leg"] == leg)
        knee = _frame(knee_d, shift)
        lo_name = lower_name(leg)
        lower = _link(lower_meta, lower_dir, lo_name, knee.origin)
        links[lo_name] = stretch_limb(lower, genome.lower.length_step * cfg.leg_length_step_m, cfg)
        joints += [shoulder, knee]
    return RobotModel(name=genome.name, links=links, joints=joints)


def assemble_urdf(genome: RobotGenome, bank: PartBank | str | Path, cfg: GeometryConfig | None = None) -> Path:
    """The genome's URDF, written once under ``<bank>/robots/<genome hash>/robot.urdf`` (atomic)."""
    bank = bank if isinstance(bank, PartBank) else PartBank(Path(bank))
    cfg = cfg or GeometryConfig()
    dest = bank.root / "robots" / genome.hash()
    urdf = dest / "robot.urdf"
    if urdf.exists():
        return urdf
    model = genome_model(genome, bank, cfg)
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.tmp-", dir=dest.parent))
    try:
        refs = write_meshes(model, tmp / "meshes")
        axes = {"shoulder": genome.upper.axis, "knee": genome.lower.axis}
        (tmp / "robot.urdf").write_text(urdf_xml(model, refs, "meshes/", axes, cfg))
        (tmp / "genome.json").write_text(genome.to_json())
        os.replace(tmp, dest)
    except OSError:
        shutil.rmtree(tmp, ignore_errors=True)
        if not urdf.exists():  # another process may have won the race
            raise
    return urdf


def assemble(genome: RobotGenome, bank: PartBank | str | Path, sim: SimConfig | None = None,
             geometry: GeometryConfig | None = None):
    """The genome as a dm-control :class:`~t2r.robot.model.Robot` entity (a PyMJCF model)."""
    from t2r.robot.model import Robot

    return Robot(assemble_urdf(genome, bank, geometry), sim or SimConfig())
