"""The batched torchrl env: specs, resets, equivalence with the dm-control task, faults."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from t2r.config import SimConfig
from t2r.sim.batched import BatchedLocomotionEnv
from t2r.sim.bench import bench_env
from t2r.sim.task import make_dm_env, make_torchrl_env


def _act(a: np.ndarray, dtype=torch.float32) -> TensorDict:
    return TensorDict({"action": torch.as_tensor(a, dtype=dtype)}, batch_size=[a.shape[0]])


@pytest.fixture(scope="module")
def env4(peer_frog_urdf):
    env = BatchedLocomotionEnv(peer_frog_urdf, SimConfig(), n_envs=4, seed=1)
    yield env
    env.close()


def test_check_env_specs(env4, peer_frog_urdf):
    check_env_specs(env4)
    wrapped = make_torchrl_env(peer_frog_urdf, SimConfig())
    check_env_specs(wrapped)  # torchrl's DMControlWrapper around the composer task
    assert wrapped.observation_spec["observation"].shape == (36,)
    wrapped.close()


def test_partial_reset(env4):
    td = env4.reset()
    busy = env4.busy_s
    assert busy > 0  # the env clocks its own reset and step time (bench learn's env share of training)
    for _ in range(5):
        td = env4.step(_act(np.random.default_rng(0).uniform(-1, 1, (4, 8))))["next"]
    assert env4.busy_s > busy
    qpos, _ = env4.qpos_qvel()
    before = qpos.copy()
    mask = torch.tensor([[False], [True], [False], [False]])
    out = env4.reset(td.clone().set("_reset", mask))  # as step_and_maybe_reset calls it
    after, _ = env4.qpos_qvel()
    np.testing.assert_array_equal(after[[0, 2, 3]], before[[0, 2, 3]])
    assert not np.allclose(after[1], before[1])
    assert after[1, 2] == pytest.approx(env4.index.spawn_height)
    assert env4.core.episode_step[1] == 0 and env4.core.episode_step[0] == 5
    assert not out["done"][1].item()
    np.testing.assert_array_equal(out["observation"][0].numpy(), td["observation"][0].numpy())


def test_equivalence_with_dm_control_task(peer_frog_urdf):
    """Env k of the batch and a dm-control task seeded for index k agree for 250 steps."""
    cfg = SimConfig(resampling_s=1.0)  # commands resampled 5 times on the way
    n, k = 4, 2
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, n_envs=n, seed=7, dtype=torch.float64)
    dm = make_dm_env(peer_frog_urdf, cfg, seed=7, env_index=k)
    td = env.reset()
    ts = dm.reset()
    np.testing.assert_allclose(td["observation"][k].numpy(), ts.observation["observation"], atol=1e-6)
    rng = np.random.default_rng(0)
    for t in range(250):
        a = 0.6 * rng.uniform(-1, 1, (n, 8))
        out = env.step(_act(a, torch.float64))["next"]
        ts = dm.step(a[k])
        np.testing.assert_allclose(out["observation"][k].numpy(), ts.observation["observation"], atol=1e-6, err_msg=f"step {t}")
        assert out["reward"][k].item() == pytest.approx(ts.reward, abs=1e-6)
        assert bool(out["done"][k]) == ts.last()
        if ts.last():
            break
    assert t == 249, "the walk should not end early"
    np.testing.assert_allclose(env.core.commands.cmd[k], dm.task.core.commands.cmd[0], atol=1e-12)
    env.close()


def test_truncation_and_termination(peer_frog_urdf):
    cfg = SimConfig(episode_s=0.2)  # 10 control steps
    env = BatchedLocomotionEnv(peer_frog_urdf, cfg, n_envs=2, seed=0)
    env.reset()
    # env 1 upside down: base lands on the ground → terminated (not truncated)
    qpos, _ = env.qpos_qvel()
    qpos[1, 3:7] = [0.0, 1.0, 0.0, 0.0]
    for t in range(10):
        out = env.step(_act(np.zeros((2, 8))))["next"]
        if out["terminated"][1]:
            break
    assert out["terminated"][1].item() and not out["truncated"][1].item()
    for _ in range(10 - t - 1):
        out = env.step(_act(np.zeros((2, 8))))["next"]
    assert out["truncated"][0].item() and not out["terminated"][0].item() and out["done"][0].item()
    env.close()
    dm = make_dm_env(peer_frog_urdf, cfg)
    dm.reset()
    for _ in range(10):
        ts = dm.step(np.zeros(8))
    assert ts.last() and ts.discount == 1.0  # time limit: bootstrap
    dm.reset()
    physics = dm.physics
    qpos = physics.data.qpos.copy()
    qpos[3:7] = [0.0, 1.0, 0.0, 0.0]
    dm.task.set_state(physics, qpos, physics.data.qvel.copy())
    for _ in range(10):
        ts = dm.step(np.zeros(8))
        if ts.last():
            break
    assert ts.last() and ts.discount == 0.0  # base contact: terminal


def test_unstable_env_is_reset_and_counted(env4):
    env4.reset()
    env4.step(_act(np.zeros((4, 8))))
    qpos, qvel = env4.qpos_qvel()
    qvel[2, 7] = np.nan
    qvel[3, 6] = 1e7
    out = env4.step(_act(np.zeros((4, 8))))["next"]
    assert out["unstable"].ravel().tolist() == [False, False, True, True]
    assert out["terminated"][2].item() and out["terminated"][3].item()
    assert torch.isfinite(out["observation"]).all() and out["reward"][2].item() == 0.0
    assert env4.unstable_count == 2
    qpos, qvel = env4.qpos_qvel()
    assert np.isfinite(qpos).all() and np.isfinite(qvel).all()
    assert qpos[2, 2] == pytest.approx(env4.index.spawn_height)  # reset in place
    out = env4.step(_act(np.zeros((4, 8))))["next"]
    assert not out["unstable"].any()


def test_bench_env_reports_cases(peer_frog_urdf):
    r = bench_env(peer_frog_urdf, n_envs=(4,), steps=2, dm_steps=3, repeats=1)
    (case,) = r["cases"]
    assert set(case) == {
        "n_envs", "terrain", "steps_per_s", "ceiling_steps_per_s", "dmcontrol_steps_per_s", "ratio_to_ceiling", "ratio_to_dmcontrol"
    }
    assert case["n_envs"] == 4 and case["terrain"] == "flat"
    assert case["steps_per_s"] > 0 and case["ceiling_steps_per_s"] > 0 and case["dmcontrol_steps_per_s"] > 0
    assert case["ratio_to_ceiling"] == pytest.approx(case["steps_per_s"] / case["ceiling_steps_per_s"])


def test_thread_count_does_not_change_results(peer_frog_urdf):
    outs = []
    for nthreads in (1, 2):
        env = BatchedLocomotionEnv(peer_frog_urdf, SimConfig(), n_envs=8, seed=3, nthreads=nthreads, dtype=torch.float64)
        env.reset()
        rng = np.random.default_rng(0)
        for _ in range(20):
            out = env.step(_act(rng.uniform(-1, 1, (8, 8)), torch.float64))["next"]
        outs.append(out["observation"].numpy())
        env.close()
    np.testing.assert_array_equal(outs[0], outs[1])
