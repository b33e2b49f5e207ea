"""Bill of materials of one robot as CSV and Markdown: the bought parts (``t2r/data/bom.yaml``
via :func:`t2r.geometry.bom.load_bom`), the printed parts with their filament, and the
servo-ID-to-joint map.

Per-joint hardware (servos, horns, their screws) is scaled to the robot's servo count
(``per_joint`` × servos); base-link parts keep their quantity.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from t2r.geometry.bom import BomItem

COLUMNS = ("item", "name", "quantity", "unit", "unit_mass_g", "total_mass_g", "source", "notes")
SERVO_COLUMNS = ("servo_id", "joint", "parent", "child", "axis", "lower_rad", "upper_rad")


def bought_rows(items: dict[str, BomItem], servo_count: int) -> list[dict]:
    """One row per bought part, quantities for ``servo_count`` joints."""
    rows = []
    for it in items.values():
        qty = it.per_joint * servo_count if it.placement != "base" else it.quantity
        rows.append({
            "item": it.key, "name": it.name, "quantity": qty, "unit": it.unit,
            "unit_mass_g": round(1000 * it.mass_kg, 2), "total_mass_g": round(1000 * it.mass_kg * qty, 2),
            "source": it.source, "notes": it.notes,
        })
    return rows


def printed_rows(parts: list[dict]) -> list[dict]:
    """One row per STL of the print pack (``parts`` as in the fabricate summary)."""
    rows = []
    for p in parts:
        piece = f" (piece {p['piece']} of {p['pieces']})" if p["pieces"] > 1 else ""
        state = "fits the bed" if p["fits_bed"] else f"DOES NOT FIT THE BED: {p['reason']}"
        rows.append({
            "item": Path(p["file"]).stem, "name": f"PLA printed part: {p['link']}{piece}", "quantity": 1,
            "unit": "print", "unit_mass_g": round(p["grams"], 1), "total_mass_g": round(p["grams"], 1),
            "source": "estimate: t2r fabricate (shell + infill of the STL's volume)",
            "notes": f"{p['file']}; ≈ {p['print_time_h']:.1f} h; {state}",
        })
    return rows


def _csv(rows: list[dict], columns: tuple[str, ...]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(columns), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (" ".join(map(str, r[k])) if isinstance(r.get(k), list) else r.get(k)) for k in columns})
    return buf.getvalue()


def _md_table(rows: list[dict], columns: tuple[str, ...]) -> list[str]:
    def cell(v) -> str:
        if isinstance(v, list):
            v = " ".join(map(str, v))
        return str(v).replace("|", "\\|").replace("\n", " ")

    out = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    out += ["| " + " | ".join(cell(r.get(c, "")) for c in columns) + " |" for r in rows]
    return out


def write_bom(dest: Path, robot_name: str, bought: list[dict], printed: list[dict], servos: list[dict],
              totals: dict) -> dict[str, Path]:
    """Write ``bom.csv`` (bought + printed rows), ``servo_ids.csv`` and ``bom.md`` into ``dest``."""
    dest.mkdir(parents=True, exist_ok=True)
    paths = {"csv": dest / "bom.csv", "servo_csv": dest / "servo_ids.csv", "md": dest / "bom.md"}
    paths["csv"].write_text(_csv(bought + printed, COLUMNS))
    paths["servo_csv"].write_text(_csv(servos, SERVO_COLUMNS))
    md = [f"# Bill of materials: {robot_name}", "",
          f"Total mass ≈ {totals['total_mass_kg']:.3f} kg: bought parts {totals['bought_kg']:.3f} kg + printed PLA "
          f"{totals['printed_kg']:.3f} kg ({totals['filament_m']:.0f} m of 1.75 mm filament); the URDF's links "
          f"weigh {totals['urdf_mass_kg']:.3f} kg. Printing ≈ {totals['print_time_h']:.1f} h on the "
          f"{totals['printer']}.", "", "## Bought parts", ""]
    md += _md_table(bought, COLUMNS)
    md += ["", "## Printed parts", ""] + _md_table(printed, COLUMNS)
    md += ["", "## Servo IDs", "",
           "Set each servo's bus ID before mounting it (Hiwonder servos ship as ID 1; one servo on the bus "
           "at a time). The servo sits in the parent link's pocket; its horn drives the child link.", ""]
    md += _md_table(servos, SERVO_COLUMNS)
    paths["md"].write_text("\n".join(md) + "\n")
    return paths
