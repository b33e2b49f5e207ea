"""`t2r report` and the gallery on a small real `t2r evolve` (synthetic evaluator, stub banks; the best
robot given a box URDF so that it renders): the HTML holds every section and its embedded images
(valid PNGs), it is logged to MLflow as an artifact of the evolution run (the folder, which
`t2r evolve` does not log, is logged first; a second report adds no run), the CLI's JSON, and the
page in headless Chromium (when the Debian package is installed)."""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
import subprocess
import sys
from html import unescape
from html.parser import HTMLParser
from pathlib import Path

import pytest
from typer.testing import CliRunner

from t2r.cli import app
from t2r.config import load_config
from t2r.evolution.bench import write_stub_bank

sys.path.insert(0, str(Path(__file__).parent))
from test_tracking import migrated_store  # noqa: E402  (one MLflow migration per session)
from box_robot import box_quadruped_urdf  # noqa: E402

runner = CliRunner()
SIZES = ["evolution.initial_population=4", "evolution.top_k=3", "evolution.children=3", "evolution.workers=1",
         "evolution.generations=1"]
VOID = {"meta", "img", "br", "hr", "link", "input", "source"}


@pytest.fixture(scope="module")
def reported(tmp_path_factory):
    """An evolution folder, its best robot with a URDF, and the report built (MLflow included)."""
    from t2r.viz.report import build_report

    root = tmp_path_factory.mktemp("report")
    write_stub_bank(root / "bank", ("ant", "bug", "cat"))
    cfg = load_config(["velocity"], overrides=SIZES)
    made = runner.invoke(app, ["evolve", "--bank", str(root / "bank"), "--out", str(root / "evo"), "--cache",
                               str(root / "cache"), "--evaluator", "synthetic", "--preference", "velocity",
                               *[a for kv in SIZES for a in ("--set", kv)], "--json"])
    assert made.exit_code == 0, made.output
    s = json.loads(made.stdout.strip().splitlines()[-1])
    assert "no trained policy" in s["best_video"]["skipped"]  # `t2r evolve` films its best robot, or says why not
    work = Path(s["cache"]) / "work" / f"{s['best']['hash']}_{s['inner_hash']}"
    box_quadruped_urdf(work / "robot" / "robot.urdf")  # where the PPO evaluator leaves its robot
    migrated_store(tmp_path_factory, root / "evo")  # an empty store where the report looks by default
    summary = build_report(root / "evo", cfg=cfg)
    return {"root": root, "evo": root / "evo", "cfg": cfg, "evolve": s, "summary": summary,
            "html": Path(summary["out"]).read_text()}


class _Balance(HTMLParser):
    def __init__(self):
        super().__init__()
        self.stack: list[str] = []
        self.errors: list[str] = []

    def handle_starttag(self, tag, attrs):
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack.pop() != tag:
            self.errors.append(tag)


def test_report_has_every_section_and_embedded_images(reported):
    from PIL import Image

    from t2r.viz.report import SECTIONS

    s, html = reported["summary"], reported["html"]
    assert Path(s["out"]) == reported["evo"] / "report.html" and s["bytes"] == len(html.encode())
    for section in SECTIONS:
        assert f'<section id="{section}">' in html, section
    pngs = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', html)
    assert len(pngs) == s["images"] == 5  # three views, gallery, fitness, Pareto front, preference comparison
    for b64 in pngs:
        im = Image.open(io.BytesIO(base64.b64decode(b64)))
        assert im.format == "PNG" and im.size[0] >= 200 and im.size[1] >= 100
    best = reported["evolve"]["best"]
    assert best["name"] in html and best["hash"] in html
    assert '"length_step"' not in html and '"length_step"' in unescape(html)  # the genome's JSON, escaped
    assert "No walking video" in html  # the synthetic evaluator trains no policy: said, not hidden
    assert "{{" not in html and "{%" not in html
    p = _Balance()
    p.feed(html)
    assert not p.errors and not p.stack  # every element closed, in order


def test_report_is_logged_to_mlflow_and_a_second_report_adds_no_run(reported):
    from mlflow.tracking import MlflowClient

    from t2r.viz.report import build_report

    m = reported["summary"]["mlflow"]
    evo = str(reported["evo"])
    assert m["tracking_uri"] == f"sqlite:///{evo}/mlflow.db" and m["logged_evolutions_now"] == 1
    client = MlflowClient(tracking_uri=m["tracking_uri"])
    (run_id,) = m["runs"]
    run = client.get_run(run_id)
    assert run.data.tags["t2r.kind"] == "evolution" and run.data.tags["t2r.out_dir"] == evo
    assert [f.path for f in client.list_artifacts(run_id, "report")] == ["report/report.html"]
    assert run_id in reported["html"]  # the page names its runs
    again = build_report(reported["evo"], cfg=reported["cfg"], gallery=False)
    assert again["mlflow"]["runs"] == [run_id] and again["mlflow"]["logged_evolutions_now"] == 0
    exp = client.get_experiment_by_name("text2robot")
    evolutions = client.search_runs([exp.experiment_id], "tags.`t2r.kind` = 'evolution'")
    assert len(evolutions) == 1


def test_gallery_rows_per_generation(reported):
    from PIL import Image

    from t2r.viz.gallery import write_gallery

    g = write_gallery(reported["evo"], reported["root"] / "g.png", per_generation=2, tile=48)
    assert g["generations"] == 2 and g["tiles"] == 4  # generation 0 and 1, two robots each
    assert g["rendered"] == 1 and g["without_model"] >= 1  # stub robots have no model; the best one does
    w, h = Image.open(g["png"]).size
    assert w >= 2 * 48 and h >= 2 * 48


def test_cli_report_json_and_errors(reported, tmp_path):
    out = tmp_path / "r.html"
    r = runner.invoke(app, ["report", str(reported["evo"]), "--out", str(out), "--no-mlflow", "--no-gallery", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert Path(s["out"]) == out and out.exists() and "skipped" in s["mlflow"] and s["images"] == 3
    assert not list(tmp_path.glob(".*tmp*"))
    bad = runner.invoke(app, ["report", str(tmp_path)])
    lines = bad.stderr.strip().splitlines()
    assert bad.exit_code == 2 and len(lines) == 1 and "no evolution run there" in lines[0]


def test_workdir_layout_and_default_store(tmp_path):
    from t2r.viz.report import default_tracking_uri, evolution_folders

    wd = tmp_path / "run"
    for pref in ("velocity", "energy"):
        (wd / "evolve" / pref).mkdir(parents=True)
        (wd / "evolve" / pref / "evolve.json").write_text("{}")
    assert evolution_folders(wd) == [wd / "evolve" / "energy", wd / "evolve" / "velocity"]
    assert default_tracking_uri(wd) == f"sqlite:///{wd}/mlflow.db"
    (wd / "mlflow.db").write_bytes(b"")
    assert default_tracking_uri(wd / "evolve" / "energy") == f"sqlite:///{wd}/mlflow.db"  # the workdir's store


@pytest.mark.skipif(shutil.which("chromium") is None, reason="no chromium (Debian package `chromium`) installed")
def test_report_in_headless_chromium(reported, tmp_path):
    """The page loads from its file, every picture decodes, no console message, a screenshot comes out."""
    url = Path(reported["summary"]["out"]).as_uri()
    flags = ["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--virtual-time-budget=3000",
             "--enable-logging=stderr", "--v=0"]
    dom = subprocess.run([*flags, "--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert dom.returncode == 0, dom.stderr[-2000:]
    ok, total = map(int, re.search(r'data-images-loaded="(\d+)/(\d+)"', dom.stdout).groups())
    assert ok == total >= 4  # (a later test may have rewritten the page without its gallery)
    assert "CONSOLE" not in dom.stderr, [l for l in dom.stderr.splitlines() if "CONSOLE" in l]
    shot = tmp_path / "report.png"
    r = subprocess.run([*flags, "--hide-scrollbars", "--window-size=1200,1600", f"--screenshot={shot}", url],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and shot.stat().st_size > 20_000, r.stderr[-2000:]
