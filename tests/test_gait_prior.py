"""Gait prior (trajectory generator) and its open-loop search."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from t2r.config import SimConfig, load_config
from t2r.errors import InputError
from t2r.sim.gait_prior import GaitPattern, GaitPrior
from t2r.sim.gait_search import direction_scores, search_gait_prior
from t2r.sim.symmetry import MirrorMap


#: a seconds-long gait search (4 candidates, 1 round) with the blend weights observed
TINY_SEARCH = [
    "sim.gait_clock_hz=1.5", "sim.gait_prior.enabled=true", "sim.gait_prior.population=4",
    "sim.gait_prior.rounds=1", "sim.gait_prior.episode_s=0.5", "sim.gait_prior.warmup_s=0.1",
    "sim.gait_prior.validate_s=0.5", "sim.gait_prior.validate_top=2", "sim.gait_prior.observe_weights=true",
]


def _pattern(nu=8, amp=0.4, phase=0.25, bias=0.1, speed=0.2):
    return GaitPattern(np.full(nu, amp), np.full(nu, phase), np.full(nu, bias), speed)


def test_pattern_offsets_known_values():
    p = _pattern(nu=2, amp=0.5, phase=0.25, bias=0.1)
    # sin(2π(φ + 0.25)) = cos(2πφ): 1 at φ = 0, 0 at φ = 0.25, −1 at φ = 0.5
    out = p.offsets(np.array([0.0, 0.25, 0.5]))
    np.testing.assert_allclose(out[:, 0], [0.6, 0.1, -0.4], atol=1e-12)
    assert out.shape == (3, 2)


def test_weights_follow_the_command():
    prior = GaitPrior(1.5, {"x+": _pattern(speed=0.2), "y-": _pattern(speed=0.1), "yaw+": _pattern(speed=1.0)})
    cmd = np.array([
        [0.0, 0.0, 0.0],  # stand
        [0.2, 0.0, 0.0],  # full x+
        [0.1, 0.0, 0.0],  # half x+
        [-0.3, 0.0, 0.0],  # backwards: no x- pattern → nothing
        [0.4, -0.05, 0.5],  # clipped x+, half y-, half yaw+
    ])
    w = prior.weights(cmd)
    # the last one: raw [1, 0.5, 0.5]; the linear pair shares one pattern (Σ ≤ 1), yaw adds on top
    np.testing.assert_allclose(w, [[0, 0, 0], [1, 0, 0], [0.5, 0, 0], [0, 0, 0], [2 / 3, 1 / 3, 0.5]], atol=1e-12)
    # zero command → the default pose
    assert np.all(prior.offsets(np.zeros(1), cmd[:1]) == 0.0)
    # blended offsets are the weighted sum of the patterns
    ph = np.array([0.3])
    expect = (2 / 3 * prior.patterns["x+"].offsets(ph) + 1 / 3 * prior.patterns["y-"].offsets(ph)
              + 0.5 * prior.patterns["yaw+"].offsets(ph))
    np.testing.assert_allclose(prior.offsets(ph, cmd[4:5]), expect)
    # full_at: full amplitude from that fraction of the pattern's speed up
    half = GaitPrior(1.5, {"x+": _pattern(speed=0.2)}, full_at=0.5)
    np.testing.assert_allclose(half.weights(np.array([[0.05, 0, 0], [0.1, 0, 0], [0.3, 0, 0]]))[:, 0], [0.5, 1, 1])
    assert GaitPrior.from_dict(half.to_dict()).full_at == 0.5


def test_too_slow_patterns_are_unused():
    prior = GaitPrior(1.5, {"x+": _pattern(speed=0.005)})
    assert prior.weights(np.array([[0.3, 0.0, 0.0]]))[0, 0] == 0.0


def test_prior_validation_and_roundtrip(tmp_path):
    with pytest.raises(InputError, match="unknown direction"):
        GaitPrior(1.5, {"sideways": _pattern()})
    with pytest.raises(InputError, match="joint count"):
        GaitPrior(1.5, {"x+": _pattern(nu=8), "x-": _pattern(nu=6)})
    prior = GaitPrior(1.8, {"x+": _pattern(), "yaw-": _pattern(amp=0.2, speed=0.9)}, meta={"robot": "r.urdf"})
    path = prior.save(tmp_path / "gait_prior.json")
    back = GaitPrior.load(path)
    assert back.freq_hz == 1.8 and list(back.patterns) == ["x+", "yaw-"] and back.meta == {"robot": "r.urdf"}
    np.testing.assert_array_equal(back.patterns["yaw-"].amp, prior.patterns["yaw-"].amp)
    (tmp_path / "bad.json").write_text(json.dumps({"freq_hz": 1.0}))
    with pytest.raises(InputError, match="bad.json: not a gait prior"):
        GaitPrior.load(tmp_path / "bad.json")
    with pytest.raises(InputError, match="cannot read"):
        GaitPrior.load(tmp_path / "missing.json")


def test_old_prior_files_still_load(tmp_path):
    """A v0.8 prior file (its per-pattern steering, since replaced by t2r.sim.steering) loads unsteered."""
    prior = GaitPrior(1.5, {"x+": _pattern(nu=3), "yaw+": _pattern(nu=3, speed=2.0)}, blend="dominant")
    new = prior.to_dict()
    assert "side" not in new and not {"steer_gain", "yaw_bias"} & set(new["patterns"]["x+"])
    old = json.loads(json.dumps(new))
    old.update(side=[1.0, -1.0, 0.0], steer_max=0.3)
    for pat in old["patterns"].values():
        pat.update(steer_gain=-0.5, yaw_bias=0.1)
    (tmp_path / "old.json").write_text(json.dumps(old))
    back = GaitPrior.load(tmp_path / "old.json")
    assert back.steer_gain == 0.0 and back.sides is None  # no steering without a calibrated gain
    assert {k: v for k, v in back.to_dict().items() if k != "steer_max"} == {k: v for k, v in new.items() if k != "steer_max"}
    ph = np.full(3, 0.25)
    cmd = np.array([[0.3, 0.0, 0.1], [0.3, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(back.offsets(ph, cmd), prior.offsets(ph, cmd))


def test_config_requires_a_clock():
    with pytest.raises(InputError, match="gait_clock_hz"):
        load_config([], None, ["sim.gait_prior.enabled=true"])
    assert load_config([], None, ["sim.gait_prior.enabled=true", "sim.gait_clock_hz=1.5"]).sim.gait_prior.enabled


def test_direction_scores():
    disp = np.array([[1.0, 0.0], [1.0, 0.5], [-1.0, 0.0], [0.0, 0.0]])
    dyaw = np.array([0.0, 0.0, 0.0, 2.0])
    s, v = direction_scores("x+", disp, dyaw, seconds=2.0, lever_m=0.2, drift_weight=0.5)
    np.testing.assert_allclose(v, [0.5, 0.5, -0.5, 0.0])
    np.testing.assert_allclose(s, [0.5, 0.5 - 0.5 * 0.25, -0.5, -0.5 * 0.2 * 1.0])
    s, v = direction_scores("y-", disp, dyaw, seconds=2.0, lever_m=0.2, drift_weight=0.5)
    np.testing.assert_allclose(v, [0.0, -0.25, 0.0, 0.0])
    s, v = direction_scores("yaw-", disp, -dyaw, seconds=2.0, lever_m=0.2, drift_weight=0.5)
    np.testing.assert_allclose(v, [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(s[3], 0.2)
    np.testing.assert_allclose(s[0], -0.5 * 0.5)


@pytest.mark.testdata
def test_env_plays_the_prior_under_zero_actions(peer_frog_urdf):
    from t2r.sim.batched import BatchedLocomotionEnv

    cfg = SimConfig(gait_clock_hz=1.5, self_collision=False)
    prior = GaitPrior(1.5, {"x+": _pattern(amp=0.3, phase=0.0, bias=0.0, speed=0.2)})
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, 2, seed=0, gait_prior=prior)
    td = env.reset()
    td.set("observation", env.set_commands(np.array([[0.2, 0.0, 0.0], [0.0, 0.0, 0.0]])))
    env.record_controls = []
    from torchrl.envs.utils import step_mdp

    for _ in range(10):
        td.set("action", torch.zeros(2, env.model.nu))
        td = step_mdp(env.step(td))
    # set-points of the last substep of step k follow default + 0.3 sin(2π f k dt) (no ramp limit hit)
    k = 9
    want = env.index.default_joint_pos + 0.3 * np.sin(2 * np.pi * 1.5 * k * env.core.control_dt)
    np.testing.assert_allclose(env.record_controls[-1][1][0, -1], want, atol=1e-9)
    # the zero-command env stands at the default pose
    np.testing.assert_allclose(env.record_controls[-1][1][1, -1], env.index.default_joint_pos, atol=1e-9)
    with pytest.raises(ValueError, match="joints"):
        BatchedLocomotionEnv(peer_frog_urdf, cfg, 1, gait_prior=GaitPrior(1.5, {"x+": _pattern(nu=6)}))


@pytest.mark.testdata
def test_search_finds_a_forward_gait(peer_frog_urdf):
    cfg = load_config(["smoke"], None, [
        "sim.gait_clock_hz=1.5", "sim.gait_prior.enabled=true", "sim.gait_prior.directions=[x+, x-]",
        "sim.gait_prior.population=32", "sim.gait_prior.rounds=2", "sim.gait_prior.episode_s=2.0",
        "sim.gait_prior.warmup_s=0.5", "sim.gait_prior.validate_s=2.0", "sim.self_collision=false",
        "sim.gait_prior.drift_weight=0",  # score = speed along the direction: what this test checks
    ]).sim
    seen = []
    prior, rounds = search_gait_prior(peer_frog_urdf, cfg, progress=seen.append)
    assert [r.round for r in seen] == [0, 1, 2] and rounds == seen  # two rounds + validation
    assert set(prior.patterns) == {"x+", "x-"} and prior.freq_hz == 1.5
    # 64 random gaits, refined once, do move the frog both ways; with no drift penalty the
    # validated score is the pattern's (mean) speed
    assert prior.patterns["x+"].speed > 0.02 and prior.patterns["x-"].speed > 0.02
    assert rounds[-1].best_score["x+"] == pytest.approx(prior.patterns["x+"].speed)
    # x+ and x- each have a free and a mirror-symmetric population (the frog has a mirror map)
    assert prior.meta["env_steps"] == 3 * 128 * 100
    mirror = prior.meta["mirror"]
    assert mirror["map"]["pair"] == [4, 5, 6, 7, 0, 1, 2, 3] and set(mirror["validation_score"]) == {"x+", "x-"}
    for d in ("x+", "x-"):  # the kept pattern is the better of the two validations
        assert rounds[-1].best_score[d] == pytest.approx(max(mirror["validation_score"][d].values()), abs=1e-4)
    mm = MirrorMap(np.array(mirror["map"]["pair"]), np.array(mirror["map"]["sign"]), 0.0)
    for d, lag in mirror["lag_cycles"].items():  # a symmetric winner is its own mirror image, lagged
        pat = prior.patterns[d]
        ph = np.linspace(0.0, 1.0, 5)
        np.testing.assert_allclose(mm.mirror(pat.offsets(ph)), pat.offsets(ph + lag), atol=1e-9)
    assert set(mirror["symmetric"]) == set(mirror["lag_cycles"])
    # the pattern respects the bounds
    p = prior.patterns["x+"]
    assert (p.amp >= 0).all() and (p.amp <= 1.0).all() and (np.abs(p.bias) <= 0.5).all()


def test_a_slow_forward_gait_restarts_the_search_with_longer_episodes(monkeypatch):
    """restart_below_score: a restart_on pattern that validates a low score (speed less drift price)
    → a second search at restart_episode_s; each direction keeps the pattern whose validation scored better."""
    import t2r.sim.gait_search as gs

    calls = []

    def fake_search(urdf, sim, progress):
        gp = sim.gait_prior
        calls.append(gp.episode_s)
        first = gp.episode_s == 3.0
        # first search: an x+ that is fast (0.2 m/s) but drifts (score 0.01), a good x-;
        # the restart: a good x+ and a worse x-
        speeds = {"x+": 0.2, "x-": 0.2} if first else {"x+": 0.26, "x-": 0.1}
        scores = {"x+": 0.01, "x-": 0.18} if first else {"x+": 0.22, "x-": 0.05}
        pats = {d: _pattern(speed=v, amp=0.3 if first else 0.6) for d, v in speeds.items()}
        meta = {"env_steps": 100 if first else 150, "wall_s": 1.0 if first else 2.0, "mirror": {"first": first}}
        rounds = [gs.SearchRound(gp.rounds, scores, speeds, meta["env_steps"], meta["wall_s"])]
        return GaitPrior(1.8, pats, meta=meta), rounds

    monkeypatch.setattr(gs, "_search_once", fake_search)
    sim = SimConfig().model_copy(deep=True)
    sim.gait_prior.directions = ["x+", "x-"]
    prior, rounds = gs.search_gait_prior("robot.urdf", sim)  # restart off by default
    assert calls == [3.0] and prior.patterns["x+"].speed == 0.2 and "restart" not in prior.meta
    sim.gait_prior.restart_below_score = 0.15
    calls.clear()
    prior, rounds = gs.search_gait_prior("robot.urdf", sim)
    assert calls == [3.0, 5.0] and len(rounds) == 2 and [r.restart for r in rounds] == [False, True]
    from t2r.rl.runner import GaitSearchProgress

    shown = str(GaitSearchProgress(1, 5, {"x+": 0.26}, 3.0, True))
    assert shown == "gait search restart round 1/5 (3 s): best x+ 0.26"
    assert str(GaitSearchProgress(6, 5, {}, 1.0)).startswith("gait search validation")
    assert str(GaitSearchProgress(7, 5, {}, 1.0)).startswith("gait search mirror transfer")
    assert prior.patterns["x+"].speed == 0.26 and prior.patterns["x+"].amp[0] == 0.6  # the restart's
    assert prior.patterns["x-"].speed == 0.2 and prior.patterns["x-"].amp[0] == 0.3  # the first search's
    r = prior.meta["restart"]
    assert r["kept"] == {"x+": "restart", "x-": "first"} and r["episode_s"] == 5.0
    assert r["validation_score"]["x-"] == {"first": 0.18, "restart": 0.05} and "score of 0.010 m/s (speed 0.200)" in r["reason"]
    assert prior.meta["env_steps"] == 250 and prior.meta["wall_s"] == 3.0 and prior.freq_hz == 1.8
    sim.gait_prior.restart_below_score = 0.01  # a score not below the bar: no restart
    calls.clear()
    gs.search_gait_prior("robot.urdf", sim)
    assert calls == [3.0]


@pytest.mark.testdata
def test_restart_plays_the_longer_episodes(peer_frog_urdf, monkeypatch):
    """The restart really searches again, with restart_episode_s episodes (a real tiny search)."""
    import t2r.sim.gait_search as gs

    steps = []
    real_play = gs._play
    def spy(env, a, p, b, sim, n, warm):
        steps.append(n)
        return real_play(env, a, p, b, sim, n, warm)

    monkeypatch.setattr(gs, "_play", spy)
    cfg = load_config(["smoke"], None, [*TINY_SEARCH, "sim.gait_prior.directions=[x+]", "sim.gait_prior.mirror=[]",
                                        "sim.gait_prior.restart_below_score=100",
                                        "sim.gait_prior.restart_episode_s=1.0"]).sim
    seen = []
    prior, rounds = search_gait_prior(peer_frog_urdf, cfg, progress=seen.append)
    assert [r.restart for r in seen] == [False, False, True, True] and rounds == seen
    # first search: 1 round of 0.5 s + 0.5 s validation; the restart: 1 round of 1 s + 0.5 s validation
    assert steps == [25, 25, 50, 25] and len(rounds) == 4
    assert prior.meta["env_steps"] == 4 * (25 + 25 + 50 + 25)
    assert prior.meta["restart"]["kept"]["x+"] in ("first", "restart")


@pytest.mark.testdata
def test_train_with_prior_writes_it_and_stores_it_in_the_policy(peer_frog_urdf, tmp_path):
    from t2r.rl.checkpoint import load_policy
    from t2r.rl.runner import GaitSearchProgress, train_robot

    cfg = load_config(["smoke"], None, [*TINY_SEARCH, "ppo.total_frames=512", "sim.n_envs=8",
                                        "ppo.critic_warmup_iters=1", "sim.episode_s=2.0"])
    seen = []
    summary = train_robot(peer_frog_urdf, cfg, tmp_path / "out", progress=seen.append)
    out = tmp_path / "out"
    prior = GaitPrior.load(out / "gait_prior.json")
    assert set(prior.patterns) == {"x+", "x-", "y+", "y-", "yaw+", "yaw-"}
    assert summary["gait_prior"]["speeds"] == {k: round(p.speed, 4) for k, p in prior.patterns.items()}
    meta = load_policy(out / "policy.pt")["meta"]
    assert meta["gait_prior"] == prior.to_dict() and meta["observe_weights"] is True
    assert meta["obs_dim"] == 36 + 2 + 6  # base observation + gait clock + the six blend weights
    texts = [str(p) for p in seen if isinstance(p, GaitSearchProgress)]
    assert texts[0].startswith("gait search round 1/1") and texts[-1].startswith("gait search validation")


def test_reach_velocities_of_the_linear_patterns():
    prior = GaitPrior(1.5, {"x+": _pattern(speed=0.3), "y-": _pattern(speed=0.1), "yaw+": _pattern(speed=2.0)})
    assert prior.reach_xy() == [[0.3, 0.0], [0.0, -0.1]]


@pytest.mark.testdata
def test_observed_blend_weights_in_both_envs(peer_frog_urdf):
    """sim.gait_prior.observe_weights: the prior's blend weights close the observation, equal in the
    batched env and in the dm-control task."""
    from t2r.sim.batched import BatchedLocomotionEnv
    from t2r.sim.task import make_dm_env

    prior = GaitPrior(1.5, {"x+": _pattern(amp=0.2, speed=0.2), "yaw+": _pattern(amp=0.2, speed=1.0)}, full_at=0.5)
    plain = SimConfig(gait_clock_hz=1.5, self_collision=False)
    cfg = plain.model_copy(update={"gait_prior": plain.gait_prior.model_copy(update={"observe_weights": True})})
    base = BatchedLocomotionEnv(peer_frog_urdf, plain, 2, seed=0, gait_prior=prior)
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, 2, seed=0, gait_prior=prior)
    assert env.core.obs_dim == base.core.obs_dim + 2
    cmd = np.array([[0.05, 0.0, 0.0], [0.0, 0.0, 0.25]])
    obs = env.set_commands(cmd).numpy()
    np.testing.assert_allclose(obs[:, -2:], prior.weights(cmd), atol=1e-6)  # [[0.5, 0], [0, 0.5]]
    np.testing.assert_allclose(obs[:, :-2], base.set_commands(cmd).numpy(), atol=1e-6)
    td = env.reset()
    td.set("observation", env.set_commands(cmd))
    td.set("action", torch.zeros(2, env.model.nu))
    nxt = env.step(td)["next", "observation"].numpy()
    np.testing.assert_allclose(nxt[:, -2:], prior.weights(cmd), atol=1e-6)
    # without a prior the flag adds nothing
    assert BatchedLocomotionEnv(peer_frog_urdf, cfg, 1, seed=0).core.obs_dim == base.core.obs_dim
    dm = make_dm_env(peer_frog_urdf, cfg, seed=0, gait_prior=prior)
    assert dm.reset().observation["observation"].shape == (env.core.obs_dim,)
    for e in (base, env):
        e.close()


@pytest.mark.testdata
def test_bench_policy_file_carries_the_prior(peer_frog_urdf, tmp_path):
    """bench_learn's policy.pt carries the same prior meta as `t2r train`'s (one helper writes both)."""
    from t2r.rl.bench import bench_learn
    from t2r.rl.checkpoint import load_policy

    cfg = load_config(["smoke"], None, [*TINY_SEARCH, "sim.n_envs=8", "ppo.steps_per_env=8", "ppo.total_frames=128"])
    r = bench_learn(peer_frog_urdf, cfg.sim, cfg.ppo, eval_every=64, seconds=0.4, env_only_steps=6,
                    grid_eval=False, checkpoint_dir=tmp_path)
    meta = load_policy(tmp_path / "policy.pt")["meta"]
    assert meta["observe_weights"] is True and set(meta["gait_prior"]["patterns"]) == set(r["gait_prior"]["speeds"])
    assert meta["obs_dim"] == 36 + 2 + 6


def test_open_loop_measurements_ignore_the_training_command_mix(monkeypatch):
    """The search, steering and library play open loop: the yaw-rate share of the training commands must not
    shift their envs' random streams (the same robot and seed find the same patterns under the library preset)."""
    import t2r.sim.gait_search as gs
    from t2r.rl.runner import gait_prior_for

    seen = []
    prior = GaitPrior(1.5, {"x+": GaitPattern(np.full(2, 0.2), np.zeros(2), np.zeros(2), 0.3)})
    monkeypatch.setattr(gs, "search_gait_prior", lambda urdf, sim, progress=None: (seen.append(sim) or prior, []))
    sim = load_config(["quick"], None, ["sim.cmd_yaw_rate_fraction=0.5", "sim.cmd_lattice_fraction=0.3",
                                        "sim.gait_prior.steer=false"]).sim
    assert gait_prior_for("robot.urdf", sim) is prior
    assert seen[0].cmd_yaw_rate_fraction == 0.0 and seen[0].cmd_lattice_fraction == 0.0
    assert seen[0].model_copy(update={"cmd_yaw_rate_fraction": 0.5, "cmd_lattice_fraction": 0.3}) == sim  # nothing else


def test_mirror_transfer_keeps_the_better_of_a_gait_and_its_opposite_mirrored(peer_frog_urdf):
    from t2r.sim.symmetry import mirror_pattern

    cfg = load_config(["smoke"], None, [
        "sim.gait_clock_hz=1.5", "sim.gait_prior.enabled=true", "sim.gait_prior.directions=[y+, y-, x+]",
        "sim.gait_prior.population=16", "sim.gait_prior.rounds=1", "sim.gait_prior.episode_s=1.5",
        "sim.gait_prior.warmup_s=0.5", "sim.gait_prior.validate_s=1.5", "sim.self_collision=false",
        "sim.gait_prior.mirror=[]", "sim.gait_prior.mirror_transfer=true",
    ]).sim
    seen = []
    prior, rounds = search_gait_prior(peer_frog_urdf, cfg, progress=seen.append)
    # one round, the validation, then the transfer round (x+ has no mirror partner: it only replays)
    assert [r.round for r in rounds] == [0, 1, 2]
    transfer = prior.meta["mirror"]["transfer"]
    assert set(transfer) == {"y+", "y-"}
    mm = MirrorMap(np.array(prior.meta["mirror"]["map"]["pair"]), np.array(prior.meta["mirror"]["map"]["sign"]), 0.0)
    ph = np.linspace(0.0, 1.0, 5)
    for d in ("y+", "y-"):
        t = transfer[d]
        assert t["kept"] == ("mirrored" if t["mirrored"] > t["own"] else "own")
        assert rounds[-1].best_score[d] == pytest.approx(t[t["kept"]], abs=1e-4)
    # a kept image is the mirror of the other side's winner (checked where that side kept its own; with this
    # seed y- keeps its own winner and y+ takes its image)
    assert (transfer["y+"]["kept"], transfer["y-"]["kept"]) == ("mirrored", "own")
    for d, other in (("y+", "y-"), ("y-", "y+")):
        if transfer[d]["kept"] == "mirrored" and transfer[other]["kept"] == "own":
            np.testing.assert_allclose(prior.patterns[d].offsets(ph),
                                       mirror_pattern(prior.patterns[other], mm).offsets(ph), atol=1e-12)
    # off by default: no transfer round
    plain = cfg.model_copy(update={"gait_prior": cfg.gait_prior.model_copy(update={"mirror_transfer": False})})
    prior2, rounds2 = search_gait_prior(peer_frog_urdf, plain)
    assert [r.round for r in rounds2] == [0, 1] and "transfer" not in prior2.meta["mirror"]


def test_mirror_transfer_leaves_a_robot_without_a_mirror_map_alone(peer_frog_urdf, monkeypatch):
    import t2r.sim.gait_search as gs

    sim = load_config(["smoke"], None, ["sim.gait_clock_hz=1.5", "sim.gait_prior.population=4"]).sim
    pats = {d: GaitPattern(np.full(8, 0.2), np.zeros(8), np.zeros(8), 0.1) for d in ("y+", "y-")}
    prior = GaitPrior(1.5, pats, meta={"mirror": {"note": ""}})
    monkeypatch.setattr(gs, "find_mirror_map", lambda *a, **k: (None, "joint 3 has no mirror partner"))
    out, rnd = gs.transfer_mirror_images(peer_frog_urdf, sim, prior, 6)
    assert rnd is None and out.patterns == prior.patterns
    assert out.meta["mirror"]["transfer"] == {"note": "joint 3 has no mirror partner"}
    alone = GaitPrior(1.5, {"x+": pats["y+"]})  # no direction with its mirror partner: nothing to play
    assert gs.transfer_mirror_images(peer_frog_urdf, sim, alone, 6) == (alone, None)
