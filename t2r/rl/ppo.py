"""PPO on torchrl building blocks, in the rsl_rl shape: a trainer loop, an update object, a typed state.

:func:`train` is the entry point; :class:`PPOTrainer` is the loop, readable top to bottom. One
iteration:

1. **collect** ``steps_per_env`` steps of every env with the stochastic policy
   (:class:`torchrl.collectors.Collector`, through :class:`~t2r.rl.collection.BatchSource`) and the
   returns of the episodes that finished; with ``ppo.async_collection`` the next batch is collected
   in a second thread while this one trains, at every iteration (a policy lag of one update; an
   evaluation first waits for that batch);
2. **update** — :class:`~t2r.rl.update.PPOUpdate`: GAE advantages, ``epochs`` passes of clipped-
   surrogate minibatch steps, the KL-adaptive (or fixed) lr, the critic warm-up; it returns CleanRL's
   diagnostics (:class:`~t2r.rl.update.UpdateStats`: policy/value loss, entropy, approx-KL, clip
   fraction, explained variance, lr);
3. **observation statistics** — the normaliser takes the batch (after the update, so the epochs
   saw one fixed normaliser);
4. **log** — a learning-curve row (the diagnostics included) and the progress callback;
5. **evaluate / keep best** — ``eval_fn`` every ``eval_every`` frames; with ``ppo.keep_best`` the
   best-scoring policy is kept, with ``ppo.patience`` training stops once it stops improving;
6. **checkpoint** every ``checkpoint_every_frames`` and at the end.

Everything but the networks and the optimizer lives in :class:`~t2r.rl.state.TrainState` (frames,
iteration, lr, curve, evaluations, keep-best, patience, RNG states), which is what a checkpoint
saves and what :meth:`PPOTrainer.resume` reads back.

The trainer is env-agnostic: any torchrl ``EnvBase`` with a flat ``"observation"`` entry and a
bounded continuous action (our batched MuJoCo env, or ``DMControlEnv`` wrapped to a flat
observation). One seed drives torch, numpy, python and the env; on CPU with one thread the same
seed gives bitwise the same result.

Exact resume: a checkpoint stores networks, optimizer, the train state and the per-env running
returns. Env state is generally not serialisable (torchrl's collector restarts trajectories on
load); an env that offers the optional *snapshot protocol* — ``snapshot() -> dict[str, Tensor]``
and ``restore_on_reset(snapshot)`` (the next full reset restores that state instead of drawing new
episodes) — is restored too, and then resumed training equals uninterrupted training bit for bit.
Without it, resume restarts the in-flight episodes.

Continuation: resuming a finished run with a larger ``ppo.total_frames`` (and otherwise the same
config) trains on to the new budget — what successive halving does with a genome that survives a
rung. The finished run's final evaluation is replayed when the longer run would have evaluated at
that frame too (the checkpoint keeps it and the RNG states after it), so continuing 50 → 100 %
equals training 100 % straight, and the frame count is the one a fresh run reaches.
"""

from __future__ import annotations

import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import torch
from torchrl.envs import EnvBase

from t2r.config import PPOConfig
from t2r.errors import InputError
from t2r.rl.checkpoint import (
    CHECKPOINT_NAME,
    POLICY_NAME,
    load_checkpoint,
    rng_state,
    save_checkpoint,
    save_policy,
    set_rng_state,
)
from t2r.rl.collection import BatchSource
from t2r.rl.networks import ActorCritic, make_actor_critic, policy_std
from t2r.rl.normalize import RunningMeanStd
from t2r.rl.state import BestPolicy, FinalEval, TrainState
from t2r.rl.update import (  # noqa: F401 - re-exported: the PPO building blocks' public home stays t2r.rl.ppo
    OBS_KEY,
    PPOUpdate,
    UpdateStats,
    adapt_lr,
    clip_fraction,
    explained_variance,
    make_advantage,
    make_loss,
    make_optimizer,
    set_actor_lr,
)

#: PPO config fields a resumed run may change: the rest must equal the checkpoint's
RESUME_MAY_CHANGE = frozenset({"total_frames", "log_every_iters", "threads", "checkpoint_every_frames", "compile",
                               "eval_every_frames"})


# --------------------------------------------------------------------------- results
@dataclass
class ProgressInfo:
    """What the progress callback receives after every ``cfg.log_every_iters`` iterations."""

    iteration: int
    frames: int
    total_frames: int
    wall_s: float
    frames_per_s: float
    eta_s: float
    mean_reward: float  # mean per-step reward of the last batch
    episode_return: float  # mean return of the episodes finished in the last batch (nan if none)
    lr: float
    kl: float
    eval: dict[str, Any] | None = None
    #: CleanRL's diagnostics of the last update (:class:`~t2r.rl.update.UpdateStats`)
    stats: UpdateStats | None = None


@dataclass
class TrainResult:
    """A finished (or stopped) training: the policy, its normaliser and the learning curve."""

    actor: Any  # ProbabilisticActor (normaliser inside; see networks.ActorCritic)
    critic: Any
    normalizer: torch.nn.Module
    # one row per iteration: frames, wall_s, mean_reward, episode_return, lr, kl, diagnostics, eval
    curve: list[dict[str, Any]]
    evals: list[dict[str, Any]]  # the eval rows only: {"frames", "wall_s", **metrics}
    frames: int
    iterations: int
    wall_s: float
    frames_per_s: float
    lr: float
    meta: dict[str, Any] = field(default_factory=dict)
    checkpoint_path: Path | None = None
    policy_path: Path | None = None
    best_eval: dict[str, Any] | None = None  # with cfg.keep_best: the eval row of the returned policy
    stopped_early: bool = False  # cfg.patience evaluations in a row found no better policy

    @property
    def normalizer_stats(self) -> dict[str, torch.Tensor]:
        """Mean, var and count of the observation normaliser (empty when normalisation is off)."""
        if isinstance(self.normalizer, RunningMeanStd):
            return {k: v.clone() for k, v in self.normalizer.state_dict().items()}
        return {}

    def policy_state(self) -> dict[str, torch.Tensor]:
        """The actor's state dict (normaliser buffers included)."""
        return self.actor.state_dict()


ProgressFn = Callable[[ProgressInfo], None]
EvalFn = Callable[[Any, int], dict[str, Any]]  # (actor, frames) -> metrics


# --------------------------------------------------------------------------- helpers
def _make_env(env_or_fn: EnvBase | Callable[[], EnvBase]) -> EnvBase:
    env = env_or_fn if isinstance(env_or_fn, EnvBase) else env_or_fn()
    if not isinstance(env, EnvBase):
        got = type(env).__name__
        raise InputError(f"train(): expected a torchrl EnvBase or a function returning one, got {got}")
    if OBS_KEY not in env.observation_spec.keys():
        keys = ", ".join(str(k) for k in env.observation_spec.keys())
        raise InputError(f"train(): env has no '{OBS_KEY}' entry (has {keys}); flatten it, e.g. CatTensors")
    return env


def seed_everything(seed: int, env: EnvBase | None = None) -> None:
    """Seed torch, numpy, python and (if given) the env from one integer."""
    torch.manual_seed(seed)
    np.random.seed(seed % 2**32)
    random.seed(seed)
    if env is not None:
        env.set_seed(seed)


def network_meta(cfg: PPOConfig, obs_dim: int, act_dim: int, clock_index: int | None = None,
                 command_index: int | None = None) -> dict[str, Any]:
    """What :func:`build_actor_critic_from_meta` needs to rebuild the networks of a policy file
    (``clock_index``/``command_index``: where the env's gait clock and commands sit in the observation,
    for a gait + feedback actor)."""
    phase = ({"phase_harmonics": cfg.phase_harmonics, "gait_hidden": list(cfg.gait_hidden), "clock_index": clock_index,
              "command_index": command_index} if cfg.phase_harmonics else {})
    explore = {"exploration": cfg.exploration} if cfg.exploration != "white" else {}  # older files: white
    return {
        "obs_dim": obs_dim,
        "act_dim": act_dim,
        "hidden": list(cfg.hidden),
        "critic_hidden": list(cfg.critic_hidden) if cfg.critic_hidden else None,
        "activation": cfg.activation,
        "obs_norm": cfg.obs_norm,
        "obs_clip": cfg.obs_clip,
        "init_log_std": cfg.init_log_std,
        **phase,
        **explore,
    }


def build_actor_critic_from_meta(meta: dict[str, Any], action_spec) -> ActorCritic:
    """Rebuild (untrained) networks from :func:`network_meta` output; load a state dict into ``.actor``."""
    return make_actor_critic(
        meta["obs_dim"],
        action_spec,
        hidden=meta["hidden"],
        critic_hidden=meta["critic_hidden"],
        activation=meta["activation"],
        obs_norm=meta["obs_norm"],
        obs_clip=meta["obs_clip"],
        init_log_std=meta["init_log_std"],
        phase_harmonics=int(meta.get("phase_harmonics", 0)),
        gait_hidden=meta.get("gait_hidden"),
        clock_index=meta.get("clock_index"),
        command_index=meta.get("command_index"),
        exploration=meta.get("exploration", "white"),
    )


def finished_returns(
    reward: torch.Tensor, done: torch.Tensor, running: torch.Tensor
) -> tuple[list[float], torch.Tensor]:
    """Episode returns completed in a batch ``(n_envs, T)``; ``running`` carries partial sums over batches."""
    running = running.clone()
    out: list[float] = []
    for t in range(reward.shape[1]):
        running += reward[:, t].double()
        d = done[:, t]
        if bool(d.any()):
            out.extend(running[d].tolist())
            running[d] = 0.0
    return out, running


# --------------------------------------------------------------------------- entry point
def train(
    env: EnvBase | Callable[[], EnvBase],
    cfg: PPOConfig,
    *,
    seed: int | None = None,
    progress: ProgressFn | None = None,
    checkpoint_dir: str | Path | None = None,
    resume_from: str | Path | None = None,
    eval_fn: EvalFn | None = None,
    eval_every: int | None = None,
    stop_after_frames: int | None = None,
    policy_extra: dict[str, Any] | None = None,
    init_actor: Callable[[ActorCritic], dict[str, Any] | None] | None = None,
) -> TrainResult:
    """Train a PPO policy on ``env`` (an env or a function making one) for ``cfg.total_frames`` frames.

    Args:
        seed: seeds everything (defaults to ``cfg.seed``).
        progress: called with a :class:`ProgressInfo` every ``cfg.log_every_iters`` iterations.
        checkpoint_dir: where ``checkpoint.pt`` (every ``cfg.checkpoint_every_frames`` and at the
            end) and ``policy.pt`` (at the end) are written.
        resume_from: a checkpoint file or folder to continue from: same env and config, except
            :data:`RESUME_MAY_CHANGE` — a larger ``total_frames`` continues a finished run.
        eval_fn: ``(actor, frames) -> metrics``, called every ``eval_every`` frames (default
            ``cfg.eval_every_frames``; 0 = only at the end) and at the end.
        stop_after_frames: stop (and checkpoint) once this many frames are done — an interruption.
        policy_extra: more weights_only-safe entries for the policy file's meta (e.g. the env's
            gait prior, without which the policy's actions mean something else).
        init_actor: called once with the freshly built networks before training (not on resume),
            e.g. behaviour cloning of a gait (:mod:`t2r.rl.imitation`) or a parent's weights; what
            it returns is kept in ``TrainResult.meta["init"]`` (and in the checkpoint, for resumes).

    Returns:
        a :class:`TrainResult`.
    """
    seed = cfg.seed if seed is None else int(seed)
    threads_before = torch.get_num_threads()
    if cfg.threads:
        torch.set_num_threads(cfg.threads)
    try:
        trainer = PPOTrainer(env, cfg, seed=seed, progress=progress, checkpoint_dir=checkpoint_dir,
                             eval_fn=eval_fn, eval_every=eval_every, stop_after_frames=stop_after_frames,
                             policy_extra=policy_extra, init_actor=init_actor, resume_from=resume_from)
        return trainer.run()
    finally:
        torch.set_num_threads(threads_before)


# --------------------------------------------------------------------------- trainer
class PPOTrainer:
    """One PPO training run: set up in ``__init__`` (fresh or from a checkpoint), trained by :meth:`run`.

    Arguments as :func:`train`'s (``seed`` resolved).
    """

    def __init__(self, env, cfg: PPOConfig, *, seed: int, progress: ProgressFn | None = None,
                 checkpoint_dir: str | Path | None = None, resume_from: str | Path | None = None,
                 eval_fn: EvalFn | None = None, eval_every: int | None = None, stop_after_frames: int | None = None,
                 policy_extra: dict[str, Any] | None = None,
                 init_actor: Callable[[ActorCritic], dict[str, Any] | None] | None = None) -> None:
        self.env = _make_env(env)
        seed_everything(seed, self.env)
        self.cfg, self.seed, self.device = cfg, seed, torch.device(cfg.device)
        self.progress, self.eval_fn, self.policy_extra = progress, eval_fn, policy_extra
        self.eval_every = cfg.eval_every_frames if eval_every is None else eval_every
        self.ckpt_dir = Path(checkpoint_dir) if checkpoint_dir is not None else None
        self.stop_frames = min(cfg.total_frames, stop_after_frames or cfg.total_frames)

        # networks, built from the same meta the policy file stores, so a saved policy always rebuilds exactly
        obs_dim = int(self.env.observation_spec[OBS_KEY].shape[-1])
        act_dim = int(self.env.action_spec.shape[-1])
        self.meta = network_meta(cfg, obs_dim, act_dim, getattr(self.env, "clock_index", None),
                                 getattr(self.env, "command_index", None))
        self.ac = build_actor_critic_from_meta(self.meta, self.env.action_spec)
        ckpt = load_checkpoint(resume_from) if resume_from is not None else None
        if ckpt is not None:
            _check_resumable(ckpt, cfg, seed, self.meta, resume_from)
        self.init_report = init_actor(self.ac) if init_actor is not None and ckpt is None else None
        self.ac.actor.to(self.device)
        self.ac.critic.to(self.device)

        # the update (loss, optimizer, lr rule) and the train state
        self.n_envs = max(1, self.env.batch_size.numel())
        self.frames_per_batch = self.n_envs * cfg.steps_per_env
        self.learner = PPOUpdate(self.ac, cfg, self.frames_per_batch, self.device)
        self.state = TrainState.fresh(cfg.lr, self.n_envs)
        rng = self.resume(ckpt) if ckpt is not None else None
        self.learner.set_lr(self.state.lr)

        st, fpb = self.state, self.frames_per_batch
        self.remaining = remaining = 0 if st.stopped_early else max(0, self.stop_frames - st.frames)
        self.source = BatchSource(self.env, self.ac.actor, fpb, remaining, ahead=cfg.async_collection, seed=seed,
                                  threads=cfg.threads, device=self.device, compile_policy=cfg.compile)
        if ckpt is not None:
            self.source.load_state_dict(ckpt)
        if rng is not None:
            set_rng_state(rng)  # after the collector's set-up, exactly where the checkpoint was taken

    # ------------------------------------------------------------------ resume
    def resume(self, ckpt: dict[str, Any]) -> dict[str, Any]:
        """Load networks, optimizer, train state and env snapshot from ``ckpt``; return the RNG states to restore.

        A finished run continued to a larger ``total_frames`` replays its final evaluation when one
        is due at that frame (as the longer run evaluates there), and then restarts from the RNG
        states after that evaluation.
        """
        self.ac.actor.load_state_dict(ckpt["actor"])
        self.ac.critic.load_state_dict(ckpt["critic"])
        self.learner.load_state_dict(ckpt)
        self.state = st = TrainState.from_dict(ckpt)
        self.init_report = ckpt.get("init_report")
        if ckpt.get("env_snapshot") is not None and _has_snapshot(self.env):
            self.env.restore_on_reset(ckpt["env_snapshot"])
        rng, final, st.final_eval = st.rng, st.final_eval, None
        if final is not None and self.cfg.total_frames > st.frames and not st.stopped_early:
            if self.eval_fn is not None and _crossed(st.frames, self.frames_per_batch, self.eval_every):
                self.record_eval(final.row)
                if st.curve:
                    st.curve[-1]["eval"] = final.row
                st.stopped_early = self.out_of_patience()
                rng = final.rng
        elif final is not None:
            st.final_eval = final  # not continued: a later continuation may still replay it
        return rng

    # ------------------------------------------------------------------ the loop
    def run(self) -> TrainResult:
        """Train until ``total_frames`` (or ``stop_after_frames``, or early stopping); then finish."""
        cfg, st = self.cfg, self.state
        if cfg.keep_best and self.eval_fn is not None and st.frames == 0:
            self.evaluate()  # the untrained policy (e.g. a cloned gait) is a candidate too
        # an env's own per-iteration metrics (read from its __dict__: batched torchrl envs forward
        # unknown attributes to their sub-envs)
        env_metrics = vars(self.env).get("metrics_fn")
        t_start = time.perf_counter()
        wall0, frames0 = st.wall_s, st.frames
        try:
            while self.remaining > 0:
                # ---- 1. collect (the batch in flight, or one now) and the episodes that finished
                data = self.source.take().to(self.device)
                st.frames += data.numel()
                st.iteration += 1
                reward = data["next", "reward"].reshape(self.n_envs, -1)
                done = data["next", "done"].reshape(self.n_envs, -1)
                returns, st.running_return = finished_returns(reward, done, st.running_return)
                extra = env_metrics() if env_metrics is not None else {}  # e.g. the terrain curriculum's levels
                self.source.prefetch()  # ppo.async_collection: the next batch is collected during this update

                # ---- 2. update: advantages, epochs × minibatches, lr rule, critic warm-up
                stats = self.learner.update(data, st.iteration)
                st.lr = stats.lr

                # ---- 3. observation statistics (after the update, so the epochs saw one fixed normaliser)
                if isinstance(self.ac.normalizer, RunningMeanStd):
                    self.ac.normalizer.update(data[OBS_KEY])

                # ---- 4. log
                st.wall_s = wall0 + time.perf_counter() - t_start
                fps = (st.frames - frames0) / max(st.wall_s - wall0, 1e-9)
                row = self.curve_row(reward, returns, stats)
                row.update(extra)

                # ---- 5. evaluate, keep the best, stop early; the final evaluation follows the loop, but
                # an interruption still runs the one due now, as the uninterrupted run does, so that
                # resuming replays the same evaluations
                last = st.frames >= self.stop_frames
                due = st.frames < cfg.total_frames and _crossed(st.frames, data.numel(), self.eval_every)
                if self.eval_fn is not None and due:
                    self.source.settle()  # nothing else runs during an evaluation
                    row["eval"] = self.evaluate()
                    if self.out_of_patience():
                        st.stopped_early = last = True  # the validation score stopped improving
                st.curve.append(row)
                if self.progress is not None and (st.iteration % cfg.log_every_iters == 0 or last):
                    self.report(row, fps, stats)

                # ---- 6. checkpoint
                due = _crossed(st.frames, data.numel(), cfg.checkpoint_every_frames)
                if self.ckpt_dir is not None and not last and due:
                    self.save()
                if last:
                    break
        except BaseException:
            self.source.shutdown()
            raise
        result = self.finish()  # its checkpoint keeps the batch collected ahead
        self.source.shutdown()
        return result

    def curve_row(self, reward: torch.Tensor, returns: list[float], stats: UpdateStats) -> dict[str, Any]:
        """The learning-curve row of the iteration just done (CleanRL's diagnostics included)."""
        st = self.state
        return {
            "iteration": st.iteration,
            "frames": st.frames,
            "wall_s": st.wall_s,
            "mean_reward": float(reward.mean()),
            # steps of exactly zero reward: with a total clipped at ≥ 0, the steps without a learning signal
            "zero_reward_frac": float((reward == 0).float().mean()),
            "episode_return": float(np.mean(returns)) if returns else float("nan"),
            "lr": st.lr,
            "kl": stats.kl,
            "action_std": policy_std(self.ac.actor),  # exploration noise (pre-tanh): what the entropy bonus grows
            "policy_loss": stats.policy_loss,
            "value_loss": stats.value_loss,
            "entropy": stats.entropy,
            "approx_kl": stats.approx_kl,
            "lag_kl": stats.lag_kl,
            "clip_fraction": stats.clip_fraction,
            "explained_variance": stats.explained_variance,
            "eval": None,
        }

    def report(self, row: dict[str, Any], fps: float, stats: UpdateStats) -> None:
        """Call the progress callback with the iteration's :class:`ProgressInfo`."""
        st = self.state
        eta = (self.cfg.total_frames - st.frames) / max(fps, 1e-9)
        self.progress(ProgressInfo(st.iteration, st.frames, self.cfg.total_frames, st.wall_s, fps, eta,
                                   row["mean_reward"], row["episode_return"], st.lr, row["kl"], row["eval"], stats))

    # ------------------------------------------------------------------ evaluation and keep-best
    def evaluate(self) -> dict[str, Any]:
        """Evaluate the current actor with ``eval_fn``; record the row (keep-best, patience) and return it."""
        st = self.state
        metrics = _plain(dict(self.eval_fn(self.ac.actor, st.frames)))
        row = {"frames": st.frames, "wall_s": st.wall_s, **metrics}
        self.record_eval(row)
        return row

    def record_eval(self, row: dict[str, Any]) -> None:
        """Append an evaluation row of the current actor; with ``keep_best`` keep it if it scores best."""
        cfg, st = self.cfg, self.state
        st.evals.append(row)
        if not cfg.keep_best:
            return
        if cfg.keep_best not in row:
            raise InputError(f"ppo.keep_best: the evaluation has no metric {cfg.keep_best!r}; "
                             f"choose one of {sorted(k for k, v in row.items() if isinstance(v, (int, float)))}")
        score = row[cfg.keep_best]
        if score is not None and (st.best is None or score > st.best.score):
            weights = {k: v.detach().clone() for k, v in self.ac.actor.state_dict().items()}
            st.best = BestPolicy(float(score), row, weights)
            st.since_best = 0
        else:
            st.since_best += 1

    def out_of_patience(self) -> bool:
        """Whether ``ppo.patience`` evaluations in a row found no better policy (early stopping)."""
        cfg = self.cfg
        return bool(cfg.keep_best and cfg.patience and self.state.since_best >= cfg.patience)

    # ------------------------------------------------------------------ checkpoint and end
    def save(self, state: TrainState | None = None) -> Path:
        """Write ``checkpoint.pt``: networks, optimizer and the train state (RNG states captured now unless given)."""
        if state is None:
            state = self.state
            state.capture_rng()
        snap = self.env.snapshot() if _has_snapshot(self.env) else None
        payload = {
            **state.to_dict(),
            **self.learner.state_dict(),
            "lr": state.lr,
            "actor": self.ac.actor.state_dict(),
            "critic": self.ac.critic.state_dict(),
            "env_snapshot": snap,
            **self.source.state_dict(),
            "meta": self.meta,
            "seed": self.seed,
            "ppo_config": self.cfg.model_dump(mode="json"),
            "init_report": _plain(self.init_report),
        }
        return save_checkpoint(self.ckpt_dir / CHECKPOINT_NAME, payload)

    def finish(self) -> TrainResult:
        """Final checkpoint, final evaluation, the kept policy, the policy file; the :class:`TrainResult`."""
        cfg, st = self.cfg, self.state
        self.source.settle()
        ckpt_path = policy_path = None
        finished = st.frames >= cfg.total_frames or st.stopped_early
        if self.ckpt_dir is not None:
            ckpt_path = self.save()
        if self.eval_fn is not None and finished and not st.stopped_early:
            before = st.copy()  # what a longer run holds at this frame, before its evaluation here
            final = self.evaluate()
            if st.curve:
                st.curve[-1]["eval"] = final
            if ckpt_path is not None:  # a continuation to a larger budget may replay this evaluation
                before.final_eval = FinalEval(final, rng_state())
                self.save(before)
        best_eval = None
        if cfg.keep_best and st.best is not None and finished:
            self.ac.actor.load_state_dict(st.best.actor)  # the checkpoint keeps the last state for resuming
            best_eval = st.best.row
        if self.ckpt_dir is not None:
            policy_path = save_policy(self.ckpt_dir / POLICY_NAME, self.ac.actor.state_dict(),
                                      {**self.meta, **(self.policy_extra or {})})
        wall = st.wall_s
        return TrainResult(
            actor=self.ac.actor,
            critic=self.ac.critic,
            normalizer=self.ac.normalizer,
            curve=st.curve,
            evals=st.evals,
            frames=st.frames,
            iterations=st.iteration,
            wall_s=wall,
            frames_per_s=st.frames / wall if wall > 0 else float("nan"),
            lr=st.lr,
            meta={**self.meta, "init": self.init_report} if self.init_report is not None else self.meta,
            checkpoint_path=ckpt_path,
            policy_path=policy_path,
            best_eval=best_eval,
            stopped_early=bool(st.stopped_early),
        )


def _check_resumable(ckpt: dict[str, Any], cfg: PPOConfig, seed: int, meta: dict[str, Any], where) -> None:
    """InputError unless ``ckpt`` was trained with this seed, these networks and this config (but
    :data:`RESUME_MAY_CHANGE`); checkpoints older than the stored config are checked on networks only."""
    if ckpt.get("meta") is not None and ckpt["meta"] != meta:
        diff = sorted(k for k in meta if ckpt["meta"].get(k) != meta[k])
        raise InputError(f"{where}: the checkpoint's networks differ from this config's ({', '.join(diff)}); "
                         "resume with the config it was trained with")
    if ckpt.get("seed") is not None and int(ckpt["seed"]) != seed:
        raise InputError(f"{where}: the checkpoint was trained with seed {ckpt['seed']}, not {seed}")
    saved = ckpt.get("ppo_config")
    if saved is None:
        return
    mine = cfg.model_dump(mode="json")
    saved = {**type(cfg)().model_dump(mode="json"), **saved}  # a field newer than the checkpoint: its default
    diff = sorted(k for k in set(saved) | set(mine) if k not in RESUME_MAY_CHANGE and saved.get(k) != mine.get(k))
    if diff:
        shown = ", ".join(f"ppo.{k} {saved.get(k)!r} → {mine.get(k)!r}" for k in diff[:4])
        raise InputError(f"{where}: the checkpoint was trained with another PPO config ({shown}); only "
                         f"{', '.join(sorted(RESUME_MAY_CHANGE))} may change on resume")


def _has_snapshot(env) -> bool:
    """Whether ``env``'s class implements the snapshot protocol (looked up on the class: batched
    torchrl envs forward unknown attributes to their sub-envs, recursively)."""
    return callable(getattr(type(env), "snapshot", None)) and callable(getattr(type(env), "restore_on_reset", None))


def _crossed(frames: int, step: int, every: int) -> bool:
    """True when ``frames - step → frames`` crosses a multiple of ``every`` (never when every = 0)."""
    return bool(every) and frames // every > (frames - step) // every


def _plain(obj: Any) -> Any:
    """numpy/torch scalars and arrays → python numbers and lists (checkpoints load with weights_only)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.ndarray, torch.Tensor)):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj
