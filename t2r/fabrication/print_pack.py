"""``fabricate``: a robot (URDF) → print pack. The library function behind ``t2r fabricate``.

Output folder (built in a temp folder next to ``out_dir`` and renamed on success)::

    stl/<link>.stl                 one printable part per link, millimetres, laid flat on the bed
    stl/<link>_part<i>of<n>.stl    the pieces of a link too large for the bed
    bom.csv, bom.md                bill of materials (bought + printed parts, masses)
    servo_ids.csv                  servo bus ID → joint (pocket link, horn link, axis, limits)
    assembly_sheet.png             labelled render: parts and servo IDs (fabrication.render)
    fabrication.json               the summary returned

The printed parts are the link meshes the URDF references: ``t2r robot`` writes the pocketed
parts (servo pockets, electronics channel: :mod:`t2r.geometry.pockets`) decimated to
``geometry.visual_max_faces`` as each link's visual mesh, so nothing is re-cut here.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from t2r.config import FabricationConfig, GeometryConfig
from t2r.errors import InputError
from t2r.fabrication.bom_export import bought_rows, printed_rows, write_bom
from t2r.fabrication.filament import estimate
from t2r.fabrication.print_bed import bed_limits, layout, make_watertight
from t2r.fabrication.robot_source import read_robot
from t2r.fabrication.servo_ids import servo_id_map
from t2r.geometry.bom import bom_total_kg, load_bom, load_print_spec
from t2r.util.atomic import atomic_dir, check_output_dir

MARKER = "fabrication.json"
PRINTER = "Creality CR-10 Smart Pro"
FILAMENT_MM2 = np.pi * 0.875**2  # 1.75 mm filament cross-section


def _check_out(out_dir: Path, urdf: Path) -> Path:
    out, robot_dir = Path(out_dir).resolve(), urdf.resolve().parent
    if out == robot_dir or out in robot_dir.parents:
        raise InputError(f"{out}: --out would replace the robot's own folder; choose another --out")
    return check_output_dir(out, marker=MARKER, what="t2r fabricate")


def fabricate(robot: str | Path, out_dir: str | Path, geo: GeometryConfig, fab: FabricationConfig,
              *, bom_path: Path | None = None, render: bool | None = None) -> dict:
    """Write the print pack of ``robot`` (URDF, robot folder or run folder) to ``out_dir``.

    Returns the summary (also ``fabrication.json``) with ``parts`` (file, link, grams,
    print_time_h, fits_bed, ...), ``bom`` (bom.csv), ``bom_md``, ``servo_ids``, ``servo_count``,
    ``total_mass_kg``, ``filament_g``, ``print_time_h``, ``assembly_sheet`` and ``warnings``.
    """
    t0 = time.perf_counter()
    parts_in = read_robot(robot)
    out = _check_out(Path(out_dir), parts_in.urdf)
    items = load_bom(bom_path)
    spec = load_print_spec(bom_path)
    warnings: list[str] = []
    if abs(spec.density_g_cm3 - geo.pla_density_g_cm3) > 1e-6 or abs(spec.infill - geo.infill) > 1e-6:
        warnings.append(f"the BOM's print settings (PLA {spec.density_g_cm3} g/cm³, infill {spec.infill}) differ "
                        f"from geometry's ({geo.pla_density_g_cm3} g/cm³, infill {geo.infill}); geometry's are used")
    limits = bed_limits(fab)
    render = fab.render if render is None else render
    rows: list[dict] = []
    robot_meshes = {}
    with atomic_dir(out, marker=MARKER) as tmp:
        (tmp / "stl").mkdir()
        for link in parts_in.links:
            mesh_m = link.mesh_robot_frame()
            robot_meshes[link.name] = mesh_m
            mm = mesh_m.copy()
            mm.apply_scale(1000.0)
            mm, closed = make_watertight(mm)
            if not closed:
                warnings.append(f"{link.name}: the mesh is not watertight; let the slicer repair it")
            placed = layout(mm, fab)
            for i, pl in enumerate(placed, start=1):
                fn = f"{link.name}.stl" if len(placed) == 1 else f"{link.name}_part{i}of{len(placed)}.stl"
                pl.mesh.export(tmp / "stl" / fn)
                est = estimate(pl.mesh, geo, spec, fab)
                rows.append({
                    "file": str(out / "stl" / fn), "link": link.name, "piece": i, "pieces": len(placed),
                    "grams": round(est.grams, 2), "model_grams": round(est.model_grams, 2),
                    "print_time_h": round(est.print_time_s / 3600.0, 3), "fits_bed": pl.fits_bed,
                    "reason": pl.reason, "size_mm": [round(v, 1) for v in pl.size_mm],
                    "base_area_cm2": round(pl.base_area_mm2 / 100.0, 2), "watertight": bool(pl.mesh.is_watertight),
                    **{k: v for k, v in est.to_dict().items() if k not in ("grams", "model_grams", "print_time_s")},
                })
            if len(placed) > 1:
                warnings.append(f"{link.name}: larger than the bed, split into {len(placed)} pieces")
            for pl in placed:
                if not pl.fits_bed:
                    warnings.append(f"{link.name}: {pl.reason}")
        servos = servo_id_map(parts_in)
        origin = {j.name: j.origin for j in parts_in.joints}
        servo_count = len(servos)
        bought = bought_rows(items, servo_count)
        printed_g = float(sum(r["grams"] for r in rows))
        bought_kg = float(sum(r["total_mass_g"] for r in bought)) / 1000.0
        urdf_kg = float(sum(l.mass_kg for l in parts_in.links))
        total_kg = bought_kg + printed_g / 1000.0
        if urdf_kg > 0 and abs(total_kg - urdf_kg) > 0.1 * urdf_kg:
            warnings.append(f"the parts weigh {total_kg:.2f} kg but the URDF's links {urdf_kg:.2f} kg "
                            "(simulated mass model and print estimate differ by more than 10 %)")
        time_h = float(sum(r["print_time_h"] for r in rows))
        totals = {"total_mass_kg": total_kg, "bought_kg": bought_kg, "printed_kg": printed_g / 1000.0,
                  "urdf_mass_kg": urdf_kg, "print_time_h": time_h, "printer": PRINTER,
                  "filament_m": printed_g / (geo.pla_density_g_cm3 * 1e-3) / FILAMENT_MM2 / 1000.0}
        paths = write_bom(tmp, parts_in.name, bought, printed_rows(rows), servos, totals)
        sheet = None
        if render:
            from t2r.fabrication.assembly_sheet import assembly_sheet

            res = assembly_sheet(
                parts_in.urdf, robot_meshes, [s | {"origin": origin[s["joint"]]} for s in servos], rows,
                tmp / "assembly_sheet.png", title=f"{parts_in.name}: assembly sheet")
            sheet = str(out / "assembly_sheet.png")
            if res["warning"]:
                warnings.append(res["warning"])
        summary = {
            "out": str(out), "urdf": str(parts_in.urdf), "robot": parts_in.name, "printer": PRINTER,
            "bed_mm": list(fab.bed_mm), "bed_usable_mm": [float(v) for v in limits],
            "parts": rows, "fits_bed": all(r["fits_bed"] for r in rows),
            "bom": str(out / paths["csv"].name), "bom_md": str(out / paths["md"].name),
            "servo_ids": str(out / paths["servo_csv"].name), "servo_map": servos, "servo_count": servo_count,
            "total_mass_kg": round(total_kg, 4), "bought_mass_kg": round(bought_kg, 4),
            "bom_catalogue_kg": round(bom_total_kg(items), 4), "urdf_mass_kg": round(urdf_kg, 4),
            "filament_g": round(printed_g, 1), "filament_m": round(totals["filament_m"], 1),
            "print_time_h": round(time_h, 2), "assembly_sheet": sheet,
            "print_settings": {"material": spec.material, "density_g_cm3": geo.pla_density_g_cm3,
                               "infill": geo.infill, "shell_mm": spec.shell_thickness_m * 1000.0,
                               "line_width_mm": spec.line_width_mm, "layer_height_mm": spec.layer_height_mm,
                               **fab.model_dump(mode="json", include={"shell_speed_mm_s", "infill_speed_mm_s",
                                                                      "max_flow_mm3_s", "layer_overhead_s"})},
            "warnings": warnings, "seconds": round(time.perf_counter() - t0, 3),
        }
        (tmp / MARKER).write_text(json.dumps(summary, indent=1))
    return summary
