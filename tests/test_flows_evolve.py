"""The evolve flow: the library's loop with Prefect-task evaluations, generations as subflows,
failures and timeouts as penalised robots, and a SIGKILLed run resumed from the cache."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from t2r.config import load_config
from t2r.evolution.archive import Archive
from t2r.evolution.bench import write_stub_bank
from t2r.evolution.loop import load_generations, run_evolution
from t2r.evolution.synthetic import SyntheticEvaluator

pytestmark = pytest.mark.integration  # a Prefect API server (the shared session harness)

ROOT = Path(__file__).resolve().parent.parent
SIZES = ["evolution.initial_population=6", "evolution.top_k=4", "evolution.children=4",
         "evolution.generations=2", "executor.max_workers=2"]


def gen_bytes(out: Path) -> list[bytes]:
    return [p.read_bytes() for p in sorted((out / "generations").glob("gen_*.json"))]


@pytest.fixture()
def bank(tmp_path) -> Path:
    return write_stub_bank(tmp_path / "bank", ("ant", "bug", "cat"))


def test_evolve_flow_matches_the_library_loop(prefect_harness, tmp_path, bank):
    from flows.evolve import run_evolve

    cfg = load_config(overrides=SIZES)
    s = run_evolve([bank], tmp_path / "flow", cfg, evaluator="synthetic", cache=str(tmp_path / "cache"), plots=False)
    ref = run_evolution([bank], cfg, tmp_path / "lib", SyntheticEvaluator(), cache=tmp_path / "cache-lib", plots=False)
    assert gen_bytes(tmp_path / "flow") == gen_bytes(tmp_path / "lib") and len(gen_bytes(tmp_path / "lib")) == 3
    assert s["best"]["hash"] == ref["best"]["hash"] and s["evaluated"] == ref["evaluated"]
    assert s["tasks"]["computed"] == s["evaluations_computed"] == ref["evaluations_computed"]
    # the same archive again: every robot comes from it, no evaluation task runs
    again = run_evolve([bank], tmp_path / "flow2", cfg, evaluator="synthetic", cache=str(tmp_path / "cache"),
                       plots=False)
    assert again["evaluations_computed"] == 0 and again["tasks"]["computed"] == 0
    assert gen_bytes(tmp_path / "flow2") == gen_bytes(tmp_path / "lib")


def test_failures_and_timeouts_are_penalised_robots(prefect_harness, tmp_path, bank):
    """A robot that fails or runs past its limit (its process is killed: the 30 s sleep does not
    finish) gets the worst fitness; the flow goes on."""
    from flows.evolve import run_evolve

    cfg = load_config(overrides=["evolution.initial_population=2", "evolution.top_k=2", "evolution.generations=0",
                                 "executor.max_workers=2"])
    t0 = time.perf_counter()
    s = run_evolve([bank], tmp_path / "slow", cfg, evaluator="synthetic", evaluator_options={"cost_s": 300.0},
                   cache=str(tmp_path / "cache"), eval_timeout_s=1.0, plots=False)
    assert time.perf_counter() - t0 < 150  # not the 300 s of the sleeps: their processes were killed
    recs = load_generations(tmp_path / "slow")[0]["evaluations"]
    assert len(recs) == 2 and all(r["reason"] and r["fitness"] == s["best"]["fitness"] for r in recs.values())
    archive = Archive(tmp_path / "cache")
    assert all("timed out" in archive.get(r["key"]).failure for r in recs.values())
    assert s["penalised"] == 2


def test_sigkill_during_a_generation_then_restart(prefect_harness, tmp_path, bank):
    """Kill the evolve flow (a subprocess, 1 s per evaluation) once the first robots are archived;
    the restarted run takes them from the cache and ends with the uninterrupted run's files."""
    cache, out = tmp_path / "cache", tmp_path / "out"
    sets = sum((["--set", s] for s in SIZES), [])
    cmd = [sys.executable, "-m", "flows.evolve", "--bank", str(bank), "--out", str(out), "--cache", str(cache),
           "--evaluator", "synthetic", "--cost-s", "1.0", "--no-plots", *sets]
    env = dict(os.environ, PREFECT_API_URL=prefect_harness["api_url"], PREFECT_LOGGING_LEVEL="WARNING",
               PREFECT_RESULTS_LOCAL_STORAGE_PATH=str(prefect_harness["storage"]), PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    records = cache / "records"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(records.glob("*.json"))) < 2 and proc.poll() is None:
        time.sleep(0.2)
    finished_before = {p.stem for p in records.glob("*.json")}
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(finished_before) >= 2, proc.stderr.read()[-2000:]
    assert len(load_generations(out)) < 3  # killed inside the run, not after it

    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    cfg = load_config(overrides=SIZES)
    ref = run_evolution([bank], cfg, tmp_path / "ref", SyntheticEvaluator(), cache=tmp_path / "ref-cache", plots=False)
    assert gen_bytes(out) == gen_bytes(tmp_path / "ref")
    assert summary["best"]["hash"] == ref["best"]["hash"]
    # the robots finished before the kill were not evaluated again
    assert summary["evaluations_cached"] >= len(finished_before)
    assert summary["evaluations_computed"] <= ref["evaluations_computed"] - len(finished_before)
