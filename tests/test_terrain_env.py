"""The curriculum drives where envs spawn on the arena and updates levels at resets."""

from __future__ import annotations

import numpy as np
import torch

from t2r.config import SimConfig, TerrainConfig
from t2r.sim.terrain_env import make_terrain_env


def test_spawns_follow_levels_and_resets_update_them(peer_frog_urdf):
    tcfg = TerrainConfig(kind="curriculum", levels=4, cols=2, initial_max_level=2,
                         proportions={"smooth_slope": 0.5, "stairs_up": 0.5})
    sim = SimConfig(self_collision=False, episode_s=1.0)
    te = make_terrain_env(peer_frog_urdf, sim, tcfg, 4, seed=0)
    env = te.env
    td = env.reset()
    qpos, _ = env.qpos_qvel()
    expected = te.curriculum.origins()
    np.testing.assert_allclose(qpos[:, :2], expected[:, :2], atol=1e-9)  # spawned on their tiles
    assert np.all(qpos[:, 2] > expected[:, 2])  # above the ground of their tile
    before = te.curriculum.levels.copy()
    # teleport env 0 three metres away (walked > half a 4 m tile) and reset it: promoted
    qpos[0, 0] += 3.0
    # env 1 stands still with a big command: demoted (unless already at level 0)
    env.core.commands.cmd[1, :2] = [0.5, 0.0]
    td["_reset"] = torch.tensor([[True], [True], [False], [False]])
    env.reset(td)
    after = te.curriculum.levels
    assert after[0] == min(before[0] + 1, tcfg.levels - 1) or before[0] == tcfg.levels - 1
    assert after[1] == max(before[1] - 1, 0)
    assert list(after[2:]) == list(before[2:])
    qpos, _ = env.qpos_qvel()
    np.testing.assert_allclose(qpos[:2, :2], te.curriculum.origins([0, 1])[:, :2], atol=1e-9)
    # the episode runs on the arena without blowing up
    for _ in range(10):
        td["action"] = torch.zeros(env.action_spec.shape)
        td = env.step(td)["next"]
    assert torch.isfinite(td["observation"]).all() and env.unstable_count == 0
    env.close()


def test_resume_on_the_curriculum_equals_uninterrupted(peer_frog_urdf, tmp_path):
    """The curriculum's levels and generator travel in the env snapshot: a training stopped and
    resumed on the arena ends with the same levels, curve and weights as one run straight through."""
    from t2r.config import PPOConfig
    from t2r.rl.ppo import train

    tcfg = TerrainConfig(kind="curriculum", levels=4, cols=2, initial_max_level=2,
                         proportions={"smooth_slope": 0.5, "stairs_up": 0.5})
    sim = SimConfig(self_collision=False, episode_s=0.2)  # 10 control steps: resets before and after the stop
    cfg = PPOConfig(total_frames=4 * 8 * 4, hidden=[16], steps_per_env=8, epochs=1, minibatches=2)

    def mk():
        return make_terrain_env(peer_frog_urdf, sim, tcfg, 4, seed=0)

    straight = mk()
    full = train(straight.env, cfg, seed=3)
    stopped = mk()
    train(stopped.env, cfg, seed=3, checkpoint_dir=tmp_path, stop_after_frames=4 * 8 * 2)
    again = mk()
    resumed = train(again.env, cfg, seed=3, resume_from=tmp_path)
    assert [r["mean_reward"] for r in resumed.curve] == [r["mean_reward"] for r in full.curve]
    np.testing.assert_array_equal(again.curriculum.levels, straight.curriculum.levels)
    np.testing.assert_array_equal(again.spawn_xy, straight.spawn_xy)
    pf, pr = full.actor.state_dict(), resumed.actor.state_dict()
    assert all(torch.equal(pf[k], pr[k]) for k in pf)
