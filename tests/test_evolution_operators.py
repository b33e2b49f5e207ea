"""Outer-loop operators: the paper's mutation mix and 50/50 crossover over 10 k draws, one gene
changed per operator (all four legs of a level at once), every child buildable from the banks."""

from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest

from t2r.config import EvolutionConfig
from t2r.errors import InputError
from t2r.evolution.banks import BankSet
from t2r.evolution.bench import write_stub_bank
from t2r.evolution.loop import initial_population, variant_genomes
from t2r.evolution.operators import (
    CROSSOVERS,
    MUTATIONS,
    OperatorContext,
    check_probabilities,
    crossover,
    mutate,
)
from t2r.robot.genome import LimbGene, RobotGenome

DESIGNS = ("ant", "bug", "cat", "dog")
N = 10_000


def within(count: int, n: int, p: float, sigmas: float = 4.5) -> bool:
    """Binomial count within ``sigmas`` standard deviations of n·p."""
    return abs(count - n * p) <= sigmas * math.sqrt(n * p * (1 - p)) + 1


def genes(g: RobotGenome) -> dict[str, object]:
    """Flat gene view: body and (level, field) pairs."""
    out: dict[str, object] = {"body": g.body}
    for level in ("upper", "lower"):
        for f, v in getattr(g, level).model_dump().items():
            out[f"{level}.{f}"] = v
    return out


def changed(a: RobotGenome, b: RobotGenome) -> set[str]:
    ga, gb = genes(a), genes(b)
    return {k for k in ga if ga[k] != gb[k]}


@pytest.fixture()
def parents(rng) -> list[RobotGenome]:
    out = []
    for _ in range(64):
        def limb():
            return LimbGene(source=DESIGNS[rng.integers(4)], length_step=int(rng.integers(10)),
                            axis="xyz"[rng.integers(3)])
        out.append(RobotGenome(body=DESIGNS[rng.integers(4)], upper=limb(), lower=limb()))
    return out


@pytest.fixture()
def rng() -> np.random.Generator:
    return np.random.default_rng(1234)


def test_mutation_mix_over_10k_draws_and_what_each_operator_changes(parents, rng):
    probs = EvolutionConfig().mutation
    assert probs == {"limb_length": 0.15, "limb_shape": 0.15, "body_shape": 0.25, "joint_axis": 0.40, "none": 0.05}
    ctx = OperatorContext(designs=DESIGNS, length_levels=("upper", "lower"))
    counts: Counter[str] = Counter()
    for i in range(N):
        parent = parents[i % len(parents)]
        child, op = mutate(parent, rng, ctx, probs)
        counts[op] += 1
        diff = changed(parent, child)
        if op == "none":
            assert child == parent
        elif op == "limb_length":
            (k,) = diff
            assert k.endswith(".length_step")
            level = k.split(".")[0]
            step = getattr(child, level).length_step
            assert 0 <= step <= 9 and abs(step - getattr(parent, level).length_step) == 1
        elif op == "limb_shape":
            (k,) = diff
            assert k.endswith(".source") and genes(child)[k] in DESIGNS
        elif op == "body_shape":
            assert diff == {"body"} and child.body in DESIGNS
        elif op == "joint_axis":
            (k,) = diff
            assert k.endswith(".axis") and genes(child)[k] in "xyz"
    for name, p in probs.items():
        assert within(counts[name], N, p), (name, counts[name])


def test_crossover_swaps_half_the_time_one_gene_from_the_other_parent(parents, rng):
    cfg = EvolutionConfig()
    assert cfg.crossover_swap == 0.5 and cfg.crossover == {"joint": 0.5, "limb": 0.5}
    counts: Counter[str] = Counter()
    for i in range(N):
        a, b = parents[i % 64], parents[(i * 7 + 3) % 64]
        child, op = crossover(a, b, rng, cfg.crossover_swap, cfg.crossover)
        counts[op] += 1
        if op == "copy":
            assert child == a
        elif op == "joint":
            diff = changed(a, child)
            assert len(diff) <= 1 and all(k.endswith(".axis") and genes(child)[k] == genes(b)[k] for k in diff)
        else:
            diff = changed(a, child)
            levels = {k.split(".")[0] for k in diff}
            assert len(levels) <= 1 and "body" not in diff
            for level in levels:
                assert getattr(child, level) == getattr(b, level)
    assert within(counts["copy"], N, 0.5) and within(counts["joint"], N, 0.25) and within(counts["limb"], N, 0.25)


def test_limb_length_reflects_at_the_ends_and_takes_small_steps(rng):
    ctx = OperatorContext(designs=DESIGNS, length_delta=2)
    low = RobotGenome.uniform("ant", length_step=0)
    high = RobotGenome.uniform("ant", length_step=9)
    for _ in range(500):
        for g in (low, high):
            child, _ = mutate(g, rng, ctx, {"limb_length": 1.0})
            assert changed(g, child) == {"lower.length_step"}  # default: the level assembly lengthens
            assert 0 <= child.lower.length_step <= 9 and 1 <= abs(child.lower.length_step - g.lower.length_step) <= 2


def test_single_design_bank_shape_operators_keep_the_genome_valid(rng):
    ctx = OperatorContext(designs=("solo",))
    g = RobotGenome.uniform("solo", 3, "z")
    for name in ("limb_shape", "body_shape"):
        child = MUTATIONS[name](g, rng, ctx)
        assert child.sources() == {"solo"}


def test_symmetry_one_gene_per_level_serves_all_four_legs():
    # the genome has no per-leg genes: a level's change reaches all four legs by construction
    assert set(RobotGenome.model_fields) == {"body", "upper", "lower"}
    assert set(LimbGene.model_fields) == {"source", "length_step", "axis"}


def test_every_child_is_valid_and_buildable_from_the_banks(tmp_path, rng):
    bank_a = write_stub_bank(tmp_path / "a", ("ant", "bug"))
    bank_b = write_stub_bank(tmp_path / "b", ("cat",))
    banks = BankSet.load([bank_a, bank_b])
    assert banks.designs == ("ant", "bug", "cat")
    ctx = OperatorContext(designs=banks.designs, length_levels=("upper", "lower"))
    cfg = EvolutionConfig()
    pop = [g for g, _ in initial_population(rng, banks.designs, 40, mix_fraction=0.5)]
    assert len({g.hash() for g in pop}) == 40
    for i in range(3000):
        a, b = pop[i % 40], pop[(i * 11 + 5) % 40]
        child, _ = mutate(a, rng, ctx, cfg.mutation) if i % 2 else crossover(a, b, rng, 0.5, cfg.crossover)
        again = RobotGenome.model_validate(child.model_dump())  # re-validated: in range, known axes
        assert again == child and banks.problems(child) == []
    ghost = RobotGenome.uniform("ghost")
    assert banks.problems(ghost) and "not in the banks" in banks.problems(ghost)[0]


def test_initial_population_draws_the_banks_variants_first(rng):
    variants = {g.hash() for g in variant_genomes(("ant", "bug"))}
    assert len(variants) == 60  # 30 variants per design: 10 length steps × 3 axes
    pop = initial_population(rng, ("ant", "bug"), 60)
    assert {g.hash() for g, _ in pop} == variants and {o for _, o in pop} == {"initial:variant"}
    more = initial_population(rng, ("ant", "bug"), 70)
    assert sum(o == "initial:mix" for _, o in more) == 10 and len({g.hash() for g, _ in more}) == 70


def test_with_lower_lengths_only_no_two_genomes_build_the_same_robot(rng):
    """The assembly lengthens the lower limbs only: with length_levels ("lower",) the upper length
    step stays 0 everywhere, so distinct genomes are distinct robots (no evaluation is wasted)."""
    def robot(g):  # what assemble_urdf reads: every gene except the upper length step
        return (g.body, g.upper.source, g.upper.axis, g.lower.source, g.lower.length_step, g.lower.axis)

    variants = variant_genomes(("ant", "bug"), levels=("lower",))
    assert len(variants) == 60 and len({robot(g) for g in variants}) == 60
    pop = [g for g, _ in initial_population(rng, ("ant", "bug"), 90, levels=("lower",))]  # 30 random mixes
    assert len({robot(g) for g in pop}) == len({g.hash() for g in pop}) == 90
    assert {g.upper.length_step for g in pop} == {0} and len({g.lower.length_step for g in pop}) == 10
    ctx = OperatorContext(designs=("ant", "bug"))
    cfg = EvolutionConfig()
    for i in range(2000):
        a, b = pop[i % 90], pop[(i * 7 + 3) % 90]
        child, _ = mutate(a, rng, ctx, cfg.mutation) if i % 2 else crossover(a, b, rng, 0.5, cfg.crossover)
        assert child.upper.length_step == 0


def test_operator_registries_and_probability_checks():
    assert set(MUTATIONS) == {"limb_length", "limb_shape", "body_shape", "joint_axis", "none"}
    assert set(CROSSOVERS) == {"joint", "limb"}
    with pytest.raises(InputError, match="unknown operator 'grow_tail'"):
        check_probabilities({"grow_tail": 1.0}, MUTATIONS, "mutation")
    with pytest.raises(ValueError):
        EvolutionConfig(mutation={"none": 0.0})
