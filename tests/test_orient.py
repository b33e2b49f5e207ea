"""Orientation normalisation: arbitrary rotations come back to z up, body along x, legs ±y.

The Meshy meshes in shared/testdata come from the official Text2Robot repository
(Apache-2.0, see shared/testdata/LICENSE-Text2Robot-Apache-2.0).
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from t2r.config import ImportConfig, ScreeningConfig
from t2r.text2mesh.fileimport import load_mesh_file
from t2r.text2mesh.orient import count_legs, normalise_orientation, voxelize_solid
from t2r.text2mesh.screening import screen

E = np.eye(3)


def _box(extents, centre) -> trimesh.Trimesh:
    return trimesh.creation.box(extents=extents, transform=trimesh.transformations.translation_matrix(centre))


def sprawled_creature() -> trimesh.Trimesh:
    """Box body along x (0.40 m) with a head at +x and four legs going out along ±y."""
    parts = [_box([0.40, 0.20, 0.10], [0, 0, 0.20]), _box([0.10, 0.12, 0.08], [0.24, 0, 0.22])]
    for x in (0.14, -0.14):
        for s in (1, -1):
            parts.append(_box([0.04, 0.22, 0.04], [x, s * 0.09, 0.17]))
            parts.append(_box([0.04, 0.04, 0.19], [x, s * 0.18, 0.095]))
    return trimesh.boolean.union(parts, engine="manifold")


def frog_creature() -> trimesh.Trimesh:
    """An organic frog: ellipsoid body and head, long sprawled rear legs and short front legs
    (capsules), front feet 2 cm lower than the rear ones (it stands on a tilted plane)."""
    tf = trimesh.transformations
    body = trimesh.creation.icosphere(subdivisions=3).apply_scale([0.16, 0.11, 0.07])
    head = trimesh.creation.icosphere(subdivisions=2).apply_scale([0.06, 0.07, 0.05])
    parts = [body.apply_translation([0, 0, 0.12]), head.apply_translation([0.15, 0, 0.15])]
    for s in (1, -1):
        rear = trimesh.creation.capsule(height=0.16, radius=0.025)
        rear.apply_transform(tf.rotation_matrix(np.radians(70), [s, 0, 0]))
        front = trimesh.creation.capsule(height=0.09, radius=0.015)
        front.apply_transform(tf.rotation_matrix(np.radians(35), [s, 0, 0]))
        parts += [rear.apply_translation([-0.10, s * 0.14, 0.07])]
        parts += [front.apply_translation([0.10, s * 0.09, 0.05])]
    frog = trimesh.boolean.union(parts, engine="manifold")
    return frog.apply_translation([0, 0, -frog.bounds[0, 2]])


def tall_dog() -> trimesh.Trimesh:
    """Upright legs longer than the body is high: the tallest extent is the up axis."""
    parts = [_box([0.40, 0.16, 0.12], [0, 0, 0.56]), _box([0.10, 0.10, 0.12], [0.24, 0, 0.64])]
    parts += [_box([0.04, 0.04, 0.52], [x, y, 0.26]) for x in (0.15, -0.15) for y in (0.06, -0.06)]
    return trimesh.boolean.union(parts, engine="manifold")


def _rotated(mesh: trimesh.Trimesh, rot: np.ndarray) -> trimesh.Trimesh:
    out = mesh.copy()
    tf = np.eye(4)
    tf[:3, :3] = rot
    tf[:3, 3] = [0.3, -0.2, 0.7]
    out.apply_transform(tf)
    return out


@pytest.fixture(scope="module")
def cfg() -> ScreeningConfig:
    return ScreeningConfig()


@pytest.fixture(scope="module")
def meshy_small(meshy_decimated) -> list[trimesh.Trimesh]:
    return [m.copy() for m in meshy_decimated]


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def test_meshy_in_its_own_frame_keeps_axes(meshy_small, cfg):
    for mesh in meshy_small:
        out, rot = normalise_orientation(mesh, cfg)
        assert np.linalg.det(rot) == pytest.approx(1.0)
        assert np.allclose(rot @ rot.T, E, atol=1e-9)
        # z stays up, legs stay along y, and the head (antennae, at +x) stays at +x
        assert rot[2, 2] > np.cos(np.radians(4))
        assert rot[1, 1] > np.cos(np.radians(5))
        assert rot[0, 0] > np.cos(np.radians(5))
        assert out.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
        assert np.allclose(out.center_mass[:2], 0.0, atol=1e-6)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_randomly_rotated_meshy_is_normalised_back(meshy_small, cfg, seed):
    rng_rot = Rotation.random(len(meshy_small), random_state=seed).as_matrix()
    for mesh, rand in zip(meshy_small, rng_rot):
        _, ref_rot = normalise_orientation(mesh, cfg)
        out, rot = normalise_orientation(_rotated(mesh, rand), cfg)
        total = rot @ rand  # original frame → result
        assert np.linalg.det(rot) == pytest.approx(1.0)
        # up is the original up (z-up Meshy mesh) within a few degrees
        assert _angle_deg(total @ E[2], E[2]) < 5
        # the legs' axis (y) and the forward sign match the unrotated normalisation
        assert _angle_deg(total.T @ E[1], ref_rot.T @ E[1]) < 5
        assert Rotation.from_matrix(total @ ref_rot.T).magnitude() < np.radians(6)
        # and the result still passes screening
        _, report = screen(out, cfg)
        assert report.passed, (seed, report.reasons)


@pytest.mark.parametrize("seed", [3, 4])
def test_rotated_sprawled_creature_recovers_frame(cfg, seed):
    mesh = sprawled_creature()
    rand = Rotation.random(random_state=seed).as_matrix()
    out, rot = normalise_orientation(_rotated(mesh, rand), cfg)
    total = rot @ rand
    # exact frame back: z up, x forward (the head end holds more volume), legs along ±y
    assert np.allclose(total, E, atol=0.02), np.round(total, 3)
    assert out.bounds[0, 2] == pytest.approx(0.0, abs=1e-9)
    legs = count_legs(
        voxelize_solid(out, 80), E[2], 0.0, band_fraction=cfg.leg_slice_fraction,
        min_area_fraction=cfg.min_leg_area_fraction,
    )
    assert legs.count == 4
    feet = np.array(legs.centroids)
    assert np.all(np.abs(feet[:, 1]) > 0.15)  # feet are out along ±y


def test_upside_down_and_lying_on_side_is_fixed(cfg):
    mesh = sprawled_creature()
    for rot in (Rotation.from_euler("x", 180, degrees=True), Rotation.from_euler("y", 90, degrees=True)):
        out, r = normalise_orientation(_rotated(mesh, rot.as_matrix()), cfg)
        assert np.allclose(r @ rot.as_matrix(), E, atol=0.02)


def test_orientation_records_its_cues(cfg):
    out, _ = normalise_orientation(sprawled_creature(), cfg)
    info = out.metadata["orientation"]
    assert info["forward_by"] == "input frame kept"  # already z-up, legs along ±y
    assert info["up_axis_legs"] == 4
    assert info["sagittal_by"] in ("symmetry", "body elongation")


def test_screen_without_orient_keeps_the_pose(cfg):
    mesh = sprawled_creature()
    mesh.apply_translation([1.0, 2.0, 3.0])
    out, report = screen(mesh, cfg.model_copy(update={"orient": False}))
    assert report.passed, report.reasons
    assert np.allclose(out.vertices, mesh.vertices)
    assert np.allclose(report.rotation, E)


@pytest.mark.parametrize("make", [frog_creature, tall_dog], ids=["frog", "tall_dog"])
@pytest.mark.parametrize("seed", [5, 6])
def test_rotated_frog_and_dog_come_back(cfg, make, seed):
    mesh = make()
    _, ref = normalise_orientation(mesh, cfg)
    # in their own frame: at most a small levelling tilt, head stays at +x
    assert Rotation.from_matrix(ref).magnitude() < np.radians(8)
    rand = Rotation.random(random_state=seed).as_matrix()
    out, rot = normalise_orientation(_rotated(mesh, rand), cfg)
    total = rot @ rand
    # up and the legs' axis come back; the head end of these two is too subtle to assert
    assert _angle_deg(total.T @ E[2], ref.T @ E[2]) < 6
    assert _angle_deg(total.T @ E[1], ref.T @ E[1]) < 6
    _, report = screen(out, cfg)
    assert report.passed, report.reasons


def test_snap_to_axes_rounds_only_numerical_noise():
    from t2r.text2mesh.orient import AXIS_SNAP, snap_to_axes

    noise = Rotation.from_rotvec([1e-8, -2e-9, 5e-9]).as_matrix()
    assert np.array_equal(snap_to_axes(noise), E)
    quarter = Rotation.from_euler("x", 90, degrees=True).as_matrix() @ noise  # a y-up file's turn, with noise
    snapped = snap_to_axes(quarter)
    assert set(np.unique(snapped)) <= {-1.0, 0.0, 1.0} and np.allclose(snapped, quarter, atol=1e-7)
    tilt = Rotation.from_rotvec([10 * AXIS_SNAP, 0, 0]).as_matrix()  # a real tilt is kept
    np.testing.assert_array_equal(snap_to_axes(tilt), tilt)


@pytest.mark.parametrize("make", [frog_creature, sprawled_creature], ids=["frog", "sprawled"])
def test_orientation_is_idempotent_so_a_candidate_builds_the_pipelines_robot(cfg, make):
    """A candidate (normalise_orientation's output) oriented again is left as it is: ``t2r robot CANDIDATE``
    (which orients) then builds the robot the pipeline builds from the same file (which does not)."""
    from t2r.geometry.normalise import orient

    once, _ = normalise_orientation(_rotated(make(), Rotation.random(random_state=3).as_matrix()), cfg)
    again, rot = orient(once, cfg)
    np.testing.assert_array_equal(rot, E)
    assert again is once
