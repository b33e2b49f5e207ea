"""Our URDFs stand in plain simulators, as they are (issue 18): plain MuJoCo (free base, the
paper's PD kp 3.8 / kv 0.1 / ±3.8 N·m, default 2 ms Euler, only the URDF's joint dynamics) and
PyBullet (``URDF_USE_INERTIA_FROM_FILE``, its position servo at ±3.8 N·m), for every kind of
robot the suite builds: the two Meshy meshes, crafted and procedural creatures, all 30 variants
of one design, assembled genomes, and the peer frog as the reference."""

from __future__ import annotations

import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from t2r.config import GeometryConfig, SimConfig
from t2r.geometry import creatures
from t2r.geometry.partbank import PartBank
from t2r.geometry.pipeline import build_robot
from t2r.robot.assembly import assemble_urdf
from t2r.robot.genome import LimbGene, RobotGenome
from t2r.robot.servo import ServoSpec
from t2r.sim.plain_stand import MAX_JOINT_SPEED, stand_in_mujoco, stand_in_pybullet

# Coarser convex decomposition than the default (≈ 5× faster CoACD): what is under test here is
# the URDF's masses, inertias and joint dynamics; test_geometry_urdf covers the default hulls.
CFG = GeometryConfig(max_faces=8000, coacd_threshold=0.3, coacd_max_input_faces=1000)
OFFICIAL_KG = 2.2
CRAFTED = ("upright", "cow", "stubby")  # t2r.geometry.creatures: legs under the body, an udder between them, short legs
PROCEDURAL = ("frog", "dog")  # archetypes of the procedural provider: a paper-strategy and an upright one


def _procedural(name: str):
    """The procedural provider's archetype ``name`` as a mesh (no text embedding needed)."""
    from t2r.text2mesh.archetypes import blend_params
    from t2r.text2mesh.procedural import mesh_creature, resolve_params

    return mesh_creature(resolve_params(blend_params({name: 1.0}), 56), 56, 8000)[0]


def _check(urdf: Path, check_urdf: bool = True) -> dict:
    root = ET.parse(urdf).getroot()
    assert len(root.findall("link")) == 9 and len(root.findall("joint")) == 8, urdf
    assert all(j.get("type") == "revolute" for j in root.findall("joint"))
    if check_urdf and shutil.which("check_urdf"):
        res = subprocess.run(["check_urdf", str(urdf)], capture_output=True, text=True, timeout=30)
        assert res.returncode == 0 and "Successfully Parsed" in res.stdout, res.stdout + res.stderr
    mj, pb = stand_in_mujoco(urdf), stand_in_pybullet(urdf)
    assert mj.stands, (urdf, mj)
    assert pb.stands, (urdf, pb)
    return {"mujoco": mj, "pybullet": pb}


@pytest.fixture(scope="module")
def designs(tmp_path_factory) -> dict[str, dict]:
    """Reports of the crafted and procedural creatures (robot.urdf only; 'upright' with 30 variants)."""
    root = tmp_path_factory.mktemp("plain")
    out = {}
    for name in CRAFTED:
        make = getattr(creatures, name)
        out[name] = build_robot(make(), CFG, root / name, variants=30 if name == "upright" else 0, source=name)
    for name in PROCEDURAL:
        out[name] = build_robot(_procedural(name), CFG, root / name, variants=0, source=name)
    return out


@pytest.fixture(scope="module")
def meshy_reports(meshy_decimated, tmp_path_factory) -> list[dict]:
    root = tmp_path_factory.mktemp("plain_meshy")
    return [build_robot(m, CFG, root / f"meshy{i}", variants=0, source=f"meshy{i}") for i, m in enumerate(meshy_decimated)]


def _mass_ok(rep: dict) -> None:
    assert abs(rep["total_mass_kg"] - OFFICIAL_KG) < 0.1 * OFFICIAL_KG, rep["total_mass_kg"]


@pytest.mark.testdata
def test_meshy_robots_stand_in_plain_simulators(meshy_reports):
    for rep in meshy_reports:
        _mass_ok(rep)
        _check(Path(rep["urdf"]))


@pytest.mark.parametrize("name", [*CRAFTED, *PROCEDURAL])
def test_creatures_stand_in_plain_simulators(designs, name):
    _mass_ok(designs[name])
    _check(Path(designs[name]["urdf"]))


def test_all_30_variants_stand_in_plain_simulators(designs):
    rep = designs["upright"]
    assert len(rep["variants"]) == 30
    worst = {"mujoco": 0.0, "pybullet": 0.0}
    for urdf in rep["variants"]:
        res = _check(Path(urdf), check_urdf=False)
        for k, r in res.items():
            worst[k] = max(worst[k], r.max_joint_speed)
    assert max(worst.values()) < MAX_JOINT_SPEED


def test_assembled_genomes_stand_in_plain_simulators(designs, tmp_path):
    bank = PartBank(tmp_path / "bank")
    for name in ("upright", "frog"):
        bank.merge_from(PartBank(Path(designs[name]["urdf"]).parent / "partbank"))
    genomes = [
        RobotGenome(body="upright", upper=LimbGene(source="frog", length_step=0, axis="z"),
                    lower=LimbGene(source="frog", length_step=4, axis="x")),
        RobotGenome(body="frog", upper=LimbGene(source="upright", length_step=0, axis="y"),
                    lower=LimbGene(source="upright", length_step=9, axis="y")),
        RobotGenome(body="upright", upper=LimbGene(source="upright", length_step=0, axis="x"),
                    lower=LimbGene(source="frog", length_step=2, axis="z")),
    ]
    for g in genomes:
        urdf = assemble_urdf(g, bank, CFG)
        masses = [float(m.get("value")) for m in ET.parse(urdf).getroot().iter("mass")]
        assert abs(sum(masses) - OFFICIAL_KG) < 0.1 * OFFICIAL_KG, (g.name, sum(masses))
        assert min(masses) > 0.02, g.name  # every link at least its hardware (the lower limbs' horns)
        _check(urdf)


@pytest.mark.testdata
def test_peer_frog_reference_stands(peer_frog_urdf):
    _check(peer_frog_urdf)


def test_project_simulation_carries_the_urdf_joint_dynamics(designs):
    """The project's simulation (t2r.robot.model.Robot) sets the same damping and friction the URDF carries."""
    from t2r.robot.model import build_scene

    urdf = Path(designs["upright"]["urdf"])
    servo = ServoSpec.from_config(SimConfig())
    dyn = [j.find("dynamics") for j in ET.parse(urdf).getroot().findall("joint")]
    scene = build_scene(urdf, SimConfig())
    physics = scene.physics()
    for joint, d in zip(scene.robot.joints, dyn):
        b = physics.bind(joint)
        assert float(np.ravel(b.damping)[0]) == pytest.approx(float(d.get("damping")), rel=1e-5)
        assert float(np.ravel(b.frictionloss)[0]) == pytest.approx(float(d.get("friction")), rel=1e-5)
    assert float(dyn[0].get("damping")) == pytest.approx(servo.back_emf_damping, rel=1e-5)


@pytest.mark.testdata
def test_torque_mode_pd_in_pybullet(peer_frog_urdf):
    """The paper's PD as explicit joint torques in PyBullet (the mode where PyBullet's explicit
    joint damping decides which limbs can stand, see t2r.sim.plain_stand): the peer frog's heavy,
    undamped limbs stand."""
    res = stand_in_pybullet(peer_frog_urdf, control="torque")
    assert res.control == "torque PD" and res.finite and res.stands, res
    with pytest.raises(ValueError, match="control"):
        stand_in_pybullet(peer_frog_urdf, control="velocity")
