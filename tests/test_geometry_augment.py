"""Augmentation (30 variants), part bank, pockets + wall check, mass model, pictures."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import trimesh

from t2r.config import GeometryConfig
from t2r.geometry import creatures, manifold_ops as mo
from t2r.geometry.augment import stretch_points, variant_plan
from t2r.geometry.bom import load_print_spec
from t2r.geometry.joints import JointFrame, horizontal_rotation
from t2r.geometry.mass import Component, mass_properties
from t2r.geometry.partbank import PartBank
from t2r.geometry.pipeline import build_robot
from t2r.geometry.pockets import check_cut, cut_link, servo_pocket

CFG = GeometryConfig()


@pytest.fixture(scope="module")
def bank30(tmp_path_factory):
    return build_robot(creatures.sprawled(), CFG, tmp_path_factory.mktemp("aug") / "robot", variants=30, source="sprawled")


def test_thirty_variants_lengths_and_axes(bank30):
    import mujoco

    rows = bank30["variant_details"]
    assert len(bank30["variants"]) == 30 and len(set(bank30["variants"])) == 30
    assert {(r["length_step"], r["axis"]) for r in rows} == {(s, a) for s in range(10) for a in "xyz"}
    ground = {r["length_step"]: r["ground_z_m"] for r in rows}
    base_ground = bank30["normalise"]["ground_z_m"]
    for step, gz in ground.items():  # the feet go down by 0.5 cm per step (legs hang straight down)
        assert gz == pytest.approx(base_ground - step * CFG.leg_length_step_m, abs=1.5e-3)
    mesh_dirs = set()
    for r in rows:
        root = ET.parse(r["urdf"]).getroot()
        axes = {j.get("name"): np.array([float(v) for v in j.find("axis").get("xyz").split()]) for j in root.findall("joint")}
        letter = "xyz".index(r["axis"])
        for j in bank30["joints"]:
            assert np.allclose(axes[j["name"]], np.array(j["rotation"])[:, letter], atol=1e-5)
        mesh_dirs |= {str(Path(m.get("filename")).parent) for m in root.iter("mesh")}
    assert len(mesh_dirs) == 10  # three axis variants share one mesh set per length step
    for path in bank30["variants"][::7]:
        assert mujoco.MjModel.from_xml_path(path).njnt == 8
    assert variant_plan(4) == [(0, "x"), (0, "y"), (0, "z"), (1, "x")]


def test_stretch_moves_tip_exactly_and_keeps_root():
    pts = np.array([[0, 0, 0.0], [0, 0, -0.02], [0, 0, -0.1]])
    out = stretch_points(pts, np.zeros(3), np.array([0, 0, -1.0]), 0.1, 0.03)
    assert np.allclose(out[:2], pts[:2]) and out[2, 2] == pytest.approx(-0.13)


def test_part_bank_is_content_addressed(bank30, tmp_path):
    ids = bank30["part_bank"]
    bank = PartBank(Path(ids["dir"]))
    upper = bank.load_part(ids["upper"])
    assert upper["kind"] == "upper" and set(upper["links"]) == {"FL_upper", "FR_upper", "RL_upper", "RR_upper"}
    assert {j["name"] for j in upper["joints"]} == {"FL_knee", "FR_knee", "RL_knee", "RR_knee"}
    assert all((Path(upper["dir"]) / l["visual"]).exists() for l in upper["links"].values())
    base = bank.load_part(ids["base"])
    assert base["links"]["base_link"]["mass"]["mass_kg"] == pytest.approx(bank30["links"]["base_link"]["mass_kg"])
    # the same design again → the same ids, no new folders
    again = build_robot(creatures.sprawled(), CFG, tmp_path / "again", variants=0, source="sprawled")
    assert {k: again["part_bank"][k] for k in ("base", "upper", "lower")} == {k: ids[k] for k in ("base", "upper", "lower")}


def test_pockets_cut_and_reported(bank30):
    pockets = bank30["pockets"]
    assert len(pockets) == 9  # 8 servo pockets + the electronics channel
    servo = [p for p in pockets if p["name"] != "electronics_channel"]
    assert all(p["size_m"] == pytest.approx([0.0444, 0.0444, 0.018]) for p in servo)
    for name, link in bank30["links"].items():
        assert link["printed_volume_cm3"] < link["volume_cm3"] + 1e-6
    assert bank30["links"]["base_link"]["printed_volume_cm3"] < bank30["links"]["base_link"]["volume_cm3"] - 0.8 * 70.5 * 128.5 * 0.1 / 10
    broken = [p["name"] for p in pockets if p["breaks_through"]]
    assert all(any(n in w for w in bank30["warnings"]) for n in broken)


def test_wall_check_thick_and_thin_parts():
    joint = JointFrame("J", "knee", "FL", "P", "C", np.zeros(3), horizontal_rotation(False), 2, 0.0, np.array([0, 0, -1.0]))
    thick = trimesh.creation.box((0.1, 0.1, 0.1))
    thick.apply_translation([0, 0, 0.02 + 0.05])  # parent above the 2 cm half-gap
    pocket = check_cut(thick, servo_pocket(joint, CFG), CFG)
    assert not pocket.breaks_through and pocket.min_wall_m == pytest.approx(0.1 / 2 - 0.0444 / 2, abs=2e-3)
    cut = cut_link(thick, [pocket])
    assert cut.is_volume and cut.volume == pytest.approx(0.001 - 0.0444**2 * 0.018, rel=1e-3)
    thin = trimesh.creation.box((0.03, 0.1, 0.1))
    thin.apply_translation([0, 0, 0.07])
    assert check_cut(thin, servo_pocket(joint, CFG), CFG).breaks_through


def test_mass_model_parallel_axis():
    cube = trimesh.creation.box((0.1, 0.1, 0.1))
    rho = CFG.pla_density_g_cm3 * 1000 * CFG.infill
    comp = Component("servo", 0.064, np.array([0.2, 0, 0]), np.array([0.044, 0.044, 0.035]), np.eye(3))
    mp = mass_properties(cube, [comp], CFG)
    # printed = infill of the solid + a solid shell of the BOM's thickness over the 6 faces (t2r.geometry.mass)
    t = load_print_spec().shell_thickness_m
    m_in = 0.001 * rho
    m_sh = CFG.pla_density_g_cm3 * 1000 * (1 - CFG.infill) * 0.06 * t
    m_c = m_in + m_sh
    assert mp.printed_kg == pytest.approx(m_c)
    assert mp.mass == pytest.approx(m_c + 0.064)
    assert mp.com[0] == pytest.approx(0.064 * 0.2 / (m_c + 0.064))
    i_cube = m_in * 0.02 / 12 + m_sh * 5 / 18 * 0.01  # solid cube a²/6, thin-walled cube shell 5a²/18
    iyy = i_cube + m_c * mp.com[0] ** 2 + 0.064 * (0.044**2 + 0.035**2) / 12 + 0.064 * (0.2 - mp.com[0]) ** 2
    assert mp.inertia[1, 1] == pytest.approx(iyy, rel=1e-6)


def test_pictures(tmp_path):
    rep = build_robot(creatures.upright(), CFG, tmp_path / "pic", variants=0, render=True)
    names = sorted(Path(p).name for p in rep["figures"])
    assert "cross_sections.png" in names
    assert "robot.png" in names, rep["warnings"]
    import imageio.v3 as iio

    img = iio.imread(Path(rep["figures"][names.index("robot.png")]))
    assert img.shape[2] == 3 and img.std() > 5  # not a blank frame


def test_longest_variant_stands(bank30):
    from t2r.geometry.urdf import settle

    row = next(r for r in bank30["variant_details"] if r["length_step"] == 9 and r["axis"] == "y")
    res = settle(Path(row["urdf"]), row["ground_z_m"])
    assert res["finite"] and res["up_z"] > 0.9 and res["base_z_m"] > 0.5 * res["start_z_m"], res


def test_bench_reports_step_breakdown(tmp_path):
    from t2r.geometry.bench import bench_geometry

    path = tmp_path / "creature.stl"
    creatures.upright().export(path)
    res = bench_geometry(path, variants=3)
    assert res["mesh_to_urdf_s"] > 0 and res["variants_3_s"] > 0
    assert {"repair", "slicing", "booleans", "coacd", "export"} <= set(res["breakdown_s"])
    assert res["strategy"] == "upright"
