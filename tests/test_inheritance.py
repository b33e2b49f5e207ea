"""`t2r bench inheritance`: frames to the parent's fitness with and without the parent's weights, the ranking."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from t2r.cli import app
from t2r.config import load_config
from t2r.evolution.archive import full_frames
from t2r.evolution.bench import write_stub_bank
from t2r.evolution.inheritance import bench_inheritance, frames_to_reach, mutated_child, validation_curve
from t2r.evolution.operators import OperatorContext
from t2r.evolution.synthetic import SyntheticEvaluator
from t2r.robot.genome import RobotGenome


@pytest.fixture()
def bank(tmp_path) -> Path:
    return write_stub_bank(tmp_path / "robot" / "partbank", ("ant", "bug", "cat", "dog"))


@dataclass(frozen=True)
class CurveEvaluator(SyntheticEvaluator):
    """Writes a validation curve like ``train_robot``'s ``metrics.json``: from scratch the return
    climbs linearly to the synthetic full return; from a parent's policy it starts at 90 % of it."""

    write_policy: bool = True

    def __call__(self, genome, banks, cfg, work_dir, *, budget_frames=None, init_policy=None):
        ev = super().__call__(genome, banks, cfg, work_dir, budget_frames=budget_frames, init_policy=init_policy)
        total = full_frames(cfg)
        every = cfg.ppo.eval_every_frames or total
        start = 0.9 if init_policy else 0.0
        points = sorted({0, *range(every, total + 1, every), total})
        evals = [{"frames": f, "mean_return": ev.episode_return * (start + (1 - start) * f / total)} for f in points]
        (Path(work_dir) / "train").mkdir(parents=True, exist_ok=True)
        (Path(work_dir) / "train" / "metrics.json").write_text(json.dumps({"evals": evals}))
        from dataclasses import replace

        return replace(ev, metrics={**ev.metrics, "init_policy_used": bool(init_policy)})


def cfg_small():
    return load_config(None, None, ["evolution.inner_frames=1000"])


def test_curve_helpers():
    curve = [(0, 1.0), (200, 3.0), (400, 5.0)]
    assert frames_to_reach(curve, 3.0) == 200 and frames_to_reach(curve, 6.0) is None
    assert frames_to_reach(curve, None) is None and frames_to_reach([], 1.0) is None
    assert validation_curve(None) == [] and validation_curve("/nonexistent") == []


def test_mutated_child_differs_and_is_valid():
    rng = np.random.default_rng(0)
    ctx = OperatorContext(designs=("ant", "bug"))
    parent = RobotGenome.uniform("ant")
    probs = {"limb_length": 0.15, "limb_shape": 0.15, "body_shape": 0.25, "joint_axis": 0.4, "none": 0.05}
    for _ in range(50):
        child, op = mutated_child(parent, rng, ctx, probs, lambda g: True)
        assert child.hash() != parent.hash() and op != "none"
    with pytest.raises(Exception, match="no operator"):
        mutated_child(parent, rng, ctx, {"none": 1.0}, lambda g: True)


def test_inherited_children_reach_the_parent_sooner(bank, tmp_path):
    cfg = cfg_small()
    r = bench_inheritance([bank], cfg, CurveEvaluator(), parents=5, eval_points=5, out=tmp_path / "inh",
                          cache=tmp_path / "cache")
    assert r["parents"] == 5 and len(r["rows"]) == 5 and r["eval_every_frames"] == 200
    assert r["inherited"]["used"] == 5
    both = 0
    for row in r["rows"]:
        assert row["child"] != row["parent"] and row["inherited_used"]
        assert [f for f, _ in row["scratch_curve"]] == [0, 200, 400, 600, 800, 1000]
        # the evaluator's curves: r·f/1000 from scratch, r·(0.9 + 0.1·f/1000) inherited, r the child's return
        ratio = row["parent_validation_return"] / row["scratch_curve"][-1][1]
        if ratio <= 1:  # a child at least as good as its parent reaches it in both arms
            both += 1
            assert row["scratch_frames_to_parent"] == next(f for f in range(0, 1001, 200) if f / 1000 >= ratio - 1e-12)
            assert row["inherited_frames_to_parent"] <= row["scratch_frames_to_parent"]
        else:
            assert row["scratch_frames_to_parent"] is None and row["inherited_frames_to_parent"] is None
    assert both >= 1 and r["scratch"]["reached_parent"] == r["inherited"]["reached_parent"] == both
    # same synthetic final fitness in both arms: the ranking is unchanged
    assert r["rho_scratch_vs_inherited"] == pytest.approx(1.0)
    assert (tmp_path / "inh" / "inheritance.json").is_file()
    from t2r.util.bench_table import table_rows  # its BENCHMARKS.md row

    (rows, skipped) = table_rows([tmp_path / "inh" / "inheritance.json"])
    assert not skipped and "`t2r bench inheritance`" in rows[0][0][0] and "5 parent/child pairs" in rows[0][0][1]
    again = bench_inheritance([bank], cfg, CurveEvaluator(), parents=5, eval_points=5, cache=tmp_path / "cache")
    assert again["rows"] == r["rows"]  # from the archive, the same


def test_bench_inheritance_cli(bank, tmp_path):
    runner = CliRunner()
    args = ["bench", "inheritance", "--bank", str(bank.parent), "--evaluator", "synthetic", "--parents", "3",
            "--out", str(tmp_path / "i"), "--set", "evolution.inner_frames=400", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    assert {"scratch", "inherited", "rho_scratch_vs_inherited", "inherited_fitter_fraction", "rows"} <= set(s)
    bad = runner.invoke(app, [*args[:-1], "--parents", "2"])
    assert bad.exit_code == 2 and "at least 3" in bad.output and "Traceback" not in bad.output
