"""URDF loading, the robot model and the servo model (peer frog from the official Text2Robot
repository, Apache-2.0)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from t2r.config import SimConfig
from t2r.errors import InputError
from t2r.robot.model import build_scene, scene_index
from t2r.robot.servo import ServoSpec, available_torque, net_torque, setpoint_ramp
from t2r.robot.urdf_loader import urdf_to_mjcf
from t2r.sim.batched import BatchedLocomotionEnv
from t2r.sim.task import make_dm_env

from box_robot import box_quadruped_urdf


def test_frog_urdf_loads_with_visuals(peer_frog_urdf):
    conv = urdf_to_mjcf(peer_frog_urdf)
    assert len(conv.assets) == 9
    scene = build_scene(peer_frog_urdf)
    physics = scene.physics()
    m = physics.model
    robot_bodies = scene.robot.mjcf_model.find_all("body")
    assert len(robot_bodies) == 9  # base + 8 links
    assert len(scene.robot.joints) == 8
    assert all(physics.bind(j).type == 3 for j in scene.robot.joints)  # mjJNT_HINGE
    assert m.nu == 8 and m.nq == 7 + 8 and m.nv == 6 + 8
    # the identified servo of t2r.robot.servo: kp 21.1, kd 0.3, armature 0.01, friction 0.05, 3.8 N·m
    np.testing.assert_allclose(m.actuator_gainprm[:, 0], 21.1)
    np.testing.assert_allclose(m.actuator_biasprm[:, 1:3], [[-21.1, -0.3]] * 8)
    np.testing.assert_allclose(m.actuator_forcerange, [[-3.8, 3.8]] * 8)
    jid = [physics.bind(j).element_id for j in scene.robot.joints]
    dof = [physics.bind(j).dofadr for j in scene.robot.joints]
    np.testing.assert_allclose(m.dof_armature[dof].ravel(), 0.01)
    np.testing.assert_allclose(m.dof_frictionloss[dof].ravel(), 0.05)
    np.testing.assert_allclose(m.dof_damping[dof].ravel(), 3.8 / 4.4)  # back-EMF
    np.testing.assert_allclose(m.jnt_range[jid], [[-1.2, 1.2]] * 8)
    assert m.jnt_limited[jid].all()
    # visual geoms kept (no collision), collision geoms present
    visual = (m.geom_contype == 0) & (m.geom_conaffinity == 0) & (m.geom_type == 7)
    assert visual.sum() == 9 and ((m.geom_contype != 0) & (m.geom_type == 7)).sum() == 9
    idx = scene_index(scene, physics)
    assert len(idx.foot_sensor) == 4 and set(idx.foot_names) == {f"body_2_{i}_1" for i in range(4)}
    assert 0.15 < idx.spawn_height < 0.35
    assert m.opt.timestep == pytest.approx(0.005)


def test_missing_mesh_is_input_error(peer_frog_urdf, tmp_path):
    shutil.copy(peer_frog_urdf, tmp_path / "frog.urdf")
    with pytest.raises(InputError, match="mesh 'meshes/base_link.stl' not found"):
        urdf_to_mjcf(tmp_path / "frog.urdf")


def test_bad_urdf_is_input_error(tmp_path):
    with pytest.raises(InputError, match="not found"):
        urdf_to_mjcf(tmp_path / "nope.urdf")
    (tmp_path / "bad.urdf").write_text("<robot><link name='a'>")
    with pytest.raises(InputError, match="not valid XML"):
        urdf_to_mjcf(tmp_path / "bad.urdf")
    (tmp_path / "sdf.urdf").write_text("<sdf/>")
    with pytest.raises(InputError, match="expected <robot>"):
        urdf_to_mjcf(tmp_path / "sdf.urdf")


def test_frog_stands_2s_with_joints_held(peer_frog_urdf):
    env = make_dm_env(peer_frog_urdf, SimConfig(), seed=3)
    env.reset()
    for _ in range(100):  # 2 s at 50 Hz
        ts = env.step(np.zeros(8))
        assert not ts.last()
    qpos = env.physics.data.qpos
    assert np.isfinite(qpos).all() and np.isfinite(env.physics.data.qvel).all()
    assert qpos[2] > 0.15  # base well above the ground
    assert np.abs(env.physics.data.qvel[:3]).max() < 0.05  # at rest


def test_setpoint_ramp_limits_rate():
    sp = np.zeros((2, 3))
    target = np.array([[1.0, -1.0, 0.01], [0.0, 0.5, -0.02]])
    ramp = setpoint_ramp(sp, target, n_sub=4, dt=0.005, velocity=5.4)
    assert ramp.shape == (2, 4, 3)
    steps = np.diff(np.concatenate([sp[:, None], ramp], axis=1), axis=1)
    assert np.abs(steps).max() <= 5.4 * 0.005 + 1e-12
    np.testing.assert_allclose(ramp[0, :, 0], 0.027 * np.arange(1, 5))
    np.testing.assert_allclose(ramp[:, -1, 2], [0.01, -0.02])  # small moves reach the target


def test_torque_speed_envelope():
    spec = ServoSpec(no_load_speed=5.4)
    lo, hi = available_torque(np.array([0.0, 2.7, 5.4, -5.4]), spec)
    np.testing.assert_allclose(hi, [3.8, 1.9, 0.0, 7.6])
    np.testing.assert_allclose(lo, [-3.8, -5.7, -7.6, 0.0])
    np.testing.assert_allclose(net_torque(np.array([3.8]), np.array([5.4]), spec), [0.0])


def _max_speed_and_force(urdf, **kw):
    cfg = SimConfig(reset_joint_noise=0.0, reset_joint_vel_noise=0.0, **kw)
    env = BatchedLocomotionEnv(urdf, cfg, n_envs=2)
    env.reset()
    speeds, forces, vel = [], [], []
    for t in range(60):  # full-range step targets, alternating every 0.3 s
        a = np.full((2, 8), 2.4 * (1 if (t // 15) % 2 == 0 else -1))
        a[1] *= -1
        env.step(TensorDict({"action": torch.tensor(a, dtype=torch.float32)}, batch_size=[2]))
        qv = env._out_state[:, :, env._qvel_sl][:, :, env.index.joint_qvel]
        speeds.append(np.abs(qv).max())
        forces.append(env._out_sens[:, :, env.index.force_sensor])
        vel.append(qv)
    env.close()
    return max(speeds), np.concatenate(forces), np.concatenate(vel)


def test_servo_limits_enforced(peer_frog_urdf):
    speed, force, _ = _max_speed_and_force(peer_frog_urdf)
    assert speed <= 5.4 + 0.05
    assert np.abs(force).max() <= 3.8 + 1e-9
    assert np.abs(force).max() > 3.0  # the step really saturates the servo


def test_without_servo_model_joints_overspeed(peer_frog_urdf):
    """The plain PD of the paper lets light limbs spin far past the servo's 5.4 rad/s."""
    speed, _, _ = _max_speed_and_force(peer_frog_urdf, back_emf=False, velocity=1e3)
    assert speed > 2 * 5.4


def test_any_urdf_robot_runs_in_the_task(tmp_path):
    urdf = box_quadruped_urdf(tmp_path / "boxbot.urdf")
    env = make_dm_env(urdf, SimConfig(), seed=0)
    ts = env.reset()
    assert ts.observation["observation"].shape == (36,)
    for _ in range(50):
        ts = env.step(np.zeros(8))
    assert not ts.last() and 0.1 < env.physics.data.qpos[2] < 0.25  # standing on its box legs
    idx = env.task.core.index
    assert idx.spawn_height == pytest.approx(0.16 + 0.02, abs=1e-6)  # hip-to-sole 0.16 m + clearance


def test_self_collision_switch(peer_frog_urdf):
    on = build_scene(peer_frog_urdf, SimConfig()).physics().model
    off = build_scene(peer_frog_urdf, SimConfig(self_collision=False)).physics().model
    col_on = on.geom_contype != 0
    assert (on.geom_contype[col_on] & on.geom_conaffinity[col_on]).all()  # robot parts collide with each other
    col_off = off.geom_contype != 0
    robot = off.geom_bodyid[col_off] > 0
    ct, ca = off.geom_contype[col_off][robot], off.geom_conaffinity[col_off][robot]
    assert not (ct[:, None] & ca[None, :]).any()  # no robot–robot pair passes the collision filter
    floor = off.geom_bodyid == 0
    assert ((off.geom_contype[floor][:, None] & ca[None, :]) | (off.geom_conaffinity[floor][:, None] & ct[None, :])).all()
