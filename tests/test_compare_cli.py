"""`t2r compare`: preferences compared from the evolution runs logged in MLflow — the JSON contract,
the table, the plot, the experiment filter, one-line errors, and output free of MLflow's lines."""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from t2r.cli import app
from t2r.evolution.loop import load_generations
from t2r.tracking.mlflow_log import log_evolution_run
from test_tracking import evolve, migrated_store

runner = CliRunner()
KEYS = {"preference", "runs", "best_fitness", "best_robot", "mean_velocity_term", "mean_energy_term"}


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    """Velocity and energy evolutions logged in experiment ``study``, a general one in ``other``."""
    root = tmp_path_factory.mktemp("compare")
    work = root / "work"
    uri = migrated_store(tmp_path_factory, work)
    runs = {}
    for pref, exp in (("velocity", "study"), ("energy", "study"), ("general", "other")):
        out, cfg, summary = evolve(root, pref)
        log_evolution_run(out, tracking_uri=uri, experiment=exp, run_name=pref, tags={"preference": pref},
                          config=cfg.model_dump(mode="json"))
        runs[pref] = (out, summary)
    return {"root": root, "work": work, "uri": uri, "runs": runs}


def last_json(result) -> dict:
    return json.loads(result.stdout.strip().splitlines()[-1])


def population_mean(out: Path, term: str) -> float:
    final = load_generations(out)[-1]
    return float(np.mean([final["evaluations"][h][term] for h in final["population"]]))


def test_compare_json_summarises_each_preference(store, tmp_path):
    r = runner.invoke(app, ["compare", "--workdir", str(store["work"]), "--out", str(tmp_path / "cmp"), "--json"])
    assert r.exit_code == 0, r.output
    s = last_json(r)
    prefs = {(p["experiment"], p["preference"]): p for p in s["preferences"]}
    assert set(prefs) == {("other", "general"), ("study", "velocity"), ("study", "energy")}
    assert s["evolution_runs"] == 3 and s["tracking_uri"] == store["uri"] and s["experiments"] == ["other", "study"]
    for (_, pref), p in prefs.items():
        out, summary = store["runs"][pref]
        assert KEYS <= set(p)
        assert p["runs"] == 1 and p["best_fitness"] == pytest.approx(summary["best"]["fitness"])
        assert p["best_robot"] == summary["best"]["name"] and p["best_robot_hash"] == summary["best"]["hash"]
        assert p["mean_velocity_term"] == pytest.approx(population_mean(out, "velocity_term"))
        assert p["mean_energy_term"] == pytest.approx(population_mean(out, "energy_term"))
        assert p["best_velocity_term"] == pytest.approx(summary["best"]["velocity_term"])
    # each preference selected for its own term
    vel, en = prefs[("study", "velocity")], prefs[("study", "energy")]
    assert vel["mean_velocity_term"] > en["mean_velocity_term"] and en["mean_energy_term"] > vel["mean_energy_term"]
    plot = Path(s["plot"])
    assert plot == tmp_path / "cmp" / "compare.png" and plot.read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "cmp" / "compare.json").read_text()) == s


def test_compare_table_and_experiment_filter(store, tmp_path):
    r = runner.invoke(app, ["compare", "--tracking-uri", store["uri"], "--experiment", "study",
                            "--out", str(tmp_path / "cmp")])
    assert r.exit_code == 0, r.output
    assert "velocity" in r.stdout and "energy" in r.stdout and "general" not in r.stdout
    assert "plot →" in r.stdout and (tmp_path / "cmp" / "compare.png").exists()
    js = runner.invoke(app, ["compare", "--tracking-uri", store["uri"], "-e", "other", "-e", "study",
                             "--out", str(tmp_path / "cmp2"), "--json"])
    assert js.exit_code == 0 and len(last_json(js)["preferences"]) == 3
    assert "other" in js.stderr and "study" in js.stderr  # several experiments: an experiment column


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("args, message", [
    (["--workdir", "W", "--tracking-uri", "sqlite:///x.db"], "not both"),
    (["--workdir", "MISSING"], "no tracking database"),
    (["--workdir", "W", "--experiment", "nope"], "'nope': not in the tracking store"),
    ([], "runs/run/mlflow.db: no tracking database"),  # `t2r run`'s default workdir (here: none)
    (["--tracking-uri", "mlruns"], "sqlite:///"),
    (["--tracking-uri", "http://127.0.0.1:PORT"], "not reachable"),
])
def test_compare_bad_input_is_one_line_and_exit_2(store, tmp_path, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    fill = {"W": str(store["work"]), "MISSING": str(tmp_path / "nothing")}
    args = [fill.get(a, a.replace("PORT", str(free_port()))) for a in args]
    r = runner.invoke(app, ["compare", *args, "--out", str(tmp_path / "cmp")])
    assert r.exit_code == 2, r.output
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and message in lines[0], r.stderr


def test_compare_with_no_evolution_runs_is_an_error(tmp_path_factory, tmp_path):
    uri = migrated_store(tmp_path_factory, tmp_path / "empty")
    r = runner.invoke(app, ["compare", "--tracking-uri", uri, "--out", str(tmp_path / "cmp")])
    assert r.exit_code == 2 and "no evolution runs" in r.stderr


def test_compare_prints_no_mlflow_lines(store, tmp_path):
    """The real command in a process: JSON on the last stdout line, nothing from MLflow anywhere."""
    p = subprocess.run([sys.executable, "-m", "t2r.cli", "compare", "--workdir", str(store["work"]),
                        "--out", str(tmp_path / "cmp"), "--json"], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout.strip().splitlines()[-1])["evolution_runs"] == 3
    assert len(p.stdout.strip().splitlines()) == 1
    noise = re.compile(r"\b(INFO|WARNING)\b|Warning:|mlflow\.[a-z_.]+:|alembic")
    assert not noise.search(p.stderr), p.stderr
