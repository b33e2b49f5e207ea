"""Continuing a finished training to a larger budget on a real robot: the trainer on the batched frog env
(50 → 100 % equals the straight run), and `train_robot(resume_from=...)` end to end."""

from __future__ import annotations

import json

import pytest
import torch

from t2r.config import PPOConfig, SimConfig, load_config

TINY = ["sim.n_envs=8", "ppo.steps_per_env=16", "ppo.hidden=[16]", "sim.episode_s=0.3", "ppo.threads=1",
        "ppo.keep_best=val_mean_return", "ppo.epochs=1"]


@pytest.mark.testdata
@pytest.mark.parametrize("ahead", [False, True], ids=["in_line", "async_collection"])
def test_continuation_on_the_frog_equals_the_straight_run(peer_frog_urdf, tmp_path, ahead):
    from t2r.rl.ppo import train
    from t2r.sim.batched import BatchedLocomotionEnv

    torch.set_num_threads(1)
    sim = SimConfig(episode_s=0.4)
    cfg = PPOConfig(total_frames=4 * 8 * 4, hidden=[16], steps_per_env=8, epochs=1, minibatches=2, keep_best="score",
                    async_collection=ahead)

    def mk():
        return BatchedLocomotionEnv(peer_frog_urdf, sim, 4, seed=0)

    def score(actor, frames):
        return {"score": float(sum(v.double().sum() for v in actor.state_dict().values()))}

    kw = dict(seed=3, eval_fn=score, eval_every=64)
    full = train(mk(), cfg, **kw)
    train(mk(), cfg.model_copy(update={"total_frames": 64}), checkpoint_dir=tmp_path, **kw)
    more = train(mk(), cfg, resume_from=tmp_path, **kw)
    assert more.frames == full.frames == 128
    assert [r["mean_reward"] for r in more.curve] == [r["mean_reward"] for r in full.curve]
    assert [(e["frames"], e["score"]) for e in more.evals] == [(e["frames"], e["score"]) for e in full.evals]
    pf, pm = full.actor.state_dict(), more.actor.state_dict()
    assert all(torch.equal(pf[k], pm[k]) for k in pf) and more.best_eval["frames"] == full.best_eval["frames"]


@pytest.mark.testdata
def test_train_robot_continues_a_shorter_run(peer_frog_urdf, tmp_path):
    from t2r.errors import InputError
    from t2r.rl.checkpoint import load_checkpoint
    from t2r.rl.runner import train_robot

    half_cfg = load_config(["smoke"], None, [*TINY, "ppo.total_frames=200"])  # batches of 128: 2 batches
    full_cfg = load_config(["smoke"], None, [*TINY, "ppo.total_frames=300"])  # a fresh run: 3 batches
    short = train_robot(peer_frog_urdf, half_cfg, tmp_path / "run")
    assert short["frames"] == 256 and "resumed_from" not in short
    assert load_checkpoint(tmp_path / "run")["frames"] == 256  # train_robot leaves the checkpoint it continues
    more = train_robot(peer_frog_urdf, full_cfg, tmp_path / "run", resume_from=tmp_path / "run")
    assert more["frames"] == 384 and more["iterations"] == 3 and more["resumed_from"]["frames"] == 256
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert [r["frames"] for r in metrics["curve"]] == [128, 256, 384]  # no frame trained twice
    assert [e["frames"] for e in metrics["evals"]] == [0, 384]  # as a straight run: frame 0 and the end
    assert more["kept"]["frames"] in (0, 384) and more["eval"]["mean_return"] is not None
    assert load_checkpoint(tmp_path / "run")["frames"] == 384
    # a continuation only grows the budget, and only of the same sim config
    with pytest.raises(InputError, match="only grows the budget"):
        train_robot(peer_frog_urdf, half_cfg, tmp_path / "x", resume_from=tmp_path / "run")
    other = load_config(["smoke"], None, [*TINY, "ppo.total_frames=512", "sim.episode_s=0.5"])
    with pytest.raises(InputError, match="another sim config"):
        train_robot(peer_frog_urdf, other, tmp_path / "x", resume_from=tmp_path / "run")
