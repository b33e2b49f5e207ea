"""`t2r bench fidelity`: Spearman ρ of short vs full budget, the seed-to-seed ceiling, continuation, reruns."""

from __future__ import annotations

import json
from dataclasses import dataclass
from itertools import combinations
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from t2r.cli import app
from t2r.config import load_config
from t2r.evolution.archive import full_frames
from t2r.evolution.bench import write_stub_bank
from t2r.evolution.fidelity import bench_fidelity, spearman, top_overlap
from t2r.evolution.synthetic import SyntheticEvaluator, unit_hash


@pytest.fixture()
def bank(tmp_path) -> Path:
    return write_stub_bank(tmp_path / "robot" / "partbank", ("ant", "bug", "cat", "dog"))


def brute_spearman(a, b) -> float:
    """Pearson correlation of ranks (no ties) by hand."""
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    ra -= ra.mean()
    rb -= rb.mean()
    return float((ra * rb).sum() / np.sqrt((ra**2).sum() * (rb**2).sum()))


def test_spearman_and_top_overlap_against_brute_force():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = rng.normal(size=9).tolist(), rng.normal(size=9).tolist()
        assert spearman(a, b) == pytest.approx(brute_spearman(a, b), abs=1e-12)
    assert spearman([1, 2, 3, 4], [10, 20, 30, 40]) == pytest.approx(1.0)
    assert spearman([1, 2, 3, 4], [4, 3, 2, 1]) == pytest.approx(-1.0)
    assert spearman([1, 2], [1, 2]) is None  # too few to rank
    assert top_overlap([1, 2, 3, 4], [1, 2, 3, 4], 0.5) == 1.0
    assert top_overlap([4, 3, 2, 1], [1, 2, 3, 4], 0.5) == 0.0
    # overlap by brute force: the top-2 sets by each list
    short, full = [5, 1, 4, 2, 3, 0], [0, 1, 5, 2, 4, 3]
    best = lambda xs: {i for i, _ in sorted(enumerate(xs), key=lambda t: -t[1])[:3]}  # noqa: E731
    assert top_overlap(short, full, 0.5) == len(best(short) & best(full)) / 3


def small_cfg(**evo):
    cfg = load_config(None, None, ["evolution.inner_frames=1000", "evolution.multi_fidelity.keep_fraction=0.25"])
    return cfg.model_copy(update={"evolution": cfg.evolution.model_copy(update=evo)})


def test_synthetic_short_budget_ranks_like_the_full_one_and_continues(bank, tmp_path):
    cfg = small_cfg()
    r = bench_fidelity([bank], cfg, SyntheticEvaluator(cost_s=0.02), robots=12, seeds=(0, 1), rung=0.25,
                       out=tmp_path / "fid")
    assert r["robots"] == 12 and r["short_frames"] == 250 and r["full_frames"] == full_frames(cfg) == 1000
    assert len(r["rows"]) == 24 and len({row["hash"] for row in r["rows"]}) == 12
    # the synthetic short budget is a damped, noisier copy of the full one: ranks agree, not perfectly
    assert 0.7 <= r["rho"] < 1.0 and r["adopt"] is True
    assert r["rho_full_seed_to_seed"] == pytest.approx(1.0)  # it ignores ppo.seed: full runs agree exactly
    for seed in ("0", "1"):
        rows = [x for x in r["rows"] if str(x["seed"]) == seed]
        assert r["per_seed"][seed]["rho"] == pytest.approx(
            brute_spearman([x["short_fitness"] for x in rows], [x["full_fitness"] for x in rows]))
    # every full evaluation continued from its short checkpoint (the same work folder at both budgets)
    assert r["per_seed"]["0"]["resumed"] == 12 and r["per_seed"]["0"]["computed"] == 24
    # seed 1 is another inner config (ppo.seed): its own evaluations, not seed 0's from the archive
    assert r["per_seed"]["1"]["computed"] == 24
    saved = r["time_saved_fraction"]
    w = r["evaluation_wall_s"]
    assert saved == pytest.approx(1 - (w["short"] + w["kept_continued"]) / (w["short"] + w["continued"]), abs=0.01)
    assert 0.2 < saved < 0.5  # equal-cost budgets, a quarter kept: ≈ 1 − 1.25 / 2
    assert Path(r["plot"]).stat().st_size > 1000
    assert json.loads((tmp_path / "fid" / "fidelity.json").read_text())["rho"] == r["rho"]
    from t2r.util.bench_table import table_rows  # its BENCHMARKS.md row

    (rows, skipped) = table_rows([tmp_path / "fid" / "fidelity.json"])
    assert not skipped and rows[0][0][0] == "`t2r bench fidelity`" and "Spearman ρ" in rows[0][0][2]
    again = bench_fidelity([bank], cfg, SyntheticEvaluator(cost_s=0.02), robots=12, seeds=(0, 1), rung=0.25)
    assert again["per_seed"]["0"]["computed"] == 0 and again["rho"] == r["rho"]  # all from the archive


@dataclass(frozen=True)
class ShortIsNoise(SyntheticEvaluator):
    """A short budget that says nothing about the full one."""

    def __call__(self, genome, banks, cfg, work_dir, *, budget_frames=None, init_policy=None):
        ev = super().__call__(genome, banks, cfg, work_dir, budget_frames=budget_frames, init_policy=init_policy)
        if budget_frames is not None and budget_frames < full_frames(cfg):
            from dataclasses import replace

            return replace(ev, episode_return=100 * unit_hash("noise", genome.hash()))
        return ev


def test_a_short_budget_that_is_noise_is_not_adopted(bank):
    r = bench_fidelity([bank], small_cfg(), ShortIsNoise(), robots=12, seeds=(0,), rung=0.25)
    assert r["rho"] is not None and r["rho"] < 0.7 and r["adopt"] is False
    assert r["rho_full_seed_to_seed"] is None  # one seed: no ceiling


def test_bench_fidelity_cli_json_and_errors(bank, tmp_path):
    runner = CliRunner()
    args = ["bench", "fidelity", "--bank", str(bank.parent), "--evaluator", "synthetic", "--robots", "6",
            "--seeds", "0", "--out", str(tmp_path / "f"), "--set", "evolution.inner_frames=400", "--json"]
    res = runner.invoke(app, args)
    assert res.exit_code == 0, res.output
    s = json.loads(res.stdout.strip().splitlines()[-1])
    assert {"rho", "rho_pooled", "rho_full_seed_to_seed", "time_saved_fraction", "adopt", "plot", "rows"} <= set(s)
    assert s["robots"] == 6 and s["short_frames"] == 100
    bad = runner.invoke(app, [*args[:-1], "--robots", "2"])
    assert bad.exit_code != 0 and "at least 3 robots" in bad.output and "Traceback" not in bad.output
    bad = runner.invoke(app, ["bench", "fidelity", "--bank", str(bank.parent), "--evaluator", "synthetic",
                              "--seeds", "zero"])
    assert bad.exit_code != 0 and "--seeds" in bad.output


def test_pairwise_brute_force_helper_is_sound():
    """The test's own reference: Spearman of a permutation against itself is 1 for every pair of lengths."""
    for a, b in combinations(range(3, 7), 2):
        xs = list(range(a))
        assert brute_spearman(xs, xs) == pytest.approx(1.0)
