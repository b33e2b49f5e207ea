"""Pictures of an evolution run's robots: one tile per robot, a row per generation.

Each robot is rendered standing in the simulator's scene (:class:`t2r.viz.robot_render.SceneCamera`,
the ``iso`` view) from its URDF: the one its evaluation used (the archive's work folder), else
the genome assembled from the run's banks; a robot with neither (the stub banks of tests) gets a
plain tile saying so (as does one that fails to render). Tiles are kept in
``OUT/gallery/<hash>-<size>.png`` and reused, so a gallery of a resumed run renders only its new
robots; the three-view strips of :func:`robot_views` go there too (``<hash>-views.png``).

:func:`write_gallery` writes ``OUT/gallery.png``: generation g's row shows its kept population
(best first, at most ``per_generation``), each tile labelled with its genes, fitness and hash, and
framed green when the robot was born in that generation, grey when it survived from an earlier one.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from t2r.errors import InputError

NEW_COLOUR = (46, 160, 67)
KEPT_COLOUR = (150, 150, 150)
BLANK_COLOUR = (236, 238, 241)


def _sim_of(data) -> Any:
    """The run's sim config (from ``evolve.json``), else the default."""
    from pydantic import ValidationError

    from t2r.config import SimConfig

    try:
        return SimConfig.model_validate(data.config.get("sim") or {})
    except ValidationError:
        return SimConfig()


def robot_urdf(data, robot) -> Path | None:
    """The robot's URDF: its evaluation's, else its genome assembled from the run's banks (None if neither)."""
    if robot.urdf is not None and Path(robot.urdf).is_file():
        return Path(robot.urdf)
    try:
        from t2r.config import GeometryConfig
        from t2r.evolution.banks import BankSet
        from t2r.robot.assembly import assemble_urdf
        from t2r.robot.genome import RobotGenome

        genome = RobotGenome.model_validate(robot.genome)
        bank = BankSet.load(list(data.manifest.get("banks") or [])).bank_for(genome)
        geometry = GeometryConfig.model_validate(data.config.get("geometry") or {})
        return assemble_urdf(genome, bank, geometry) if bank is not None else None
    except Exception:  # noqa: BLE001 - stub banks (tests) have no meshes to assemble
        return None


def _save_png(img: np.ndarray, path: Path) -> Path:
    import io

    from PIL import Image

    from t2r.util.atomic import write_bytes_atomic

    buf = io.BytesIO()
    Image.fromarray(np.asarray(img, dtype=np.uint8)).save(buf, format="PNG")
    return write_bytes_atomic(path, buf.getvalue())


def robot_tile(data, robot, size: int = 160) -> np.ndarray | None:
    """The robot's ``iso`` picture (``size`` × ``size``), cached in ``OUT/gallery``; None without a URDF."""
    from PIL import Image

    from t2r.viz.robot_render import VIEWS, SceneCamera

    cached = data.out / "gallery" / f"{robot.hash}-{size}.png"
    if cached.is_file():
        return np.asarray(Image.open(cached).convert("RGB"))
    urdf = robot_urdf(data, robot)
    if urdf is None:
        return None
    with SceneCamera(urdf, _sim_of(data), (size, size)) as cam:
        img = cam.frame(azimuth=VIEWS["iso"][0], elevation=VIEWS["iso"][1])
    _save_png(img, cached)
    return img


def robot_views(data, robot, size: tuple[int, int] = (192, 256)) -> Path | None:
    """The robot from the three :data:`~t2r.viz.robot_render.VIEWS` as one PNG (cached); None without a URDF."""
    from t2r.viz.robot_render import render_views, views_strip

    path = data.out / "gallery" / f"{robot.hash}-views.png"
    if path.is_file():
        return path
    urdf = robot_urdf(data, robot)
    if urdf is None:
        return None
    return views_strip(render_views(urdf, _sim_of(data), size), path, title=f"{robot.name}  ({robot.hash})")


def short_name(genome: dict[str, Any]) -> str:
    """``body u<length><axis> l<length><axis>`` (the limbs' designs when they are not the body's)."""
    body = str(genome["body"])
    parts = [body if len(body) <= 12 else f"{body[:5]}~{body[-6:]}"]
    for level, mark in (("upper", "u"), ("lower", "l")):
        g = genome[level]
        src = "" if g["source"] == genome["body"] else f"{g['source']}:"
        parts.append(f"{src}{mark}{g['length_step']}{g['axis']}")
    return " ".join(parts)


def _blank(size: int, text: str) -> np.ndarray:
    from PIL import Image, ImageDraw

    im = Image.new("RGB", (size, size), BLANK_COLOUR)
    ImageDraw.Draw(im).text((8, size // 2 - 6), text, fill=(110, 110, 110))
    return np.asarray(im)


def write_gallery(out: str | Path, path: str | Path | None = None, *, per_generation: int = 8,
                  tile: int = 160) -> dict[str, Any]:
    """Write the gallery PNG of the evolution folder ``out`` (default ``OUT/gallery.png``); returns
    ``{"png", "generations", "tiles", "rendered", "without_model"}``."""
    from PIL import Image, ImageDraw

    from t2r.tracking.evolution_data import load_evolution

    if per_generation < 1:
        raise InputError(f"--per-generation {per_generation}: must be ≥ 1")
    if tile < 32:
        raise InputError(f"--tile {tile}: at least 32 pixels")
    data = load_evolution(out)
    robots = {r.hash: r for r in data.robots}
    rows = []
    for st in data.states:
        pop = [h for h in st["population"] if h in robots][:per_generation]
        rows.append((int(st["generation"]), pop))
    pictures: dict[str, np.ndarray | None] = {}
    for _, pop in rows:
        for h in pop:
            if h not in pictures:
                try:
                    pictures[h] = robot_tile(data, robots[h], tile)
                except Exception:  # noqa: BLE001 - a robot that does not render (no GL, a broken mesh): blank
                    pictures[h] = None
    pad, label_h, head_w, title_h = 5, 26, 64, 32
    cols = max(len(pop) for _, pop in rows)
    width = head_w + cols * (tile + 2 * pad)
    height = title_h + len(rows) * (tile + 2 * pad + label_h)
    sheet = Image.new("RGB", (width, height), "white")
    draw = ImageDraw.Draw(sheet)
    draw.text((pad, 4), f"{data.out.name}: kept population per generation", fill=(20, 20, 20))
    draw.text((pad, 16), f"preference {data.preference}; green: born then", fill=(90, 90, 90))
    for r, (g, pop) in enumerate(rows):
        y0 = title_h + r * (tile + 2 * pad + label_h)
        draw.text((pad, y0 + tile // 2), f"gen {g}", fill=(20, 20, 20))
        recs = data.states[g]["evaluations"]
        for c, h in enumerate(pop):
            rb = robots[h]
            x0 = head_w + c * (tile + 2 * pad)
            colour = NEW_COLOUR if rb.generation == g else KEPT_COLOUR
            draw.rectangle([x0, y0, x0 + tile + 2 * pad - 1, y0 + tile + 2 * pad - 1], fill=colour)
            img = pictures[h] if pictures[h] is not None else _blank(tile, "no robot model")
            sheet.paste(Image.fromarray(np.asarray(img, dtype=np.uint8)), (x0 + pad, y0 + pad))
            fit = recs[h]["fitness"]
            draw.text((x0 + 2, y0 + tile + 2 * pad + 2), short_name(rb.genome)[: max(8, tile // 5)], fill=(30, 30, 30))
            draw.text((x0 + 2, y0 + tile + 2 * pad + 13), f"{fit:.4g}  {h[:8]}", fill=(30, 30, 30))
    png = Path(path) if path is not None else data.out / "gallery.png"
    png.parent.mkdir(parents=True, exist_ok=True)
    tmp = png.with_name(f".{png.stem}.tmp-{os.getpid()}{png.suffix}")
    sheet.save(tmp)
    os.replace(tmp, png)
    rendered = sum(1 for v in pictures.values() if v is not None)
    return {"png": str(png), "generations": len(rows), "tiles": sum(len(p) for _, p in rows),
            "rendered": rendered, "without_model": len(pictures) - rendered}
