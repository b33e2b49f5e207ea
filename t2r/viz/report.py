"""``t2r report``: one self-contained HTML page per experiment.

Input: a ``t2r evolve --out`` folder, or a ``t2r run`` workdir (its ``evolve/<preference>/``
folders, one evolution each). Sections: a summary table; robots (the best robot's three-view
render, its walking video when ``t2r run``/``t2r evolve`` wrote one, the per-generation gallery
of :mod:`t2r.viz.gallery`); fitness per generation (figure + table); the velocity/energy Pareto
front (figure + the front's robots); genomes (the best robots' genes, the best genome's JSON);
the preference comparison of the MLflow evolution runs (:mod:`t2r.tracking.compare`, else a
note); the MLflow runs. Images and videos are embedded as base64 ``data:`` URIs, so the file
stands alone; it is written atomically (default ``RUN/report.html``) and, unless tracking is
off, logged as the artifact ``report/<name>`` of each evolution run and of the pipeline run
(:mod:`t2r.tracking.report_log`; a folder that ``t2r evolve`` made and nobody logged yet is
logged first). The template is ``t2r/viz/templates/report.html`` (jinja2, autoescaped).
"""

from __future__ import annotations

import base64
import json
import math
import tempfile
import time
from pathlib import Path
from typing import Any

from t2r.errors import InputError
from t2r.util.atomic import write_text_atomic

SECTIONS = ("summary", "robots", "fitness", "pareto", "genomes", "preferences", "tracking")
MIME = {".png": "image/png", ".gif": "image/gif", ".mp4": "video/mp4"}
TOP_ROBOTS = 10


def data_uri(path: str | Path) -> str:
    """The file as a base64 ``data:`` URI (PNG, GIF or MP4)."""
    path = Path(path)
    mime = MIME.get(path.suffix.lower())
    if mime is None:
        raise InputError(f"{path}: cannot embed a {path.suffix} file (PNG, GIF or MP4 only)")
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def _num(x: Any, digits: int = 4) -> str:
    if isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x):
        return f"{x:.{digits}g}"
    return "-"


def evolution_folders(run: str | Path) -> list[Path]:
    """The evolution folders of ``run``: itself (``evolve.json``), or a workdir's ``evolve/*/``."""
    run = Path(run).expanduser().resolve()
    if not run.is_dir():
        raise InputError(f"{run}: not a folder; pass a `t2r run` workdir or a `t2r evolve --out` folder")
    if (run / "evolve.json").is_file():
        return [run]
    found = sorted(p.parent for p in (run / "evolve").glob("*/evolve.json"))
    if not found:
        raise InputError(f"{run}: no evolution run there (no evolve.json, nor evolve/*/evolve.json); "
                         "run `t2r run` or `t2r evolve --out` first")
    return found


def default_tracking_uri(run: Path) -> str:
    """``sqlite:///<workdir>/mlflow.db``: the workdir holding ``run`` (``run`` itself, or the ``t2r run``
    workdir above an ``evolve/<preference>`` folder when its database is there)."""
    from t2r.tracking.mlflow_log import tracking_uri_for

    run = Path(run).resolve()
    if not (run / "mlflow.db").exists() and run.parent.name == "evolve" and (run.parent.parent / "mlflow.db").exists():
        return tracking_uri_for(run.parent.parent, None)
    return tracking_uri_for(run, None)


def _robot_row(r, st_records: dict[str, Any]) -> dict[str, Any]:
    rec = st_records.get(r.hash, r.record)
    return {"hash": r.hash, "name": r.name, "genome": r.genome, "fitness": rec.get("fitness"),
            "velocity_term": rec.get("velocity_term"), "energy_term": rec.get("energy_term"),
            "generation": r.generation, "operator": r.origin.get("operator") or r.origin.get("kind") or "-",
            "kept": r.in_final_population}


def _figure(path: Path, fallback) -> str | None:
    """A data URI of ``path``, else of the figure ``fallback()`` draws (None when it cannot)."""
    try:
        return data_uri(path if path.is_file() else fallback())
    except Exception:  # noqa: BLE001 - a missing figure leaves its section with the table only
        return None


def _evolution_section(data, tmp: Path, index: int, *, renders: bool, gallery: bool) -> dict[str, Any]:
    """The template's dict for one evolution (see the module docstring)."""
    from t2r.viz.evolution_plots import plot_fitness, plot_pareto

    final = data.states[-1]
    recs = final["evaluations"]
    best = data.summary.get("best") or {}
    robots = {r.hash: r for r in data.robots}
    by_gen = [{"generation": st["generation"], **st["stats"]} for st in data.states]
    tag = f"{index}-{data.out.name}"
    ranked = sorted((r for r in data.robots if recs.get(r.hash)),
                    key=lambda r: (-recs[r.hash]["fidelity"], -recs[r.hash]["fitness"], r.hash))
    pareto = [_robot_row(robots[h], recs) for h in (data.summary.get("pareto") or []) if h in robots]
    pareto.sort(key=lambda r: -(r["velocity_term"] or 0.0))

    def pareto_fig() -> Path:
        pts = [(r.hash, recs[r.hash]) for r in data.robots if recs.get(r.hash) and recs[r.hash].get("reason") is None
               and recs[r.hash].get("velocity_term") is not None and recs[r.hash].get("energy_term") is not None]
        front = set(data.summary.get("pareto") or [])
        b = recs.get(best.get("hash"), {})
        return plot_pareto([p["velocity_term"] for _, p in pts], [p["energy_term"] for _, p in pts],
                           [h in front for h, _ in pts], tmp / f"pareto-{tag}.png",
                           best=(b["velocity_term"], b["energy_term"]) if b.get("velocity_term") is not None
                           and b.get("energy_term") is not None else None)

    sec: dict[str, Any] = {
        "preference": data.preference or "-", "out": str(data.out), "generations": data.final_generation,
        "evaluated": len(recs), "evaluator": data.manifest.get("evaluator") or "-",
        "best": {k: best.get(k) for k in ("name", "hash", "fitness", "velocity_term", "energy_term")},
        "best_genome_json": json.dumps(best.get("genome") or {}, indent=2),
        "by_generation": by_gen, "pareto": pareto, "top": [_robot_row(r, recs) for r in ranked[:TOP_ROBOTS]],
        "fitness_png": _figure(data.out / "fitness.png", lambda: plot_fitness(by_gen, tmp / f"fitness-{tag}.png")),
        "pareto_png": _figure(data.out / "pareto.png", pareto_fig),
        "views": None, "views_note": "rendering was switched off (--no-renders)",
        "gallery": None, "gallery_note": "switched off (--no-gallery)",
        "video": None, "video_kind": None, "video_caption": "", "video_note": "",
    }
    if renders and best.get("hash") in robots:
        from t2r.viz.gallery import robot_views

        try:
            views = robot_views(data, robots[best["hash"]])
            sec["views"] = data_uri(views) if views else None
            sec["views_note"] = "the robot has no URDF (the synthetic evaluator on stub banks builds none)"
        except Exception as exc:  # noqa: BLE001 - no GL context, a broken mesh: the report still comes
            sec["views_note"] = f"rendering failed ({type(exc).__name__}: {str(exc)[:160]})"
    if gallery:
        from t2r.viz.gallery import write_gallery

        try:
            g = write_gallery(data.out)
            sec["gallery"] = data_uri(g["png"])
        except Exception as exc:  # noqa: BLE001
            sec["gallery_note"] = f"it failed ({type(exc).__name__}: {str(exc)[:160]})"
    videos = sorted((data.out / "video").glob(f"best-{best.get('hash')}.*"))
    videos = [v for v in videos if v.suffix.lower() in (".gif", ".mp4") and not v.name.startswith(".")]
    if videos:
        sec["video"], sec["video_kind"] = data_uri(videos[0]), videos[0].suffix.lower().lstrip(".")
        sec["video_caption"] = f"{videos[0].name}, the forward command of viz.video_command"
    else:
        sec["video_note"] = ("none was written: the best robot has no trained policy (the synthetic evaluator "
                             "trains none), or viz.best_video is off; make one with `t2r video "
                             f"{data.out / 'best'} --out walk.mp4`")
    return sec


def _render(context: dict[str, Any]) -> str:
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("t2r.viz", "templates"),
                             autoescape=jinja2.select_autoescape(["html"]), undefined=jinja2.StrictUndefined)
    env.filters["num"] = _num
    return env.get_template("report.html").render(**context)




def build_report(run: str | Path, out: str | Path | None = None, cfg=None, *, tracking_uri: str | None = None,
                 mlflow: bool = True, renders: bool = True, gallery: bool = True) -> dict[str, Any]:
    """Write the report of ``run`` (see the module docstring); returns the summary: ``out``, ``bytes``,
    ``sections``, ``images`` (embedded), ``evolutions`` (folders), ``mlflow`` (``tracking_uri``,
    ``experiment``, ``runs`` the report was logged to, ``artifacts``; or ``skipped``), ``wall_s``."""
    from t2r import __version__
    from t2r.config import Config
    from t2r.tracking.evolution_data import load_evolution

    t0 = time.perf_counter()
    cfg = cfg or Config()
    folders = evolution_folders(run)
    root = Path(run).expanduser().resolve()
    html_path = Path(out).expanduser().resolve() if out is not None else root / "report.html"
    if html_path.suffix.lower() not in (".html", ".htm"):
        raise InputError(f"--out {html_path}: give an .html file name")
    datas = [load_evolution(f) for f in folders]
    track = mlflow and cfg.tracking.enabled
    uri = tracking_uri or cfg.tracking.tracking_uri or default_tracking_uri(root)
    with tempfile.TemporaryDirectory(prefix="t2r-report-") as tmpdir:
        tmp = Path(tmpdir)
        sections = [_evolution_section(d, tmp, i, renders=renders, gallery=gallery) for i, d in enumerate(datas)]
        ml: dict[str, Any] = {"tracking_uri": None,
                              "note": "MLflow was not used (--no-mlflow or tracking.enabled false)"}
        comparison_png, comparison_rows, comparison_scope = None, [], ""
        comparison_note = "No MLflow evolution runs to compare (--no-mlflow or tracking.enabled false)."
        if track:
            from t2r.tracking.report_log import report_runs

            names = {str(d.out): f"evolve {d.preference or d.out.name}" for d in datas}
            try:
                ml = report_runs(uri, [d.out for d in datas], experiment=cfg.tracking.experiment, run_names=names,
                                 compare_dir=tmp / "compare")
            except Exception as exc:  # noqa: BLE001 - an unreachable store: the page still comes, without it
                track = False
                ml = {"tracking_uri": None, "note": f"MLflow store {uri} unavailable: {type(exc).__name__}: "
                                                    f"{str(exc)[:200]}"}
                comparison_note = "No comparison: the MLflow store was unavailable."
            comp = ml.get("comparison")
            if comp:
                comparison_rows = comp["preferences"]
                comparison_png = data_uri(comp["plot"])
                comparison_scope = ("the evolution runs under the pipeline run" if ml.get("pipeline_run_id")
                                    else f"every evolution run of experiment {ml['experiment']}")
            elif track:
                comparison_note = "No evolution runs in the tracking store to compare."
        context = {
            "title": f"Text2Robot report: {root.name}", "run": str(root),
            "created": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "version": __version__, "evolutions": sections,
            "comparison_png": comparison_png, "comparison_rows": comparison_rows,
            "comparison_scope": comparison_scope, "comparison_note": comparison_note,
            "mlflow": ml, "report_name": html_path.name,
        }
        text = _render(context)
    write_text_atomic(html_path, text)
    summary: dict[str, Any] = {"out": str(html_path), "bytes": html_path.stat().st_size, "sections": list(SECTIONS),
                               "images": text.count('src="data:image/'), "videos": text.count('src="data:video/'),
                               "evolutions": [str(f) for f in folders]}
    if track:
        from t2r.tracking.report_log import log_report

        run_ids = [r for r in dict.fromkeys([e["run_id"] for e in ml["evolutions"].values()]
                                            + [ml.get("pipeline_run_id")]) if r]
        try:
            artifacts = log_report(uri, run_ids, html_path)
        except Exception as exc:  # noqa: BLE001 - the page is written; say why it is not in MLflow
            summary["mlflow"] = {"skipped": f"logging to {uri} failed: {type(exc).__name__}: {str(exc)[:200]}"}
        else:
            summary["mlflow"] = {"tracking_uri": uri, "experiment": ml["experiment"], "runs": run_ids,
                                 "artifacts": artifacts,
                                 "logged_evolutions_now": sum(1 for e in ml["evolutions"].values() if e["logged_now"])}
    else:
        summary["mlflow"] = {"skipped": ml["note"]}
    summary["wall_s"] = round(time.perf_counter() - t0, 2)
    return summary
