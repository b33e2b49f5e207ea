"""Steering a walking gait by its stride differential (t2r.sim.gait_prior steering, t2r.sim.steering),
and the DAgger rounds of the gait clone (t2r.rl.imitation)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from t2r.config import PPOConfig, SimConfig
from t2r.errors import InputError
from t2r.rl.ppo import build_actor_critic_from_meta, network_meta
from t2r.rl.protocol import LocomotionProtocol
from t2r.sim import gait_search
from t2r.sim.gait_prior import GaitPattern, GaitPrior
from t2r.sim.steering import calibrate_steering


def _prior(**kw) -> GaitPrior:
    walk = GaitPattern(np.array([0.4, 0.4]), np.array([0.0, 0.5]), np.array([0.1, -0.1]), speed=0.3)
    turn = GaitPattern(np.array([0.2, 0.2]), np.array([0.0, 0.0]), np.zeros(2), speed=1.0)
    return GaitPrior(2.0, {"x+": walk, "yaw+": turn}, full_at=0.5, blend="dominant", **kw)


def test_yaw_command_sets_the_stride_differential_of_walking_gaits_only():
    plain = _prior()
    steered = _prior(sides=np.array([1.0, -1.0]), steer_gain=2.0, steer_max=0.3)
    phase = np.array([0.125, 0.125, 0.125])
    cmd = np.array([[0.3, 0.0, 0.1], [0.3, 0.0, -1.0], [0.3, 0.0, 0.0]])
    f = steered.steering(cmd)
    np.testing.assert_allclose(f, [[1.2, 0.8], [0.7, 1.3], [1.0, 1.0]])  # u = 2·yaw, capped at ±0.3
    walk = plain.patterns["x+"]
    swing = walk.offsets(phase) - walk.bias
    np.testing.assert_allclose(steered.offsets(phase[:1], cmd[:1]), walk.bias + swing[:1] * f[:1])
    np.testing.assert_allclose(steered.offsets(phase[2:], cmd[2:]), plain.offsets(phase[2:], cmd[2:]))  # no yaw: no change
    assert plain.steering(cmd) is None
    spin = np.array([[0.0, 0.0, 1.0]])  # the turning gait itself is not modulated
    np.testing.assert_allclose(steered.offsets(phase[:1], spin), plain.offsets(phase[:1], spin))


def test_steering_survives_the_json_round_trip_and_checks_the_joint_count(tmp_path):
    steered = _prior(sides=np.array([1.0, -1.0]), steer_gain=-1.5, steer_max=0.4)
    back = GaitPrior.load(steered.save(tmp_path / "gait_prior.json"))
    assert back.steer_gain == -1.5 and back.steer_max == 0.4 and back.sides.tolist() == [1.0, -1.0]
    old = {k: v for k, v in steered.to_dict().items() if k not in ("sides", "steer_gain", "steer_max")}
    assert GaitPrior.from_dict(old).steer_gain == 0.0  # files of earlier versions do not steer
    with pytest.raises(InputError, match="sides"):
        _prior(sides=np.array([1.0, -1.0, 0.0]))


def _fake_play(rate_of_u, fall_above: float = 1.0):
    """A stand-in for the open-loop player: yaw change from the left amplitude's differential; |u| above
    ``fall_above`` falls."""
    def play(env, amp, phase, bias, sim, steps, warm):
        u = amp[:, 0] / amp[:, 0].mean() - 1.0 if amp[:, 0].std() > 0 else np.zeros(len(amp))
        secs = (steps - warm) * env.core.control_dt
        return np.zeros((len(amp), 2)), rate_of_u(u) * secs, np.abs(u) > fall_above + 1e-9
    return play


@pytest.mark.parametrize("rate, gain, reason", [
    (lambda u: -0.8 * u + 0.05, -1.25, None),  # turns right for u > 0: the gain has the sign that turns left
    (lambda u: 0.01 * u, 0.0, "hardly"),
    (lambda u: u + 0.5 - 6.0 * u ** 2, 0.0, "monotonic"),  # turns most at u = 0
])
def test_calibration_measures_sign_and_size_of_the_turn(monkeypatch, peer_frog_urdf, rate, gain, reason):
    monkeypatch.setattr(gait_search, "_play", _fake_play(rate))
    sim = SimConfig(n_envs=4, gait_clock_hz=1.5, self_collision=False, gait_prior={"enabled": True, "steer_max": 0.3})
    pat = GaitPattern(np.full(8, 0.3), np.zeros(8), np.zeros(8), speed=0.3)
    prior, rep = calibrate_steering(peer_frog_urdf, sim, GaitPrior(1.5, {"x+": pat}), seconds=0.2)
    assert rep["gain"] == pytest.approx(gain, rel=1e-3)
    if reason is None:
        assert prior.steer_gain == pytest.approx(gain, rel=1e-3) and prior.sides is not None
        assert sorted(set(prior.sides.tolist())) == [-1.0, 1.0]  # the frog's legs are on both sides
    else:
        assert prior.steer_gain == 0.0 and reason in rep["reason"]


def test_a_fall_halves_the_probe_and_the_cap(monkeypatch, peer_frog_urdf):
    sim = SimConfig(n_envs=4, gait_clock_hz=1.5, self_collision=False, gait_prior={"enabled": True, "steer_max": 0.4})
    pat = GaitPattern(np.full(8, 0.3), np.zeros(8), np.zeros(8), speed=0.3)
    monkeypatch.setattr(gait_search, "_play", _fake_play(lambda u: 1.0 * u, fall_above=0.3))
    prior, rep = calibrate_steering(peer_frog_urdf, sim, GaitPrior(1.5, {"x+": pat}), seconds=0.2)
    assert rep["probe_u"] == prior.steer_max == 0.2 and rep["gain"] == pytest.approx(1.0, rel=1e-3)
    monkeypatch.setattr(gait_search, "_play", _fake_play(lambda u: 1.0 * u, fall_above=0.1))
    prior, rep = calibrate_steering(peer_frog_urdf, sim, GaitPrior(1.5, {"x+": pat}), seconds=0.2)
    assert prior.steer_gain == 0.0 and "fell" in rep["reason"] and "0.20" in rep["reason"]


def test_calibration_on_the_real_frog_reports_what_it_played(peer_frog_urdf):
    sim = SimConfig(n_envs=4, gait_clock_hz=1.5, self_collision=False, gait_prior={"enabled": True})
    pat = GaitPattern(np.full(8, 0.25), np.linspace(0, 0.5, 8), np.zeros(8), speed=0.2)
    prior, rep = calibrate_steering(peer_frog_urdf, sim, GaitPrior(1.5, {"x+": pat}), envs_per_arm=2, seconds=1.0)
    assert (rep["gain"] == 0.0) == (prior.steer_gain == 0.0)
    if "yaw_rate" in rep:  # it stood through a probe: the arms it played, the cap it measured
        assert set(rep["yaw_rate"]) == {f"{s}{rep['probe_u']:.2f}" for s in "-+"} | {"+0.00"}
    else:
        assert "fell" in rep["reason"]
    no_walk, rep2 = calibrate_steering(peer_frog_urdf, sim, GaitPrior(1.5, {"yaw+": pat}))
    assert no_walk.steer_gain == 0.0 and "no x+" in rep2["reason"]


def test_search_baseline_and_dagger_rounds(peer_frog_urdf):
    from t2r.rl.imitation import clone_gait

    sim = SimConfig(n_envs=4, gait_clock_hz=1.5, episode_s=0.6, self_collision=False,
                    gait_prior={"enabled": True, "use": "clone"})
    x = GaitPattern(np.full(8, 0.25), np.linspace(0, 0.5, 8), np.zeros(8), speed=0.2)
    sides = np.array([1.0, 1.0, -1.0, -1.0, 1.0, 1.0, -1.0, -1.0])
    prior = GaitPrior(1.5, {"x+": x}, full_at=0.5, sides=sides, steer_gain=1.0)
    proto = LocomotionProtocol(peer_frog_urdf, sim, 0, prior, grid=False)
    assert proto.search_prior.steer_gain == 0.0
    assert LocomotionProtocol(peer_frog_urdf, sim, 0, dataclasses.replace(prior, steer_gain=0.0),
                              grid=False).search_prior is None
    base = proto.baselines()
    assert set(base) == {"zero_action", "random_action", "open_loop", "open_loop_search"}
    env = proto.make_env(4)
    meta = network_meta(PPOConfig(hidden=[32, 32]), int(env.observation_spec["observation"].shape[-1]), 8)
    torch.manual_seed(0)
    ac = build_actor_critic_from_meta(meta, env.action_spec)
    rep = clone_gait(ac, env, prior, steps=20, epochs=5, lr=3e-3, dagger_rounds=2)
    env.close()
    assert rep.samples == 3 * 20 * 4 and rep.dagger_rounds == 2 and len(rep.dagger_rms_rad) == 2
    assert all(r >= 0 for r in rep.dagger_rms_rad) and rep.to_dict()["dagger_rms_rad"] == list(rep.dagger_rms_rad)
