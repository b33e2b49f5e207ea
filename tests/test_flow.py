"""The pipeline flow (``t2r run``): stages as cached tasks; an identical rerun computes nothing; a
changed preference reuses every mesh and URDF bank. (What the rerun saves in time is measured by
``t2r bench rerun``, not asserted here: a timed assertion fails on a loaded machine.)"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from t2r.config import load_config

pytestmark = pytest.mark.integration  # a Prefect API server (the shared session harness)

PIPE = ["text2mesh.candidates=1", "evolution.initial_population=4", "evolution.top_k=3", "evolution.children=2",
        "evolution.generations=1", "executor.max_workers=2"]
GEOMETRY_TASKS = ("text-to-mesh", "mesh-to-urdf-bank", "standing-check")


@pytest.fixture(scope="module")
def runs(prefect_harness, tmp_path_factory):
    """First run, identical rerun, and a rerun with another preference, on one workdir."""
    from flows.pipeline import pipeline

    wd = str(tmp_path_factory.mktemp("pipeline") / "run")
    cfg = load_config(["smoke"], None, PIPE)
    got = {}
    for name, prefs in (("first", ["velocity"]), ("again", ["velocity"]), ("energy", ["energy"])):
        t0 = time.perf_counter()
        got[name] = pipeline(["frog"], wd, cfg, prefs, "evolve", "synthetic")
        got[name]["measured_s"] = time.perf_counter() - t0
        print(f"pipeline run {name}: {got[name]['measured_s']:.1f} s, {got[name]['tasks_computed']} tasks computed")
    return got


def test_first_run_summary(runs):
    s = runs["first"]
    for key in ("workdir", "tracking_uri", "experiment", "parent_run_id", "best_robot", "tasks_computed",
                "tasks_cached", "wall_s", "stages", "stages_run"):
        assert key in s, key
    assert s["stages_run"] == ["mesh", "robot", "sim", "evolve"]
    assert s["stages"]["sim"]["finite"] and s["stages"]["robot"]["strategy"]
    assert s["stages"]["evolve"]["velocity"]["evaluated"] >= 4
    assert s["tasks_computed"] == 4 + s["stages"]["evolve"]["velocity"]["evaluations_computed"]  # + fabricate
    fab = s["stages"]["fabricate"]  # the best robot's print pack
    assert fab["urdf"] == s["best_robot"] and fab["parts"] and Path(fab["bom"]).is_file()
    assert s["tracking_uri"].startswith("sqlite:///") and s["best_robot"].endswith(".urdf")


def test_identical_rerun_computes_nothing(runs):
    first, again = runs["first"], runs["again"]
    assert again["tasks_computed"] == 0, again["tasks"]
    assert again["tasks_cached"] == 4  # mesh, bank, standing check, fabricate; the evolution is complete on disk
    assert again["stages"]["evolve"]["velocity"]["evaluations_computed"] == 0
    assert again["best_robot"] == first["best_robot"]


def test_preference_change_reuses_meshes_and_banks(runs):
    s = runs["energy"]
    for name in GEOMETRY_TASKS:
        assert s["tasks"][name] == {"computed": 0, "cached": 1, "failed": 0}, (name, s["tasks"])
    assert s["stages"]["robot"]["urdf_sha256"] == runs["first"]["stages"]["robot"]["urdf_sha256"]
    evo = s["stages"]["evolve"]["energy"]
    assert evo["evaluations_cached"] >= 4  # generation 0 is the velocity run's generation 0: shared archive
