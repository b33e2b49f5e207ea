"""Find and read the robot that ``t2r fabricate`` prints.

``ROBOT`` may be a URDF file, a ``t2r robot`` folder (``robot.urdf`` or the URDF its
``report.json`` names), a ``t2r run`` folder (``run.json`` → ``best_robot``) or a ``t2r evolve``
folder (``summary.json`` → ``best.urdf``). :func:`read_robot` parses the URDF into its printed
links (visual mesh file, link origin in robot coordinates, inertial mass) and revolute joints.
Links are assumed parallel to the robot frame (rpy 0 on joints, as ``t2r robot`` writes them);
visual origins (xyz + rpy) are honoured.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from t2r.errors import InputError


@dataclass
class LinkPart:
    """One printed link: its name, visual mesh file, robot-frame origin and URDF mass."""

    name: str
    mesh_file: Path
    origin: np.ndarray
    visual_transform: np.ndarray
    mass_kg: float

    def mesh_robot_frame(self) -> trimesh.Trimesh:
        """The visual mesh in robot coordinates (metres)."""
        try:
            mesh = trimesh.load(self.mesh_file, force="mesh")
        except Exception as exc:  # noqa: BLE001 - any reader failure is bad input
            raise InputError(f"{self.mesh_file}: cannot read the mesh of link {self.name} ({exc})") from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise InputError(f"{self.mesh_file}: the mesh of link {self.name} is empty")
        mesh.apply_transform(self.visual_transform)
        mesh.apply_translation(self.origin)
        return mesh


@dataclass
class JointInfo:
    """A revolute joint: name, parent and child links, origin (robot frame) and axis."""

    name: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float


@dataclass
class RobotParts:
    """A parsed URDF: the printable links and the actuated joints, in file order."""

    urdf: Path
    name: str
    links: list[LinkPart] = field(default_factory=list)
    joints: list[JointInfo] = field(default_factory=list)


def _from_json(path: Path, keys: list[tuple[str, ...]]) -> str | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        raise InputError(f"{path}: not a readable JSON summary") from None
    for key in keys:
        v = data
        for k in key:
            v = v.get(k) if isinstance(v, dict) else None
        if isinstance(v, str) and v:
            return v
    return None


def resolve_urdf(robot: str | Path) -> Path:
    """The URDF file that ``robot`` (file or folder, see the module docstring) designates."""
    path = Path(robot).expanduser()
    if not path.exists():
        raise InputError(f"{path}: not found; give a URDF, a `t2r robot` folder or a `t2r run`/`t2r evolve` folder")
    if path.is_file():
        if path.suffix.lower() != ".urdf":
            raise InputError(f"{path}: not a URDF file (expected .urdf or a folder)")
        return path
    candidates: list[Path] = []
    for summary, keys in (("run.json", [("best_robot",)]), ("summary.json", [("best", "urdf"), ("best_robot",)]),
                          ("report.json", [("urdf",)])):
        if (path / summary).is_file():
            named = _from_json(path / summary, keys)
            if named:
                p = Path(named)
                candidates.append(p if p.is_absolute() else path / p)
                if summary == "report.json":  # a moved robot folder: its URDF by name
                    candidates.append(path / Path(named).name)
            elif summary != "report.json":
                raise InputError(f"{path / summary}: names no best robot (did the run finish its robot stages?)")
    candidates += [path / "robot.urdf", path / "best" / "robot" / "robot.urdf"]
    candidates += sorted(path.glob("*.urdf")) + sorted((path / "best" / "robot").glob("*.urdf"))
    for c in candidates:
        if c.is_file():
            return c
    if candidates[:1] and not candidates[0].is_file() and candidates[0].suffix == ".urdf":
        raise InputError(f"{path}: its summary names {candidates[0]}, which does not exist")
    raise InputError(f"{path}: no URDF found (expected robot.urdf, a report.json, run.json or summary.json)")


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    if not text:
        return np.full(n, default)
    try:
        vals = [float(v) for v in text.split()]
    except ValueError:
        raise InputError(f"bad number list {text!r} in the URDF") from None
    if len(vals) != n:
        raise InputError(f"expected {n} numbers, got {text!r} in the URDF")
    return np.asarray(vals)


def _transform(origin: ET.Element | None) -> np.ndarray:
    if origin is None:
        return np.eye(4)
    xyz = _floats(origin.get("xyz"), 3)
    rpy = _floats(origin.get("rpy"), 3)
    t = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
    t[:3, 3] = xyz
    return t


def _mesh_path(urdf: Path, filename: str) -> Path:
    rel = filename.split("://", 1)[-1]
    options = [Path(rel)] if Path(rel).is_absolute() else []
    options += [urdf.parent / rel, urdf.parent / "meshes" / Path(rel).name, urdf.parent / Path(rel).name]
    for c in options:
        if c.is_file():
            return c
    raise InputError(f"{urdf}: mesh {filename!r} not found next to the URDF")


ACTUATED = ("revolute", "continuous")  # the joint types that get a servo


def read_robot(robot: str | Path) -> RobotParts:
    """Parse the URDF that ``robot`` designates; InputError when it is not a printable robot."""
    from t2r.robot.urdf_loader import parse_urdf

    urdf = resolve_urdf(robot)
    root = parse_urdf(urdf)
    joints_el = [j for j in root.findall("joint") if j.get("type") in ACTUATED]
    parent_of: dict[str, tuple[str, np.ndarray]] = {}
    for j in root.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is None or child is None:
            raise InputError(f"{urdf}: joint {j.get('name')!r} lacks <parent> or <child>")
        parent_of[child.get("link", "")] = (parent.get("link", ""), _transform(j.find("origin"))[:3, 3])

    def world_origin(link: str, depth: int = 0) -> np.ndarray:
        if link not in parent_of or depth > 64:
            return np.zeros(3)
        p, off = parent_of[link]
        return world_origin(p, depth + 1) + off

    parts = RobotParts(urdf=urdf, name=root.get("name", urdf.stem))
    for link in root.findall("link"):
        name = link.get("name", "")
        vis = link.find("visual")
        mesh = vis.find("geometry/mesh") if vis is not None else None
        if mesh is None or not mesh.get("filename"):
            continue  # a link without a mesh is not printed
        scale = _floats(mesh.get("scale"), 3, 1.0)
        tf = _transform(vis.find("origin")) @ np.diag([*scale, 1.0])
        mass_el = link.find("inertial/mass")
        mass = float(mass_el.get("value", 0.0)) if mass_el is not None else 0.0
        parts.links.append(LinkPart(name, _mesh_path(urdf, mesh.get("filename")), world_origin(name), tf, mass))
    for j in joints_el:
        limit, axis_el = j.find("limit"), j.find("axis")
        child = j.find("child").get("link", "")
        parts.joints.append(JointInfo(
            name=j.get("name", ""), parent=j.find("parent").get("link", ""), child=child,
            origin=world_origin(child),
            axis=_floats(axis_el.get("xyz"), 3) if axis_el is not None else np.array([1.0, 0.0, 0.0]),
            lower=float(limit.get("lower", 0.0)) if limit is not None else 0.0,
            upper=float(limit.get("upper", 0.0)) if limit is not None else 0.0,
        ))
    if not parts.links:
        raise InputError(f"{urdf}: no link has a visual mesh; nothing to print")
    return parts
