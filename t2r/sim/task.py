"""The locomotion task as a dm-control composer Task, and :func:`make_dm_env`.

Velocity-command tracking (x, y, yaw) for any URDF robot on an arena (flat plane by
default). Actions are joint-position offsets, ``target = 0.5·a + default``, played through the
servo model at 50 Hz (dt 0.005 s × decimation 4); termination on base contact (discount 0),
truncation at the episode time limit (discount 1). Observations, rewards and command logic
are :class:`~t2r.sim.core.LocomotionCore` with N = 1 — the very code the batched env runs —
and the env's randomness comes from ``env_generators(seed, ·)[env_index]`` so that it can be
compared with env ``env_index`` of a :class:`~t2r.sim.batched.BatchedLocomotionEnv`.
Usable with dm-control's tools and torchrl's ``DMControlWrapper``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from t2r.util.dm import composer, mjcf
from dm_control.composer.observation import observable
from dm_env import specs

from t2r.config import SimConfig
from t2r.robot.model import Scene, build_scene, scene_index
from t2r.sim.core import LocomotionCore, SpawnFn, StepResult, env_generators
from t2r.sim.gait_prior import GaitPrior
from t2r.sim.observations import policy_obs_dim


class LocomotionTask(composer.Task):
    """Velocity-tracking locomotion on ``scene`` (robot + arena), one env."""

    def __init__(
        self,
        scene: Scene,
        cfg: SimConfig | None = None,
        *,
        seed: int | None = None,
        env_index: int = 0,
        spawn_fn: SpawnFn | None = None,
        gait_prior: GaitPrior | None = None,
    ) -> None:
        self.cfg = cfg or scene.cfg
        self._gait_prior = gait_prior
        self._scene = scene
        self._seed = self.cfg.seed if seed is None else seed
        self._env_index = env_index
        self._spawn_fn = spawn_fn
        self.core: LocomotionCore | None = None
        self.last: StepResult | None = None
        n_joints = len(scene.robot.joints)
        self._obs = np.zeros(policy_obs_dim(n_joints, self.cfg, gait_prior))
        self._ramp = np.zeros((self.cfg.decimation, len(scene.robot.actuators)))
        self._substep = 0
        self.set_timesteps(control_timestep=self.cfg.dt * self.cfg.decimation, physics_timestep=self.cfg.dt)
        obs = observable.Generic(lambda physics: self._obs.copy())
        obs.enabled = True
        self._task_observables = {"observation": obs}

    @property
    def root_entity(self) -> composer.Entity:
        """The arena, with the robot attached."""
        return self._scene.arena

    @property
    def task_observables(self) -> dict:
        """One observable: the policy observation vector."""
        return self._task_observables

    def action_spec(self, physics: mjcf.Physics) -> specs.BoundedArray:
        """Joint-position offsets, one per actuator, in ±action_clip."""
        nu = len(self._scene.robot.actuators)
        c = self.cfg.action_clip
        return specs.BoundedArray((nu,), np.float64, -c * np.ones(nu), c * np.ones(nu), name="action")

    def initialize_episode(self, physics: mjcf.Physics, random_state: np.random.RandomState) -> None:
        """Reset the core for this env, set the initial state and set-points."""
        if self.core is None:
            index = scene_index(self._scene, physics)
            rngs = env_generators(self._seed, 1, self._env_index)
            physics.forward()  # derived quantities of the default pose before the first reset
            self.core = LocomotionCore(1, index, self.cfg, rngs, self._spawn_fn, self._gait_prior)
        template = physics.model.qpos0.copy()
        qpos, qvel = self.core.reset(np.array([0]), template)
        self.set_state(physics, qpos[0], qvel[0])

    def set_state(self, physics: mjcf.Physics, qpos: np.ndarray, qvel: np.ndarray) -> None:
        """Put the physics into (qpos, qvel) at time 0 and refresh the observation (test hook)."""
        physics.data.time = 0.0
        physics.data.qpos[:] = qpos
        physics.data.qvel[:] = qvel
        physics.data.ctrl[:] = self.core.setpoint[0]
        self._obs = self.core.observe(qpos[None], qvel[None])[0]

    def before_step(self, physics: mjcf.Physics, action: np.ndarray, random_state) -> None:
        """Turn the action into per-substep PD set-points."""
        self._ramp = self.core.controls(np.asarray(action, dtype=np.float64)[None])[0]
        self._substep = 0

    def before_substep(self, physics: mjcf.Physics, action: np.ndarray, random_state) -> None:
        """Apply this substep's set-point."""
        physics.data.ctrl[:] = self._ramp[self._substep]
        self._substep += 1

    def after_step(self, physics: mjcf.Physics, random_state: np.random.RandomState) -> None:
        """Score the step with the shared core (sensordata is the last substep's)."""
        d = physics.data
        self.last = self.core.post_step(d.qpos[None].copy(), d.qvel[None].copy(), d.sensordata[None].copy())
        self._obs = self.last.obs[0]

    def get_reward(self, physics: mjcf.Physics) -> float:
        """Σ weighted terms × dt, clipped at ≥ 0."""
        return float(self.last.reward[0])

    def should_terminate_episode(self, physics: mjcf.Physics) -> bool:
        """Base contact or time limit."""
        return bool(self.last.terminated[0] or self.last.truncated[0])

    def reseed(self, seed: int) -> None:
        """Restart this env's random stream from ``seed`` (takes effect from the next reset)."""
        self._seed = int(seed)
        if self.core is not None:
            self.core.rngs[:] = env_generators(self._seed, 1, self._env_index)

    def get_discount(self, physics: mjcf.Physics) -> float:
        """0 on base contact (termination), 1 otherwise (also at the time limit)."""
        return 0.0 if (self.last is not None and self.last.terminated[0]) else 1.0


def make_dm_env(
    robot_urdf: str | Path,
    cfg: SimConfig | None = None,
    *,
    seed: int | None = None,
    env_index: int = 0,
    arena: composer.Entity | mjcf.RootElement | None = None,
    spawn_fn: SpawnFn | None = None,
    gait_prior: GaitPrior | None = None,
) -> composer.Environment:
    """A dm-control ``composer.Environment`` of the locomotion task for a URDF robot.

    The time limit is handled by the task (truncation with discount 1), so composer's own is
    infinite; ``legacy_step=False`` makes each substep a plain ``mj_step``, as in
    ``mujoco.rollout``.
    """
    cfg = cfg or SimConfig()
    scene = build_scene(robot_urdf, cfg, arena)
    task = LocomotionTask(scene, cfg, seed=seed, env_index=env_index, spawn_fn=spawn_fn, gait_prior=gait_prior)
    return composer.Environment(
        task,
        time_limit=float("inf"),
        random_state=cfg.seed if seed is None else seed,
        strip_singleton_obs_buffer_dim=True,
        legacy_step=False,
    )


def _wrapper_class():
    from torchrl.envs.libs.dm_control import DMControlWrapper

    class ComposerDMControlWrapper(DMControlWrapper):
        """torchrl's ``DMControlWrapper`` accepting a composer ``Environment`` of this task.

        The stock wrapper type-checks for ``dm_control.rl.control.Environment`` and seeds
        through ``task._random``; composer environments pass through the same conversion
        code unchanged, and seeding goes to :meth:`LocomotionTask.reseed`.
        """

        def _check_kwargs(self, kwargs: dict) -> None:
            env = kwargs.get("env")
            if not isinstance(env, composer.Environment):
                super()._check_kwargs(kwargs)

        def _set_seed(self, _seed: int | None) -> None:
            if _seed is None:
                return None
            task = self._env.task
            if isinstance(task, LocomotionTask):
                task.reseed(_seed)
            self.reset()

    return ComposerDMControlWrapper


def make_torchrl_env(robot_urdf: str | Path, cfg: SimConfig | None = None, **kwargs):
    """torchrl's ``DMControlWrapper`` around :func:`make_dm_env` (one env; the slow reference path)."""
    return _wrapper_class()(env=make_dm_env(robot_urdf, cfg, **kwargs))
