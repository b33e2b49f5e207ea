"""Kinematic reach (t2r.sim.reach) on a hand-made leg with known lever arms."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from t2r.robot.model import SceneIndex
from t2r.sim.reach import foot_sweep_speed, foot_tips, walk_speed_bound

# a base on a free joint with one leg: a hip hinge about y at the base origin, a knee hinge about x
# 5 cm lower, and a 2 cm box foot centred 10 cm below the hip (lowest point 11 cm below)
LEG = """
<mujoco><worldbody><body name="base"><freejoint/><geom type="box" size="0.05 0.05 0.01"/>
  <body name="thigh"><joint name="hip" type="hinge" axis="0 1 0"/>
    <geom type="capsule" fromto="0 0 0 0 0 -0.05" size="0.005" contype="0" conaffinity="0"/>
    <body name="shin" pos="0 0 -0.05"><joint name="knee" type="hinge" axis="1 0 0"/>
      <geom name="foot" type="box" pos="0 0 -0.05" size="0.01 0.01 0.01"/>
    </body></body></body></worldbody></mujoco>
"""


def _leg() -> tuple[mujoco.MjModel, SceneIndex]:
    m = mujoco.MjModel.from_xml_string(LEG)
    jq = np.array([m.jnt_qposadr[m.joint(n).id] for n in ("hip", "knee")])
    jv = np.array([m.jnt_dofadr[m.joint(n).id] for n in ("hip", "knee")])
    index = SceneIndex(nq=m.nq, nv=m.nv, nu=0, base_qpos=0, base_qvel=0, joint_qpos=jq, joint_qvel=jv,
                       foot_sensor=np.zeros(0, int), base_sensor=0, force_sensor=np.zeros(0, int),
                       default_joint_pos=np.zeros(2), spawn_height=0.11, size_m=0.1, joint_names=("hip", "knee"),
                       foot_names=("shin",), foot_body=np.array([m.body("shin").id]))
    return m, index


def test_foot_tip_is_the_lowest_collision_point():
    m, index = _leg()
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    assert foot_tips(m, d, index.foot_body)[0, 2] == pytest.approx(-0.11)


def test_sweep_speed_is_servo_speed_times_lever_arms():
    m, index = _leg()
    w = 5.4
    # hip (axis y) swings the tip along x with an 11 cm lever, knee (axis x) along y with a 6 cm lever
    np.testing.assert_allclose(foot_sweep_speed(m, index, w), [[0.11 * w, 0.06 * w]], atol=1e-9)
    # knee bent 90° toward +y: the shin points along y, so the knee's lever for y motion vanishes
    # (it now moves the tip vertically) and the hip's lever for x is only the 5 cm thigh… plus the
    # tip's 1 cm below the shin axis; the best over both poses keeps the default's figures
    bent = foot_sweep_speed(m, index, w, np.array([[0.0, -np.pi / 2]]))
    assert bent[0, 0] < 0.11 * w and bent[0, 1] < 0.06 * w
    both = foot_sweep_speed(m, index, w, np.array([[0.0, 0.0], [0.0, -np.pi / 2]]))
    np.testing.assert_allclose(both, [[0.11 * w, 0.06 * w]], atol=1e-9)


def _tip_at(m, index, q):
    d = mujoco.MjData(m)
    d.qpos[index.joint_qpos] = q
    mujoco.mj_kinematics(m, d)
    return foot_tips(m, d, index.foot_body)[0]


def test_sweep_speed_matches_finite_differences_at_random_poses():
    """Joints at ±ω for a tiny dt: the fastest tip displacement per axis is the bound."""
    m, index = _leg()
    w, dt = 5.4, 1e-6
    for q in np.random.default_rng(1).uniform(-1.0, 1.0, (5, 2)):
        tip = _tip_at(m, index, q)
        fd = max((np.abs(_tip_at(m, index, q + np.array(s) * w * dt) - tip)[:2] / dt for s in
                  ((1, 1), (1, -1), (-1, 1), (-1, -1))), key=lambda v: v[0])
        fd_y = max(np.abs(_tip_at(m, index, q + np.array(s) * w * dt) - tip)[1] / dt for s in
                   ((1, 1), (1, -1), (-1, 1), (-1, -1)))
        bound = foot_sweep_speed(m, index, w, q[None, :])[0]
        assert bound == pytest.approx([fd[0], fd_y], rel=1e-4)


def test_walk_speed_bound_tries_the_default_pose_and_random_ones():
    m, index = _leg()
    out = walk_speed_bound(m, index, 5.4, 0.5, n_poses=32)
    default = foot_sweep_speed(m, index, 5.4)[0]
    assert out["x"] >= default[0] and out["y"] >= default[1] and len(out["per_foot"]) == 1
    poses = np.random.default_rng(0).uniform(-0.5, 0.5, (32, 2))
    assert out["x"] == pytest.approx(max(default[0], foot_sweep_speed(m, index, 5.4, poses)[0, 0]))


def test_foot_slip_is_the_contact_points_horizontal_speed():
    from t2r.sim.reach import foot_slip_speeds, slip_along

    m = mujoco.MjModel.from_xml_string(LEG.replace("<worldbody>", '<worldbody><geom type="plane" size="1 1 .1"/>'))
    d = mujoco.MjData(m)
    foot = [m.body("shin").id]
    d.qpos[2] = 0.109  # the foot's bottom 1 mm into the floor: in contact
    d.qvel[:3] = [0.2, -0.1, 0.0]  # the whole robot dragged sideways, joints still: every point slides at ‖v‖
    mujoco.mj_forward(m, d)
    assert foot_slip_speeds(m, d, foot)[0] == pytest.approx(np.hypot(0.2, 0.1), rel=1e-9)
    d.qvel[:] = 0.0
    d.qvel[6] = 1.0  # hip swinging at 1 rad/s with the base still: the tip, 11 cm below the axis, slides at 0.11 m/s
    mujoco.mj_forward(m, d)
    assert foot_slip_speeds(m, d, foot)[0] == pytest.approx(0.11, abs=2e-3)
    d.qpos[2] = 0.2  # lifted: no contact, no slip sample
    mujoco.mj_forward(m, d)
    assert np.isnan(foot_slip_speeds(m, d, foot)[0])
    states = np.stack([np.r_[0, 0, 0.109, 1, 0, 0, 0, 0, 0], np.r_[0, 0, 0.2, 1, 0, 0, 0, 0, 0]])
    vels = np.zeros((2, m.nv))
    vels[:, 0] = 0.3
    out = slip_along(m, foot, states, vels)
    assert out[0, 0] == pytest.approx(0.3) and np.isnan(out[1, 0])
