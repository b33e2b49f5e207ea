"""URDF export: per-link visual STL (metres, link frame), CoACD collision hulls, inertials
(printed part + bill-of-materials hardware, :mod:`t2r.geometry.mass`), eight revolute joints
(servo limits, and the servo's passive ``<dynamics damping friction>`` so that any simulator
loading the file alone sees the same joint as ours, :func:`joint_dynamics`), materials, and the
``<mujoco><compiler/></mujoco>`` extension so ``mujoco.MjModel.from_xml_path`` loads the file directly.

Link frames are parallel to the robot frame (rpy = 0); a link's origin is the origin of the
joint that carries it (the base link's is the robot origin, the centre of mass of the
normalised mesh). A joint's axis is the chosen axis (x | y | z) of its joint frame expressed in
robot coordinates.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from t2r.config import GeometryConfig, SimConfig
from t2r.geometry.joints import JointFrame
from t2r.geometry.mass import MassProperties
from t2r.robot.servo import ServoSpec

MATERIALS = {
    "base_link": ("pla_body", "0.80 0.62 0.35 1.0"),
    "upper": ("pla_upper", "0.35 0.55 0.80 1.0"),
    "lower": ("pla_lower", "0.30 0.70 0.45 1.0"),
}


@dataclass
class LinkData:
    """One link in robot coordinates: visual mesh, convex collision hulls, mass properties."""

    name: str
    visual: trimesh.Trimesh
    hulls: list[trimesh.Trimesh]
    mass: MassProperties
    origin: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class RobotModel:
    """Everything the exporter needs: nine links and eight joints (per leg shoulder, knee)."""

    name: str
    links: dict[str, LinkData]
    joints: list[JointFrame]


def _fmt(v) -> str:
    return " ".join(f"{float(x):.6g}" for x in v)


def _material(link: str) -> tuple[str, str]:
    return MATERIALS["base_link"] if link == "base_link" else MATERIALS[link.split("_")[-1]]


def write_meshes(model: RobotModel, mesh_dir: Path) -> dict[str, dict]:
    """Write each link's visual and hull STLs (link frame, metres); returns file names."""
    mesh_dir.mkdir(parents=True, exist_ok=True)
    refs: dict[str, dict] = {}
    for name, link in model.links.items():
        vis = link.visual.copy()
        vis.apply_translation(-link.origin)
        vis.export(mesh_dir / f"{name}.stl")
        cols = []
        for i, hull in enumerate(link.hulls):
            h = hull.copy()
            h.apply_translation(-link.origin)
            fn = f"{name}_col{i}.stl"
            h.export(mesh_dir / fn)
            cols.append(fn)
        refs[name] = {"visual": f"{name}.stl", "collision": cols}
    return refs


def joint_dynamics(servo: ServoSpec | None = None) -> dict[str, float]:
    """The URDF ``<dynamics>`` of every joint, from the servo model the project's simulation uses.

    ``damping`` is the servo's back-EMF term effort/no_load_speed (N·m·s/rad), ``friction`` its
    gear train's dry friction (N·m): :class:`~t2r.robot.model.Robot` sets the same two values on
    its joints, so a plain simulator that loads the URDF sees the same passive joint.
    """
    servo = servo or ServoSpec.from_config(SimConfig())
    return {"damping": float(servo.back_emf_damping), "friction": float(servo.frictionloss)}


def urdf_xml(
    model: RobotModel, refs: dict[str, dict], mesh_prefix: str, axes: dict[str, str], cfg: GeometryConfig,
    servo: ServoSpec | None = None,
) -> str:
    """The URDF text. ``axes`` maps joint kind ('shoulder', 'knee') to a frame axis letter;
    joint dynamics come from ``servo`` (default: the ``sim`` config's servo, :func:`joint_dynamics`)."""
    dyn = joint_dynamics(servo)
    robot = ET.Element("robot", name=model.name)
    mj = ET.SubElement(robot, "mujoco")
    ET.SubElement(
        mj, "compiler", strippath="false", balanceinertia="true", discardvisual="false", fusestatic="false", angle="radian"
    )
    for mat, rgba in MATERIALS.values():
        ET.SubElement(ET.SubElement(robot, "material", name=mat), "color", rgba=rgba)
    for name, link in model.links.items():
        el = ET.SubElement(robot, "link", name=name)
        inert = ET.SubElement(el, "inertial")
        ET.SubElement(inert, "origin", xyz=_fmt(link.mass.com - link.origin), rpy="0 0 0")
        ET.SubElement(inert, "mass", value=f"{link.mass.mass:.6g}")
        I = link.mass.inertia
        ET.SubElement(
            inert, "inertia",
            ixx=f"{I[0, 0]:.6g}", ixy=f"{I[0, 1]:.6g}", ixz=f"{I[0, 2]:.6g}",
            iyy=f"{I[1, 1]:.6g}", iyz=f"{I[1, 2]:.6g}", izz=f"{I[2, 2]:.6g}",
        )
        vis = ET.SubElement(el, "visual", name=f"{name}_visual")
        ET.SubElement(vis, "origin", xyz="0 0 0", rpy="0 0 0")
        ET.SubElement(ET.SubElement(vis, "geometry"), "mesh", filename=f"{mesh_prefix}{refs[name]['visual']}")
        ET.SubElement(vis, "material", name=_material(name)[0])
        for i, fn in enumerate(refs[name]["collision"]):
            col = ET.SubElement(el, "collision", name=f"{name}_collision{i}")
            ET.SubElement(col, "origin", xyz="0 0 0", rpy="0 0 0")
            ET.SubElement(ET.SubElement(col, "geometry"), "mesh", filename=f"{mesh_prefix}{fn}")
    for j in model.joints:
        parent = model.links[j.parent]
        child = model.links[j.child]
        el = ET.SubElement(robot, "joint", name=j.name, type="revolute")
        ET.SubElement(el, "parent", link=j.parent)
        ET.SubElement(el, "child", link=j.child)
        ET.SubElement(el, "origin", xyz=_fmt(child.origin - parent.origin), rpy="0 0 0")
        ET.SubElement(el, "axis", xyz=_fmt(j.axis(axes[j.kind])))
        ET.SubElement(
            el, "limit",
            lower=f"{-cfg.joint_limit_rad:.6g}", upper=f"{cfg.joint_limit_rad:.6g}",
            effort=f"{cfg.joint_effort_nm:.6g}", velocity=f"{cfg.joint_velocity_rad_s:.6g}",
        )
        ET.SubElement(el, "dynamics", damping=f"{dyn['damping']:.6g}", friction=f"{dyn['friction']:.6g}")
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding="unicode") + "\n"


def mujoco_spec(urdf_path: Path, *, floating: bool = True, floor: bool = True, kp: float = 3.8, kd: float = 0.1):
    """Load a URDF into an ``mujoco.MjSpec``; optionally add a free joint, a floor and position
    actuators (PD, servo torque limit) on every hinge, with visual geoms made non-colliding."""
    import mujoco

    spec = mujoco.MjSpec.from_file(str(urdf_path))
    root = spec.worldbody.first_body()
    if floating:
        root.add_freejoint()
    if floor:
        spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], name="floor")
    for g in spec.geoms:
        if g.name.endswith("_visual"):
            g.contype = 0
            g.conaffinity = 0
            g.group = 1
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            damping = np.zeros(3)
            damping[0] = kd
            try:
                j.damping = kd
            except TypeError:  # MuJoCo ≥ 4: damping is a 3-vector (polynomial coefficients)
                j.damping = damping
            act = spec.add_actuator(name=f"{j.name}_pos", target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=kp)
            act.forcerange = [-3.8, 3.8]
            act.forcelimited = True
    return spec


def settle(urdf_path: Path, ground_z: float, seconds: float = 2.0, clearance: float = 0.005) -> dict:
    """Drop the robot (free base, joints held at 0 by position servos) from ``clearance`` above
    a floor and simulate ``seconds``; returns base height, uprightness and joint excursion."""
    import mujoco

    m = mujoco_spec(Path(urdf_path)).compile()
    d = mujoco.MjData(m)
    start = -float(ground_z) + clearance
    d.qpos[2] = start
    for _ in range(int(seconds / m.opt.timestep)):
        mujoco.mj_step(m, d)
    return {
        "finite": bool(np.all(np.isfinite(d.qpos))),
        "start_z_m": start,
        "base_z_m": float(d.xpos[1][2]),
        "up_z": float(d.xmat[1].reshape(3, 3)[2, 2]),
        "max_joint_rad": float(np.abs(d.qpos[7:]).max()),
        "n_actuators": int(m.nu),
    }
