"""The curriculum and experiment flows on stub banks with the synthetic evaluator: they run,
archive apart from the flat-ground evaluations, and a rerun takes everything from the cache."""

from __future__ import annotations

import pytest

from t2r.config import load_config
from t2r.evolution.bench import write_stub_bank
from t2r.robot.genome import RobotGenome

pytestmark = pytest.mark.integration  # a Prefect API server (the shared session harness)


def test_curriculum_flow_evaluates_on_the_curriculum_once(prefect_harness, tmp_path):
    from flows.curriculum import curriculum, curriculum_on_executor

    bank = write_stub_bank(tmp_path / "bank", ("ant", "bug"))
    genomes = [RobotGenome.uniform("ant", 3, "y").model_dump(mode="json"),
               RobotGenome.uniform("bug", 5, "x").model_dump(mode="json")]
    cfg = load_config(overrides=["executor.max_workers=2"])
    first = curriculum([str(bank)], genomes, cfg, str(tmp_path / "cache"), "synthetic")
    assert [r["cached"] for r in first["robots"]] == [False, False] and first["tasks"]["computed"] == 2
    assert all(r["failure"] is None for r in first["robots"])
    # as a deployment runs it (``t2r serve``'s ``flow: curriculum``): on cfg.executor's task runner
    again = curriculum_on_executor([str(bank)], genomes, cfg, str(tmp_path / "cache"), "synthetic")
    assert [r["cached"] for r in again["robots"]] == [True, True] and again["tasks"]["computed"] == 0
    assert [r["fitness"] for r in again["robots"]] == [r["fitness"] for r in first["robots"]]


def test_experiment_flow_diverse_vs_single_is_a_cached_task(prefect_harness, tmp_path):
    from flows.experiment import experiment

    single = write_stub_bank(tmp_path / "single", ("cat",))
    pool = write_stub_bank(tmp_path / "pool", ("ant", "bug"))
    cfg = load_config(overrides=["evolution.initial_population=4", "evolution.top_k=3", "evolution.children=2",
                                 "evolution.generations=1"])
    banks = [str(single), str(pool)]
    first = experiment(banks, str(tmp_path / "exp"), cfg, ["diverse-vs-single"], evaluator="synthetic")
    d = first["diverse-vs-single"]
    assert d["diverse"]["designs"] == ["ant", "bug", "cat"] and d["single"]["designs"] == ["cat"]
    assert first["tasks"]["computed"] == 1
    again = experiment(banks, str(tmp_path / "exp"), cfg, ["diverse-vs-single"], evaluator="synthetic")
    assert again["tasks"]["computed"] == 0 and again["tasks"]["cached"] == 1
    assert again["diverse-vs-single"]["diverse"]["final_best"] == d["diverse"]["final_best"]
