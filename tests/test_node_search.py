"""Gaits searched for the lattice nodes that the library serves poorly (t2r.sim.node_search)."""

from __future__ import annotations

import numpy as np
import pytest

from t2r.config import SimConfig
from t2r.sim.gait_prior import GaitEntry, GaitPattern, GaitPrior
from t2r.sim.node_search import lattice_nodes, nearest_entries, node_errors, search_lattice_nodes, velocity_scores

def _prior(entries: list[tuple[list[float], float]]) -> GaitPrior:
    """A lattice library whose entries walk at the given (velocity, spread)."""
    rng = np.random.default_rng(0)
    lib = tuple(GaitEntry(GaitPattern(rng.uniform(0.1, 0.4, 4), rng.uniform(0, 1, 4), np.zeros(4), 0.3),
                          np.array(v, float), f"e{k}", s) for k, (v, s) in enumerate(entries))
    walk = lib[0].pattern
    return GaitPrior(2.0, {"x+": walk}, blend="library", library=lib, lattice=((0.0, 0.3), (-0.1, 0.1), (-0.2, 0.0, 0.2)))


def test_lattice_nodes_are_every_combination_of_the_axes():
    prior = _prior([([0.3, 0.0, 0.0], 0.0)])
    nodes = lattice_nodes(prior)
    assert nodes.shape == (2 * 2 * 3, 3)
    assert {tuple(n) for n in nodes} == {(x, y, w) for x in (0.0, 0.3) for y in (-0.1, 0.1) for w in (-0.2, 0.0, 0.2)}


def test_node_errors_weigh_yaw_by_the_lever_and_count_the_spread():
    # the library's only walking entry turns at -0.06 rad/s: it serves (0.3, 0, 0) and (0.3, 0, 0.2) alike
    prior = _prior([([0.3, 0.0, -0.06], 0.02), ([0.0, 0.0, 0.0], 0.0)])
    nodes = np.array([[0.3, 0.0, 0.0], [0.3, 0.0, 0.2]])
    err, idx = node_errors(prior, nodes, lever_m=1.0)
    np.testing.assert_array_equal(idx, [0, 0])
    np.testing.assert_allclose(err, [np.hypot(0.06, 0.02), np.hypot(0.26, 0.02)])
    err_small, _ = node_errors(prior, nodes, lever_m=0.25)
    np.testing.assert_allclose(err_small, [np.hypot(0.015, 0.02), np.hypot(0.065, 0.02)])
    # where standing is nearest, the stand's error is the command itself
    err0, idx0 = node_errors(prior, np.array([[0.0, 0.1, 0.0]]), lever_m=1.0)
    assert idx0[0] in (-1, 1) and err0[0] == pytest.approx(0.1)


def test_nearest_entries_and_scores():
    prior = _prior([([0.3, 0.0, -0.06], 0.0), ([0.28, 0.0, 0.18], 0.0), ([0.0, 0.0, 0.5], 0.0)])
    assert nearest_entries(prior, np.array([0.3, 0.0, 0.2]), 1.0, k=2) == [1, 0]
    # with a small lever, yaw hardly counts: the straighter entry's vx wins
    assert nearest_entries(prior, np.array([0.3, 0.0, 0.2]), 0.01, k=1) == [0]
    vel = np.array([[0.3, 0.0, 0.2], [0.2, 0.0, 0.2], [0.3, 0.0, 0.1], [0.3, 0.0, 0.2]])
    s = velocity_scores(vel, np.array([0.3, 0.0, 0.2]), 1.0, np.array([False, False, False, True]))
    np.testing.assert_allclose(s[:3], [0.0, -0.1, -0.1])
    assert s[3] == -10.0


def test_search_adds_a_measured_entry_per_poor_node(peer_frog_urdf):
    sim = SimConfig(gait_clock_hz=1.5, episode_s=1.0, self_collision=False,
                    gait_prior={"enabled": True, "use": "clone", "library": True, "library_lookup": "lattice",
                                "library_lattice": [[0.0, 0.3], [0.0, 0.1], [0.0, 0.5]], "episode_s": 0.5,
                                "validate_s": 0.5, "warmup_s": 0.2, "validate_top": 2, "node_search_nodes": 3,
                                "node_search_population": 4, "node_search_rounds": 2, "node_search_tol": 0.0})
    walk = GaitPattern(np.full(8, 0.25), np.linspace(0, 0.5, 8), np.zeros(8), speed=0.2)
    entry = GaitEntry(walk, np.array([0.3, 0.0, 0.0]), "x+ 1", 0.0)
    prior = GaitPrior(1.5, {"x+": walk}, blend="library", library=(entry,),
                      lattice=tuple(tuple(a) for a in sim.gait_prior.library_lattice))
    out, rep = search_lattice_nodes(peer_frog_urdf, sim, prior)
    assert rep["nodes"] == 3 and len(rep["by_node"]) == 3 and rep["env_steps"] > 0
    assert len(out.library) == 1 + rep["found"]
    for row, e in zip([r for r in rep["by_node"] if r["found"] is not None], out.library[1:]):
        assert e.label.startswith("node (") and np.isfinite(e.velocity).all() and e.spread >= 0
        np.testing.assert_allclose(e.velocity, row["found"], atol=1e-4)
        assert np.isfinite(row["after_error"])
    # nothing to search: the prior comes back as it was
    quiet = sim.model_copy(update={"gait_prior": sim.gait_prior.model_copy(update={"node_search_tol": 10.0})})
    same, rep2 = search_lattice_nodes(peer_frog_urdf, quiet, prior)
    assert same is prior and rep2["nodes"] == 0 and "within" in rep2["reason"]
