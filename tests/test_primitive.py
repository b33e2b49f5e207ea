"""The primitive-geometry baseline (RoboGrammar-style quadrupeds): derivations, mass matching,
export through the URDF path and the part bank, loading and standing in the project's simulation."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from t2r.config import GeometryConfig, SimConfig
from t2r.errors import InputError
from t2r.evolution.primitive import (
    DOWN_ANGLES_DEG,
    PrimitiveSpec,
    derive,
    filter_reasons,
    generate_primitive_designs,
    hardware_mass_kg,
    primitive_source,
    static_margin_m,
    urdf_mass_kg,
)
from t2r.geometry.partbank import PartBank
from t2r.robot.assembly import assemble_urdf, genome_model
from t2r.robot.genome import LimbGene, RobotGenome
from t2r.robot.model import build_scene
from t2r.sim.task import make_dm_env

TARGET = 1.9
N = 3


@pytest.fixture(scope="module")
def designs(tmp_path_factory):
    out = tmp_path_factory.mktemp("prim") / "designs"
    return out, generate_primitive_designs(N, 7, out, GeometryConfig(), TARGET)


def test_derivations_are_seeded_filtered_and_varied():
    specs = [derive(np.random.default_rng([3, i])) for i in range(24)]
    again = [derive(np.random.default_rng([3, i])) for i in range(24)]
    assert specs == again  # a design depends on (seed, index) only
    assert all(not filter_reasons(s) for s in specs)
    assert all(PrimitiveSpec.from_dict(json.loads(json.dumps(s.to_dict()))) == s for s in specs)
    # the grammar really varies: segment counts, shapes and mount orientations all occur
    assert {len(s.segments) for s in specs} >= {1, 2} and len({len(s.segments) for s in specs}) >= 2
    assert {seg.shape for s in specs for seg in s.segments} == {"box", "capsule"}
    assert len({s.front.down_deg for s in specs} | {s.rear.down_deg for s in specs}) >= 3
    assert {s.front.down_deg for s in specs} <= set(DOWN_ANGLES_DEG)


def test_output_layout_and_shared_bank(designs):
    out, rows = designs
    assert [s for s, _ in rows] == [primitive_source(7, i) for i in range(N)]
    report = json.loads((out / "report.json").read_text())
    assert report["n"] == N and report["target_mass_kg"] == TARGET and len(report["designs"]) == N
    shared = sorted(p.stem for p in (out / "partbank" / "designs").glob("*.json"))
    assert shared == [s for s, _ in rows]
    for source, urdf in rows:
        assert urdf == out / source / "robot.urdf" and urdf.exists()
        assert (out / source / "partbank" / "designs" / f"{source}.json").exists()
        rep = json.loads((out / source / "report.json").read_text())
        assert rep["generator"] == "primitive" and rep["source"] == source
        assert rep["static_margin_m"] >= 0.02 and rep["ground_z_m"] < 0


def test_nine_links_eight_revolute_joints_and_scene(designs):
    _, rows = designs
    for _, urdf in rows:
        root = ET.parse(urdf).getroot()
        assert len(root.findall("link")) == 9
        joints = root.findall("joint")
        assert len(joints) == 8 and all(j.get("type") == "revolute" for j in joints)
        scene = build_scene(urdf, SimConfig())
        physics = scene.physics()
        assert len(scene.robot.mjcf_model.find_all("body")) == 9 and len(scene.robot.joints) == 8
        assert all(physics.bind(j).type == 3 for j in scene.robot.joints)  # hinge
        assert len(scene.robot.feet) == 4


def test_mass_matched_to_target_and_to_a_reference_urdf(designs, tmp_path):
    _, rows = designs
    cfg = GeometryConfig()
    for source, urdf in rows:
        total = urdf_mass_kg(urdf)
        assert total == pytest.approx(TARGET, rel=0.05)
        rep = json.loads((urdf.parent / "report.json").read_text())
        assert rep["total_mass_kg"] == pytest.approx(TARGET, rel=1e-6)
        assert rep["hardware_mass_kg"] == pytest.approx(hardware_mass_kg(cfg))
        assert rep["density_scale"] > 0
        servos = [c for l in rep["links"].values() for c in l["components"] if c.startswith("servo_htd45h@")]
        assert len(servos) == 8  # the BOM's servo at every joint (and its horns, screws, the electronics)
        horns = [c for l in rep["links"].values() for c in l["components"] if c.startswith("servo_horn@")]
        assert len(horns) == 8, rep["links"]
    # the target can come from a reference robot's URDF instead
    ref = rows[0][1]
    got = generate_primitive_designs(1, 11, tmp_path / "ref", cfg, reference_urdf=ref)
    assert urdf_mass_kg(got[0][1]) == pytest.approx(urdf_mass_kg(ref), rel=0.05)


def test_bad_targets_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="below the hardware"):
        generate_primitive_designs(1, 0, tmp_path / "a", GeometryConfig(), 0.5)
    with pytest.raises(InputError, match="positive"):
        generate_primitive_designs(1, 0, tmp_path / "b", GeometryConfig(), -1.0)
    with pytest.raises(InputError, match="at least one"):
        generate_primitive_designs(0, 0, tmp_path / "c", GeometryConfig(), 2.0)


def test_seeded_determinism(designs, tmp_path):
    out, rows = designs
    again = generate_primitive_designs(2, 7, tmp_path / "again", GeometryConfig(), TARGET)
    for (s1, u1), (s2, u2) in zip(rows, again):
        assert s1 == s2 and u1.read_text() == u2.read_text()
        d1 = json.loads((out / "partbank" / "designs" / f"{s1}.json").read_text())
        d2 = json.loads((tmp_path / "again" / "partbank" / "designs" / f"{s2}.json").read_text())
        assert d1 == d2  # content-addressed parts: byte-identical meshes and metadata
    other = generate_primitive_designs(1, 8, tmp_path / "other", GeometryConfig(), TARGET)
    assert other[0][1].read_text() != rows[0][1].read_text()


def test_stands_two_seconds_at_the_default_pose(designs):
    _, rows = designs
    for _, urdf in rows:
        ground = -json.loads((urdf.parent / "report.json").read_text())["ground_z_m"]
        env = make_dm_env(urdf, SimConfig(), seed=2)
        env.reset()
        heights = []
        for _ in range(100):  # 2 s at 50 Hz
            ts = env.step(np.zeros(8))
            assert not ts.last()  # no base contact
            heights.append(env.physics.data.qpos[2])
        q = env.physics.data.qpos
        assert np.isfinite(q).all() and min(heights) > 0.8 * ground  # the base origin stays up
        up = 1 - 2 * (q[4] ** 2 + q[5] ** 2)  # body z axis · world z
        assert up > 0.95 and np.abs(env.physics.data.qvel[:3]).max() < 0.05


def test_genomes_of_primitive_designs_assemble(designs):
    out, rows = designs
    bank = PartBank(out / "partbank")
    a, b = rows[0][0], rows[1][0]
    cfg = GeometryConfig()
    mixed = RobotGenome(body=a, upper=LimbGene(source=b, length_step=0, axis="z"),
                        lower=LimbGene(source=a, length_step=4, axis="x"))
    urdf = assemble_urdf(mixed, bank, cfg)
    root = ET.parse(urdf).getroot()
    assert len(root.findall("link")) == 9 and len(root.findall("joint")) == 8
    scene = build_scene(urdf, SimConfig())
    assert len(scene.robot.joints) == 8
    # length augmentation lengthens the lower limbs and keeps the printed PLA density there
    plain = genome_model(RobotGenome.uniform(a), bank, cfg)
    longer = genome_model(RobotGenome.uniform(a, length_step=4), bank, cfg)
    assert longer.links["FL_lower"].visual.bounds[0][2] < plain.links["FL_lower"].visual.bounds[0][2] - 0.015
    assert longer.links["FL_lower"].mass.mass > plain.links["FL_lower"].mass.mass
    assert static_margin_m(plain) >= 0.02
