"""The locomotion protocol: how a robot is trained and judged, shared by `t2r train` and `t2r bench learn`.

One place decides:

* **the envs** — the batched env of the robot, with the gait prior added to the policy's targets
  (``sim.gait_prior.use = "residual"``) or not (``"clone"``: the network is behaviour-cloned from
  the prior and then acts alone, :mod:`t2r.rl.imitation`);
* **the episodes** — training envs are seeded ``seed``; validation episodes (which choose the
  kept policy, ``ppo.keep_best``) ``seed + VALIDATION_SEED``; test episodes (which report it)
  ``seed + TEST_SEED``, other reset noise than the validation's;
* **the evaluation** — :func:`~t2r.rl.evaluate.locomotion_eval`: the 20 s forward test at
  0.3 m/s, the command grid and, on test episodes, the reachable grid;
* **the baselines** — on the same test episodes: ``zero_action``, ``random_action`` and, when a
  gait search ran, ``open_loop`` (the prior the network is cloned from, played with no policy:
  the searched patterns, steered by the yaw command when steering was calibrated, or its library of
  measured gaits) and ``open_loop_search`` (the searched patterns alone by the dominant blend; only
  when the prior steers or plays a library);
* **where the actions come from** — ``action_source``: ``"policy"`` when the network alone
  outputs the joint targets, ``"policy+gait_prior"`` for a residual on the open-loop prior.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Callable

import torch

from t2r.config import EvaluationConfig, SimConfig, TerrainConfig
from t2r.errors import InputError
from t2r.rl.evaluate import TEST_SEED, VALIDATION_SEED, forward_test, locomotion_eval, reachable_grid

#: baseline name → actor kind of :class:`ScriptedActor` and which gait prior plays under it (None, the
#: protocol's ``"prior"``, or its ``"search"`` copy)
BASELINES = {"zero_action": ("zero", None), "random_action": ("random", None), "open_loop": ("zero", "prior"),
             "open_loop_search": ("zero", "search")}


class ScriptedActor:
    """A policy that ignores its observation: zero actions, or uniform random ones over the action spec."""

    def __init__(self, action_spec, kind: str, seed: int = 0) -> None:
        if kind not in ("zero", "random"):
            raise InputError(f"baseline {kind!r}: choose 'zero' or 'random'")
        act_dim = int(action_spec.shape[-1])
        self.low = torch.as_tensor(action_spec.space.low, dtype=torch.float32).reshape(-1)[-act_dim:]
        self.high = torch.as_tensor(action_spec.space.high, dtype=torch.float32).reshape(-1)[-act_dim:]
        self.kind = kind
        self.gen = torch.Generator().manual_seed(seed)

    def __call__(self, td):
        shape = tuple(td.batch_size) + tuple(self.low.shape)
        if self.kind == "zero":
            a = torch.zeros(shape)
        else:
            a = self.low + (self.high - self.low) * torch.rand(shape, generator=self.gen)
        return td.set("action", a)


class LocomotionProtocol:
    """Envs, episodes, evaluations and baselines of one robot (see the module doc)."""

    def __init__(self, urdf: str | Path, sim: SimConfig, seed: int, prior=None, *, vx: float = 0.3,
                 seconds: float | None = None, grid: bool = True, terrain: TerrainConfig | None = None,
                 evaluation: EvaluationConfig | None = None) -> None:
        self.urdf, self.sim, self.seed, self.prior = Path(urdf), sim, int(seed), prior
        #: what validation and test measure (the command grid, which baselines)
        self.evaluation = evaluation if evaluation is not None else EvaluationConfig()
        #: with ``terrain.kind == "curriculum"`` training runs on the arena with promotion/demotion
        self.terrain = terrain if terrain is not None and terrain.kind == "curriculum" else None
        self.terrain_env = None  # the TerrainEnv of training, once built
        self.vx, self.grid = vx, grid
        self.seconds = float(sim.episode_s if seconds is None else seconds)  # evaluation episode length
        self.clone = prior is not None and sim.gait_prior.use == "clone"
        if self.clone and abs(float(prior.freq_hz) - float(sim.gait_clock_hz)) > 1e-9:
            raise InputError(f"sim.gait_clock_hz {sim.gait_clock_hz}: the cloned gait runs at {prior.freq_hz} Hz")
        #: the prior inside the training/evaluation envs (None when the network acts alone)
        self.env_prior = None if self.clone else prior

    @property
    def action_source(self) -> str:
        """``"policy"`` when the network alone outputs the joint targets, else ``"policy+gait_prior"``."""
        return "policy" if self.env_prior is None else "policy+gait_prior"

    @property
    def search_prior(self):
        """The searched patterns alone (dominant blend, no steering, no library), or None when the prior is
        just that (or absent)."""
        if self.prior is None or not (self.prior.steer_gain or self.prior.blend == "library"):
            return None
        import dataclasses

        return dataclasses.replace(self.prior, steer_gain=0.0, blend="dominant", library=(), lattice=None)

    def make_env(self, n: int, episodes_seed: int = 0, *, with_prior=None):
        """A batched env of ``n`` envs seeded ``seed + episodes_seed``; ``with_prior`` overrides the protocol's
        prior: True (the protocol's prior), False (none) or a :class:`~t2r.sim.gait_prior.GaitPrior`."""
        from t2r.sim.batched import BatchedLocomotionEnv

        if with_prior is None:
            prior = self.env_prior
        elif isinstance(with_prior, bool):
            prior = self.prior if with_prior else None
        else:
            prior = with_prior
        return BatchedLocomotionEnv(self.urdf, self.sim, n, seed=self.seed + episodes_seed, gait_prior=prior)

    def training_env(self):
        """The env PPO collects from (``sim.n_envs`` envs; on the curriculum arena with ``terrain``)."""
        if self.terrain is None:
            return self.make_env(self.sim.n_envs)
        from t2r.sim.terrain_env import make_terrain_env

        self.terrain_env = make_terrain_env(self.urdf, self.sim, self.terrain, self.sim.n_envs, seed=self.seed,
                                            gait_prior=self.env_prior)
        return self.terrain_env.env

    def terrain_summary(self, actor) -> dict[str, Any]:
        """``{"terrain": {mean_level, by_type, eval}}`` after curriculum training (empty without it).

        ``eval`` is the forward test of ``actor`` on one tile of each terrain type at
        ``terrain.eval_level``, test episodes; ``mean_level``/``by_type`` are the levels at the end.
        """
        if self.terrain_env is None:
            return {}
        import numpy as np

        from t2r.rl.evaluate import record_batched, summarize
        from t2r.sim.terrain_env import tiles_env

        te, cfg = self.terrain_env, self.terrain
        level = min(cfg.eval_level, cfg.levels - 1)
        types = list(dict.fromkeys(te.arena.column_types))
        per = 8  # episodes per terrain type
        tiles = [(level, te.arena.column_types.index(t)) for t in types for _ in range(per)]
        env, _ = tiles_env(self.urdf, self.sim, cfg, tiles, seed=self.seed + TEST_SEED, arena_seed=self.seed,
                           gait_prior=self.env_prior)
        try:
            steps = int(round(self.seconds / env.core.control_dt))
            trajs = record_batched(env, actor, steps, np.array([self.vx, 0.0, 0.0]), heading=np.zeros(env.n))
        finally:
            env.close()
        rows = [summarize(t, speed_limit=self.sim.velocity) for t in trajs]
        per_type: dict[str, Any] = {}
        for k, name in enumerate(types):
            mine = rows[k * per : (k + 1) * per]
            per_type[name] = {"distance_m": float(np.mean([r["distance_m"] for r in mine])),
                              "lateral_m": float(np.mean([r["lateral_m"] for r in mine])),
                              "falls": int(sum(r["falls"] for r in mine))}
        return {"terrain": {"mean_level": te.mean_level(), "by_type": te.levels_by_type(), "eval_level": level,
                            "eval": per_type}}

    def init_actor(self, progress: Callable | None = None) -> Callable | None:
        """``ppo.train``'s ``init_actor`` hook: behaviour cloning of the prior in clone mode, else None."""
        if not self.clone:
            return None
        from t2r.rl.imitation import clone_gait

        gp = self.sim.gait_prior

        def init(ac) -> dict[str, Any]:
            env = self.make_env(self.sim.n_envs, episodes_seed=1)
            try:
                rep = clone_gait(ac, env, self.prior, steps=gp.clone_steps, epochs=gp.clone_epochs,
                                 noise=gp.clone_noise, batch=gp.clone_batch, seed=self.seed,
                                 dagger_rounds=gp.dagger_rounds)
            finally:
                env.close()
            if progress is not None:
                dag = (f", DAgger rounds' own-state rms {list(rep.dagger_rms_rad)} rad" if rep.dagger_rounds else "")
                progress(f"gait cloned into the policy: {rep.samples} samples, rms {rep.rms_rad:.3f} rad{dag}, "
                         f"{rep.wall_s:.0f} s")
            return {"clone": rep.to_dict()}

        return init

    def evaluate(self, actor, episodes_seed: int, *, reachable: bool = False, with_prior: bool | None = None,
                 forward_only: bool = False, grid=None) -> dict[str, Any]:
        """:func:`~t2r.rl.evaluate.locomotion_eval` of ``actor`` on episodes ``episodes_seed``."""
        def envs(n: int):
            return self.make_env(n, episodes_seed, with_prior=with_prior)

        if forward_only or not self.grid:
            return forward_test(envs, actor, speed_limit=self.sim.velocity, vx=self.vx, seconds=self.seconds)
        reach = self.prior.reach_xy() if self.prior is not None else None
        return locomotion_eval(envs, actor, speed_limit=self.sim.velocity, vx=self.vx, seconds=self.seconds,
                               reach_xy=reach, reachable=reachable, play_grid=self.evaluation.command_grid,
                               grid=grid)

    def validate(self, actor, _frames: int = 0) -> dict[str, Any]:
        """The validation evaluation (chooses the kept policy), on ``evaluation.validation_grid``."""
        grid = reachable_grid() if self.evaluation.validation_grid == "reachable" else None
        return self.evaluate(actor, VALIDATION_SEED, grid=grid)

    def test(self, actor) -> dict[str, Any]:
        """The held-out test evaluation (reports the kept policy), reachable grid included."""
        return self.evaluate(actor, TEST_SEED, reachable=self.grid)

    def baselines(self, *, forward_only: bool = False) -> dict[str, dict[str, Any]]:
        """The ``evaluation.baselines`` (``zero_action``, ``random_action``, ``open_loop`` — the latter only
        with a prior) on the test episodes."""
        probe = self.make_env(1)
        spec = probe.action_spec
        probe.close()
        out: dict[str, dict[str, Any]] = {}
        priors = {None: False, "prior": self.prior, "search": self.search_prior}
        for name, (kind, which) in BASELINES.items():
            with_prior = priors[which]
            if name not in self.evaluation.baselines or with_prior is None:
                continue
            t0 = time.perf_counter()
            row = self.evaluate(ScriptedActor(spec, kind, self.seed), TEST_SEED, reachable=self.grid and not forward_only,
                                with_prior=with_prior, forward_only=forward_only)
            row["eval_s"] = round(time.perf_counter() - t0, 2)
            out[name] = row
        return out


def improvement_goals(trained: dict[str, Any], baselines: dict[str, dict[str, Any]]) -> dict[str, bool]:
    """Whether the policy beats the open-loop gait on reachable tracking by ≥ 30 %, and whether the reward pays
    standing still far less than walking: the zero action's forward-test return at most half the open-loop
    gait's (the kept policy's without a gait search). Each goal only when its figures were measured."""
    goals: dict[str, bool] = {}
    ol = baselines.get("open_loop", {}).get("reachable_vel_error_mps")
    mine = trained.get("reachable_vel_error_mps")
    if ol is not None and mine is not None:
        goals["reachable_30pct_below_open_loop"] = mine <= 0.7 * ol
    stand = baselines.get("zero_action", {}).get("mean_return")
    walk = baselines.get("open_loop", trained).get("mean_return")
    if stand is not None and walk is not None:
        goals["zero_action_return_below_half_walking"] = stand <= 0.5 * walk
    return goals
