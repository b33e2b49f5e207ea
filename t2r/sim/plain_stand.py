"""Stand test in plain simulators: does a URDF stand still as it is, without our servo model?

A user of another simulator gets only the URDF. These functions load it the way such a user
would, put the robot's lowest collision point ``clearance_m`` above a flat floor in the zero
pose, let it settle onto its legs for ``settle_s`` (the paper's soft gains let the legs give a
little under the robot's weight) and then hold the zero pose for ``seconds``:

* :func:`stand_in_mujoco` — ``MjSpec`` from the URDF (the standard ``<mujoco><compiler>``
  tag is injected by :func:`t2r.robot.urdf_loader.urdf_to_mjcf`), a free joint, a floor, one
  position actuator per hinge with the paper's gains (kp 3.8 N·m/rad, kv 0.1 N·m·s/rad, force
  ±3.8 N·m); MuJoCo's defaults otherwise (2 ms step, Euler integrator), no damping beyond the
  URDF's ``<dynamics>``.
* :func:`stand_in_pybullet` — ``loadURDF`` with ``URDF_USE_INERTIA_FROM_FILE`` on a plane,
  PyBullet's default 1/240 s step. ``control="position"`` (default) holds the joints with
  PyBullet's own position servo (``POSITION_CONTROL``, force limit ±3.8 N·m, PyBullet's default
  gains — its gains are per-step, not N·m/rad, so the paper's numbers do not carry over);
  ``control="torque"`` applies the paper's PD in SI units as joint torques. PyBullet adds the
  URDF's joint damping as an explicit torque (forward Euler), which is unstable for any light
  limb once damping·dt/I > 2 (for 0.86 N·m·s/rad at 1/240 s: I < 1.8e-3 kg·m², i.e. every real
  limb), and so is the explicit kv 0.1 for limbs under ≈ 2e-4 kg·m²: in torque mode a URDF with
  the servo's damping cannot stand in PyBullet, whatever its masses.

Both return :class:`StandResult`; ``stands`` means finite, upright and max |q̇| < 1 rad/s over
the ``seconds`` after settling.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

KP, KV, EFFORT = 3.8, 0.1, 3.8  # the paper's gains (DESIGN §4)
MAX_JOINT_SPEED = 1.0  # rad/s: "stands without moving"


@dataclass(frozen=True)
class StandResult:
    """What happened while holding the zero pose; speeds in rad/s, heights in m.

    ``max_joint_speed`` is over the ``seconds`` after settling, ``settle_max_joint_speed``
    over the settling; ``base_drop_m`` is how far the base sank over the ``seconds`` after
    settling.
    """

    simulator: str
    control: str
    seconds: float
    finite: bool
    max_joint_speed: float
    settle_max_joint_speed: float
    final_joint_speed: float
    max_joint_rad: float
    base_drop_m: float
    up_z: float

    @property
    def stands(self) -> bool:
        """Finite, base upright (z axis within ~45° of vertical), joints still (< 1 rad/s)."""
        return self.finite and self.up_z > 0.7 and self.max_joint_speed < MAX_JOINT_SPEED

    def to_dict(self) -> dict:
        """JSON-ready dict (with ``stands``)."""
        return {**asdict(self), "stands": self.stands}


class _Tracker:
    """Max joint speeds in the settling and standing phases; notices non-finite states."""

    def __init__(self, settle_steps: int) -> None:
        self.settle_steps = settle_steps
        self.settle = 0.0
        self.stand = 0.0
        self.finite = True
        self.last = np.zeros(0)
        self.z_settled = float("nan")

    def add(self, step: int, q: np.ndarray, v: np.ndarray, base_z: float) -> bool:
        if step == self.settle_steps - 1 or (self.settle_steps == 0 and step == 0):
            self.z_settled = base_z
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            self.finite = False
            return False
        speed = float(np.abs(v).max()) if v.size else 0.0
        if step < self.settle_steps:
            self.settle = max(self.settle, speed)
        else:
            self.stand = max(self.stand, speed)
        self.last = v
        return True

    def result(self, simulator: str, control: str, seconds: float, q: np.ndarray, base_z: float, up: float) -> StandResult:
        drop = self.z_settled - base_z
        ok = self.finite and bool(np.isfinite(drop)) and bool(np.isfinite(up))
        inf = float("inf")
        return StandResult(
            simulator=simulator, control=control, seconds=seconds, finite=ok,
            max_joint_speed=self.stand if ok else inf, settle_max_joint_speed=self.settle if ok else inf,
            final_joint_speed=(float(np.abs(self.last).max()) if self.last.size else 0.0) if ok else inf,
            max_joint_rad=(float(np.abs(q).max()) if q.size else 0.0) if ok else inf,
            base_drop_m=drop if ok else inf, up_z=up if ok else -1.0,
        )


def _mujoco_model(urdf: Path, kp: float, kv: float, effort: float):
    import mujoco

    from t2r.robot.urdf_loader import urdf_to_mjcf

    conv = urdf_to_mjcf(urdf)  # the standard compiler tag; meshes by base name; the URDF's dynamics kept
    spec = mujoco.MjSpec.from_string(conv.xml, assets=conv.assets)
    spec.worldbody.first_body().add_freejoint()
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[5, 5, 0.1], name="floor")
    for j in spec.joints:
        if j.type == mujoco.mjtJoint.mjJNT_HINGE:
            act = spec.add_actuator(name=f"{j.name}_pos", target=j.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=kp, kv=kv)
            act.forcerange = [-effort, effort]
            act.forcelimited = True
    return spec.compile()


def _lowest_collision_z(m, d) -> float:
    """Lowest world z of any colliding geom of the robot at the current pose."""
    import mujoco

    zs = []
    for g in range(m.ngeom):
        if (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0) or m.geom_bodyid[g] == 0:
            continue
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            mid = m.geom_dataid[g]
            v = m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]]
            zs.append(float((v @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g])[:, 2].min()))
        else:
            zs.append(float(d.geom_xpos[g][2] - m.geom_rbound[g]))
    return min(zs)


def stand_in_mujoco(
    urdf: str | Path, seconds: float = 2.0, *, settle_s: float = 0.5, kp: float = KP, kv: float = KV,
    effort: float = EFFORT, clearance_m: float = 0.002,
) -> StandResult:
    """Hold the zero pose in plain MuJoCo (URDF as it is, defaults, free base); see the module doc."""
    import mujoco

    m = _mujoco_model(Path(urdf), kp, kv, effort)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    d.qpos[2] += clearance_m - _lowest_collision_z(m, d)
    mujoco.mj_forward(m, d)
    dt = float(m.opt.timestep)
    n_settle = int(round(settle_s / dt))
    track = _Tracker(n_settle)
    for step in range(n_settle + int(round(seconds / dt))):
        mujoco.mj_step(m, d)
        if not track.add(step, d.qpos[7:], d.qvel[6:], float(d.qpos[2])):
            break
    w, x, y, z = d.xquat[1]
    up = float(w * w - x * x - y * y + z * z)
    return track.result(f"mujoco {mujoco.__version__}", "position actuator", seconds, d.qpos[7:], float(d.qpos[2]), up)


def stand_in_pybullet(
    urdf: str | Path, seconds: float = 2.0, *, control: str = "position", settle_s: float = 0.5, kp: float = KP,
    kv: float = KV, effort: float = EFFORT, clearance_m: float = 0.002,
) -> StandResult:
    """Hold the zero pose in plain PyBullet (``URDF_USE_INERTIA_FROM_FILE``); see the module doc."""
    import pybullet as pb

    if control not in ("position", "torque"):
        raise ValueError(f"control must be 'position' or 'torque', got {control!r}")
    cid = pb.connect(pb.DIRECT)
    try:
        kw = {"physicsClientId": cid}
        pb.setGravity(0, 0, -9.81, **kw)
        plane = pb.createMultiBody(0, pb.createCollisionShape(pb.GEOM_PLANE, **kw), **kw)
        robot = pb.loadURDF(str(urdf), [0, 0, 0], flags=pb.URDF_USE_INERTIA_FROM_FILE, **kw)
        joints = [i for i in range(pb.getNumJoints(robot, **kw)) if pb.getJointInfo(robot, i, **kw)[2] == pb.JOINT_REVOLUTE]
        lo = min(pb.getAABB(robot, i, **kw)[0][2] for i in [-1] + joints)  # includes the contact margin
        pos, orn = pb.getBasePositionAndOrientation(robot, **kw)
        z0 = pos[2] + 0.1 - lo
        pb.resetBasePositionAndOrientation(robot, [pos[0], pos[1], z0], orn, **kw)
        gaps = [c[8] for c in pb.getClosestPoints(robot, plane, 0.5, **kw)]  # exact distance to the floor
        if gaps:
            z0 += clearance_m - min(gaps)
            pb.resetBasePositionAndOrientation(robot, [pos[0], pos[1], z0], orn, **kw)
        n = len(joints)
        if control == "torque":  # switch off the default velocity motors, then apply the PD ourselves
            pb.setJointMotorControlArray(robot, joints, pb.VELOCITY_CONTROL, forces=[0.0] * n, **kw)
        else:
            pb.setJointMotorControlArray(robot, joints, pb.POSITION_CONTROL, targetPositions=[0.0] * n,
                                         forces=[effort] * n, **kw)
        dt = float(pb.getPhysicsEngineParameters(**kw)["fixedTimeStep"])
        n_settle = int(round(settle_s / dt))
        track = _Tracker(n_settle)
        q = np.zeros(n)
        for step in range(n_settle + int(round(seconds / dt))):
            states = pb.getJointStates(robot, joints, **kw)
            q = np.array([s[0] for s in states])
            v = np.array([s[1] for s in states])
            if step and not track.add(step - 1, q, v, float(pb.getBasePositionAndOrientation(robot, **kw)[0][2])):
                break
            if control == "torque":
                tau = np.clip(kp * (0.0 - q) - kv * v, -effort, effort)
                pb.setJointMotorControlArray(robot, joints, pb.TORQUE_CONTROL, forces=tau.tolist(), **kw)
            pb.stepSimulation(**kw)
        pos, orn = pb.getBasePositionAndOrientation(robot, **kw)
        up = float(np.array(pb.getMatrixFromQuaternion(orn)).reshape(3, 3)[2, 2])
        label = "POSITION_CONTROL" if control == "position" else "torque PD"
        return track.result(f"pybullet {pb.getAPIVersion()}", label, seconds, q, float(pos[2]), up)
    finally:
        pb.disconnect(physicsClientId=cid)
