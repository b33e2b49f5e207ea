"""Assembly sheet: a labelled picture of the robot (every printed part named, every joint's
servo ID at its origin) beside the servo-ID table and the print list, as one PNG.

The picture is a MuJoCo offscreen render (``MUJOCO_GL=egl``; the project's stage and URDF
loader from :mod:`t2r.viz.robot_render` / :func:`t2r.geometry.urdf.mujoco_spec`) with the labels
projected through the render camera; without a GL context it falls back to a matplotlib 3-D
drawing of the link meshes.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import trimesh

os.environ.setdefault("MUJOCO_GL", "egl")

AZIMUTH, ELEVATION = 135.0, -30.0


def _render_mujoco(urdf: Path, base_height: float, center: np.ndarray, radius: float,
                   size: tuple[int, int]) -> tuple[np.ndarray, callable]:
    """RGB image of the robot in its zero pose and a function robot-frame point → pixel (col, row)."""
    import mujoco

    from t2r.viz.robot_render import staged_model

    model, data = staged_model(urdf, size, base_height)
    lift = np.array([0.0, 0.0, base_height])
    cam = mujoco.MjvCamera()
    cam.lookat[:] = center + lift
    fovy = float(model.vis.global_.fovy)
    cam.distance = 1.15 * radius / math.sin(math.radians(fovy) / 2)
    cam.azimuth, cam.elevation = AZIMUTH, ELEVATION
    opt = mujoco.MjvOption()
    opt.geomgroup[:] = 0
    opt.geomgroup[1] = 1  # visual meshes (and the stage floor)
    meshes = model.geom_type == mujoco.mjtGeom.mjGEOM_MESH
    if not np.any(meshes & (model.geom_group == 1)):
        opt.geomgroup[0] = 1  # a foreign URDF whose visuals MuJoCo discarded: draw its collision meshes
    h, w = size
    with mujoco.Renderer(model, h, w) as r:
        r.update_scene(data, camera=cam, scene_option=opt)
        glc = r.scene.camera[0]
        pos, fwd, up = (np.asarray(v, float) for v in (glc.pos, glc.forward, glc.up))
        img = r.render()
    if float(np.std(img)) < 1.0:
        raise RuntimeError("the render came out blank")
    right = np.cross(fwd, up)
    tan = math.tan(math.radians(fovy) / 2)
    aspect = w / h

    def project(p: np.ndarray) -> tuple[float, float]:
        d = np.asarray(p, float) + lift - pos
        z = max(float(d @ fwd), 1e-6)
        u = float(d @ right) / (z * tan * aspect)
        v = float(d @ up) / (z * tan)
        return (u + 1) / 2 * w, (1 - v) / 2 * h

    return img, project


def _draw_3d(ax, meshes: dict[str, trimesh.Trimesh], colors: dict[str, str]) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    for name, m in meshes.items():
        tri = m.triangles[:: max(1, len(m.faces) // 1500)]
        ax.add_collection3d(Poly3DCollection(tri, facecolor=colors[name], edgecolor="none", alpha=0.55))
    pts = np.concatenate([m.vertices for m in meshes.values()])
    lo, hi = pts.min(0), pts.max(0)
    c, r = (lo + hi) / 2, float((hi - lo).max()) / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.view_init(elev=-ELEVATION, azim=AZIMUTH + 180)
    ax.set_axis_off()


def _color(link: str) -> str:
    if link == "base_link":
        return "#c99e59"
    return "#5a8ccc" if link.endswith("upper") else "#4db373" if link.endswith("lower") else "#999999"


def assembly_sheet(urdf: Path, meshes: dict[str, trimesh.Trimesh], servos: list[dict], parts: list[dict],
                   out_png: Path, title: str = "") -> dict:
    """Write the sheet for the robot at ``urdf``; ``meshes`` are the links in robot coordinates (m),
    ``servos`` the servo-ID rows with ``origin`` (robot frame, m), ``parts`` the print list.
    Returns ``{"png": path, "renderer": "mujoco" | "matplotlib", "warning": str | None}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = np.concatenate([m.vertices for m in meshes.values()])
    lo, hi = pts.min(0), pts.max(0)
    center, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
    centroids = {n: np.asarray(m.centroid) for n, m in meshes.items()}
    fig = plt.figure(figsize=(15, 8.5), dpi=100)
    fig.suptitle(title or f"Assembly sheet: {urdf.stem}", fontsize=14, x=0.02, ha="left")
    renderer, warning = "mujoco", None
    try:
        img, project = _render_mujoco(urdf, -float(lo[2]) + 0.002, center, radius, (720, 900))
        ax = fig.add_axes([0.0, 0.0, 0.6, 0.93])
        ax.imshow(img)
        ax.set_axis_off()

        cx, cy = project(center)

        def label(p, text, leader=False, **kw):
            x, y = project(p)
            if leader:  # a leader line outwards from the robot's centre (offset in points, y up)
                kw |= {"xytext": (55.0 if x >= cx else -55.0, -35.0 if y >= cy else 35.0),
                       "textcoords": "offset points", "arrowprops": {"arrowstyle": "-", "color": "0.3", "lw": 0.8}}
            ax.annotate(text, (x, y), **kw)
    except Exception as exc:  # noqa: BLE001 - no GL context here: draw with matplotlib
        renderer, warning = "matplotlib", f"MuJoCo render unavailable ({type(exc).__name__}: {exc}); matplotlib 3-D used"
        ax = fig.add_axes([0.0, 0.0, 0.6, 0.93], projection="3d")
        _draw_3d(ax, meshes, {n: _color(n) for n in meshes})

        def label(p, text, leader=False, **kw):
            ax.text(*p, text, **kw)

    for name, c in centroids.items():
        label(c, name, fontsize=9, color="black", ha="center", leader=True,
              bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": _color(name), "alpha": 0.9})
    for s in servos:
        label(np.asarray(s["origin"]), str(s["servo_id"]), fontsize=10, color="white", weight="bold", ha="center",
              va="center", bbox={"boxstyle": "circle,pad=0.25", "fc": "#c0392b", "ec": "white"})
    tx = fig.add_axes([0.61, 0.05, 0.38, 0.86])
    tx.set_axis_off()
    lines = ["SERVO IDs (red circles)", "id  joint           pocket in      horn drives"]
    lines += [f"{s['servo_id']:>2}  {s['joint']:<15} {s['parent']:<14} {s['child']}" for s in servos]
    lines += ["", "PRINTED PARTS", "file                         g     h    bed"]
    for p in parts:
        lines.append(f"{Path(p['file']).name:<26} {p['grams']:>6.0f} {p['print_time_h']:>5.1f}  "
                     f"{'ok' if p['fits_bed'] else 'TOO BIG'}")
    lines.append(f"{'total':<26} {sum(p['grams'] for p in parts):>6.0f} {sum(p['print_time_h'] for p in parts):>5.1f}")
    lines += ["", "Steps: write each servo's ID (table above), fit it into the",
              "pocket of its parent link, screw the horn to the child link;",
              "split pieces are glued or bolted at their flat cut faces;",
              "electronics go into the base link's channel."]
    tx.text(0.0, 1.0, "\n".join(lines), family="monospace", fontsize=8.5, va="top")
    out_png = Path(out_png)
    fig.savefig(out_png)
    plt.close(fig)
    return {"png": out_png, "renderer": renderer, "warning": warning}

