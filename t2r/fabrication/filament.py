"""Filament and print-time estimate of one printed part (mesh in millimetres).

Two masses are reported:

* ``grams`` — what the printer lays down: a solid shell (surface area × the bill of
  materials' ``printing`` shell thickness, at most the volume) plus ``geometry.infill`` of the
  interior, at ``geometry.pla_density_g_cm3``;
* ``model_grams`` — what the simulation assumed: the mass model itself
  (:func:`t2r.geometry.mass.printed_mass_kg` on the part). Both use the same settings and agree;
  ``heavier_than_model`` flags a part where they drift apart by more than 5 % (e.g. a URDF built
  with another mass model).

Print time = shell volume / (shell speed × line width × layer height) + infill volume /
(infill speed × line width × layer height), each flow capped at ``max_flow_mm3_s``, + layers ×
``layer_overhead_s``. Supports, brims and purge lines are not counted.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import trimesh

from t2r.config import FabricationConfig, GeometryConfig
from t2r.geometry.bom import PrintSpec
from t2r.geometry.mass import printed_mass_kg


@dataclass
class FilamentEstimate:
    """Material and time of one part; volumes in cm³, masses in g, time in s."""

    volume_cm3: float
    shell_cm3: float
    infill_cm3: float
    grams: float
    model_grams: float
    heavier_than_model: bool
    print_time_s: float
    layers: int

    def to_dict(self) -> dict:
        """JSON-ready dict (rounded)."""
        return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in asdict(self).items()}


def model_grams(mesh_mm: trimesh.Trimesh, geo: GeometryConfig, spec: PrintSpec | None = None) -> float:
    """The mass model's printed mass of the part (g)."""
    m = mesh_mm.copy()
    m.apply_scale(1e-3)
    return 1000.0 * float(printed_mass_kg(m, geo, spec))


def estimate(mesh_mm: trimesh.Trimesh, geo: GeometryConfig, spec: PrintSpec, fab: FabricationConfig) -> FilamentEstimate:
    """Estimate filament and print time of ``mesh_mm`` (millimetres, lying on the bed at z ≥ 0)."""
    vol = float(abs(mesh_mm.volume))
    shell = min(float(mesh_mm.area) * spec.shell_thickness_m * 1000.0, vol)
    infill = geo.infill * (vol - shell)
    grams = (shell + infill) * geo.pla_density_g_cm3 * 1e-3  # g/cm³ = 1e-3 g/mm³
    bead = spec.line_width_mm * spec.layer_height_mm
    shell_flow = min(fab.shell_speed_mm_s * bead, fab.max_flow_mm3_s)
    infill_flow = min(fab.infill_speed_mm_s * bead, fab.max_flow_mm3_s)
    layers = max(1, int(round(float(mesh_mm.extents[2]) / spec.layer_height_mm)))
    seconds = shell / shell_flow + infill / infill_flow + layers * fab.layer_overhead_s
    model = model_grams(mesh_mm, geo, spec)
    return FilamentEstimate(
        volume_cm3=vol / 1000.0, shell_cm3=shell / 1000.0, infill_cm3=infill / 1000.0, grams=grams,
        model_grams=model, heavier_than_model=bool(grams > 1.05 * model), print_time_s=seconds, layers=layers,
    )
