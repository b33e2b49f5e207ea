"""The standing check: hold the default pose with zero actions and report whether the robot stays up.

A cheap sanity check of a freshly built robot (seconds), run before any training: a robot that
explodes, sinks or tips over here will not learn to walk.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from t2r.config import SimConfig


def standing_check(urdf: str | Path, sim: SimConfig, seconds: float = 2.0, n_envs: int = 4) -> dict[str, Any]:
    """Hold the default pose (zero actions) for ``seconds`` in the batched env; report stability."""
    import torch

    from t2r.sim.batched import BatchedLocomotionEnv

    env = BatchedLocomotionEnv(urdf, sim, n_envs, seed=0)
    try:
        td = env.reset()
        steps = int(round(seconds / (sim.dt * sim.decimation)))
        zero = torch.zeros(env.action_spec.shape)
        terminated = torch.zeros(n_envs, dtype=torch.bool)
        for _ in range(steps):
            td["action"] = zero
            td = env.step(td)["next"]
            terminated |= td["terminated"].reshape(-1)
        qpos, _ = env.qpos_qvel()
        z = qpos[:, 2]
        quat = qpos[:, 3:7]
        upright = 1.0 - 2.0 * (quat[:, 1] ** 2 + quat[:, 2] ** 2)  # z-axis of the base · world z
        return {
            "urdf": str(urdf),
            "seconds": seconds,
            "n_envs": n_envs,
            "base_height_m": float(np.mean(z)),
            "upright": float(np.mean(upright)),
            "finite": bool(np.all(np.isfinite(qpos))),
            "fell": bool(terminated.any()),
            "unstable_resets": int(env.unstable_count),
        }
    finally:
        env.close()
