"""The robot as a dm-control composer Entity (PyMJCF), the default arena and the scene.

:class:`Robot` wraps any URDF robot (ours or a peer's): every hinge joint gets the servo of
:mod:`t2r.robot.servo` (position actuator with kp/kd and torque limit, back-EMF damping, joint
range), collision comes from the convex hulls of the link meshes (``maxhullvert`` caps the
hull size), self-collision is on (MuJoCo already skips parent–child pairs), the feet (leaf
links) and the base get contact sensors, every actuator a force sensor, and the base an IMU
site with gyro/accelerometer/velocimeter. :func:`build_scene` attaches it with a free joint to an
arena (flat plane by default, or any pre-built arena entity) and sets the physics options;
:class:`SceneIndex` holds the addresses the numpy code needs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from t2r.util.dm import composer, mjcf

from t2r.config import SimConfig
from t2r.errors import InputError
from t2r.robot.servo import ServoSpec
from t2r.robot.urdf_loader import urdf_to_mjcf

# Collision bits: with self-collision off the robot's geoms get contype 2 / conaffinity 1, so
# robot–robot pairs fail the (contype & conaffinity) test both ways while default world geoms
# (1/1) still collide with the robot.
_NO_SELF_COLLISION = (2, 1)


class Robot(composer.Entity):
    """A URDF robot as a composer Entity with the servo model on every hinge joint."""

    def _build(self, urdf_path: str | Path, cfg: SimConfig | None = None) -> None:  # type: ignore[override]
        cfg = cfg or SimConfig()
        self.servo = ServoSpec.from_config(cfg)
        conv = urdf_to_mjcf(urdf_path)
        self.source = conv.source
        root = mjcf.from_xml_string(conv.xml, assets=conv.assets, model_dir=str(conv.source.parent))
        root.model = "robot"
        self._mjcf_root = root
        bodies = list(root.worldbody.body)
        if len(bodies) != 1:
            raise InputError(f"{urdf_path}: expected one root link, found {len(bodies)}")
        self.base = bodies[0]
        for mesh in root.asset.mesh:
            if cfg.maxhullvert > 0:
                mesh.maxhullvert = max(cfg.maxhullvert, 4)
        self.joints = [j for j in root.find_all("joint") if (j.type or "hinge") == "hinge"]
        if not self.joints:
            raise InputError(f"{urdf_path}: the robot has no revolute joints to actuate")
        servo = self.servo
        self.actuators = []
        for joint in self.joints:
            joint.range = [-servo.joint_range, servo.joint_range]
            joint.limited = "true"
            joint.damping = servo.back_emf_damping
            joint.armature = servo.armature
            joint.frictionloss = servo.frictionloss
            act = root.actuator.add(
                "position",
                name=f"servo_{joint.name}",
                joint=joint,
                kp=servo.kp,
                kv=servo.kd,
                forcelimited="true",
                forcerange=[-servo.effort, servo.effort],
                ctrllimited="true",
                ctrlrange=[-servo.joint_range, servo.joint_range],
            )
            self.actuators.append(act)
        for geom in root.find_all("geom"):
            is_collision = geom.contype is None or geom.contype != 0 or (geom.conaffinity or 0) != 0
            if is_collision and not cfg.self_collision:
                geom.contype, geom.conaffinity = _NO_SELF_COLLISION
            if is_collision:
                geom.condim = 3
        self.feet = [b for b in root.find_all("body") if not list(b.body)]
        self.imu_site = self.base.add("site", name="imu", pos=[0, 0, 0], size=[0.01], group=4)
        sensor = root.sensor
        self.foot_sensors = [
            sensor.add("contact", name=f"contact_{b.name}", body1=b, data="found", num=1) for b in self.feet
        ]
        self.base_sensor = sensor.add("contact", name="contact_base", body1=self.base, data="found", num=1)
        self.force_sensors = [
            sensor.add("actuatorfrc", name=f"frc_{a.name}", actuator=a) for a in self.actuators
        ]
        sensor.add("gyro", name="imu_gyro", site=self.imu_site)
        sensor.add("accelerometer", name="imu_acc", site=self.imu_site)
        sensor.add("velocimeter", name="imu_vel", site=self.imu_site)

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        """The robot's MJCF root."""
        return self._mjcf_root


class FlatArena(composer.Entity):
    """The default world: a flat plane (friction 1, condim 3) and a light."""

    def _build(self, size_m: float = 50.0) -> None:  # type: ignore[override]
        root = mjcf.RootElement(model="arena")
        root.asset.add(
            "texture", name="grid", type="2d", builtin="checker",
            rgb1=[0.2, 0.3, 0.4], rgb2=[0.3, 0.4, 0.5], width=256, height=256,
        )
        root.asset.add("material", name="grid", texture="grid", texrepeat=[20, 20], reflectance=0.1)
        root.worldbody.add(
            "geom", name="floor", type="plane", size=[size_m, size_m, 0.1], material="grid", condim=3
        )
        root.worldbody.add("light", pos=[0, 0, 3], dir=[0, 0, -1], directional="true")
        self._mjcf_root = root

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        """The arena's MJCF root."""
        return self._mjcf_root


class MjcfArena(composer.Entity):
    """Wrap a pre-built arena MJCF root (e.g. a terrain of tiles) as a composer Entity."""

    def _build(self, root: mjcf.RootElement) -> None:  # type: ignore[override]
        self._mjcf_root = root

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        """The arena's MJCF root."""
        return self._mjcf_root


def apply_physics_options(root: mjcf.RootElement, cfg: SimConfig) -> None:
    """Timestep, integrator and solver options on the scene root.

    Warm-starting is disabled so that the full physics state (time, qpos, qvel) determines the
    next step exactly: ``mujoco.rollout`` restarts each call from that state, and the batched
    env must match the dm-control task step for step.
    """
    root.option.timestep = cfg.dt
    root.option.integrator = cfg.integrator
    root.option.iterations = cfg.solver_iterations
    root.option.ls_iterations = cfg.ls_iterations
    root.option.flag.warmstart = "disable"


@dataclass
class Scene:
    """A robot attached (free-floating) to an arena; ``root`` is what composer compiles."""

    arena: composer.Entity
    robot: Robot
    cfg: SimConfig

    @property
    def root(self) -> mjcf.RootElement:
        """The scene's MJCF root (the arena's)."""
        return self.arena.mjcf_model

    def physics(self) -> mjcf.Physics:
        """Compile the scene into a dm-control Physics (same path composer takes)."""
        return mjcf.Physics.from_mjcf_model(self.root)


def build_scene(
    robot_urdf: str | Path,
    cfg: SimConfig | None = None,
    arena: composer.Entity | mjcf.RootElement | None = None,
) -> Scene:
    """Load the robot, attach it with a free joint to ``arena`` (flat plane by default)."""
    cfg = cfg or SimConfig()
    robot = Robot(robot_urdf, cfg)
    if arena is None:
        arena = FlatArena()
    elif isinstance(arena, mjcf.RootElement):
        arena = MjcfArena(arena)
    frame = arena.attach(robot)
    frame.add("freejoint", name="root")
    apply_physics_options(arena.mjcf_model, cfg)
    return Scene(arena=arena, robot=robot, cfg=cfg)


@dataclass(frozen=True)
class SceneIndex:
    """Addresses into qpos/qvel/sensordata/ctrl of a compiled scene, plus spawn geometry."""

    nq: int
    nv: int
    nu: int
    base_qpos: int  # free joint: pos (3) + quat (4)
    base_qvel: int  # world linear (3) + local angular (3)
    joint_qpos: np.ndarray
    joint_qvel: np.ndarray
    foot_sensor: np.ndarray
    base_sensor: int
    force_sensor: np.ndarray
    default_joint_pos: np.ndarray
    spawn_height: float  # base z above ground for the default pose, m
    size_m: float  # largest bounding-box extent of the robot, m
    joint_names: tuple[str, ...]
    foot_names: tuple[str, ...]
    foot_body: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))  # body ids of the feet

    @property
    def n_joints(self) -> int:
        """Number of actuated joints."""
        return len(self.joint_qpos)


def is_collision_geom(m: mujoco.MjModel, g: int) -> bool:
    """Whether geom ``g`` takes part in collisions (contype or conaffinity set)."""
    return not (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0)


def geom_world_points(m: mujoco.MjModel, d: mujoco.MjData, g: int) -> np.ndarray:
    """World-frame points (K, 3) bounding geom ``g`` after kinematics: a mesh's vertices, else its AABB corners."""
    if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        v = m.mesh_vert[m.mesh_vertadr[mid] : m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
    else:
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        v = m.geom_aabb[g, :3] + corners * m.geom_aabb[g, 3:]
    return v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]


def scene_index(scene: Scene, physics: mjcf.Physics) -> SceneIndex:
    """Resolve the addresses of ``scene`` in ``physics`` and measure the spawn height."""
    robot = scene.robot
    m = physics.model.ptr
    # The free joint lives on the attachment frame of the arena.
    free_joints = [j for j in scene.root.find_all("joint") if j.tag == "freejoint"]
    if len(free_joints) != 1:
        raise InputError(
            f"{robot.source}: expected exactly one free joint in the scene, found {len(free_joints)}"
        )
    free = physics.bind(free_joints[0])
    jq = np.array([physics.bind(j).qposadr for j in robot.joints]).ravel()
    jv = np.array([physics.bind(j).dofadr for j in robot.joints]).ravel()
    adr = lambda s: int(physics.bind(s).adr)  # noqa: E731
    default = np.zeros(len(robot.joints))
    # spawn height: lowest collision point with the base at the origin and joints at default
    d = mujoco.MjData(m)
    d.qpos[int(free.qposadr) : int(free.qposadr) + 7] = [0, 0, 0, 1, 0, 0, 0]
    d.qpos[jq] = default
    mujoco.mj_kinematics(m, d)
    robot_body_ids = {int(physics.bind(b).element_id) for b in robot.mjcf_model.find_all("body")}
    robot_body_ids.add(int(physics.bind(robot.base).element_id))
    pts = [geom_world_points(m, d, g) for g in range(m.ngeom)
           if m.geom_bodyid[g] in robot_body_ids and is_collision_geom(m, g)]
    if not pts:
        raise InputError(f"{robot.source}: the robot has no collision geometry")
    allp = np.concatenate(pts)
    return SceneIndex(
        nq=m.nq,
        nv=m.nv,
        nu=m.nu,
        base_qpos=int(free.qposadr),
        base_qvel=int(free.dofadr),
        joint_qpos=jq,
        joint_qvel=jv,
        foot_sensor=np.array([adr(s) for s in robot.foot_sensors]),
        base_sensor=adr(robot.base_sensor),
        force_sensor=np.array([adr(s) for s in robot.force_sensors]),
        default_joint_pos=default,
        spawn_height=float(-allp[:, 2].min() + scene.cfg.spawn_clearance),
        size_m=float((allp.max(0) - allp.min(0)).max()),
        joint_names=tuple(j.name for j in robot.joints),
        foot_names=tuple(b.name for b in robot.feet),
        foot_body=np.array([int(physics.bind(b).element_id) for b in robot.feet], dtype=np.int64),
    )
