"""URDF → MJCF through MuJoCo's own URDF importer (``mujoco.MjSpec``).

MuJoCo's URDF parser needs a ``<mujoco><compiler .../></mujoco>`` tag to find mesh files
(``meshdir`` + ``strippath``), keep the visual geoms (``discardvisual="false"``), fix doubtful
inertias (``balanceinertia``) and keep every link as its own body (``fusestatic="false"``).
We inject that tag, check every referenced mesh first (a missing mesh is an
:class:`~t2r.errors.InputError` naming it), and return the MJCF text plus the mesh bytes so
that PyMJCF (dm-control) can take it from there. The root link stays fixed to the world
here; the free-floating base joint is added when the robot is attached to an arena.

The peer robot used in the tests (``testdata/peer_urdf/example_frog``) comes from the
official Text2Robot repository (Apache-2.0, see ``LICENSE-Text2Robot-Apache-2.0``).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco

from t2r.errors import InputError


@dataclass(frozen=True)
class UrdfMjcf:
    """A URDF converted to MJCF: the XML text, its mesh assets and the source path."""

    xml: str
    assets: dict[str, bytes] = field(repr=False)
    source: Path
    robot_name: str


def _mesh_files(root: ET.Element, urdf_path: Path) -> list[tuple[str, Path]]:
    """(filename as written, resolved path) of every mesh the URDF references."""
    out: list[tuple[str, Path]] = []
    for mesh in root.iter("mesh"):
        name = mesh.get("filename")
        if not name:
            raise InputError(f"{urdf_path}: a <mesh> element has no filename attribute")
        rel = name.split("://", 1)[-1]  # package://robot/meshes/x.stl → robot/meshes/x.stl
        here = urdf_path.parent
        candidates = [here / rel, here / "meshes" / Path(rel).name, here / Path(rel).name]
        if rel.startswith("/"):
            candidates.insert(0, Path(rel))
        found = next((c for c in candidates if c.is_file()), None)
        if found is None:
            raise InputError(
                f"{urdf_path}: mesh '{name}' not found (looked in {here} and its meshes/ folder); "
                "copy the meshes next to the URDF"
            )
        out.append((name, found))
    return out


def parse_urdf(urdf_path: str | Path) -> ET.Element:
    """The ``<robot>`` element of a URDF file; :class:`InputError` when the file is missing, not
    XML, not a URDF or has no ``<link>``."""
    path = Path(urdf_path)
    if not path.is_file():
        raise InputError(f"{path}: URDF file not found")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(f"{path}: not valid XML ({exc}); fix or re-export the URDF") from None
    if root.tag != "robot":
        raise InputError(f"{path}: root element is <{root.tag}>, expected <robot>; is this a URDF?")
    if root.find("link") is None:
        raise InputError(f"{path}: the URDF has no <link>")
    return root


def urdf_to_mjcf(urdf_path: str | Path) -> UrdfMjcf:
    """Convert a URDF file into MJCF text + mesh assets (visuals kept, inertia balanced).

    Raises :class:`InputError` for a missing or unparsable URDF, a URDF without links, any
    missing mesh file, or a model MuJoCo refuses to compile.
    """
    path = Path(urdf_path)
    root = parse_urdf(path)
    meshes = _mesh_files(root, path)
    # All meshes of one folder are addressed by base name through the asset dict, so mesh
    # files may sit anywhere the URDF points to.
    assets: dict[str, bytes] = {}
    for name, found in meshes:
        base = Path(name.split("://", 1)[-1]).name
        data = found.read_bytes()
        if base in assets and assets[base] != data:
            raise InputError(f"{path}: two different meshes share the file name '{base}'; rename one")
        assets[base] = data
    for old in root.findall("mujoco"):
        root.remove(old)
    mj = ET.SubElement(root, "mujoco")
    ET.SubElement(
        mj,
        "compiler",
        strippath="true",
        balanceinertia="true",
        discardvisual="false",
        fusestatic="false",
        angle="radian",
    )
    text = ET.tostring(root, encoding="unicode")
    try:
        spec = mujoco.MjSpec.from_string(text, assets=assets)
        spec.compile()  # validates meshes/inertias now, with the URDF named in the error
    except (ValueError, mujoco.FatalError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: MuJoCo cannot load this URDF: {first}") from None
    xml = spec.to_xml()
    return UrdfMjcf(xml=xml, assets=assets, source=path, robot_name=root.get("name", path.stem))
