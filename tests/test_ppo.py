"""PPO trainer: GAE/truncation on hand-computed cases, the clipped loss, the KL rule,
determinism, resume = uninterrupted, and a smoke training that learns (point-mass env)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import pytest
import torch
from tensordict import TensorDict
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, set_exploration_type

from t2r.config import PPOConfig
from t2r.rl.networks import gaussian_kl, make_actor_critic
from t2r.rl.ppo import adapt_lr, finished_returns, make_advantage, make_loss, train

sys.path.insert(0, str(Path(__file__).parent))
from point_mass_env import PointMassEnv  # noqa: E402

torch.set_num_threads(1)

TINY = dict(hidden=[32, 32], steps_per_env=20, epochs=2, minibatches=2, lr=3e-3)


class _LinearValue(torch.nn.Module):
    """V(s) = s[..., 0] (a known critic for hand-computed GAE)."""

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return obs[..., :1]


def _value_operator():
    from torchrl.modules import ValueOperator

    return ValueOperator(_LinearValue(), in_keys=["observation"])


def _traj(done_flags, term_flags):
    """3-step trajectory: V(s_t) = 1, 2, 3; V(s'_t) = 2, 3, 10; rewards 1, 1, 1."""
    obs = torch.tensor([[1.0], [2.0], [3.0]])
    nxt = torch.tensor([[2.0], [3.0], [10.0]])
    done = torch.tensor(done_flags).reshape(3, 1)
    term = torch.tensor(term_flags).reshape(3, 1)
    return TensorDict(
        {
            "observation": obs,
            "next": {
                "observation": nxt,
                "reward": torch.ones(3, 1),
                "done": done,
                "terminated": term,
                "truncated": done & ~term,
            },
        },
        [3],
    )


def _hand_gae(v, vn, r, done, term, g, lam):
    adv = [0.0] * 3
    a = 0.0
    for t in reversed(range(3)):
        delta = r[t] + g * vn[t] * (1 - term[t]) - v[t]
        a = delta + g * lam * (1 - done[t]) * a
        adv[t] = a
    return adv


@pytest.mark.parametrize(
    "done,term",
    [
        ([False, False, True], [False, False, False]),  # time-out at the end: bootstrap V(s'_2) = 10
        ([False, False, True], [False, False, True]),  # fall at the end: no bootstrap
        ([False, True, False], [False, False, False]),  # mid-batch truncation: trace cut, bootstrap V(s'_1)
    ],
)
def test_gae_hand_computed(done, term):
    cfg = PPOConfig(gamma=0.9, lmbda=0.5)
    td = _traj(done, term)
    make_advantage(_value_operator(), cfg)(td)
    want = _hand_gae([1, 2, 3], [2, 3, 10], [1, 1, 1], [int(x) for x in done], [int(x) for x in term], 0.9, 0.5)
    torch.testing.assert_close(td["advantage"].squeeze(-1), torch.tensor(want), rtol=0, atol=1e-5)
    torch.testing.assert_close(td["value_target"].squeeze(-1), torch.tensor(want) + torch.tensor([1.0, 2.0, 3.0]))


def test_truncation_bootstraps_but_termination_does_not():
    cfg = PPOConfig(gamma=0.9, lmbda=0.5)
    trunc, term = _traj([False, False, True], [False, False, False]), _traj([False, False, True], [False, False, True])
    adv = make_advantage(_value_operator(), cfg)
    adv(trunc)
    adv(term)
    # last step: truncated δ = 1 + 0.9·10 − 3 = 7; terminated δ = 1 − 3 = −2
    assert trunc["advantage"][2].item() == pytest.approx(7.0)
    assert term["advantage"][2].item() == pytest.approx(-2.0)


def test_collector_keeps_final_observation_on_truncation():
    """GAE can only bootstrap a time-out if ("next","observation") is the last state, not the reset one."""
    torch.manual_seed(0)
    env = PointMassEnv(n=4, horizon=5)
    env.set_seed(0)
    ac = make_actor_critic(4, env.action_spec, hidden=[8])
    coll = Collector(env, ac.actor, frames_per_batch=4 * 12, total_frames=4 * 12, auto_register_policy_transforms=False)
    data = next(iter(coll))
    coll.shutdown()
    trunc = data["next", "truncated"].squeeze(-1)
    assert trunc[:, 4].all() and trunc[:, 9].all() and not trunc[:, :4].any()
    # after a time-out the next root observation is a fresh episode (v = 0), the "next" one is not
    assert torch.all(data["observation"][:, 5, :2] == 0)
    assert torch.all(data["next", "observation"][:, 4, :2] != 0)
    # and the per-env command changes across the reset, so next obs ≠ following obs
    assert not torch.equal(data["next", "observation"][:, 4], data["observation"][:, 5])


def test_clipped_surrogate_hand_computed():
    torch.manual_seed(0)
    env = PointMassEnv(n=3, dim=1)
    cfg = PPOConfig(hidden=[8], normalize_advantage=False, entropy_coeff=0.0, clip_epsilon=0.2, value_clip=0.0)
    ac = make_actor_critic(2, env.action_spec, hidden=[8], obs_norm=False)
    loss = make_loss(ac, cfg)
    obs = torch.randn(3, 2)
    action = torch.tensor([[0.3], [-0.2], [0.5]])
    td = TensorDict({"observation": obs, "action": action}, [3])
    with torch.no_grad():
        logp = ac.actor.get_dist(td.clone()).log_prob(action)
    ratio = torch.tensor([1.5, 0.5, 1.1])
    td["action_log_prob"] = logp.reshape(3) - ratio.log()
    td["advantage"] = torch.tensor([[1.0], [-1.0], [2.0]])
    td["value_target"] = torch.zeros(3, 1)
    out = loss(td)
    # min(r·A, clip(r, 0.8, 1.2)·A) = 1.2, −0.8, 2.2
    assert out["loss_objective"].item() == pytest.approx(-(1.2 - 0.8 + 2.2) / 3, abs=1e-5)
    assert out["clip_fraction"].item() == pytest.approx(2 / 3)
    # critic: l2 × critic_coeff on V = MLP output vs target 0
    with torch.no_grad():
        v = ac.critic(td.clone())["state_value"]
    assert out["loss_critic"].item() == pytest.approx(cfg.critic_coeff * v.square().mean().item(), rel=1e-4)


def test_adaptive_lr_rule_and_bounds():
    cfg = PPOConfig(kl_target=0.01, lr_min=1e-4, lr_max=1e-2)
    assert adapt_lr(1e-3, 0.03, cfg) == pytest.approx(1e-3 / 1.5)  # kl > 2·target
    assert adapt_lr(1e-3, 0.004, cfg) == pytest.approx(1.5e-3)  # kl < target/2
    assert adapt_lr(1e-3, 0.01, cfg) == pytest.approx(1e-3)  # in band
    assert adapt_lr(1e-2, 0.0, cfg) == pytest.approx(1e-2)  # upper bound
    assert adapt_lr(1e-4, 1.0, cfg) == pytest.approx(1e-4)  # lower bound
    assert adapt_lr(1e-3, 1.0, cfg.model_copy(update={"lr_schedule": "fixed"})) == 1e-3


def test_gaussian_kl_matches_torch():
    torch.manual_seed(0)
    l0, l1 = torch.randn(5, 3), torch.randn(5, 3)
    s0, s1 = torch.rand(5, 3) + 0.1, torch.rand(5, 3) + 0.1
    ref = torch.distributions.kl_divergence(
        torch.distributions.Independent(torch.distributions.Normal(l0, s0), 1),
        torch.distributions.Independent(torch.distributions.Normal(l1, s1), 1),
    ).mean()
    torch.testing.assert_close(gaussian_kl(l0, s0, l1, s1), ref)


def test_finished_returns_carries_partial_sums():
    r = torch.ones(2, 4)
    d = torch.tensor([[False, True, False, False], [False, False, False, True]])
    out, run = finished_returns(r, d, torch.tensor([5.0, 0.0], dtype=torch.float64))
    assert sorted(out) == [4.0, 7.0] and run.tolist() == [2.0, 0.0]


def _params(result):
    return {**{f"a.{k}": v for k, v in result.actor.state_dict().items()}, **{f"c.{k}": v for k, v in result.critic.state_dict().items()}}


def test_same_seed_same_result_and_progress():
    cfg = PPOConfig(total_frames=16 * 20 * 3, **TINY)
    seen = []
    a = train(PointMassEnv(16), cfg, seed=3, progress=seen.append)
    b = train(PointMassEnv(16), cfg, seed=3)
    c = train(PointMassEnv(16), cfg, seed=4)
    pa, pb, pc = _params(a), _params(b), _params(c)
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    assert not all(torch.equal(pa[k], pc[k]) for k in pa)
    assert [r["mean_reward"] for r in a.curve] == [r["mean_reward"] for r in b.curve]
    assert [p.frames for p in seen] == [320, 640, 960] and a.frames == 960 and a.iterations == 3
    assert all(p.frames_per_s > 0 and p.eta_s >= 0 for p in seen) and seen[-1].eta_s == 0
    assert a.frames_per_s > 0 and a.normalizer_stats["count"].item() == 960


def test_critic_warmup_freezes_the_actor():
    cfg = PPOConfig(total_frames=16 * 20 * 2, critic_warmup_iters=2, **TINY)
    init = train(PointMassEnv(16), cfg.model_copy(update={"total_frames": 1}), seed=3)  # one collection, no update yet
    warm = train(PointMassEnv(16), cfg, seed=3)
    moved = train(PointMassEnv(16), cfg.model_copy(update={"critic_warmup_iters": 0}), seed=3)
    a0, a1, a2 = (dict(r.actor.named_parameters()) for r in (init, warm, moved))
    # the actor (and its log-std) did not move during the warm-up; without it, it did
    assert all(torch.equal(a0[k], a1[k]) for k in a0)
    assert not all(torch.equal(a0[k], a2[k]) for k in a0)
    # the curve logs the exploration std: frozen through the warm-up (exp(init_log_std)), moved after it
    assert [r["action_std"] for r in warm.curve] == pytest.approx([math.exp(cfg.init_log_std)] * 2)
    assert moved.curve[-1]["action_std"] != pytest.approx(math.exp(cfg.init_log_std), abs=1e-7)
    assert all(r["zero_reward_frac"] == 0.0 for r in moved.curve)  # the point mass pays exp(−err²) > 0 everywhere


def test_resume_equals_uninterrupted(tmp_path):
    cfg = PPOConfig(total_frames=16 * 20 * 4, **TINY)
    full = train(PointMassEnv(16), cfg, seed=1)
    part = train(PointMassEnv(16), cfg, seed=1, checkpoint_dir=tmp_path, stop_after_frames=16 * 20 * 2)
    assert part.frames == 640 and (tmp_path / "checkpoint.pt").is_file()
    resumed = train(PointMassEnv(16), cfg, seed=1, resume_from=tmp_path)
    pf, pr = _params(full), _params(resumed)
    assert resumed.frames == full.frames == 1280 and resumed.iterations == 4
    assert all(torch.equal(pf[k], pr[k]) for k in pf), [k for k in pf if not torch.equal(pf[k], pr[k])]
    assert [r["mean_reward"] for r in resumed.curve] == [r["mean_reward"] for r in full.curve]
    assert resumed.lr == full.lr


def _deterministic_mean_reward(actor, seed=123, steps=40):
    env = PointMassEnv(64, horizon=20)
    env.set_seed(seed)
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = env.rollout(steps, actor, break_when_any_done=False, auto_reset=True)
    return td["next", "reward"].mean().item()


def test_smoke_training_improves_return():
    cfg = PPOConfig(total_frames=32 * 20 * 25, hidden=[32, 32], steps_per_env=20, epochs=4, minibatches=2, lr=3e-3)
    torch.manual_seed(0)
    untrained = make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[32, 32]).actor
    before = _deterministic_mean_reward(untrained)
    evals = []

    def eval_fn(actor, frames):
        return {"mean_reward": _deterministic_mean_reward(actor)}

    res = train(PointMassEnv(32), cfg, seed=0, eval_fn=eval_fn, eval_every=32 * 20 * 10)
    after = _deterministic_mean_reward(res.actor)
    evals = res.evals
    # optimum ≈ 0.9 per step (two transient steps per 20-step episode); random/untrained ≈ 0.2–0.3
    assert after > before + 0.3, (before, after)
    assert [e["frames"] for e in evals] == [6400, 12800, 16000]
    assert evals[-1]["mean_reward"] == pytest.approx(after)
    assert math.isfinite(res.curve[-1]["episode_return"])


def test_trains_on_dm_control_through_torchrl_wrapper():
    """Env-agnostic: a dm-control task (pendulum) runs end to end, truncation at 1000 steps."""
    pytest.importorskip("dm_control")
    from t2r.rl.bench import episode_returns, make_dmc_env

    cfg = PPOConfig(total_frames=2 * 128, hidden=[16], steps_per_env=128, epochs=1, minibatches=2)
    res = train(lambda: make_dmc_env("pendulum", "swingup", frame_skip=8), cfg, seed=0)
    assert res.frames == 256 and res.iterations == 2 and math.isfinite(res.curve[-1]["mean_reward"])
    rets = episode_returns(make_dmc_env("pendulum", "swingup", frame_skip=8, seed=1, n_envs=2), res.actor)
    assert len(rets) == 2 and all(0.0 <= r <= 1000.0 for r in rets)


def test_sample_kl_estimator_adapts_lr_deterministically():
    cfg = PPOConfig(total_frames=16 * 20 * 2, kl_estimator="sample", **TINY)
    a = train(PointMassEnv(16), cfg, seed=5)
    b = train(PointMassEnv(16), cfg, seed=5)
    assert a.lr == b.lr and a.lr != cfg.lr and all(math.isfinite(r["kl"]) for r in a.curve)
    fixed = train(PointMassEnv(16), cfg.model_copy(update={"lr_schedule": "fixed"}), seed=5)
    assert fixed.lr == cfg.lr


def test_keep_best_returns_the_best_evaluated_policy(tmp_path):
    from t2r.rl.checkpoint import load_policy

    cfg = PPOConfig(total_frames=16 * 20 * 4, keep_best="score", **TINY)
    scores = iter([5.0, 1.0, 9.0, 2.0, 3.0])  # frame 0, then every 320 frames, then the final eval
    snaps = []

    def eval_fn(actor, frames):
        snaps.append({k: v.clone() for k, v in actor.state_dict().items()})
        return {"score": next(scores)}

    res = train(PointMassEnv(16), cfg, seed=1, eval_fn=eval_fn, eval_every=320, checkpoint_dir=tmp_path)
    assert [e["frames"] for e in res.evals] == [0, 320, 640, 960, 1280]
    assert res.best_eval["frames"] == 640 and res.best_eval["score"] == 9.0
    kept = res.actor.state_dict()
    assert all(torch.equal(kept[k], snaps[2][k]) for k in kept)
    saved = load_policy(tmp_path / "policy.pt")["actor"]
    assert all(torch.equal(saved[k], snaps[2][k]) for k in kept)
    with pytest.raises(Exception, match="keep_best"):
        train(PointMassEnv(16), cfg.model_copy(update={"keep_best": "nope"}), eval_fn=lambda a, f: {"score": 1.0})


def test_keep_best_survives_resume(tmp_path):
    cfg = PPOConfig(total_frames=16 * 20 * 4, keep_best="score", **TINY)

    def scorer():
        table = {0: 1.0, 320: 7.0, 640: 2.0, 960: 3.0, 1280: 4.0}  # best at 320, before the interruption
        return lambda actor, frames: {"score": table[frames]}

    full = train(PointMassEnv(16), cfg, seed=1, eval_fn=scorer(), eval_every=320)
    train(PointMassEnv(16), cfg, seed=1, eval_fn=scorer(), eval_every=320, checkpoint_dir=tmp_path,
          stop_after_frames=640)
    resumed = train(PointMassEnv(16), cfg, seed=1, eval_fn=scorer(), eval_every=320, resume_from=tmp_path)
    assert full.best_eval["frames"] == resumed.best_eval["frames"] == 320
    pf, pr = _params(full), _params(resumed)
    assert all(torch.equal(pf[k], pr[k]) for k in pf)


def test_patience_stops_once_the_validation_score_stops_improving(tmp_path):
    cfg = PPOConfig(total_frames=16 * 20 * 8, keep_best="score", patience=2, **TINY)
    table = {0: 1.0, 320: 7.0, 640: 2.0, 960: 3.0, 1280: 9.0, 1600: 9.5}  # 2 misses after 320: stop at 960
    res = train(PointMassEnv(16), cfg, seed=1, eval_fn=lambda a, f: {"score": table[f]}, eval_every=320,
                checkpoint_dir=tmp_path)
    assert res.stopped_early and res.frames == 960 and [e["frames"] for e in res.evals] == [0, 320, 640, 960]
    assert res.best_eval["frames"] == 320 and (tmp_path / "policy.pt").is_file()
    # without patience the same run goes on and finds the later, better policy
    full = train(PointMassEnv(16), cfg.model_copy(update={"patience": 0}), seed=1,
                 eval_fn=lambda a, f: {"score": table.get(f, 0.0)}, eval_every=320)
    assert not full.stopped_early and full.frames == cfg.total_frames and full.best_eval["frames"] == 1600
    # the count of misses is training state: interrupted after the first miss, resumed, it stops at the same frame
    part = tmp_path / "part"
    train(PointMassEnv(16), cfg, seed=1, eval_fn=lambda a, f: {"score": table[f]}, eval_every=320,
          checkpoint_dir=part, stop_after_frames=400)  # stops at 640, one miss in
    resumed = train(PointMassEnv(16), cfg, seed=1, eval_fn=lambda a, f: {"score": table[f]}, eval_every=320,
                    resume_from=part)
    assert resumed.stopped_early and resumed.frames == 960 and resumed.best_eval["frames"] == 320
    pf, pr = _params(res), _params(resumed)
    assert all(torch.equal(pf[k], pr[k]) for k in pf)
    again = train(PointMassEnv(16), cfg, seed=1, eval_fn=lambda a, f: {"score": table[f]}, resume_from=tmp_path)
    assert again.stopped_early and again.frames == 960  # a finished early stop stays finished


def test_critic_lr_is_a_fixed_group_of_its_own(tmp_path):
    """ppo.critic_lr: the KL rule adapts the actor's lr only; the critic keeps its own, also across resume."""
    from t2r.rl.checkpoint import load_checkpoint
    from t2r.rl.ppo import make_optimizer, set_actor_lr

    cfg = PPOConfig(total_frames=16 * 20 * 3, critic_lr=2e-3, **TINY)
    ac = make_actor_critic(4, PointMassEnv(2).action_spec, hidden=[32, 32])
    loss = make_loss(ac, cfg)
    opt = make_optimizer(loss, cfg)
    groups = {g["name"]: g for g in opt.param_groups}
    n_critic = sum(1 for n, _ in loss.named_parameters() if n.startswith("critic"))
    assert len(groups["critic"]["params"]) == n_critic and len(groups["actor"]["params"]) > 0
    set_actor_lr(opt, 1e-5)
    assert groups["actor"]["lr"] == 1e-5 and groups["critic"]["lr"] == 2e-3
    # shared (rsl_rl) by default: one group that follows the adapted lr
    shared = make_optimizer(loss, cfg.model_copy(update={"critic_lr": None}))
    assert len(shared.param_groups) == 1

    res = train(PointMassEnv(16), cfg, seed=2, checkpoint_dir=tmp_path)
    saved = {g["name"]: g["lr"] for g in load_checkpoint(tmp_path)["optimizer"]["param_groups"]}
    assert res.lr != cfg.lr and saved == {"actor": res.lr, "critic": 2e-3}
    # a different critic lr changes the training (the critic does follow its own rate)
    other = train(PointMassEnv(16), cfg.model_copy(update={"critic_lr": 1e-4}), seed=2)
    ca, cb = (r.critic.state_dict() for r in (res, other))
    assert not all(torch.equal(ca[k], cb[k]) for k in ca)


def _scored_by_weights(draw_rng: bool = False):
    """An eval_fn whose score is a function of the actor's weights (and, optionally, one that draws from
    the global torch RNG, as an evaluation with random episodes would)."""

    def eval_fn(actor, frames):
        if draw_rng:
            torch.rand(3)
        w = sum(float(v.double().sum()) for k, v in actor.state_dict().items() if k.endswith("weight"))
        return {"score": w}

    return eval_fn


@pytest.mark.parametrize("eval_every,draw_rng", [(640, True), (0, False), (960, True)])
def test_continuing_a_finished_run_to_a_larger_budget_equals_the_straight_run(tmp_path, eval_every, draw_rng):
    """Successive halving's continuation: a finished 50 % run, continued with total_frames = 100 %, is the 100 %
    run — same weights, curve, evaluations and kept policy; its final evaluation is replayed only when the
    longer run evaluates at that frame too (eval_every 640), else dropped (0: end only; 960: not due at 640)."""
    cfg = PPOConfig(total_frames=16 * 20 * 4, keep_best="score", **TINY)
    half = cfg.model_copy(update={"total_frames": 16 * 20 * 2})
    kw = dict(seed=1, eval_every=eval_every)
    full = train(PointMassEnv(16), cfg, eval_fn=_scored_by_weights(draw_rng), **kw)
    short = train(PointMassEnv(16), half, eval_fn=_scored_by_weights(draw_rng), checkpoint_dir=tmp_path, **kw)
    assert short.frames == 640 and short.evals[-1]["frames"] == 640  # the short run's own final evaluation
    more = train(PointMassEnv(16), cfg, eval_fn=_scored_by_weights(draw_rng), resume_from=tmp_path, **kw)
    assert more.frames == full.frames == 1280 and more.iterations == full.iterations == 4
    pf, pm = _params(full), _params(more)
    assert all(torch.equal(pf[k], pm[k]) for k in pf), [k for k in pf if not torch.equal(pf[k], pm[k])]
    assert [e["frames"] for e in more.evals] == [e["frames"] for e in full.evals]
    assert [e["score"] for e in more.evals] == [e["score"] for e in full.evals]
    assert more.best_eval["frames"] == full.best_eval["frames"] and more.lr == full.lr
    assert [r["mean_reward"] for r in more.curve] == [r["mean_reward"] for r in full.curve]
    assert [r["eval"] is None for r in more.curve] == [r["eval"] is None for r in full.curve]


def test_continuation_reaches_the_fresh_frame_count_and_trains_no_frame_twice(tmp_path):
    """A budget that is not a multiple of the batch: the continuation stops where a fresh run does."""
    seen = []
    cfg = PPOConfig(total_frames=1000, **TINY)  # batches of 320: a fresh run does 4 (1280 frames)
    fresh = train(PointMassEnv(16), cfg, seed=0)
    train(PointMassEnv(16), cfg.model_copy(update={"total_frames": 250}), seed=0, checkpoint_dir=tmp_path)
    more = train(PointMassEnv(16), cfg, seed=0, resume_from=tmp_path, progress=seen.append)
    assert fresh.frames == more.frames == 1280 and [p.frames for p in seen] == [640, 960, 1280]
    assert [r["iteration"] for r in more.curve] == [1, 2, 3, 4]
    # the diagnostics reach the progress callback
    assert all(p.stats is not None and math.isfinite(p.stats.value_loss) and p.stats.lr == p.lr for p in seen)


def test_resume_refuses_another_config(tmp_path):
    from t2r.errors import InputError

    cfg = PPOConfig(total_frames=320, **TINY)
    train(PointMassEnv(16), cfg, seed=0, checkpoint_dir=tmp_path)
    with pytest.raises(InputError, match="ppo.gamma"):
        train(PointMassEnv(16), cfg.model_copy(update={"gamma": 0.9, "total_frames": 640}), seed=0,
              resume_from=tmp_path)
    with pytest.raises(InputError, match="networks differ"):
        train(PointMassEnv(16), cfg.model_copy(update={"hidden": [8]}), seed=0, resume_from=tmp_path)
    with pytest.raises(InputError, match="seed"):
        train(PointMassEnv(16), cfg, seed=1, resume_from=tmp_path)
    ok = train(PointMassEnv(16), cfg.model_copy(update={"total_frames": 640, "log_every_iters": 2}), seed=0,
               resume_from=tmp_path)
    assert ok.frames == 640
