"""Joint mirror maps and mirror-symmetric gait patterns."""

from __future__ import annotations

import numpy as np
import pytest

from t2r.sim.symmetry import (MirrorMap, env_joint_geometry, find_mirror_map, joint_anchors_axes, joint_sides,
                              symmetrize_patterns)

# a toy quadruped: per leg a pitch joint (axis +y) and a roll joint (axis +x) at the hip, and a
# spine yaw joint (axis +z) on the midplane; legs 0/1 front left/right, 2/3 hind left/right
_HIPS = np.array([[0.1, 0.05, 0.0], [0.1, -0.05, 0.0], [-0.1, 0.05, 0.0], [-0.1, -0.05, 0.0]])
ANCHORS = np.concatenate([np.repeat(_HIPS, 2, axis=0), [[0.0, 0.0, 0.0]]])
AXES = np.array([[0, 1, 0], [1, 0, 0]] * 4 + [[0, 0, 1]], dtype=float)


def test_mirror_map_of_a_symmetric_robot():
    mm, why = find_mirror_map(ANCHORS, AXES, size_m=0.3)
    assert why == ""
    np.testing.assert_array_equal(mm.pair, [2, 3, 0, 1, 6, 7, 4, 5, 8])
    # pitch keeps its angle, roll and the spine's yaw flip
    np.testing.assert_array_equal(mm.sign, [1, -1, 1, -1, 1, -1, 1, -1, -1])
    assert mm.max_mismatch_m == pytest.approx(0.0, abs=1e-12)
    q = np.arange(9.0)
    np.testing.assert_array_equal(mm.mirror(mm.mirror(q)), q)  # an involution
    assert mm.mirror(q)[2] == 0.0 and mm.mirror(q)[3] == -1.0 and mm.mirror(q)[8] == -8.0


def test_joint_sides():
    np.testing.assert_array_equal(joint_sides(ANCHORS, 0.3), [1, 1, -1, -1, 1, 1, -1, -1, 0])
    np.testing.assert_array_equal(joint_sides(ANCHORS + [0.0, 0.4, 0.0], 0.3), joint_sides(ANCHORS, 0.3))


def test_mirror_map_follows_the_midplane_and_tolerates_small_asymmetry():
    shifted = ANCHORS + np.array([0.0, 0.2, 0.0])
    shifted[0, 2] += 0.01  # one hip 1 cm off its mirror image: within 15 % of 0.3 m
    mm, why = find_mirror_map(shifted, AXES, size_m=0.3)
    assert why == "" and mm.max_mismatch_m == pytest.approx(0.01, abs=1e-3)


def test_asymmetric_robots_have_no_mirror_map():
    lopsided = ANCHORS.copy()
    lopsided[0] += [0.2, 0.0, 0.0]  # the front-left hip moved 20 cm back
    mm, why = find_mirror_map(lopsided, AXES, size_m=0.3)
    assert mm is None and "no mirror partner" in why
    # two hips in mirror places whose axes differ by 60°
    mm, why = find_mirror_map(np.array([[0.0, 0.2, 0.0], [0.0, -0.2, 0.0]]),
                              np.array([[0.0, 1.0, 0.0], [0.0, 0.5, np.sqrt(0.75)]]), size_m=0.5)
    assert mm is None and "axis" in why
    assert find_mirror_map(np.zeros((0, 3)), np.zeros((0, 3)), 0.3) == (None, "no joints")


@pytest.mark.parametrize("lag", [0.0, 0.5])
def test_symmetrized_patterns_are_their_own_mirror_image_lagged(lag):
    mm, _ = find_mirror_map(ANCHORS, AXES, size_m=0.3)
    rng = np.random.default_rng(0)
    k, nu = 5, 9
    amp, phase, bias = rng.uniform(0, 1, (k, nu)), rng.uniform(0, 1, (k, nu)), rng.uniform(-0.5, 0.5, (k, nu))
    symmetrize_patterns(amp, phase, bias, np.full(k, lag), mm)

    def q(t):  # (k, nu) joint offsets at clock phase t
        return bias + amp * np.sin(2 * np.pi * (t + phase))

    for t in np.linspace(0, 1, 7):  # the right side plays the left side's mirror image, `lag` later
        np.testing.assert_allclose(mm.mirror(q(t)), q(t + lag), atol=1e-12)
    # the spine (its own partner, sign −1) may swing only at a half-cycle lag, never hold an offset
    assert np.all(bias[:, 8] == 0) and (np.all(amp[:, 8] == 0) if lag == 0 else np.all(amp[:, 8] > 0))


@pytest.mark.testdata
def test_peer_frog_mirror_map(peer_frog_urdf):
    from t2r.config import SimConfig
    from t2r.sim.batched import BatchedLocomotionEnv

    env = BatchedLocomotionEnv(peer_frog_urdf, SimConfig(), 1)
    idx = env.index
    anchors, axes = joint_anchors_axes(env.model, idx.joint_qpos, idx.base_qpos, idx.default_joint_pos)
    np.testing.assert_array_equal(env_joint_geometry(env)[0], anchors)
    assert np.allclose(np.linalg.norm(axes, axis=1), 1.0)
    mm, why = find_mirror_map(anchors, axes, idx.size_m)
    assert isinstance(mm, MirrorMap) and why == ""
    # joint_k_0/1 (left legs, y > 0) pair with joint_k_2/3; the hip and knee signs differ
    # because the URDF's knee axes point opposite ways on the two sides
    names = idx.joint_names
    assert [names[j] for j in mm.pair] == ["joint_1_2", "joint_2_2", "joint_1_3", "joint_2_3",
                                           "joint_1_0", "joint_2_0", "joint_1_1", "joint_2_1"]
    # the peer frog's legs are not quite symmetric: hips up to 2 cm off their mirror images
    assert 0.005 < mm.max_mismatch_m < 0.03


def test_our_own_robots_have_a_mirror_map(tmp_path):
    """A robot from our mesh → URDF pipeline is built left/right symmetric: every joint has a partner."""
    from t2r.config import GeometryConfig, SimConfig
    from t2r.geometry import creatures
    from t2r.geometry.pipeline import build_robot
    from t2r.sim.batched import BatchedLocomotionEnv

    report = build_robot(creatures.sprawled(), GeometryConfig(), tmp_path / "robot", variants=0, source="sprawled")
    env = BatchedLocomotionEnv(report["urdf"], SimConfig(), 1)
    anchors, axes = env_joint_geometry(env)
    mm, why = find_mirror_map(anchors, axes, env.index.size_m, 0.15)
    assert why == "" and mm.max_mismatch_m < 0.005
    side = joint_sides(anchors, env.index.size_m)
    assert np.all(side != 0) and np.all(side[mm.pair] == -side)  # partners sit on opposite sides


def test_mirror_pattern_plays_the_mirror_image_of_the_posture():
    from t2r.sim.gait_prior import GaitPattern
    from t2r.sim.symmetry import mirror_pattern

    mm, _ = find_mirror_map(ANCHORS, AXES, size_m=0.3)
    rng = np.random.default_rng(0)
    pat = GaitPattern(rng.uniform(0, 1, 9), rng.uniform(0, 1, 9), rng.uniform(-0.5, 0.5, 9), 0.12)
    img = mirror_pattern(pat, mm)
    ph = np.linspace(0.0, 1.0, 7)
    # at every clock phase the image's posture is the mirror of the original's (no lag)
    np.testing.assert_allclose(img.offsets(ph), mm.mirror(pat.offsets(ph)), atol=1e-12)
    back = mirror_pattern(img, mm)  # an involution
    np.testing.assert_allclose(back.offsets(ph), pat.offsets(ph), atol=1e-12)
    assert img.speed == pat.speed and (img.amp >= 0).all()
