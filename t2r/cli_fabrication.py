"""``t2r fabricate``: a robot → print pack (STLs in mm laid flat, bed check and splits, filament
and print time, bill of materials, servo IDs, assembly sheet). Registered on :data:`t2r.cli.app`
when :mod:`t2r.cli` imports this module."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from t2r.cli import Common, ConfigOpt, DebugOpt, JsonOpt, PresetOpt, SetOpt, ShowOpt, app, execute, info
from t2r.config import Config


@app.command("fabricate")
def fabricate_cmd(
    robot: Annotated[Path, typer.Argument(metavar="ROBOT", help="a URDF, a `t2r robot` folder, or a `t2r run` / `t2r evolve` folder (its best robot)")],
    out: Annotated[Path, typer.Option("--out", "-o", help="output folder (the print pack)")] = Path("runs/fabricate"),
    bom: Annotated[Optional[Path], typer.Option("--bom", help="bill of materials YAML (default: the package's t2r/data/bom.yaml)")] = None,
    sheet: Annotated[Optional[bool], typer.Option("--sheet/--no-sheet", help="write the assembly sheet PNG (default fabrication.render)")] = None,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Robot → print pack: one STL per part (mm, flat, split to fit the CR-10 Smart Pro), filament, BOM, servo IDs."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.fabrication.print_pack import fabricate

        r = fabricate(robot, out, cfg.geometry, cfg.fabrication, bom_path=bom, render=sheet)
        bad = [p for p in r["parts"] if not p["fits_bed"]]
        info(common, f"{len(r['parts'])} STL parts, {r['filament_g']:.0f} g PLA, ≈ {r['print_time_h']:.1f} h printing, "
                     f"{r['servo_count']} servos, robot ≈ {r['total_mass_kg']:.2f} kg"
                     + (f"; {len(bad)} part(s) DO NOT FIT the bed" if bad else "; every part fits the bed")
                     + f" → {r['out']}")
        info(common, f"  bill of materials: {r['bom']} ({Path(r['bom_md']).name}), servo IDs: {r['servo_ids']}"
                     + (f", assembly sheet: {r['assembly_sheet']}" if r["assembly_sheet"] else ""))
        for w in r["warnings"][:8]:
            info(common, f"  warning: {w}")
        return r

    execute(common, body)
