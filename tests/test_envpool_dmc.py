"""EnvPool-stepped dm-control suite tasks as one batched torchrl env (t2r.rl.envpool_dmc)."""

from __future__ import annotations

import pytest
import torch

pytest.importorskip("envpool", reason="EnvPool ships Linux wheels only; the DMControlEnv fallback is tested below")

from torchrl.envs.utils import check_env_specs  # noqa: E402

from t2r.rl import bench, envpool_dmc  # noqa: E402
from t2r.rl.envpool_dmc import EnvPoolDMControlEnv, envpool_task_id  # noqa: E402


def test_task_ids_follow_envpool_names():
    assert envpool_task_id("walker", "walk") == "WalkerWalk-v1"
    assert envpool_task_id("ball_in_cup", "catch") == "BallInCupCatch-v1"
    assert envpool_task_id("humanoid_CMU", "stand") == "HumanoidCMUStand-v1"
    assert envpool_task_id("nosuch", "task") is None


def test_specs_match_dm_controls_flat_observation():
    env = EnvPoolDMControlEnv("WalkerWalk-v1", 3, seed=0)
    check_env_specs(env)
    ref = bench._single_dmc_env("walker", "walk", 1)  # torchrl's DMControlEnv + CatTensors
    assert env.observation_spec["observation"].shape[-1] == ref.observation_spec["observation"].shape[-1] == 24
    assert env.action_spec.shape == (3, 6)
    td = env.rollout(50, break_when_any_done=False)
    r = td["next", "reward"]
    assert td.batch_size == (3, 50) and (r >= 0).all() and (r <= 1).all()
    env.close()
    ref.close()


def _constant_action_episode(frame_skip: int) -> tuple[float, int]:
    env = EnvPoolDMControlEnv("CartpoleSwingup-v1", 1, frame_skip=frame_skip, seed=3)
    td = env.reset()
    total, steps = 0.0, 0
    while True:
        td["action"] = torch.full((1, 1), 0.3)
        td = env.step(td)
        total += float(td["next", "reward"].sum())
        steps += 1
        if td["next", "done"].any():
            env.close()
            return total, steps
        td = td["next"]


def test_action_repeat_sums_rewards_and_stops_at_the_episode_end():
    one, n1 = _constant_action_episode(1)
    three, n3 = _constant_action_episode(3)
    assert n1 == 1000 and n3 == 334  # 1000 control steps: the last repeat is cut at the episode's end
    assert three == pytest.approx(one, rel=1e-5)  # the same control steps, the rewards summed


def test_collector_reset_starts_a_full_new_episode_and_keeps_other_copies():
    env = EnvPoolDMControlEnv("CartpoleSwingup-v1", 2, frame_skip=4, seed=0)
    td = env.rollout(600, break_when_any_done=False)
    done_at = torch.nonzero(td["next", "done"][0].flatten()).flatten().tolist()
    assert done_at == [249, 499] and not td["next", "terminated"].any()  # a time limit is a truncation
    assert td["next", "truncated"][:, 249].all()
    stepped = env.rand_step(env.reset())
    mask = torch.tensor([[False], [True]])
    after = env.reset(stepped["next"].clone().set("_reset", mask))
    assert torch.equal(after["observation"][0], stepped["next", "observation"][0])  # copy 0 untouched
    env.close()


def test_same_seed_same_rollout():
    a, b = (EnvPoolDMControlEnv("WalkerWalk-v1", 2, seed=7) for _ in range(2))
    actions = torch.rand(20, 2, 6) * 2 - 1
    outs = []
    for env in (a, b):
        td, obs = env.reset(), []
        for act in actions:
            td["action"] = act
            td = env.step(td)["next"]
            obs.append(td["observation"])
        outs.append(torch.stack(obs))
        env.close()
    assert torch.equal(outs[0], outs[1])


def test_without_envpool_the_trainer_falls_back_to_dmcontrolenv(monkeypatch):
    monkeypatch.setattr(envpool_dmc, "envpool_available", lambda: False)
    env = bench.make_dmc_env("pendulum", "swingup", frame_skip=2, seed=0, n_envs=2)
    assert type(env).__name__ == "SerialEnv"
    td = env.rand_step(env.reset())
    assert td["observation"].shape == (2, 3)
    env.close()
