"""``t2r bench rerun``: what the pipeline's cache saves, measured as a user meets it.

Runs the same ``t2r run`` command line three times as separate processes on one workdir — a
first run, an identical rerun, and a rerun with only the preference changed — and reports each
one's wall time (process start to exit: imports and the ephemeral Prefect server included, as a
user waits for them), the tasks each computed or took from the cache, and the rerun's share of
the first run's time (the platform's goal: an identical rerun computes no stage body and takes
≤ 10 % of the first). Timings belong in this benchmark, not in tests: a test asserts what was
computed, which does not depend on the machine's load.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

from t2r.errors import InputError

GOAL_RATIO = 0.10
GEOMETRY_TASKS = ("text-to-mesh", "mesh-to-urdf-bank", "standing-check")

Runner = Callable[[list[str]], tuple[float, dict[str, Any]]]


def run_cli(args: list[str]) -> tuple[float, dict[str, Any]]:
    """Run ``t2r ARGS --json`` in a new process; its wall seconds and the JSON summary it printed."""
    cmd = [sys.executable, "-c", "from t2r.cli import main; main()", *args, "--json"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        last = (proc.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise InputError(f"t2r {' '.join(args)} exited {proc.returncode}: {last}")
    lines = proc.stdout.strip().splitlines()
    try:
        return wall, json.loads(lines[-1])
    except (IndexError, json.JSONDecodeError):
        raise InputError(f"t2r {' '.join(args)}: no JSON summary on the last line of its output") from None


def _phase(name: str, wall: float, summary: dict[str, Any]) -> dict[str, Any]:
    return {"name": name, "wall_s": round(wall, 3), "flow_wall_s": summary.get("wall_s"),
            "tasks_computed": summary.get("tasks_computed"), "tasks_cached": summary.get("tasks_cached"),
            "tasks": summary.get("tasks", {}), "best_robot": summary.get("best_robot")}


def bench_rerun(prompt: str, workdir: Path, run_args: Sequence[str], preference: str = "velocity",
                other_preference: str = "energy", fresh: bool = True,
                runner: Runner = run_cli, progress: Callable[[str], None] = lambda m: None) -> dict[str, Any]:
    """First run, identical rerun and a changed-preference rerun of ``t2r run PROMPT``.

    ``run_args`` are the further ``t2r run`` options (preset, overrides, evaluator). ``fresh``
    empties ``workdir`` first (only a folder that is empty or an earlier ``t2r run`` workdir: anything
    else is refused), so the first run computes everything. Returns the phases and
    ``rerun_ratio`` (identical rerun wall / first wall), ``goal_met`` and whether the changed
    preference reused every geometry stage.
    """
    workdir = Path(workdir)
    loadavg = list(os.getloadavg())
    if fresh and workdir.exists() and any(workdir.iterdir()):
        if not (workdir / "config.json").is_file() or not (workdir / ".prefect").is_dir():
            raise InputError(f"--workdir {workdir}: not empty and not a `t2r run` workdir; give a new or an "
                             "earlier benchmark's folder (it is emptied first)")
        shutil.rmtree(workdir)
    base = ["run", prompt, "--workdir", str(workdir), *run_args]
    phases = []
    for name, pref in (("first", preference), ("again", preference), ("other_preference", other_preference)):
        progress(f"{name}: t2r run {prompt} --preference {pref}")
        wall, summary = runner([*base, "--preference", pref])
        phases.append(_phase(name, wall, summary))
        progress(f"{name}: {wall:.1f}s, {summary.get('tasks_computed')} tasks computed, "
                 f"{summary.get('tasks_cached')} cached")
    first, again, other = phases
    ratio = again["wall_s"] / first["wall_s"] if first["wall_s"] > 0 else None
    reused = all((other["tasks"].get(t) or {}).get("computed", 1) == 0 for t in GEOMETRY_TASKS)
    return {
        "benchmark": "rerun", "prompt": prompt, "workdir": str(workdir), "run_args": list(run_args),
        "phases": phases, "first_s": first["wall_s"], "again_s": again["wall_s"],
        "rerun_ratio": None if ratio is None else round(ratio, 4), "goal_ratio": GOAL_RATIO,
        "again_tasks_computed": again["tasks_computed"],
        "goal_met": ratio is not None and ratio <= GOAL_RATIO and again["tasks_computed"] == 0,
        "same_best_robot": again["best_robot"] == first["best_robot"],
        "other_preference_reused_geometry": reused,
        "loadavg_before": loadavg,
    }
