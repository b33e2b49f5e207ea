"""``t2r video``, ``t2r render``, ``t2r gallery`` and ``t2r report``: pictures of robots and runs.
Registered on :data:`t2r.cli.app` when :mod:`t2r.cli` imports this module."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from t2r.cli import Common, ConfigOpt, DebugOpt, JsonOpt, PresetOpt, SetOpt, ShowOpt, app, execute, info
from t2r.config import Config
from t2r.errors import InputError


def _size(text: str) -> tuple[int, int]:
    """``"HxW"`` (pixels) → (h, w)."""
    try:
        h, w = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--size {text!r}: give HEIGHTxWIDTH in pixels, e.g. 240x320") from None
    if not (16 <= h <= 2160 and 16 <= w <= 3840):
        raise InputError(f"--size {text!r}: each side 16–2160 (height) / 3840 (width) pixels")
    return h, w


# ----------------------------------------------------------------------------- t2r video
@app.command("video")
def video_cmd(
    policy: Annotated[Path, typer.Argument(metavar="POLICY", help="policy.pt, a `t2r train` folder, or a `t2r evolve` folder / its best/")],
    out: Annotated[Path, typer.Option("--out", "-o", help="video file: .mp4 or .gif")] = Path("walk.mp4"),
    command: Annotated[str, typer.Option("--command", help="held command vx,vy,yaw (m/s, m/s, rad/s)")] = "0.3,0,0",
    seconds: Annotated[float, typer.Option("--seconds", help="length of the video, s")] = 10.0,
    fps: Annotated[float, typer.Option("--fps", help="frames per second (rounded to whole control steps)")] = 25.0,
    size: Annotated[str, typer.Option("--size", help="HEIGHTxWIDTH in pixels")] = "240x320",
    robot: Annotated[Optional[Path], typer.Option("--robot", help="URDF (default: the one the policy was trained on)")] = None,
    seed: Annotated[int, typer.Option("--seed", help="env seed (the start pose's noise)")] = 0,
    shadows: Annotated[bool, typer.Option("--shadows/--no-shadows", help="draw shadows (slower in software GL)")] = True,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Film a trained policy walking at a held command with a tracking camera (mp4 or GIF by the suffix)."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.rl.export_onnx import parse_command
        from t2r.viz.video import record_video

        cmd = [float(c) for c in parse_command(command)]
        s = record_video(policy, out, command=cmd, seconds=seconds, fps=fps, size=_size(size), robot=robot,
                         cfg=cfg, seed=seed, shadows=shadows)
        info(common, f"{s['frames']} frames at {s['fps']:.4g} fps ({s['seconds']:.1f} s, {s['size'][0]}×{s['size'][1]}) "
                     f"of {Path(s['robot']).name} at command {cmd}: moved {s['distance_m']:.2f} m, "
                     f"{s['falls']} fall(s), {s['wall_s']:.0f} s → {s['out']}")
        return s

    execute(common, body)


# ----------------------------------------------------------------------------- t2r render
@app.command("render")
def render_cmd(
    robot: Annotated[Path, typer.Argument(metavar="ROBOT", help="a URDF or a `t2r robot` folder")],
    out: Annotated[Path, typer.Option("--out", "-o", help="PNG of the three views side by side")] = Path("robot.png"),
    size: Annotated[str, typer.Option("--size", help="HEIGHTxWIDTH of each view in pixels")] = "240x320",
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Render a robot standing in the simulator from three views (iso, side, top) into one PNG."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.rl.runner import resolve_robot
        from t2r.viz.robot_render import render_views, views_strip

        if out.suffix.lower() != ".png":
            raise InputError(f"--out {out}: give a .png file name")
        urdf = resolve_robot(robot)
        views = render_views(urdf, cfg.sim, _size(size))
        path = views_strip(views, out, title=urdf.stem)
        info(common, f"{', '.join(views)} views of {urdf.name} → {path}")
        return {"out": str(path), "views": list(views), "robot": str(urdf)}

    execute(common, body)


# ----------------------------------------------------------------------------- t2r gallery
@app.command("gallery")
def gallery_cmd(
    run: Annotated[Path, typer.Argument(metavar="RUN", help="a `t2r evolve --out` folder")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="PNG to write (default RUN/gallery.png)")] = None,
    per_generation: Annotated[int, typer.Option("--per-generation", help="robots shown per generation")] = 8,
    tile: Annotated[int, typer.Option("--tile", help="tile size in pixels")] = 160,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """An image grid of an evolution run's robots: each generation's kept population, rendered."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.viz.gallery import write_gallery

        g = write_gallery(run, out, per_generation=per_generation, tile=tile)
        info(common, f"{g['generations']} generations, {g['tiles']} tiles ({g['rendered']} robots rendered, "
                     f"{g['without_model']} without a model) → {g['png']}")
        return g

    execute(common, body)


# ----------------------------------------------------------------------------- t2r report
@app.command("report")
def report_cmd(
    run: Annotated[Path, typer.Argument(metavar="RUN", help="a `t2r run` workdir or a `t2r evolve --out` folder")],
    out: Annotated[Optional[Path], typer.Option("--out", "-o", help="HTML file (default RUN/report.html)")] = None,
    tracking_uri: Annotated[Optional[str], typer.Option("--tracking-uri", help="MLflow store (default sqlite:///WORKDIR/mlflow.db)")] = None,
    mlflow: Annotated[bool, typer.Option("--mlflow/--no-mlflow", help="read the MLflow runs and log the report to them")] = True,
    renders: Annotated[bool, typer.Option("--renders/--no-renders", help="render the best robots (three views)")] = True,
    gallery: Annotated[bool, typer.Option("--gallery/--no-gallery", help="render the per-generation gallery")] = True,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """A self-contained HTML report of an experiment: robots, fitness, Pareto front, genomes, preferences; logged to MLflow."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.viz.report import build_report

        r = build_report(run, out, cfg, tracking_uri=tracking_uri, mlflow=mlflow, renders=renders, gallery=gallery)
        m = r["mlflow"]
        where = (f"logged to {len(m['runs'])} MLflow run(s) in {m['tracking_uri']}" if "runs" in m
                 else f"not logged: {m['skipped']}")
        info(common, f"report of {len(r['evolutions'])} evolution(s): {r['images']} images, {r['videos']} videos, "
                     f"{r['bytes'] / 1e6:.1f} MB, {where} → {r['out']}")
        return r

    execute(common, body)
