"""The library of measured open-loop gaits (t2r.sim.gait_library) and the prior's ``blend: library``."""

from __future__ import annotations

import numpy as np
import pytest

from t2r.config import SimConfig
from t2r.errors import InputError
from t2r.rl.protocol import LocomotionProtocol
from t2r.sim.gait_library import library_candidates, measure_library
from t2r.sim.gait_prior import GaitEntry, GaitPattern, GaitPrior, phasor_sum


def _pattern(rng: np.random.Generator, n: int = 4, speed: float = 0.3) -> GaitPattern:
    return GaitPattern(rng.uniform(0.1, 0.5, n), rng.uniform(0, 1, n), rng.uniform(-0.2, 0.2, n), speed=speed)


def test_phasor_sum_is_the_weighted_sum_of_the_oscillations():
    rng = np.random.default_rng(0)
    a, b = _pattern(rng), _pattern(rng)
    factors = np.array([1.4, 0.6, 1.4, 0.6])
    phase = np.linspace(0.0, 1.0, 17)
    one = phasor_sum([a, b], [0.75, 0.5], factors)
    steered_a = GaitPattern(a.amp * factors, a.phase, a.bias, 0.0)
    steered_b = GaitPattern(b.amp * factors, b.phase, b.bias, 0.0)
    np.testing.assert_allclose(one.offsets(phase), 0.75 * steered_a.offsets(phase) + 0.5 * steered_b.offsets(phase),
                               atol=1e-12)
    assert np.all(one.amp >= 0) and one.speed == 0.0


def _library_prior(**kw) -> GaitPrior:
    rng = np.random.default_rng(1)
    walk, turn = _pattern(rng), _pattern(rng, speed=1.0)
    entries = (GaitEntry(walk, np.array([0.3, 0.0, 0.0]), "x+ 1"),
               GaitEntry(phasor_sum([walk], [0.5]), np.array([0.15, 0.0, 0.0]), "x+ 0.5", spread=0.2),
               GaitEntry(turn, np.array([0.0, 0.0, 0.8]), "yaw+ 1"))
    return GaitPrior(2.0, {"x+": walk, "yaw+": turn}, blend="library", library=entries, **kw)


def test_library_plays_the_entry_of_least_expected_error_or_stands():
    prior = _library_prior()
    cmd = np.array([[0.3, 0.0, 0.0],  # x+ 1 exactly
                    [0.16, 0.0, 0.0],  # x+ 0.5 is nearest by its mean, but its spread 0.2 makes x+ 1 better
                    [0.0, 0.0, 0.7],  # turn
                    [0.0, 0.05, 0.0],  # nothing is nearer than standing still
                    [-0.3, 0.0, 0.0]])  # backwards: no entry, stand
    np.testing.assert_array_equal(prior.library_index(cmd), [0, 0, 2, -1, -1])
    phase = np.full(len(cmd), 0.3)
    out = prior.offsets(phase, cmd)
    np.testing.assert_allclose(out[0], prior.library[0].pattern.offsets(phase[:1])[0])
    np.testing.assert_allclose(out[2], prior.library[2].pattern.offsets(phase[:1])[0])
    np.testing.assert_allclose(out[3:], 0.0)
    # without its spread the half-amplitude entry would be chosen for 0.16 m/s
    sure = GaitPrior(2.0, prior.patterns, blend="library",
                     library=tuple(GaitEntry(e.pattern, e.velocity, e.label) for e in prior.library))
    assert sure.library_index(cmd[1:2])[0] == 1


def test_library_prior_round_trips_and_needs_entries(tmp_path):
    prior = _library_prior()
    back = GaitPrior.load(prior.save(tmp_path / "gait_prior.json"))
    assert back.blend == "library" and [e.label for e in back.library] == ["x+ 1", "x+ 0.5", "yaw+ 1"]
    assert back.library[1].spread == pytest.approx(0.2)
    cmd, phase = np.array([[0.3, 0.0, 0.0], [0.0, 0.0, 0.7]]), np.array([0.1, 0.6])
    np.testing.assert_allclose(back.offsets(phase, cmd), prior.offsets(phase, cmd))
    with pytest.raises(InputError, match="library"):
        GaitPrior(2.0, prior.patterns, blend="library")


def test_candidates_combine_one_pattern_per_role_and_steer_the_walk():
    rng = np.random.default_rng(2)
    prior = GaitPrior(2.0, {"x+": _pattern(rng), "yaw+": _pattern(rng, speed=1.0),
                            "y+": _pattern(rng, speed=0.001)})  # y+ too slow: not used
    cands = library_candidates(prior, np.array([1.0, -1.0, 1.0, -1.0]), steer_max=0.4)
    labels = [c[0] for c in cands]
    # walk: none or x+ at 4 amplitudes; turn: none or yaw+ at 2; the walk steered at u = -0.4, 0, 0.4
    assert len(labels) == len(set(labels)) == 4 * 3 * 3 + 2
    assert not any("y+" in label for label in labels)
    assert "x+ 1 + yaw+ 0.5 u-0.4" in labels and "yaw+ 1" in labels
    walk = prior.patterns["x+"]
    steered = dict(cands)["x+ 1 u+0.4"]
    np.testing.assert_allclose(steered.amp, walk.amp * np.array([1.4, 0.6, 1.4, 0.6]))


def test_library_needs_the_clone():
    with pytest.raises(ValueError, match="use=clone"):
        SimConfig(gait_clock_hz=1.5, gait_prior={"enabled": True, "library": True, "use": "residual"})


def test_measured_library_on_the_peer_frog(peer_frog_urdf):
    sim = SimConfig(gait_clock_hz=1.5, episode_s=1.0, self_collision=False,
                    gait_prior={"enabled": True, "use": "clone", "library": True, "validate_s": 0.6, "warmup_s": 0.2,
                                "library_lookup": "lattice"})
    walk = GaitPattern(np.full(8, 0.25), np.linspace(0, 0.5, 8), np.zeros(8), speed=0.2)
    turn = GaitPattern(np.full(8, 0.2), np.zeros(8), np.zeros(8), speed=0.5)
    prior = GaitPrior(1.5, {"x+": walk, "yaw+": turn})
    lib, rep = measure_library(peer_frog_urdf, sim, prior, reps=2, chunk=40)  # 38 candidates, 76 envs: 2 chunks
    assert rep["candidates"] == 38 and rep["entries"] + len(rep["fell"]) == 38 and rep["entries"] > 0
    assert lib.blend == "library" and len(lib.library) == rep["entries"] and lib.sides is not None
    vel = np.stack([e.velocity for e in lib.library])
    assert np.isfinite(vel).all() and np.abs(vel[:, :2]).max() < 1.0
    assert all(e.spread >= 0 for e in lib.library)
    assert lib.lattice == tuple(tuple(a) for a in sim.gait_prior.library_lattice)  # library_lookup: lattice
    assert np.isfinite(lib.offsets(np.zeros(3), np.array([[0.1, 0.0, 0.1], [0.0, 0.0, 0.0], [-0.2, 0.1, -0.3]]))).all()
    # the baseline of the searched patterns alone is the dominant blend without the library
    proto = LocomotionProtocol(peer_frog_urdf, sim, 0, lib, grid=False)
    assert proto.search_prior.blend == "dominant" and proto.search_prior.library == ()
    assert LocomotionProtocol(peer_frog_urdf, sim, 0, prior, grid=False).search_prior is None


def test_lattice_plays_the_nodes_entries_and_blends_them_continuously(tmp_path):
    axes = ((-0.3, 0.0, 0.3), (-0.15, 0.15), (0.0, 0.8))
    prior = _library_prior(lattice=axes)
    nearest = _library_prior()
    phase = np.linspace(0.0, 1.0, 7)
    # at a node the lattice plays what the nearest lookup picks for that node
    for node in ([0.3, -0.15, 0.0], [0.0, 0.15, 0.8], [-0.3, -0.15, 0.0]):
        cmd = np.tile(node, (phase.size, 1))
        np.testing.assert_allclose(prior.offsets(phase, cmd), nearest.offsets(phase, cmd), atol=1e-12)
    # half-way between two nodes along vx: the phasor mean of the two nodes' gaits (one sine again)
    a, b = np.array([0.0, -0.15, 0.0]), np.array([0.3, -0.15, 0.0])
    mid = np.tile((a + b) / 2, (phase.size, 1))
    two = [nearest.library_index(c[None])[0] for c in (a, b)]
    pats = [prior.library[i].pattern if i >= 0 else None for i in two]
    expect = 0.5 * (pats[1].offsets(phase)) + (0.0 if pats[0] is None else 0.5 * pats[0].offsets(phase))
    np.testing.assert_allclose(prior.offsets(phase, mid), expect, atol=1e-12)
    # continuous in the command (the nearest lookup jumps), clamped outside the lattice
    sweep = np.column_stack([np.linspace(-0.3, 0.3, 601), np.full(601, 0.05), np.full(601, 0.2)])
    ph = np.full(601, 0.37)
    assert np.abs(np.diff(prior.offsets(ph, sweep), axis=0)).max() < 0.01
    assert np.abs(np.diff(nearest.offsets(ph, sweep), axis=0)).max() > 0.05
    far = np.array([[0.9, 0.5, 3.0]])
    np.testing.assert_allclose(prior.offsets(ph[:1], far), prior.offsets(ph[:1], np.array([[0.3, 0.15, 0.8]])))
    back = GaitPrior.load(prior.save(tmp_path / "gait_prior.json"))
    assert back.lattice == axes
    np.testing.assert_allclose(back.offsets(ph, sweep), prior.offsets(ph, sweep))


def test_lattice_axes_are_checked():
    with pytest.raises(InputError, match="increasing"):
        _library_prior(lattice=((0.0, 0.3), (0.1, 0.1), (0.0, 1.0)))
    with pytest.raises(InputError, match="three axes"):
        _library_prior(lattice=((0.0, 0.3), (0.0, 1.0)))
    with pytest.raises(ValueError, match="library_lattice"):
        SimConfig(gait_clock_hz=1.5, gait_prior={"library_lattice": [[0.0, 0.3], [0.0], [0.0, 1.0]]})


def test_library_preset_sets_the_lattice_teacher_on_a_budget_preset():
    from t2r.config import load_config

    cfg = load_config(["quick", "library"])
    gp = cfg.sim.gait_prior
    assert gp.enabled and gp.use == "clone" and gp.library and gp.library_lookup == "lattice"
    assert gp.clone_batch == 512 and cfg.sim.cmd_yaw_rate_fraction == 0.5 and gp.mirror_transfer
    quick = load_config(["quick"]).sim.gait_prior
    assert quick.library is False and quick.mirror_transfer is False  # the default path keeps the searched patterns
