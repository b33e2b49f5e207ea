"""The locomotion logic shared by the dm-control task and the batched env, for N envs.

:class:`LocomotionCore` owns every non-physics piece of state (commands, last actions,
set-points, foot timers, episode step counters) and turns physics readings into
observations, rewards and termination flags with the same vectorised numpy code whether
N = 1 (inside :class:`~t2r.sim.task.LocomotionTask`) or N = 256 (inside
:class:`~t2r.sim.batched.BatchedLocomotionEnv`). Randomness comes from one generator per env
(:func:`env_generators`), so env i of a batch equals a single task seeded for index i.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from t2r.config import SimConfig
from t2r.robot.model import SceneIndex
from t2r.robot.servo import ServoSpec, net_torque, setpoint_ramp
from t2r.sim.gait_prior import GaitPrior
from t2r.sim.commands import CommandRanges, CommandState
from t2r.sim.observations import (BaseState, clock_features, compute_observation, obs_dim, policy_obs_dim,
                                  term_index)
from t2r.sim.rewards import REWARD_TERMS, RewardContext, compute_rewards, reward_terms

#: spawn_fn(env_index, rng) -> (x, y, ground_z) in m; the default spawns at the origin.
SpawnFn = Callable[[int, np.random.Generator], tuple[float, float, float]]


def env_generators(seed: int, n: int, start: int = 0) -> list[np.random.Generator]:
    """Independent generators for envs ``start .. start+n-1`` of a run seeded ``seed``."""
    return [np.random.default_rng([seed, i]) for i in range(start, start + n)]


def default_spawn(env_index: int, rng: np.random.Generator) -> tuple[float, float, float]:
    """Spawn every env at the origin of a flat plane."""
    return 0.0, 0.0, 0.0


@dataclass
class StepResult:
    """Outputs of one control step for N envs."""

    obs: np.ndarray  # (N, obs_dim) float
    reward: np.ndarray  # (N,)
    terms: np.ndarray  # (N, n_terms) weighted × dt, registry order
    joint_power: np.ndarray  # (N,) W, unweighted
    terminated: np.ndarray  # (N,) bool, base contact
    truncated: np.ndarray  # (N,) bool, time limit


class LocomotionCore:
    """Commands, action → set-point ramp, observations, rewards and termination for N envs."""

    def __init__(
        self,
        n: int,
        index: SceneIndex,
        cfg: SimConfig,
        rngs: list[np.random.Generator],
        spawn_fn: SpawnFn | None = None,
        gait_prior: GaitPrior | None = None,
    ) -> None:
        if len(rngs) != n:
            raise ValueError(f"need {n} generators, got {len(rngs)}")
        self.n, self.index, self.cfg, self.rngs = n, index, cfg, rngs
        self.spawn_fn = spawn_fn or default_spawn
        self.servo = ServoSpec.from_config(cfg)
        self.control_dt = cfg.dt * cfg.decimation
        self.max_steps = int(round(cfg.episode_s / self.control_dt))
        self.ranges = CommandRanges.from_config(cfg, index.size_m)
        self.commands = CommandState(n, self.ranges)
        self.reward_terms = reward_terms(cfg.rewards)  # {term: {weight, params}}, read once
        j, f = index.n_joints, len(index.foot_sensor)
        self.obs_dim = policy_obs_dim(j, cfg, gait_prior)
        self.clock_hz = float(cfg.gait_clock_hz)
        #: where the gait clock's (sin, cos) sit in the observation (None without a clock)
        self.clock_index = obs_dim(j) if self.clock_hz > 0 else None
        self.command_index = term_index("commands", j)  # the 3 commands (vx, vy, yaw rate), scaled
        if gait_prior is not None:
            if gait_prior.n_joints != index.n_joints:
                raise ValueError(f"gait prior has {gait_prior.n_joints} joints, the robot {index.n_joints}")
            if self.clock_hz <= 0:
                raise ValueError("a gait prior needs sim.gait_clock_hz > 0")
            # the clock the policy sees is the prior's
            self.clock_hz = float(gait_prior.freq_hz)
        self.gait_prior = gait_prior
        self.term_names = tuple(REWARD_TERMS)
        self.actions = np.zeros((n, j))
        self.last_actions = np.zeros((n, j))
        self.last_joint_vel = np.zeros((n, j))
        self.setpoint = np.zeros((n, j))
        self.air_time = np.zeros((n, f))
        self.stance_time = np.zeros((n, f))
        self.last_contact = np.zeros((n, f), dtype=bool)
        self.episode_step = np.zeros(n, dtype=np.int64)
        self.tracked_vel = np.zeros((n, 3))  # EMA of (vx, vy, yaw rate) when cfg.tracking_window_s > 0

    # ------------------------------------------------------------------ reset
    def reset(self, ids: np.ndarray, template_qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Reset envs ``ids``; returns their initial (qpos (k, nq), qvel (k, nv)).

        Joints start at default ± reset_joint_noise (clipped to the range) with velocities
        ± reset_joint_vel_noise; the base is upright at the spawn point, at rest.
        """
        ids = np.asarray(ids, dtype=np.int64).ravel()
        idx, cfg = self.index, self.cfg
        qpos = np.repeat(template_qpos[None, :], ids.size, axis=0)
        qvel = np.zeros((ids.size, idx.nv))
        lim = self.servo.joint_range
        for row, i in enumerate(ids):
            rng = self.rngs[i]
            x, y, z = self.spawn_fn(int(i), rng)
            qpos[row, idx.base_qpos : idx.base_qpos + 7] = [x, y, z + idx.spawn_height, 1.0, 0.0, 0.0, 0.0]
            noise = rng.uniform(-cfg.reset_joint_noise, cfg.reset_joint_noise, idx.n_joints)
            qpos[row, idx.joint_qpos] = np.clip(idx.default_joint_pos + noise, -lim, lim)
            vnoise = cfg.reset_joint_vel_noise
            qvel[row, idx.joint_qvel] = rng.uniform(-vnoise, vnoise, idx.n_joints)
        self.commands.reset(ids, self.rngs)
        self.commands.steer_to_heading(ids, np.zeros(np.asarray(ids).size))  # the base spawns with heading 0
        self.actions[ids] = 0.0
        self.last_actions[ids] = 0.0
        self.last_joint_vel[ids] = qvel[:, idx.joint_qvel]
        self.setpoint[ids] = qpos[:, idx.joint_qpos]
        self.air_time[ids] = 0.0
        self.stance_time[ids] = 0.0
        self.last_contact[ids] = False
        self.episode_step[ids] = 0
        self.tracked_vel[ids] = 0.0
        return qpos, qvel

    def observe(self, qpos: np.ndarray, qvel: np.ndarray, ids: np.ndarray | None = None) -> np.ndarray:
        """Observations of envs ``ids`` (all by default) from their qpos/qvel."""
        sel = slice(None) if ids is None else np.asarray(ids)
        state = BaseState.from_qpos_qvel(qpos, qvel, self.index)
        cmd, last = self.commands.cmd[sel], self.last_actions[sel]
        obs = compute_observation(state, cmd, last, self.index.default_joint_pos, self.cfg)
        return self._with_extras(obs, self.episode_step[sel], cmd)

    def gait_phase(self, steps: np.ndarray) -> np.ndarray:
        """Gait-clock phase (cycles) after ``steps`` control steps of an episode."""
        return self.clock_hz * self.control_dt * np.asarray(steps, dtype=np.float64)

    def extra_features(self, steps: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        """The observation's columns after the base terms (from ``clock_index`` on): the gait clock at
        ``steps`` and (``gait_prior.observe_weights``) the prior's blend weights for commands ``cmd``."""
        parts = [np.zeros((len(cmd), 0))]
        if self.clock_hz > 0:
            parts.append(clock_features(self.gait_phase(steps)))
        if self.gait_prior is not None and self.cfg.gait_prior.observe_weights:
            parts.append(self.gait_prior.weights(cmd))
        return np.concatenate(parts, axis=1)

    def _with_extras(self, obs: np.ndarray, steps: np.ndarray, cmd: np.ndarray) -> np.ndarray:
        """Append :meth:`extra_features` to the base observation."""
        extras = self.extra_features(steps, cmd)
        return np.concatenate([obs, extras], axis=1) if extras.shape[1] else obs

    # ------------------------------------------------------------------ step
    def controls(self, actions: np.ndarray) -> np.ndarray:
        """Store the actions and return the PD set-points for every substep (N, decimation, nu).

        target = action_scale·a + default (+ the gait prior's offsets at this step's clock phase
        and command), clipped to the joint range; the set-point moves towards it at
        ≤ ``velocity`` rad/s (:func:`~t2r.robot.servo.setpoint_ramp`).
        """
        a = np.clip(np.asarray(actions, dtype=np.float64), -self.cfg.action_clip, self.cfg.action_clip)
        self.actions = a
        lim = self.servo.joint_range
        target = self.cfg.action_scale * a + self.index.default_joint_pos
        if self.gait_prior is not None:
            target = target + self.gait_prior.offsets(self.gait_phase(self.episode_step), self.commands.cmd)
        target = np.clip(target, -lim, lim)
        ramp = setpoint_ramp(self.setpoint, target, self.cfg.decimation, self.cfg.dt, self.servo.velocity)
        self.setpoint = ramp[:, -1].copy()
        return ramp

    def post_step(self, qpos: np.ndarray, qvel: np.ndarray, sensordata: np.ndarray) -> StepResult:
        """Advance the bookkeeping after the physics of a control step and score it.

        ``sensordata`` is the sensor vector recorded by the last substep's ``mj_step``.
        """
        idx, cfg = self.index, self.cfg
        state = BaseState.from_qpos_qvel(qpos, qvel, idx)
        self.episode_step += 1
        self.commands.update(state.heading, self.rngs)
        contact = sensordata[:, idx.foot_sensor] > 0
        terminated = sensordata[:, idx.base_sensor] > 0
        truncated = self.episode_step >= self.max_steps
        # foot timers (legged_gym's filtered contact: contact now or last step)
        dt = self.control_dt
        filt = contact | self.last_contact
        first_contact = (self.air_time > 0) & filt
        lifted = ~contact & ~self.last_contact
        first_liftoff = (self.stance_time > 0) & lifted
        self.air_time += dt
        self.stance_time += dt
        torque = net_torque(sensordata[:, idx.force_sensor], state.joint_vel, self.servo)
        tracked = None
        if cfg.tracking_window_s > 0:
            alpha = dt / (cfg.tracking_window_s + dt)
            now = np.column_stack([state.lin_vel[:, :2], state.ang_vel[:, 2]])
            self.tracked_vel += alpha * (now - self.tracked_vel)
            tracked = self.tracked_vel.copy()
        ctx = RewardContext(
            commands=self.commands.cmd[:, :3],
            lin_vel=state.lin_vel,
            ang_vel=state.ang_vel,
            gravity=state.gravity,
            torques=torque,
            joint_vel=state.joint_vel,
            last_joint_vel=self.last_joint_vel,
            actions=self.actions,
            last_actions=self.last_actions,
            first_contact=first_contact,
            air_time=self.air_time.copy(),
            first_liftoff=first_liftoff,
            stance_time=self.stance_time.copy(),
            dt=dt,
            contact=contact,
            tracked_vel=tracked,
            heading_error=self.commands.heading_error(state.heading),
        )
        reward, terms = compute_rewards(ctx, self.reward_terms, cfg.only_positive_rewards)
        power = np.sum(np.abs(state.joint_vel * torque), axis=1)
        self.air_time *= ~filt
        self.stance_time *= ~lifted
        self.last_contact = contact
        self.last_actions = self.actions.copy()
        self.last_joint_vel = state.joint_vel.copy()
        obs = compute_observation(state, self.commands.cmd, self.last_actions, idx.default_joint_pos, cfg)
        obs = self._with_extras(obs, self.episode_step, self.commands.cmd)
        return StepResult(obs, reward, terms, power, terminated, truncated)
