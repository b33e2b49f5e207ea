"""``build_robot``: mesh → repaired, normalised, sliced, pocketed robot → URDF (+ variants,
part bank, report.json, optional pictures). The library function behind ``t2r robot``.

Output folder (written to a temp folder next to ``out_dir`` and renamed on success)::

    robot.urdf                 base design (length step 0, cfg.shoulder_axis / cfg.knee_axis)
    meshes/step<S>/…stl        visual + collision meshes of length step S (shared by 3 axes)
    variants/step<S>_axis<A>.urdf
    partbank/                  content-addressed parts (see partbank.py)
    report.json                strategy, planes, joint frames, volumes, masses, timings, warnings
    figures/*.png              when render=True
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import trimesh

from t2r.config import GeometryConfig, ImportConfig
from t2r.errors import InputError
from t2r.geometry.augment import length_variant, variant_plan
from t2r.geometry.collision import convex_decomposition
from t2r.geometry.bom import bom_total_kg, load_bom, load_print_spec
from t2r.geometry.mass import mass_properties, robot_hardware
from t2r.geometry.normalise import normalise_mesh, orient
from t2r.geometry.partbank import PartBank
from t2r.geometry.pockets import cut_link, plan_cuts
from t2r.geometry.repair import repair_mesh
from t2r.geometry.slicing import split_legs, segment
from t2r.geometry.urdf import LinkData, RobotModel, urdf_xml, write_meshes
from t2r.text2mesh.fileimport import load_mesh_file
from t2r.util.atomic import atomic_dir, check_output_dir
from t2r.util.meshops import simplify


def load_mesh(path: str | Path, cfg: ImportConfig | None = None) -> trimesh.Trimesh:
    """Read a mesh file (any format the importer knows) in metres; InputError when it is bad."""
    return load_mesh_file(Path(path), cfg or ImportConfig())


class _Timer:
    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def __call__(self, key: str):
        timer = self

        class _Ctx:
            def __enter__(self):
                self.t = time.perf_counter()

            def __exit__(self, *exc):
                timer.seconds[key] = timer.seconds.get(key, 0.0) + time.perf_counter() - self.t

        return _Ctx()


def make_model(
    mesh: trimesh.Trimesh, cfg: GeometryConfig, name: str = "robot", timer: _Timer | None = None
) -> tuple[RobotModel, dict]:
    """Normalised mesh → :class:`RobotModel` (pockets, masses, hulls) + a partial report."""
    timer = timer or _Timer()
    with timer("slicing"):
        split, attempts = split_legs(mesh, cfg)
        seg = segment(mesh, split, cfg)
    warnings = list(seg.warnings)
    with timer("booleans"):
        cuts = plan_cuts(seg.links, seg.joints, cfg) if cfg.cut_pockets else []
        printed = {n: cut_link(m, [c for c in cuts if c.link == n]) for n, m in seg.links.items()}
    for c in cuts:
        if c.breaks_through:
            warnings.append(
                f"{c.name} breaks through {c.link} (min wall {1000 * c.min_wall_m:.1f} mm, {100 * c.inside_fraction:.0f} % inside)"
            )
        elif c.min_wall_m < cfg.min_wall_m:
            warnings.append(f"{c.name}: thin wall in {c.link} ({1000 * c.min_wall_m:.1f} mm)")
    with timer("mass"):
        bom, print_spec = load_bom(), load_print_spec()
        base_com = np.asarray(printed["base_link"].center_mass)
        comps = robot_hardware(seg.joints, np.array([0.0, 0.0, base_com[2]]), bom)
        masses = {n: mass_properties(printed[n], comps.get(n, []), cfg, print_spec) for n in seg.links}
    with timer("coacd"):
        hulls = {n: convex_decomposition(m, cfg) for n, m in seg.links.items()}
    origins = {"base_link": np.zeros(3)}
    origins.update({j.child: np.asarray(j.origin, dtype=float) for j in seg.joints})
    links = {
        n: LinkData(n, simplify(printed[n], cfg.visual_max_faces), hulls[n], masses[n], origins[n]) for n in seg.links
    }
    model = RobotModel(name=name, links=links, joints=seg.joints)
    by = {j.name: np.asarray(j.origin) for j in seg.joints}
    mirror = max(
        float(np.max(np.abs(by[f"{fr}L_{k}"] * [1, -1, 1] - by[f"{fr}R_{k}"])))
        for fr in "FR"
        for k in ("shoulder", "knee")
    )
    if mirror > cfg.mirror_warn_m:
        warnings.append(f"left/right joints differ by up to {100 * mirror:.1f} cm from mirror images (asymmetric mesh)")
    part = {
        "strategy": split.strategy,
        "strategy_reason": split.reason,
        "strategy_attempts": attempts,
        "leg_stretch": split.stretch or {"factor": 1.0, "added_m": 0.0},  # short upright legs lengthened
        "planes": split.planes
        + [{"kind": "knee", "leg": j.leg, "axis": "z", "value_m": j.plane_value} for j in seg.joints if j.kind == "knee"],
        "joints": [j.to_dict() for j in seg.joints],
        "mirror_error_m": mirror,
        "pockets": [c.to_dict() for c in cuts],
        "links": {
            n: {
                "volume_cm3": float(seg.links[n].volume * 1e6),
                "printed_volume_cm3": float(printed[n].volume * 1e6),
                "hulls": len(hulls[n]),
                "hull_vertices_max": max(len(h.vertices) for h in hulls[n]),
                **masses[n].to_dict(),
            }
            for n in seg.links
        },
        "curves": {"shoulder": split.curves, "knee": seg.knee_curves},
        "warnings": warnings,
    }
    return model, part


def mass_budget(model: RobotModel, cfg: GeometryConfig) -> dict:
    """The robot's mass by source: printed PLA, each BOM item summed over the links, the total."""
    bom = load_bom()
    items: dict[str, float] = {}
    for link in model.links.values():
        for comp in link.mass.parts:
            key = comp.name.split("@")[0]
            items[key] = items.get(key, 0.0) + float(comp.mass)
    printed = float(sum(l.mass.printed_kg for l in model.links.values()))
    return {
        "printed_pla_kg": printed,
        "hardware_kg": float(sum(items.values())),
        "bom_total_kg": bom_total_kg(bom),
        "by_item_kg": items,
        "total_kg": printed + float(sum(items.values())),
        "print": {"pla_density_g_cm3": cfg.pla_density_g_cm3, "infill": cfg.infill,
                  "shell_thickness_m": load_print_spec().shell_thickness_m},
    }


def write_urdfs(model: RobotModel, dest: Path, out_dir: Path, urdf_name: str, variants: int,
                cfg: GeometryConfig) -> list[dict]:
    """Write ``dest/urdf_name`` (the base design) and ``variants`` length × axis variants with their meshes.

    ``dest`` is where files go now (a temporary folder), ``out_dir`` where they will live (the
    paths in the returned rows): one row per variant with its URDF, length step, leg extension,
    axis, total mass and lowest point.
    """
    refs0 = write_meshes(model, dest / "meshes" / "step0")
    axes0 = {"shoulder": cfg.shoulder_axis, "knee": cfg.knee_axis}
    (dest / urdf_name).write_text(urdf_xml(model, refs0, "meshes/step0/", axes0, cfg))
    rows = []
    by_step: dict[int, tuple[RobotModel, dict]] = {0: (model, refs0)}
    for step, axis in variant_plan(variants, cfg.leg_length_steps):
        if step not in by_step:
            vm = length_variant(model, step, cfg)
            by_step[step] = (vm, write_meshes(vm, dest / "meshes" / f"step{step}"))
        vm, refs = by_step[step]
        rel = Path("variants") / f"step{step}_axis{axis}.urdf"
        (dest / rel).parent.mkdir(exist_ok=True)
        (dest / rel).write_text(urdf_xml(vm, refs, f"../meshes/step{step}/", {"shoulder": axis, "knee": axis}, cfg))
        rows.append({
            "urdf": str(out_dir / rel),
            "length_step": step,
            "leg_extension_m": step * cfg.leg_length_step_m,
            "axis": axis,
            "total_mass_kg": float(sum(l.mass.mass for l in vm.links.values())),
            "ground_z_m": float(min(l.visual.bounds[0, 2] for l in vm.links.values())),
        })
    return rows


def build_robot(
    mesh: trimesh.Trimesh | str | Path,
    cfg: GeometryConfig,
    out_dir: str | Path,
    variants: int | None = None,
    *,
    name: str = "robot",
    source: str | None = None,
    do_orient: bool = False,
    render: bool = False,
) -> dict:
    """Build the robot folder for ``mesh`` (a Trimesh or a mesh file) in ``out_dir``.

    Returns the report (also written to ``report.json``) with at least ``urdf``, ``variants``
    (URDF paths), ``strategy``, ``volume_cm3``, ``total_mass_kg`` and ``seconds``.
    ``variants`` defaults to ``cfg.variants``; 0 writes only ``robot.urdf``.
    """
    t0 = time.perf_counter()
    timer = _Timer()
    out_dir = Path(out_dir)
    check_output_dir(out_dir, what="robot")  # fail before the heavy work, not after it
    src_name = source or (Path(mesh).stem if isinstance(mesh, (str, Path)) else name)
    with timer("load"):
        tm = load_mesh(mesh) if isinstance(mesh, (str, Path)) else mesh
    rot = np.eye(3)
    if do_orient:
        with timer("orient"):
            tm, rot = orient(tm)
    with timer("repair"):
        repaired, rep = repair_mesh(tm, cfg, source=src_name)
    with timer("normalise"):
        norm, nrep = normalise_mesh(repaired, cfg, rotation=rot)
    model, part = make_model(norm, cfg, name=name, timer=timer)
    if part["leg_stretch"]["added_m"]:  # the legs were lengthened: the robot stands lower
        nrep.ground_z_m = float(part["leg_stretch"]["ground_z_m"])
    n_var = cfg.variants if variants is None else int(variants)
    if n_var < 0 or n_var > 3 * cfg.leg_length_steps:
        raise InputError(f"--variants {n_var}: must be between 0 and {3 * cfg.leg_length_steps}")

    with atomic_dir(out_dir) as tmp:
        with timer("export"):
            variant_rows = write_urdfs(model, tmp, out_dir, f"{name}.urdf", n_var, cfg)
        with timer("partbank"):
            bank_ids = PartBank(tmp / "partbank").add_design(model, src_name)
        total_mass = float(sum(l.mass.mass for l in model.links.values()))
        report = {
            "urdf": str(out_dir / f"{name}.urdf"),
            "variants": [r["urdf"] for r in variant_rows],
            "variant_details": variant_rows,
            "strategy": part["strategy"],
            "volume_cm3": nrep.volume_cm3,
            "total_mass_kg": total_mass,
            "printed_mass_kg": float(sum(l.mass.printed_kg for l in model.links.values())),
            "mass_budget": mass_budget(model, cfg),
            "source": src_name,
            "repair": rep.to_dict(),
            "normalise": nrep.to_dict(),
            "part_bank": {"dir": str(out_dir / "partbank"), **bank_ids},
            **{k: v for k, v in part.items() if k != "strategy"},
        }
        if render:
            with timer("render"):
                from t2r.viz.cross_section import plot_cross_sections
                from t2r.viz.robot_render import render_robot

                (tmp / "figures").mkdir(exist_ok=True)
                plot_cross_sections(norm, report, tmp / "figures" / "cross_sections.png")
                try:
                    render_robot(
                        tmp / f"{name}.urdf", tmp / "figures" / "robot.png", joints=model.joints, base_height=-nrep.ground_z_m
                    )
                except Exception as exc:  # noqa: BLE001 - rendering is optional (no GL)
                    report["warnings"].append(f"render skipped: {type(exc).__name__}: {exc}")
            report["figures"] = [str(out_dir / "figures" / p.name) for p in sorted((tmp / "figures").glob("*.png"))]
        report["timings_s"] = {k: round(v, 4) for k, v in timer.seconds.items()}
        report["seconds"] = round(time.perf_counter() - t0, 4)
        (tmp / "report.json").write_text(json.dumps(report, indent=1))
    return report
