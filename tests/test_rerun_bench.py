"""``t2r bench rerun``: three ``t2r run`` processes, their walls and task counts, the rerun ratio.

The benchmark's arithmetic and its command lines are tested with an injected runner (the real
pipeline runs are covered by tests/test_flow.py); its BENCHMARKS.md row; a bad option exits 2.
"""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from flows.rerun_bench import GEOMETRY_TASKS, bench_rerun
from t2r.cli import app
from t2r.errors import InputError
from t2r.util.bench_table import write_benchmarks_md


def _summary(computed: int, geometry_computed: int, best: str = "b/robot.urdf") -> dict:
    tasks = {t: {"computed": geometry_computed, "cached": 1 - geometry_computed, "failed": 0} for t in GEOMETRY_TASKS}
    return {"tasks_computed": computed, "tasks_cached": 3 - geometry_computed * 3, "tasks": tasks,
            "best_robot": best, "wall_s": 1.0}


def _fake(walls_and_summaries):
    calls = []
    it = iter(walls_and_summaries)

    def runner(args):
        calls.append(args)
        return next(it)

    return runner, calls


def test_ratio_goal_and_command_lines(tmp_path):
    wd = tmp_path / "wd"
    (wd / ".prefect").mkdir(parents=True)  # an earlier run's workdir: emptied first
    (wd / "config.json").write_text("{}")
    (wd / "stale").write_text("x")
    runner, calls = _fake([(100.0, _summary(9, 1)), (6.0, _summary(0, 0)), (40.0, _summary(4, 0))])
    r = bench_rerun("frog", wd, ["--preset", "smoke", "--evaluator", "synthetic"], runner=runner)
    assert not (wd / "stale").exists()  # fresh: the first run computes everything
    assert r["rerun_ratio"] == 0.06 and r["goal_met"] and r["again_tasks_computed"] == 0
    assert r["other_preference_reused_geometry"] and r["same_best_robot"]
    assert [c[-1] for c in calls] == ["velocity", "velocity", "energy"]
    assert calls[0][:4] == ["run", "frog", "--workdir", str(wd)] and "--evaluator" in calls[0]
    assert [p["name"] for p in r["phases"]] == ["first", "again", "other_preference"]


def test_refuses_to_empty_a_folder_that_is_not_a_run(tmp_path):
    keep = tmp_path / "precious"
    keep.mkdir()
    (keep / "thesis.tex").write_text("x")
    runner, calls = _fake([])
    with pytest.raises(InputError, match="not a `t2r run` workdir"):
        bench_rerun("frog", keep, [], runner=runner)
    assert (keep / "thesis.tex").exists() and calls == []


def test_goal_not_met_when_slow_or_recomputing(tmp_path):
    runner, _ = _fake([(100.0, _summary(9, 1)), (20.0, _summary(0, 0)), (40.0, _summary(4, 1))])
    r = bench_rerun("frog", tmp_path / "a", [], runner=runner)
    assert r["rerun_ratio"] == 0.2 and not r["goal_met"] and not r["other_preference_reused_geometry"]
    runner, _ = _fake([(100.0, _summary(9, 1)), (5.0, _summary(2, 0)), (40.0, _summary(4, 0))])
    assert not bench_rerun("frog", tmp_path / "b", [], runner=runner)["goal_met"]  # fast, but computed work


def test_benchmarks_row(tmp_path):
    runner, _ = _fake([(100.0, _summary(9, 1)), (6.0, _summary(0, 0)), (40.0, _summary(4, 0))])
    r = bench_rerun("frog", tmp_path / "wd", ["--preset", "smoke"], runner=runner)
    res = tmp_path / "bench"
    res.mkdir()
    (res / "rerun.json").write_text(json.dumps(r))
    summary = write_benchmarks_md(res, tmp_path / "B.md", "test box")
    assert summary["rows"] == 1
    text = (tmp_path / "B.md").read_text()
    assert "`t2r bench rerun`" in text and "6.0%" in text and "geometry reused" in text


def test_unknown_preference_exits_2(tmp_path):
    res = CliRunner().invoke(app, ["bench", "rerun", "frog", "--workdir", str(tmp_path / "w"), "--preference", "fastest"])
    assert res.exit_code == 2 and "fastest" in res.output
