"""Bill of materials: the package's BOM loads, bad files are one-line InputErrors, the config
agrees with it, the printed-part model, and report.json's masses add up to the BOM."""

from __future__ import annotations

import json
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh

from t2r.config import GeometryConfig, SimConfig
from t2r.errors import InputError
from t2r.geometry import creatures
from t2r.geometry.bom import bom_total_kg, default_bom_path, load_bom, load_print_spec
from t2r.geometry.mass import Component, printed_body
from t2r.geometry.pipeline import build_robot
from t2r.robot.servo import ServoSpec

CFG = GeometryConfig()
OFFICIAL_KG = 2.2  # DESIGN §4: the official bank's robots; the peer frog weighs 2.21 kg


def test_package_bom_has_the_papers_parts_with_sources():
    bom = load_bom()
    assert default_bom_path().is_file()
    assert bom["servo_htd45h"].quantity == 8 and bom["servo_htd45h"].mass_kg == pytest.approx(0.064)
    for key in ("raspberry_pi_4b", "lipo_3s_5200mah", "dcdc_12v_stepdown", "servo_debug_board", "servo_horn"):
        assert key in bom and bom[key].source.strip(), key
    assert any(k.startswith("screw_") for k in bom) and any(k.startswith("nut_") for k in bom)
    assert all(i.source.startswith(("datasheet", "estimate")) for i in bom.values())  # says which it is
    assert 1.0 < bom_total_kg(bom) < 1.4
    spec = load_print_spec()
    assert spec.shell_thickness_m == pytest.approx(spec.shells * spec.line_width_mm / 1000)
    # top/bottom skins as thick as the walls: one shell thickness holds for every face
    assert spec.top_bottom_layers * spec.layer_height_mm == pytest.approx(spec.shells * spec.line_width_mm)


def test_bom_ships_as_package_data():
    pyproject = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    assert "data/*.yaml" in pyproject["tool"]["setuptools"]["package-data"]["t2r"]


def test_print_settings_of_the_config_equal_the_bom():
    """The BOM's printing section states the PLA settings the mass model uses (config geometry)."""
    spec = load_print_spec()
    assert CFG.pla_density_g_cm3 == pytest.approx(spec.density_g_cm3) and CFG.infill == pytest.approx(spec.infill)


def test_primitive_baseline_carries_the_bom_hardware():
    from t2r.evolution.primitive import hardware_mass_kg

    assert hardware_mass_kg() == pytest.approx(sum(i.total_kg for i in load_bom().values()))


@pytest.mark.parametrize("text, match", [
    (None, "file not found"),
    ("parts: [unclosed", "not readable YAML"),
    ("parts: {}", "non-empty 'parts'"),
    ("parts:\n  x: {name: a, mass_kg: 0.1, quantity: 1, unit: piece}", "missing field 'source'"),
    ("parts:\n  x: {name: a, mass_kg: -1, quantity: 1, unit: piece, source: s}", "mass_kg must be a positive"),
    ("parts:\n  x: {name: a, mass_kg: 0.1, quantity: 1.5, unit: piece, source: s}", "quantity must be a positive integer"),
    ("parts:\n  x: {name: a, mass_kg: 0.1, quantity: 3, unit: piece, source: s, placement: joint}", "multiple of 8"),
    ("parts:\n  x: {name: a, mass_kg: 0.1, quantity: 1, unit: piece, source: s, placement: roof}", "placement must be"),
    ("parts:\n  x: {name: a, mass_kg: 0.1, quantity: 1, unit: piece, source: s, size_m: [1, 2]}", "size_m must be"),
])
def test_bad_bom_is_a_one_line_input_error(tmp_path, text, match):
    path = tmp_path / "bom.yaml"
    if text is not None:
        path.write_text(text)
    with pytest.raises(InputError, match=match) as err:
        load_bom(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_bad_print_section_is_an_input_error(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_text("parts:\n  x: {name: a, mass_kg: 0.1, quantity: 1, unit: piece, source: s}\n"
                    "printing: {density_g_cm3: 1.24, infill: 2, shells: 3, line_width_mm: 0.4, "
                    "top_bottom_layers: 6, layer_height_mm: 0.2}\n")
    with pytest.raises(InputError, match="infill is a fraction"):
        load_print_spec(path)


def test_printed_part_shell_plus_infill_and_thin_parts_solid():
    t = load_print_spec().shell_thickness_m
    rho = CFG.pla_density_g_cm3 * 1000
    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    m, com, inertia = printed_body(cube, CFG)
    assert m == pytest.approx(rho * (CFG.infill * 1e-3 + (1 - CFG.infill) * 0.06 * t))
    assert np.allclose(com, 0, atol=1e-12) and np.all(np.linalg.eigvalsh(inertia) > 0)
    # heavier than infill alone, lighter than solid
    assert rho * CFG.infill * 1e-3 < m < rho * 1e-3
    plate = trimesh.creation.box((0.1, 0.1, 1.5 * t))  # thinner than two shells: printed solid
    m_plate, _, i_plate = printed_body(plate, CFG)
    assert m_plate == pytest.approx(rho * plate.volume)
    np.testing.assert_allclose(i_plate, rho * plate.moment_inertia, rtol=1e-9)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("bom")
    rep = build_robot(creatures.upright(), CFG, root / "upright", variants=3, source="upright")
    return rep, json.loads((root / "upright" / "report.json").read_text())


def test_report_masses_sum_to_the_bom(built):
    rep, saved = built
    bom = load_bom()
    budget = saved["mass_budget"]
    # every BOM item appears once per robot, at its full quantity
    assert budget["by_item_kg"].keys() == bom.keys()
    for key, item in bom.items():
        assert budget["by_item_kg"][key] == pytest.approx(item.total_kg), key
    assert budget["hardware_kg"] == pytest.approx(bom_total_kg(bom))
    # links: components add up to each link's mass; links add up to the robot
    hw = 0.0
    for name, link in saved["links"].items():
        parts = link["mass_by_component_kg"]
        assert sum(parts.values()) == pytest.approx(link["mass_kg"]), name
        assert parts["printed_pla"] == pytest.approx(link["printed_kg"]) and link["printed_kg"] > 0
        hw += link["hardware_kg"]
    assert hw == pytest.approx(bom_total_kg(bom))
    assert saved["total_mass_kg"] == pytest.approx(budget["printed_pla_kg"] + bom_total_kg(bom))
    assert saved["total_mass_kg"] == pytest.approx(sum(l["mass_kg"] for l in saved["links"].values()))
    # the goal: within 10 % of the official robots
    assert abs(saved["total_mass_kg"] - OFFICIAL_KG) < 0.1 * OFFICIAL_KG
    for row in rep["variant_details"]:  # lengthened limbs keep their hardware
        assert row["total_mass_kg"] >= saved["total_mass_kg"] - 1e-9


def test_links_at_least_their_hardware_and_plausible_inertia(built):
    _, saved = built
    for name, link in saved["links"].items():
        com = np.array(link["com_m"])
        hw = [Component.from_dict(h, com) for h in link["hardware"]]
        assert hw, f"{name} carries no hardware"
        assert link["mass_kg"] >= sum(c.mass for c in hw) + link["printed_kg"] - 1e-12
        i_hw = sum(c.inertia() + c.mass * (np.dot(c.center - com, c.center - com) * np.eye(3)
                                           - np.outer(c.center - com, c.center - com)) for c in hw)
        rest = np.array(link["inertia_kg_m2"]) - i_hw  # the printed part's share: must be PSD
        assert np.linalg.eigvalsh(rest).min() > -1e-12, name
    lows = [l["mass_kg"] for n, l in saved["links"].items() if n.endswith("_lower")]
    assert min(lows) > 0.02  # horn + fasteners + printed limb (was 2–14 g with estimates)


def test_urdf_dynamics_come_from_the_servo_model(built):
    rep, _ = built
    servo = ServoSpec.from_config(SimConfig())
    for urdf in [rep["urdf"], *rep["variants"]]:
        joints = ET.parse(urdf).getroot().findall("joint")
        assert len(joints) == 8
        for j in joints:
            dyn = j.find("dynamics")
            assert float(dyn.get("damping")) == pytest.approx(servo.back_emf_damping, rel=1e-5)
            assert float(dyn.get("friction")) == pytest.approx(servo.frictionloss, rel=1e-5)
            lim = j.find("limit")
            assert float(lim.get("effort")) == pytest.approx(servo.effort)
            assert float(lim.get("velocity")) == pytest.approx(servo.velocity)
