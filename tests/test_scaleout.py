"""One generation of the ``evolve`` flow (its evaluations mapped as Prefect tasks) on a real Ray
instance (a temporary local one, started by the runner with 2 CPUs) and on a real Dask
``LocalCluster`` attached by address: both write the generation files of the local process pool
and of the plain library loop (the synthetic evaluator is deterministic)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
from prefect.testing.utilities import prefect_test_harness

from flows.evolve import evolve
from flows.runners import make_task_runner
from t2r.config import load_config
from t2r.evolution.bench import write_stub_bank
from t2r.evolution.loop import run_evolution
from t2r.evolution.synthetic import SyntheticEvaluator

pytestmark = pytest.mark.integration

SIZES = ["evolution.initial_population=4", "evolution.top_k=2", "evolution.children=2",
         "evolution.generations=1", "evolution.workers=1"]


@pytest.fixture(scope="module")
def prefect_api():
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    with prefect_test_harness(server_startup_timeout=90):
        yield


@pytest.fixture(scope="module")
def bank(tmp_path_factory) -> Path:
    return write_stub_bank(tmp_path_factory.mktemp("bank") / "bank", ("ant", "bug", "cat"))


@pytest.fixture(scope="module")
def reference(bank, tmp_path_factory) -> list[bytes]:
    """The plain library loop, in this process: the generation files every runner must reproduce."""
    root = tmp_path_factory.mktemp("reference")
    run_evolution([bank], load_config(overrides=SIZES), root / "out", SyntheticEvaluator(), cache=root / "cache",
                  plots=False)
    return gen_bytes(root / "out")


def gen_bytes(out: Path) -> list[bytes]:
    return [p.read_bytes() for p in sorted((out / "generations").glob("gen_*.json"))]


def run_with(executor: list[str], bank: Path, root: Path) -> dict[str, Any]:
    """The evolve flow on the task runner of ``executor.*`` overrides (as ``t2r run --executor`` builds it)."""
    cfg = load_config(overrides=SIZES + executor)
    flow = evolve.with_options(task_runner=make_task_runner(cfg.executor))
    return flow([str(bank)], str(root / "out"), cfg, evaluator="synthetic", cache=str(root / "cache"), plots=False)


def check(summary: dict[str, Any], root: Path, reference: list[bytes]) -> None:
    assert summary["generations"] == 1 and summary["evaluations_computed"] == summary["evaluated"] == 6
    assert summary["tasks"]["computed"] == 6 and summary["tasks"]["failed"] == 0
    assert gen_bytes(root / "out") == reference and len(reference) == 2


def test_one_generation_on_the_local_process_pool(prefect_api, bank, reference, tmp_path):
    check(run_with(["executor.kind=local", "executor.max_workers=2"], bank, tmp_path), tmp_path, reference)


def test_one_generation_on_a_local_ray_instance(prefect_api, bank, reference, tmp_path):
    ray = pytest.importorskip("ray")
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    try:
        summary = run_with(["executor.kind=ray", "executor.max_workers=2"], bank, tmp_path)
    finally:
        if ray.is_initialized():
            ray.shutdown()
    check(summary, tmp_path, reference)


def test_one_generation_on_a_dask_local_cluster_by_address(prefect_api, bank, reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    import dask

    # started like infra/dask-worker.sh starts workers: non-daemonic (evaluations run in child processes)
    with dask.config.set({"distributed.worker.daemon": False}), \
            distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                     dashboard_address=None, resources={"CPU": 2}) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://127.0.0.1:")
        # 2 CPUs per evaluation: each worker holds one at a time (the annotation must reach the scheduler)
        summary = run_with(["executor.kind=dask", f"executor.address={address}", "executor.cpus_per_task=2"],
                           bank, tmp_path)
        assert "evaluate_robot_task" in cluster.scheduler.task_prefixes or any(
            "evaluate" in k for k in cluster.scheduler.task_prefixes), cluster.scheduler.task_prefixes
        assert len(cluster.workers) == 2
    check(summary, tmp_path, reference)
