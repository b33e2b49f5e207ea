"""dm-control suite tasks stepped by EnvPool as one batched torchrl env.

torchrl's ``DMControlEnv`` steps one task per Python call through dm-control's Python task
code (observation, reward, physics sub-steps): ≈ 280 frames/s on a core whatever the batch.
EnvPool (Weng et al. 2022) ships the suite's tasks re-implemented in C++ on MuJoCo and steps a
whole batch in its own threads; its suite tasks are tested against dm-control's for the same
observations and rewards. This module exposes an EnvPool batch as a torchrl
:class:`~torchrl.envs.EnvBase` of batch size ``num_envs`` with one flat float32
``"observation"`` (dm-control's observation entries concatenated in their order), so PPO sees the
same env as through ``DMControlEnv`` + ``CatTensors``.

torchrl has an EnvPool wrapper (``MultiThreadedEnv``), but it converts specs through the old
``gym`` package and lets EnvPool auto-reset, which records one transition per episode from the
final observation to the next episode's first; here a finished copy is reset only when the
collector asks (``"_reset"``), and action repeat (``frame_skip``) steps each copy on its own, so a
copy whose episode ends inside a repeat is not stepped on.
"""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

OBS_KEY = "observation"
_NOT_OBSERVATIONS = ("env_id", "players")


def envpool_available() -> bool:
    """Whether EnvPool can be imported here (it ships Linux wheels only)."""
    try:
        import envpool  # noqa: F401
    except ImportError:
        return False
    return True


def envpool_task_id(domain: str, task: str) -> str | None:
    """EnvPool's id of a dm-control suite task (``walker``, ``walk`` → ``WalkerWalk-v1``), or None if it has none."""
    import envpool

    def camel(name: str) -> str:
        return "".join(p[:1].upper() + p[1:] for p in name.split("_"))

    task_id = f"{camel(domain)}{camel(task)}-v1"
    return task_id if task_id in envpool.list_all_envs() else None


class EnvPoolDMControlEnv(EnvBase):
    """``num_envs`` copies of an EnvPool dm-control task as one torchrl env.

    ``frame_skip`` repeats each action that many control steps, summing the rewards (an agent
    frame is ``frame_skip`` control steps). ``num_threads`` 0 lets EnvPool use one thread per copy,
    capped at the cores. Copy ``i`` is seeded ``seed + i`` by EnvPool.
    """

    def __init__(self, task_id: str, num_envs: int, *, frame_skip: int = 1, num_threads: int = 0, seed: int = 0):
        super().__init__(batch_size=torch.Size([num_envs]), device="cpu")
        if frame_skip < 1:
            raise ValueError(f"frame_skip {frame_skip} must be ≥ 1")
        self.task_id, self.num_envs, self.action_repeat, self.num_threads = task_id, num_envs, frame_skip, num_threads
        self._pool = self._make_pool(seed)
        spec = self._pool.observation_spec()
        self._obs_names = [n for n in spec._fields if n not in _NOT_OBSERVATIONS]
        obs_dim = sum(int(np.prod(getattr(spec, n).shape)) for n in self._obs_names)
        act = self._pool.action_spec()
        n = self.batch_size
        self.observation_spec = Composite({OBS_KEY: Unbounded((*n, obs_dim), dtype=torch.float32)}, shape=n)
        bound = lambda b: torch.tensor(np.broadcast_to(b, act.shape), dtype=torch.float32).expand(*n, *act.shape)  # noqa: E731
        self.action_spec = Bounded(low=bound(act.minimum), high=bound(act.maximum), shape=(*n, *act.shape),
                                   dtype=torch.float32)
        self.reward_spec = Unbounded((*n, 1), dtype=torch.float32)
        self.done_spec = Composite({k: Categorical(2, (*n, 1), dtype=torch.bool)
                                    for k in ("done", "terminated", "truncated")}, shape=n)
        self._obs = np.zeros((num_envs, obs_dim), np.float32)

    def _make_pool(self, seed: int):
        import envpool

        return envpool.make_dm(self.task_id, num_envs=self.num_envs, batch_size=self.num_envs,
                               num_threads=self.num_threads, seed=int(seed))

    def _flat(self, observation) -> np.ndarray:
        parts = [np.asarray(getattr(observation, n), dtype=np.float32) for n in self._obs_names]
        return np.concatenate([p.reshape(len(p), -1) for p in parts], axis=1)

    def _set_seed(self, seed: int | None) -> None:
        if seed is not None:
            self._pool.close()
            self._pool = self._make_pool(seed)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        ids = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask.reshape(-1).numpy())
        if len(ids):
            ts = self._pool.reset(ids.astype(np.int32))
            self._obs[np.asarray(ts.observation.env_id)] = self._flat(ts.observation)
        false = torch.zeros((self.num_envs, 1), dtype=torch.bool)
        return TensorDict({OBS_KEY: torch.from_numpy(self._obs.copy()), "done": false, "terminated": false.clone(),
                           "truncated": false.clone()}, batch_size=self.batch_size)

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get("action").detach().cpu().numpy().astype(np.float64)
        reward = np.zeros(self.num_envs)
        done = np.zeros(self.num_envs, bool)
        terminated = np.zeros(self.num_envs, bool)
        for _ in range(self.action_repeat):
            ids = np.flatnonzero(~done).astype(np.int32)
            if not len(ids):
                break
            ts = self._pool.step(action[ids], ids)
            got = np.asarray(ts.observation.env_id)
            reward[got] += np.asarray(ts.reward, dtype=np.float64)
            last = np.asarray(ts.step_type) == 2  # dm_env.StepType.LAST
            done[got] |= last
            terminated[got] |= last & (np.asarray(ts.discount) == 0)
            self._obs[got] = self._flat(ts.observation)
        col = lambda a: torch.from_numpy(a.reshape(-1, 1))  # noqa: E731
        return TensorDict({OBS_KEY: torch.from_numpy(self._obs.copy()),
                           "reward": col(reward.astype(np.float32)),
                           "done": col(done), "terminated": col(terminated), "truncated": col(done & ~terminated)},
                          batch_size=self.batch_size)

    def close(self, *, raise_if_closed: bool = True) -> None:
        pool = getattr(self, "_pool", None)
        if pool is not None:
            pool.close()
            self._pool = None
        super().close(raise_if_closed=raise_if_closed)
