"""Bill of materials: the bought parts of one robot and the print settings of its PLA parts.

The data lives in the package (``t2r/data/bom.yaml``) so that the mass model
(:mod:`t2r.geometry.mass`) and fabrication read the same figures. Masses in kg, sizes in m.
Every part names its ``source`` (a datasheet figure or an estimate with its range).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from t2r.errors import InputError

PLACEMENTS = ("joint", "joint_child", "base")
N_JOINTS = 8


@dataclass(frozen=True)
class BomItem:
    """One line of the bill of materials.

    ``quantity`` is per robot; ``placement`` says where the mass model puts it: ``joint`` (one
    share per joint, in the parent link at the joint), ``joint_child`` (the child link, at the
    joint) or ``base`` (the base link's electronics channel); ``size_m`` is the box the mass
    model gives it (x, y, z in the frame it is placed in).
    """

    key: str
    name: str
    mass_kg: float
    quantity: int
    unit: str
    source: str
    notes: str = ""
    placement: str = "base"
    size_m: tuple[float, float, float] = (0.01, 0.01, 0.01)

    @property
    def total_kg(self) -> float:
        """Mass of all units of this item on one robot (kg)."""
        return self.mass_kg * self.quantity

    @property
    def per_joint(self) -> int:
        """Units at each joint (0 for base items)."""
        return self.quantity // N_JOINTS if self.placement != "base" else 0


@dataclass(frozen=True)
class PrintSpec:
    """PLA print settings of the mass model: solid shell of ``shell_thickness_m`` plus infill."""

    material: str
    density_g_cm3: float
    infill: float
    shells: int
    line_width_mm: float
    top_bottom_layers: int
    layer_height_mm: float
    density_source: str = ""
    notes: str = ""

    @property
    def shell_thickness_m(self) -> float:
        """Wall thickness (m): perimeters × line width (top/bottom layers chosen to match)."""
        return self.shells * self.line_width_mm / 1000.0

    @property
    def density_kg_m3(self) -> float:
        """Solid PLA density (kg/m³)."""
        return self.density_g_cm3 * 1000.0


def default_bom_path() -> Path:
    """The BOM shipped with the package."""
    return Path(str(resources.files("t2r") / "data" / "bom.yaml"))


def _read(path: Path | None) -> tuple[Path, dict]:
    path = Path(path) if path is not None else default_bom_path()
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise InputError(f"bill of materials {path}: file not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"bill of materials {path}: not readable YAML ({type(exc).__name__})") from None
    if not isinstance(data, dict) or not isinstance(data.get("parts"), dict) or not data["parts"]:
        raise InputError(f"bill of materials {path}: expected a mapping with a non-empty 'parts' section")
    return path, data


def _item(path: Path, key: str, raw: object) -> BomItem:
    where = f"bill of materials {path}: part '{key}'"
    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected a mapping of fields")
    for f in ("name", "mass_kg", "quantity", "unit", "source"):
        if f not in raw:
            raise InputError(f"{where}: missing field '{f}'")
    mass, qty = raw["mass_kg"], raw["quantity"]
    if isinstance(mass, bool) or not isinstance(mass, (int, float)) or not mass > 0:
        raise InputError(f"{where}: mass_kg must be a positive number, got {mass!r}")
    if isinstance(qty, bool) or not isinstance(qty, int) or qty < 1:
        raise InputError(f"{where}: quantity must be a positive integer, got {qty!r}")
    placement = raw.get("placement", "base")
    if placement not in PLACEMENTS:
        raise InputError(f"{where}: placement must be one of {', '.join(PLACEMENTS)}, got {placement!r}")
    if placement != "base" and qty % N_JOINTS:
        raise InputError(f"{where}: a {placement} part needs a quantity that is a multiple of {N_JOINTS}, got {qty}")
    size = raw.get("size_m", [0.01, 0.01, 0.01])
    if (
        not isinstance(size, (list, tuple))
        or len(size) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in size)
    ):
        raise InputError(f"{where}: size_m must be three positive lengths in m, got {size!r}")
    if not str(raw["source"]).strip():
        raise InputError(f"{where}: 'source' is empty (say where the mass comes from)")
    return BomItem(
        key=key,
        name=str(raw["name"]),
        mass_kg=float(mass),
        quantity=qty,
        unit=str(raw["unit"]),
        source=str(raw["source"]),
        notes=str(raw.get("notes", "") or ""),
        placement=placement,
        size_m=tuple(float(v) for v in size),  # type: ignore[arg-type]
    )


def load_bom(path: Path | None = None) -> dict[str, BomItem]:
    """The parts of the bill of materials by key (the package's BOM when ``path`` is None).

    Raises :class:`InputError` (one line) for a missing, unreadable or malformed file.
    """
    path, data = _read(path)
    return {str(k): _item(path, str(k), v) for k, v in data["parts"].items()}


def load_print_spec(path: Path | None = None) -> PrintSpec:
    """The ``printing`` section of the bill of materials (PLA density, infill, shells)."""
    path, data = _read(path)
    raw = data.get("printing")
    where = f"bill of materials {path}: printing"
    if not isinstance(raw, dict):
        raise InputError(f"{where}: missing section")
    num = {"density_g_cm3": float, "infill": float, "shells": int, "line_width_mm": float,
           "top_bottom_layers": int, "layer_height_mm": float}
    vals = {}
    for f, typ in num.items():
        v = raw.get(f)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or v <= 0 or (typ is int and not isinstance(v, int)):
            raise InputError(f"{where}: '{f}' must be a positive {typ.__name__}, got {v!r}")
        vals[f] = typ(v)
    if vals["infill"] > 1:
        raise InputError(f"{where}: infill is a fraction in (0, 1], got {vals['infill']}")
    return PrintSpec(material=str(raw.get("material", "PLA")), density_source=str(raw.get("density_source", "")),
                     notes=str(raw.get("notes", "") or ""), **vals)


def bom_total_kg(items: dict[str, BomItem]) -> float:
    """Sum of all bought parts of one robot (kg)."""
    return float(sum(i.total_kg for i in items.values()))
