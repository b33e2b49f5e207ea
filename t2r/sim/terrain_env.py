"""The batched env on a terrain arena with the promotion/demotion curriculum wired in.

:func:`make_terrain_env` builds the arena (``t2r.sim.terrain``), a
:class:`~t2r.sim.curriculum.TerrainCurriculum` over it, and a
:class:`~t2r.sim.batched.BatchedLocomotionEnv` whose spawn points come from each env's
current tile and whose resets update the levels (legged_gym's rule, DESIGN §4): an env that
walked more than half a tile from its spawn point is promoted; one that walked less than half
its commanded distance (‖cmd_xy‖ × episode length) is demoted.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from t2r.config import SimConfig, TerrainConfig
from t2r.sim.batched import BatchedLocomotionEnv
from t2r.sim.curriculum import TerrainCurriculum
from t2r.sim.terrain import Arena, build_arena


@dataclass
class TerrainEnv:
    """The env with its arena and curriculum (the curriculum state lives here, not in the env)."""

    env: BatchedLocomotionEnv
    arena: Arena
    curriculum: TerrainCurriculum
    spawn_xy: np.ndarray  # (N, 2) where each env started its current episode
    started: np.ndarray  # (N,) has the env spawned since the env was built (its first reset walks nothing)

    def snapshot_arrays(self) -> dict[str, np.ndarray]:
        """The curriculum's state for the env's snapshot (levels, columns, spawn points, its generator)."""
        from t2r.sim.batched import _pcg64_to_bytes

        return {"terrain_levels": self.curriculum.levels, "terrain_columns": self.curriculum.columns,
                "terrain_spawn_xy": self.spawn_xy, "terrain_started": self.started,
                "terrain_rng": _pcg64_to_bytes(self.curriculum.rng)}

    def restore_arrays(self, snap: dict[str, np.ndarray]) -> None:
        """Restore :meth:`snapshot_arrays` (in place: the env's spawn and reset hooks hold these arrays)."""
        from t2r.sim.batched import _pcg64_from_bytes

        self.curriculum.levels[:] = snap["terrain_levels"]
        self.curriculum.columns[:] = snap["terrain_columns"]
        self.spawn_xy[:] = snap["terrain_spawn_xy"]
        self.started[:] = snap["terrain_started"].astype(bool)
        _pcg64_from_bytes(self.curriculum.rng, snap["terrain_rng"])

    def mean_level(self) -> float:
        """Mean level over all envs."""
        return self.curriculum.mean_level()

    def levels_by_type(self) -> dict[str, float]:
        """Mean level of the envs on each terrain type (arena column type)."""
        types = np.array(self.arena.column_types)[self.curriculum.columns]
        return {str(t): float(self.curriculum.levels[types == t].mean()) for t in dict.fromkeys(types)}  # str:
        # numpy's str_ keys would make checkpoints unloadable under torch.load(weights_only=True)

    def metrics(self) -> dict[str, object]:
        """What the trainer logs per iteration: ``terrain_mean_level`` and ``terrain_levels``."""
        return {"terrain_mean_level": self.mean_level(), "terrain_levels": self.levels_by_type()}


def make_terrain_env(
    robot_urdf: str | Path, sim: SimConfig, terrain: TerrainConfig, n_envs: int, *, seed: int = 0,
    spawn_jitter_m: float = 0.0, gait_prior=None,
) -> TerrainEnv:
    """A batched env on ``terrain`` whose resets apply the terrain curriculum."""
    arena = build_arena(terrain, seed=seed)
    curriculum = TerrainCurriculum(n_envs, terrain, origin_grid=arena.origin_grid(), seed=seed,
                                   spawn_jitter_m=spawn_jitter_m)
    spawn_xy = np.zeros((n_envs, 2))
    started = np.zeros(n_envs, dtype=bool)  # has the env run an episode since its first spawn?
    holder: dict[str, BatchedLocomotionEnv] = {}

    def spawn(i: int, rng: np.random.Generator) -> tuple[float, float, float]:
        x, y, z = curriculum.spawn(i, rng)
        spawn_xy[i] = (x, y)
        started[i] = True
        return x, y, z

    def on_reset(ids: np.ndarray, final_qpos: np.ndarray) -> None:
        env = holder.get("env")
        keep = started[ids]  # an env's very first reset has walked nothing yet
        if env is None or not keep.any():
            return
        ids, final_qpos = ids[keep], final_qpos[keep]
        walked = np.linalg.norm(final_qpos[:, :2] - spawn_xy[ids], axis=1)
        commanded = np.linalg.norm(env.core.commands.cmd[ids, :2], axis=1) * sim.episode_s
        curriculum.update(ids, walked, commanded)

    env = BatchedLocomotionEnv(robot_urdf, sim, n_envs, seed=seed, arena=arena.mjcf_model, spawn_fn=spawn,
                               reset_callback=on_reset, gait_prior=gait_prior)
    holder["env"] = env
    te = TerrainEnv(env, arena, curriculum, spawn_xy, started)
    env.metrics_fn = te.metrics
    env.terrain = te  # the curriculum state travels with the env the trainer holds
    return te


def tiles_env(robot_urdf: str | Path, sim: SimConfig, terrain: TerrainConfig, tiles: list[tuple[int, int]],
              *, seed: int = 0, arena_seed: int = 0, gait_prior=None) -> tuple[BatchedLocomotionEnv, Arena]:
    """A batched env whose env i always starts at the centre of tile ``tiles[i]`` (level, column).

    The arena is built afresh from (``terrain``, ``arena_seed``): the same arena as training's.
    """
    arena = build_arena(terrain, seed=arena_seed)
    centres = arena.tile_centres()

    def spawn(i: int, rng: np.random.Generator) -> tuple[float, float, float]:
        level, col = tiles[i]
        x, y = centres[level, col]
        return float(x), float(y), float(arena.spawn_z[level, col])

    env = BatchedLocomotionEnv(robot_urdf, sim, len(tiles), seed=seed, arena=arena.mjcf_model, spawn_fn=spawn,
                               gait_prior=gait_prior)
    return env, arena
