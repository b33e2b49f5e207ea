"""The fast path: a torchrl ``EnvBase`` with ``batch_size=[N]`` over N states of one model.

Each ``step`` turns the (N, nu) actions into per-substep PD set-points (the servo ramp),
advances all N physics states by ``decimation`` substeps in one ``mujoco.rollout`` call (a
persistent thread pool when ``nthreads > 1``), then computes observations, rewards and
termination vectorised with :class:`~t2r.sim.core.LocomotionCore` — the same code the
dm-control task runs. Warm-starting is off in the model, so the state vector (time, qpos,
qvel) fully determines the next step and env i equals a dm-control task seeded for index i.

Terrain: pass a pre-built arena (``arena=``, e.g. ``t2r.sim.terrain.build_arena(...).mjcf_model``),
a ``spawn_fn(env_index, rng) -> (x, y, ground_z)`` and, for a curriculum, a
``reset_callback(ids, final_qpos)`` that sees where each env ended before it is reset.
A ``gait_prior`` (:class:`~t2r.sim.gait_prior.GaitPrior`) is added to the joint targets.

Partial resets honour the ``"_reset"`` mask. An env that goes unstable (non-finite state,
|qvel| above ``unstable_vel``, or MuJoCo's own divergence reset) is reset on the spot,
reported with ``terminated=True``, reward 0 and ``unstable=True``, and counted in
:attr:`BatchedLocomotionEnv.unstable_count`; the rest of the batch is untouched.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np
import torch
from t2r.util.dm import composer, mjcf
from mujoco import rollout
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from t2r.config import SimConfig
from t2r.robot.model import build_scene, scene_index
from t2r.sim.commands import heading_yaw_command
from t2r.sim.gait_prior import GaitPrior
from t2r.sim.core import LocomotionCore, SpawnFn, env_generators
from t2r.sim.observations import yaw_from_quat

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS.value


class BatchedLocomotionEnv(EnvBase):
    """N locomotion envs of one robot, stepped together (numpy + ``mujoco.rollout``)."""

    batch_locked = True

    def __init__(
        self,
        robot_urdf: str | Path,
        cfg: SimConfig | None = None,
        n_envs: int | None = None,
        *,
        seed: int | None = None,
        arena: composer.Entity | mjcf.RootElement | None = None,
        spawn_fn: SpawnFn | None = None,
        reset_callback: Callable[[np.ndarray, np.ndarray], None] | None = None,
        nthreads: int | None = None,
        gait_prior: GaitPrior | None = None,
        dtype: torch.dtype = torch.float32,
        device: str | torch.device = "cpu",
    ) -> None:
        cfg = cfg or SimConfig()
        n = int(n_envs or cfg.n_envs)
        super().__init__(batch_size=torch.Size([n]), device=device)
        self.cfg, self.n = cfg, n
        #: wall-clock seconds spent inside this env's step and reset (what the env costs a trainer)
        self.busy_s = 0.0
        # curriculum hook: called with (ids, final qpos of those envs) before they are reset
        self.reset_callback = reset_callback
        #: optional () -> {name: number} read by the trainer every iteration (e.g. curriculum levels)
        self.metrics_fn: Callable[[], dict] | None = None
        self._dtype = dtype
        scene = build_scene(robot_urdf, cfg, arena)
        self._physics = scene.physics()
        self.model: mujoco.MjModel = self._physics.model.ptr
        self.index = scene_index(scene, self._physics)
        self._seed = cfg.seed if seed is None else seed
        self.core = LocomotionCore(n, self.index, cfg, env_generators(self._seed, n), spawn_fn, gait_prior)
        m = self.model
        self.nthreads = int(nthreads or cfg.nthreads)
        self._datas = [mujoco.MjData(m) for _ in range(self.nthreads)]
        self._models = [m] * n  # skip_checks needs one model entry per batch row
        self._pool = rollout.Rollout(nthread=self.nthreads if self.nthreads > 1 else 0)
        d = mujoco.MjData(m)
        self._nstate = mujoco.mj_stateSize(m, _FULL)
        self._template_state = np.empty(self._nstate)
        mujoco.mj_getState(m, d, self._template_state, _FULL)
        self._qpos_sl = slice(1, 1 + m.nq)  # FULLPHYSICS layout: time, qpos, qvel, act, ...
        self._qvel_sl = slice(1 + m.nq, 1 + m.nq + m.nv)
        self._state = np.tile(self._template_state, (n, 1))
        dec = cfg.decimation
        self._out_state = np.zeros((n, dec, self._nstate))
        self._out_sens = np.zeros((n, dec, m.nsensordata))
        self._obs = np.zeros((n, self.core.obs_dim))
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self.unstable_count = 0
        self.last_result = None
        # set to [] to log (start state, per-substep ctrl) of every step (benchmarks)
        self.record_controls: list[tuple[np.ndarray, np.ndarray]] | None = None
        self._own_ranges = self.core.ranges  # the configured command process (set_commands(None) restores it)
        self._held: tuple[np.ndarray, np.ndarray | None] | None = None
        self._pending_restore: dict[str, np.ndarray] | None = None
        self._make_specs()

    @property
    def clock_index(self) -> int | None:
        """Index of the gait clock's sin in the observation (cos follows), or None without a clock."""
        return self.core.clock_index

    @property
    def command_index(self) -> int:
        """Index of the first of the 3 commands (vx, vy, yaw rate) in the observation."""
        return self.core.command_index

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        n, nu, dt = self.n, self.model.nu, self._dtype
        c = self.cfg.action_clip
        n_terms = len(self.core.term_names)
        self.observation_spec = Composite(
            observation=Unbounded((n, self.core.obs_dim), dtype=dt),
            reward_terms=Unbounded((n, n_terms), dtype=dt),
            joint_power=Unbounded((n, 1), dtype=dt),
            unstable=Categorical(2, (n, 1), dtype=torch.bool),
            shape=(n,),
        )
        self.action_spec = Bounded(-c, c, (n, nu), dtype=dt)
        self.reward_spec = Unbounded((n, 1), dtype=dt)
        self.done_spec = Composite(
            done=Categorical(2, (n, 1), dtype=torch.bool),
            terminated=Categorical(2, (n, 1), dtype=torch.bool),
            truncated=Categorical(2, (n, 1), dtype=torch.bool),
            shape=(n,),
        )

    def _t(self, x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x, dtype=self._dtype, device=self.device)

    def _b(self, x: np.ndarray) -> torch.Tensor:
        return torch.as_tensor(x.reshape(self.n, 1), dtype=torch.bool, device=self.device)

    # ------------------------------------------------------------------ reset
    def _reset_ids(self, ids: np.ndarray) -> None:
        if self.reset_callback is not None and ids.size:
            self.reset_callback(ids, self._state[ids, self._qpos_sl].copy())
        qpos, qvel = self.core.reset(ids, self.model.qpos0)
        self._state[ids] = self._template_state
        self._state[ids, 0] = 0.0
        self._state[ids, self._qpos_sl] = qpos
        self._state[ids, self._qvel_sl] = qvel
        if self._held is not None and ids.size:
            self._apply_held(ids)
        self._obs[ids] = self.core.observe(qpos, qvel, ids)
        self._terminated[ids] = False
        self._truncated[ids] = False

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        t0 = time.perf_counter()
        try:
            return self._reset_now(tensordict)
        finally:
            self.busy_s += time.perf_counter() - t0

    def _reset_now(self, tensordict: TensorDictBase | None) -> TensorDictBase:
        mask = None if tensordict is None else tensordict.get("_reset", None)
        if mask is None:
            ids = np.arange(self.n)
        else:
            ids = np.flatnonzero(mask.reshape(self.n).cpu().numpy())
        if self._pending_restore is not None and ids.size == self.n:
            self._restore(self._pending_restore)
            self._pending_restore = None
        else:
            self._reset_ids(ids)
        n_terms = len(self.core.term_names)
        return TensorDict(
            {
                "observation": self._t(self._obs),
                "reward_terms": torch.zeros((self.n, n_terms), dtype=self._dtype),
                "joint_power": torch.zeros((self.n, 1), dtype=self._dtype),
                "unstable": torch.zeros((self.n, 1), dtype=torch.bool),
                "done": self._b(self._terminated | self._truncated),
                "terminated": self._b(self._terminated),
                "truncated": self._b(self._truncated),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    # ------------------------------------------------------------------ step
    def physics_step(self, ctrl: np.ndarray) -> None:
        """Advance all N states by ``decimation`` substeps with per-substep controls (N, dec, nu)."""
        self._pool.rollout(
            self._models,
            self._datas,
            self._state,
            np.ascontiguousarray(ctrl),
            nstep=self.cfg.decimation,
            state=self._out_state,
            sensordata=self._out_sens,
            skip_checks=True,
        )

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        t0 = time.perf_counter()
        try:
            return self._step_now(tensordict)
        finally:
            self.busy_s += time.perf_counter() - t0

    def _step_now(self, tensordict: TensorDictBase) -> TensorDictBase:
        actions = tensordict.get("action").detach().cpu().numpy().astype(np.float64, copy=False)
        ctrl = self.core.controls(actions)
        if self.record_controls is not None:
            self.record_controls.append((self._state.copy(), ctrl))
        t_expected = self._state[:, 0] + self.cfg.decimation * self.cfg.dt
        self.physics_step(ctrl)
        new = self._out_state[:, -1]
        sens = self._out_sens[:, -1]
        finite = np.isfinite(new).all(axis=1) & np.isfinite(sens).all(axis=1)
        qvel = new[:, self._qvel_sl]
        with np.errstate(invalid="ignore"):
            fast = ~(np.abs(qvel) <= self.cfg.unstable_vel).all(axis=1)
        reset_by_mujoco = np.abs(new[:, 0] - t_expected) > 0.5 * self.cfg.dt
        bad = ~finite | fast | reset_by_mujoco
        self._state[:] = new
        if bad.any():
            self._state[bad] = self._template_state  # finite placeholder, replaced below
            sens = sens.copy()
            sens[bad] = 0.0
        res = self.core.post_step(self._state[:, self._qpos_sl], self._state[:, self._qvel_sl], sens)
        self._obs[:] = res.obs
        terminated, truncated = res.terminated.copy(), res.truncated.copy()
        reward, terms, power = res.reward, res.terms, res.joint_power
        if bad.any():
            ids = np.flatnonzero(bad)
            self.unstable_count += int(ids.size)
            self._reset_ids(ids)
            reward, terms, power = reward.copy(), terms.copy(), power.copy()
            reward[ids], terms[ids], power[ids] = 0.0, 0.0, 0.0
            terminated[ids], truncated[ids] = True, False
        self._terminated, self._truncated = terminated, truncated
        self.last_result = res
        return TensorDict(
            {
                "observation": self._t(self._obs),
                "reward": self._t(reward.reshape(self.n, 1)),
                "reward_terms": self._t(terms),
                "joint_power": self._t(power.reshape(self.n, 1)),
                "unstable": self._b(bad),
                "done": self._b(terminated | truncated),
                "terminated": self._b(terminated),
                "truncated": self._b(truncated),
            },
            batch_size=self.batch_size,
            device=self.device,
        )

    def _set_seed(self, seed: int | None) -> None:
        self._seed = 0 if seed is None else int(seed)
        self.core.rngs[:] = env_generators(self._seed, self.n)

    # ------------------------------------------------------------------ hooks
    def set_commands(self, commands: np.ndarray | None, heading: np.ndarray | None = None) -> torch.Tensor:
        """Hold fixed commands from now on (evaluation); returns the refreshed observations (N, obs_dim).

        ``commands`` is (3,) or (N, 3) = (vx m/s, vy m/s, yaw rate rad/s), held with no resampling
        (also across resets); with ``heading`` (N,) rad the yaw rate instead steers to that heading
        (heading mode). ``None`` restores the env's own command process (resampling, config heading
        mode) without touching the current commands. Put the returned observation into the
        tensordict of the next ``step``.
        """
        core = self.core
        if commands is None:
            core.ranges = core.commands.ranges = self._own_ranges
            self._held = None
            return self._t(self._obs)
        cmd = np.broadcast_to(np.asarray(commands, dtype=np.float64), (self.n, 3)).copy()
        head = None if heading is None else np.broadcast_to(np.asarray(heading, dtype=np.float64), (self.n,)).copy()
        ranges = dataclasses.replace(self._own_ranges, resample_steps=10**9, heading_mode=head is not None)
        core.ranges = core.commands.ranges = ranges
        self._held = (cmd, head)
        self._apply_held(np.arange(self.n))
        qpos, qvel = self.qpos_qvel()
        self._obs[:] = core.observe(qpos, qvel)
        return self._t(self._obs)

    def _apply_held(self, ids: np.ndarray) -> None:
        cmd, head = self._held
        c = self.core.commands.cmd
        c[ids, :3] = cmd[ids]
        c[ids, 3] = 0.0 if head is None else head[ids]
        if head is not None:
            qpos, _ = self.qpos_qvel()
            heading = yaw_from_quat(qpos[ids, self.index.base_qpos + 3 : self.index.base_qpos + 7])
            c[ids, 2] = heading_yaw_command(head[ids], heading, self.core.ranges)

    def snapshot(self) -> dict[str, torch.Tensor]:
        """Everything that determines the future of the batch, as tensors (checkpoint-safe).

        Physics state vectors, the core's bookkeeping (commands, actions, set-points, foot
        timers, episode steps), the current observations and done flags, each env's random
        generator state and, on a terrain curriculum, its levels and generator. With
        :meth:`restore_on_reset` a resumed training continues bit for bit.
        """
        core = self.core
        arrays = {
            "state": self._state,
            "obs": self._obs,
            "terminated": self._terminated,
            "truncated": self._truncated,
            "cmd": core.commands.cmd,
            "cmd_steps": core.commands.steps,
            "actions": core.actions,
            "last_actions": core.last_actions,
            "last_joint_vel": core.last_joint_vel,
            "setpoint": core.setpoint,
            "air_time": core.air_time,
            "stance_time": core.stance_time,
            "last_contact": core.last_contact,
            "episode_step": core.episode_step,
            "tracked_vel": core.tracked_vel,
            "rng": np.stack([_pcg64_to_bytes(r) for r in core.rngs]),
        }
        terrain = getattr(self, "terrain", None)  # a terrain curriculum's levels decide the next spawns
        if terrain is not None:
            arrays.update(terrain.snapshot_arrays())
        return {k: torch.from_numpy(np.array(v, copy=True)) for k, v in arrays.items()}

    def restore_on_reset(self, snapshot: dict[str, torch.Tensor]) -> None:
        """Make the next full reset restore ``snapshot`` (from :meth:`snapshot`) instead of new episodes."""
        if tuple(snapshot["state"].shape) != self._state.shape:
            raise ValueError(
                f"snapshot of shape {tuple(snapshot['state'].shape)} does not fit this env {self._state.shape}"
            )
        self._pending_restore = {k: v.numpy().copy() for k, v in snapshot.items()}

    def _restore(self, snap: dict[str, np.ndarray]) -> None:
        core = self.core
        self._state[:] = snap["state"]
        self._obs[:] = snap["obs"]
        self._terminated[:] = snap["terminated"]
        self._truncated[:] = snap["truncated"]
        core.commands.cmd[:] = snap["cmd"]
        core.commands.steps[:] = snap["cmd_steps"]
        for name in ("actions", "last_actions", "last_joint_vel", "setpoint", "air_time", "stance_time",
                     "tracked_vel"):
            setattr(core, name, snap[name].copy())
        core.last_contact = snap["last_contact"].astype(bool).copy()
        core.episode_step[:] = snap["episode_step"]
        for r, b in zip(core.rngs, snap["rng"]):
            _pcg64_from_bytes(r, b)
        terrain = getattr(self, "terrain", None)
        if terrain is not None and "terrain_levels" in snap:
            terrain.restore_arrays(snap)

    def physics_state(self) -> np.ndarray:
        """The (N, nstate) FULLPHYSICS state vectors (a view; tests and tools may edit it)."""
        return self._state

    def qpos_qvel(self) -> tuple[np.ndarray, np.ndarray]:
        """Views of qpos (N, nq) and qvel (N, nv) inside the state vectors."""
        return self._state[:, self._qpos_sl], self._state[:, self._qvel_sl]

    def close(self, *, raise_if_closed: bool = True) -> None:
        """Shut the rollout thread pool down."""
        if self._pool is not None and self._pool.rollout_ is not None:
            self._pool.close()
        try:
            super().close(raise_if_closed=raise_if_closed)
        except TypeError:
            super().close()


def _pcg64_to_bytes(rng: np.random.Generator) -> np.ndarray:
    """A PCG64 generator's full state as 37 bytes: state and increment (128-bit each), has_uint32, uinteger."""
    st = rng.bit_generator.state
    if st["bit_generator"] != "PCG64":
        raise ValueError(f"snapshot supports PCG64 generators, got {st['bit_generator']}")
    s, inc = st["state"]["state"], st["state"]["inc"]
    head = s.to_bytes(16, "little") + inc.to_bytes(16, "little")
    tail = bytes([int(st["has_uint32"])]) + int(st["uinteger"]).to_bytes(4, "little")
    return np.frombuffer(head + tail, dtype=np.uint8).copy()


def _pcg64_from_bytes(rng: np.random.Generator, b: np.ndarray) -> None:
    raw = bytes(np.asarray(b, dtype=np.uint8))
    rng.bit_generator.state = {
        "bit_generator": "PCG64",
        "state": {"state": int.from_bytes(raw[:16], "little"), "inc": int.from_bytes(raw[16:32], "little")},
        "has_uint32": raw[32],
        "uinteger": int.from_bytes(raw[33:37], "little"),
    }
