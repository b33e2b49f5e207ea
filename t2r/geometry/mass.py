"""Mass model: printed PLA parts plus the bought hardware of the bill of materials.

Masses in kg, lengths in m, inertia in kg·m² about the link's centre of mass, expressed in robot
(= link) axes.

* **Printed part** — a slicer prints a solid shell of ``t = shells × line width`` (top/bottom
  layers chosen to match, :class:`~t2r.geometry.bom.PrintSpec`) and fills the interior with
  ``cfg.infill`` of plastic. The part weighs ``ρ·(infill·V + (1 − infill)·A·t)`` (A: surface
  area, including pocket walls) and at most ``ρ·V`` (thin parts print solid). Its inertia is
  the infill share of the solid's plus the shell's, computed exactly on the surface triangles.
* **Hardware** — every :class:`~t2r.geometry.bom.BomItem` is a uniform box of its ``size_m``:
  servos (+ their case screws and nuts) in the parent link at each joint, horns (+ their
  screws and nuts) in the child link at each joint, electronics in the base link's channel.

The link's inertia is the sum of its bodies' about the common centre of mass (parallel-axis
theorem), so it is never below that of its printed part plus the hardware it carries.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

from t2r.config import GeometryConfig
from t2r.geometry.bom import BomItem, PrintSpec, load_bom, load_print_spec


@dataclass
class Component:
    """A solid box of uniform density: name, mass (kg), centre (m), size (m), axes (columns)."""

    name: str
    mass: float
    center: np.ndarray
    size: np.ndarray
    rotation: np.ndarray

    def inertia(self) -> np.ndarray:
        """Inertia about the box centre in robot axes."""
        a, b, c = np.asarray(self.size, dtype=float)
        local = self.mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        r = np.asarray(self.rotation, dtype=float)
        return r @ local @ r.T

    def to_dict(self, com: np.ndarray) -> dict:
        """JSON-ready dict; the centre relative to the link's centre of mass ``com`` (frame-free)."""
        return {
            "name": self.name,
            "mass_kg": float(self.mass),
            "offset_m": [float(v) for v in np.asarray(self.center, dtype=float) - com],
            "size_m": [float(v) for v in self.size],
            "rotation": np.asarray(self.rotation, dtype=float).tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict, com: np.ndarray) -> Component:
        """Inverse of :meth:`to_dict` for a link whose centre of mass is now at ``com``."""
        return cls(
            str(d["name"]), float(d["mass_kg"]), np.asarray(com, dtype=float) + np.asarray(d["offset_m"], dtype=float),
            np.asarray(d["size_m"], dtype=float), np.asarray(d["rotation"], dtype=float),
        )


@dataclass
class MassProperties:
    """Total mass, centre of mass and inertia about it; ``printed_kg`` is the PLA share.

    ``parts`` are the hardware components themselves (kept so that a link whose printed part
    changes, e.g. a lengthened limb, can be recomputed with :func:`with_printed`).
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray
    printed_kg: float
    components: list[str]
    parts: list[Component] = field(default_factory=list)

    @property
    def hardware_kg(self) -> float:
        """Mass of the bought parts in this link (kg)."""
        return float(sum(c.mass for c in self.parts))

    def by_component(self) -> dict[str, float]:
        """Mass of each body of the link (kg): ``printed_pla`` then every hardware component."""
        out = {"printed_pla": float(self.printed_kg)}
        for c in self.parts:
            out[c.name] = out.get(c.name, 0.0) + float(c.mass)
        return out

    def to_dict(self) -> dict:
        """JSON-ready dict (hardware offsets relative to the centre of mass, so frame-free)."""
        com = np.asarray(self.com, dtype=float)
        return {
            "mass_kg": float(self.mass),
            "printed_kg": float(self.printed_kg),
            "hardware_kg": self.hardware_kg,
            "com_m": [float(v) for v in com],
            "inertia_kg_m2": np.asarray(self.inertia, dtype=float).tolist(),
            "components": self.components,
            "mass_by_component_kg": self.by_component(),
            "hardware": [c.to_dict(com) for c in self.parts],
        }

    @classmethod
    def from_dict(cls, d: dict, com: np.ndarray) -> MassProperties:
        """Inverse of :meth:`to_dict` for a link whose centre of mass is now at ``com`` (robot frame)."""
        com = np.asarray(com, dtype=float)
        return cls(
            mass=float(d["mass_kg"]), com=com, inertia=np.asarray(d["inertia_kg_m2"], dtype=float),
            printed_kg=float(d["printed_kg"]), components=list(d.get("components", [])),
            parts=[Component.from_dict(h, com) for h in d.get("hardware", [])],
        )


def _surface_second_moment(mesh: trimesh.Trimesh) -> tuple[float, np.ndarray, np.ndarray]:
    """Area, first moment (Σ A·centroid) and second moment ∫ x xᵀ dA of the mesh surface."""
    tri = np.asarray(mesh.triangles, dtype=float)
    area = np.asarray(mesh.area_faces, dtype=float)
    s = tri.sum(axis=1)
    first = (area[:, None] * s / 3.0).sum(axis=0)
    second = np.einsum("f,fki,fkj->ij", area, tri, tri) + np.einsum("f,fi,fj->ij", area, s, s)
    return float(area.sum()), first, second / 12.0


def printed_body(
    mesh: trimesh.Trimesh, cfg: GeometryConfig, spec: PrintSpec | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass, centre of mass, inertia about it) of ``mesh`` printed with a solid shell and infill."""
    spec = spec or load_print_spec()
    rho = cfg.pla_density_g_cm3 * 1000.0
    vol = float(abs(mesh.volume))
    if vol <= 0:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    com_v = np.asarray(mesh.center_mass, dtype=float)
    i_v = np.asarray(mesh.moment_inertia, dtype=float)  # trimesh: about the COM, unit density
    area, first, second = _surface_second_moment(mesh)
    t = spec.shell_thickness_m
    if area * t >= vol:  # thinner than two shells: printed solid
        return rho * vol, com_v, rho * i_v
    m_in = rho * cfg.infill * vol
    k = rho * (1.0 - cfg.infill) * t  # shell mass per unit area on top of the infill
    m_sh = k * area
    com_sh = first / area
    i_sh_origin = k * (np.trace(second) * np.eye(3) - second)
    i_sh = _shift(i_sh_origin, -m_sh, com_sh)  # about the shell's own centre
    total = m_in + m_sh
    com = (m_in * com_v + m_sh * com_sh) / total
    inertia = _shift(rho * cfg.infill * i_v, m_in, com_v - com) + _shift(i_sh, m_sh, com_sh - com)
    return total, com, 0.5 * (inertia + inertia.T)


def printed_mass_kg(mesh: trimesh.Trimesh, cfg: GeometryConfig, spec: PrintSpec | None = None) -> float:
    """Mass of ``mesh`` printed with shells and infill (kg)."""
    return printed_body(mesh, cfg, spec)[0]


def _shift(inertia_com: np.ndarray, mass: float, offset: np.ndarray) -> np.ndarray:
    """Parallel-axis theorem: inertia about a point at ``-offset`` from the COM."""
    d = np.asarray(offset, dtype=float)
    return inertia_com + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))


def mass_properties(
    printed: trimesh.Trimesh, components: list[Component], cfg: GeometryConfig, spec: PrintSpec | None = None
) -> MassProperties:
    """Combine the printed part and the hardware components into one rigid body."""
    m_p, com_p, i_p = printed_body(printed, cfg, spec)
    bodies = [(m_p, com_p, i_p)] if m_p > 0 else []
    for comp in components:
        bodies.append((comp.mass, np.asarray(comp.center, dtype=float), comp.inertia()))
    total = sum(b[0] for b in bodies)
    com = sum(b[0] * b[1] for b in bodies) / total
    inertia = sum(_shift(b[2], b[0], b[1] - com) for b in bodies)
    inertia = 0.5 * (inertia + inertia.T)
    return MassProperties(total, com, inertia, m_p, [c.name for c in components], list(components))


def with_printed(mass: MassProperties, printed: trimesh.Trimesh, cfg: GeometryConfig) -> MassProperties:
    """``mass`` with its printed part replaced by ``printed`` (same hardware)."""
    return mass_properties(printed, mass.parts, cfg)


def _box(item: BomItem, name: str, center: np.ndarray, rotation: np.ndarray, count: int = 1) -> Component:
    return Component(name, item.mass_kg * count, np.asarray(center, dtype=float), np.asarray(item.size_m, dtype=float),
                     np.asarray(rotation, dtype=float))


def joint_hardware(
    joint_name: str, origin: np.ndarray, rotation: np.ndarray, bom: dict[str, BomItem] | None = None
) -> tuple[list[Component], list[Component]]:
    """(parent side, child side) hardware of one joint from the BOM, boxes at the joint origin.

    Parent side: the servo and what holds it (``placement: joint``); child side: the horn and
    its screws (``placement: joint_child``). Names are ``<bom key>@<joint>``.
    """
    bom = bom if bom is not None else load_bom()
    parent, child = [], []
    for item in bom.values():
        if item.placement == "base":
            continue
        comp = _box(item, f"{item.key}@{joint_name}", origin, rotation, item.per_joint)
        (parent if item.placement == "joint" else child).append(comp)
    return parent, child


def base_hardware(center: np.ndarray, bom: dict[str, BomItem] | None = None) -> list[Component]:
    """The BOM's base-link items (electronics, wiring, fasteners) as boxes centred at ``center``."""
    bom = bom if bom is not None else load_bom()
    return [_box(i, i.key, center, np.eye(3), i.quantity) for i in bom.values() if i.placement == "base"]


def robot_hardware(joints, base_center: np.ndarray, bom: dict[str, BomItem] | None = None) -> dict[str, list[Component]]:
    """Hardware per link name for ``joints`` (JointFrames with name/parent/child/origin/rotation)."""
    bom = bom if bom is not None else load_bom()
    comps: dict[str, list[Component]] = {"base_link": base_hardware(base_center, bom)}
    for j in joints:
        parent, child = joint_hardware(j.name, j.origin, j.rotation, bom)
        comps.setdefault(j.parent, []).extend(parent)
        comps.setdefault(j.child, []).extend(child)
    return comps
