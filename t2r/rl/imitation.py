"""Behaviour cloning of an open-loop gait into the policy network (the network then acts alone).

The gait search (:mod:`t2r.sim.gait_search`) finds one periodic joint pattern per direction; a
:class:`~t2r.sim.gait_prior.GaitPrior` plays them by command and clock phase. Instead of adding
that pattern to the policy's targets (a residual policy, where the network never owns the gait),
:func:`clone_gait` teaches the actor network to output it: the env runs *without* the prior but
with its clock in the observation, the "expert" action is the prior's joint offsets divided by the
action scale, and the actor's deterministic action is regressed onto it. PPO then starts from a
network that already walks and whose every output it may change.

The demonstrations are collected DART-style (Laskey et al. 2017): the env is driven by the expert
action plus Gaussian noise of ``noise`` rad, so the network also sees the states just off the
expert's path and learns the expert's action there. Then ``dagger_rounds`` rounds of DAgger (Ross
et al. 2011): the network itself drives the env, the expert labels every state the network
visits, and the network is refitted on all the data so far, so it learns to recover from its own
mistakes instead of compounding them (a clone fitted to 0.05 rad can still walk a fraction of its
expert's distance). The expert is a function of what the network observes (clock, command), the
prior's steering included, so the network can represent it exactly.

A gait + feedback actor (:mod:`t2r.rl.networks`) fits its gait network, a function of the command and
the clock alone. One collection holds only as many commands as envs (a command lasts
``sim.resampling_s``, longer than a collection), so every collected row also gets a copy with a fresh
command from the training distribution and a random clock, labelled by the expert
(:func:`command_augmented`): the gait network then sees ≈ as many commands as samples.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from t2r.rl.networks import ActorCritic, GaitFeedbackHead, imitation_parameters
from t2r.rl.normalize import RunningMeanStd


@dataclass(frozen=True)
class CloneReport:
    """What :func:`clone_gait` did: samples, fit error (in actions and in rad) and time."""

    samples: int
    epochs: int
    mse_action: float  # mean squared error of the cloned action, in action units
    rms_rad: float  # root-mean-square error of the cloned joint target, rad
    wall_s: float
    dagger_rounds: int = 0
    #: per DAgger round: rms (rad) of the network's own actions against the expert's on the states it drove to
    dagger_rms_rad: tuple[float, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {"samples": self.samples, "epochs": self.epochs, "mse_action": self.mse_action,
                "rms_rad": self.rms_rad, "wall_s": self.wall_s, "dagger_rounds": self.dagger_rounds,
                "dagger_rms_rad": list(self.dagger_rms_rad)}


def expert_actions(env, prior, steps: np.ndarray | None = None, cmd: np.ndarray | None = None) -> np.ndarray:
    """The prior's joint offsets as actions (N, nu), at the env's clock after ``steps`` control steps and commands
    ``cmd`` (default: the env's current ones)."""
    core = env.core
    steps = core.episode_step if steps is None else steps
    cmd = core.commands.cmd if cmd is None else cmd
    offsets = prior.offsets(core.gait_phase(steps), cmd)
    return np.clip(offsets / core.cfg.action_scale, -0.98 * core.cfg.action_clip, 0.98 * core.cfg.action_clip)


def collect_demonstrations(env, prior, steps: int, *, noise: float = 0.05, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """(observations, expert actions) over ``steps`` control steps of every env of ``env``.

    ``env`` is a batched env without a gait prior; the prior's patterns drive it (plus noise,
    in rad of joint target) and label every visited observation.
    """
    rng = np.random.default_rng(seed)
    scale = env.core.cfg.action_scale
    obs, acts = [], []
    td = env.reset()
    for _ in range(steps):
        expert = expert_actions(env, prior)
        obs.append(td["observation"].clone())
        acts.append(torch.as_tensor(expert, dtype=torch.float32))
        played = expert + rng.normal(0.0, noise / scale, expert.shape)
        td.set("action", torch.as_tensor(played, dtype=torch.float32))
        _, td = env.step_and_maybe_reset(td)
    return torch.cat(obs), torch.cat(acts)


def command_augmented(env, prior, obs: torch.Tensor, *, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    """Copies of observations ``obs`` (B, obs_dim) of ``env`` with the command and the clock re-drawn — each
    command from the env's training distribution (:func:`~t2r.sim.commands.sample_command`; a heading target
    becomes the yaw rate heading mode would ask for, from a heading error within the draw's range), each clock
    at a uniform step of an episode, the columns after the clock (the prior's blend weights) recomputed by the
    env for them — and the expert's actions for them."""
    from t2r.sim.commands import heading_yaw_command, sample_command

    core = env.core
    rng = np.random.default_rng(seed)
    cmd = np.stack([sample_command(rng, core.ranges) for _ in range(obs.shape[0])])
    held = ~np.isnan(cmd[:, 3])
    cmd[held, 2] = heading_yaw_command(cmd[held, 3], np.zeros(int(held.sum())), core.ranges)
    steps = rng.integers(0, core.max_steps, obs.shape[0])
    out = obs.clone()
    c, k = env.command_index, env.clock_index
    out[:, c : c + 3] = torch.as_tensor(cmd[:, :3] * np.asarray(core.cfg.obs_commands), dtype=out.dtype)
    out[:, k:] = torch.as_tensor(core.extra_features(steps, cmd), dtype=out.dtype)
    return out, torch.as_tensor(expert_actions(env, prior, steps, cmd), dtype=torch.float32)


def collect_on_policy(env, ac: ActorCritic, prior, steps: int) -> tuple[torch.Tensor, torch.Tensor, float]:
    """(observations, expert actions, rms of the network's actions against the expert's, rad) over ``steps``
    control steps of every env of ``env``, driven by the network's deterministic action (a DAgger round)."""
    scale = env.core.cfg.action_scale
    obs, acts, sq = [], [], 0.0
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(steps):
            expert = torch.as_tensor(expert_actions(env, prior), dtype=torch.float32)
            obs.append(td["observation"].clone())
            acts.append(expert)
            td = ac.actor(td)
            sq += float((td["action"] - expert).square().mean())
            _, td = env.step_and_maybe_reset(td)
    return torch.cat(obs), torch.cat(acts), float(np.sqrt(sq / max(steps, 1))) * scale


def fit_actor(ac: ActorCritic, obs: torch.Tensor, actions: torch.Tensor, *, epochs: int = 30, lr: float = 1e-3,
              batch: int = 4096, seed: int = 0, normalizer_obs: torch.Tensor | None = None) -> float:
    """Regress the actor's deterministic action onto ``actions``; returns the final MSE (action units).

    The observation normaliser takes the statistics of ``normalizer_obs`` (default: ``obs``; the new
    samples only, when refitting on aggregated data) first (PPO's running update continues from them).
    A gait + feedback actor fits its gait network only (:func:`~t2r.rl.networks.imitation_parameters`).
    """
    if isinstance(ac.normalizer, RunningMeanStd):
        ac.normalizer.update(obs if normalizer_obs is None else normalizer_obs)
    params = imitation_parameters(ac.actor)
    opt = torch.optim.Adam(params, lr=lr)
    gen = torch.Generator().manual_seed(seed)
    n = obs.shape[0]
    last = float("nan")
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        for _ in range(epochs):
            perm = torch.randperm(n, generator=gen)
            total = 0.0
            for i in range(0, n, batch):
                idx = perm[i : i + batch]
                td = TensorDict({ac.obs_key: obs[idx]}, batch_size=[idx.numel()])
                pred = ac.actor(td)["action"]
                loss = (pred - actions[idx]).square().mean()
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total += float(loss.detach()) * idx.numel()
            last = total / n
    return last


def clone_gait(ac: ActorCritic, env, prior, *, steps: int, epochs: int = 30, noise: float = 0.05,
               lr: float = 1e-3, batch: int = 4096, seed: int = 0, dagger_rounds: int = 0) -> CloneReport:
    """Collect demonstrations of ``prior`` on ``env`` and fit ``ac``'s actor to them (in place), then
    ``dagger_rounds`` DAgger rounds (the module doc)."""
    t0 = time.perf_counter()
    augment = any(isinstance(m, GaitFeedbackHead) for m in ac.actor.modules())

    def with_copies(o: torch.Tensor, a: torch.Tensor, r: int) -> tuple[torch.Tensor, torch.Tensor]:
        if not augment:
            return o, a
        o2, a2 = command_augmented(env, prior, o, seed=seed + 1000 + r)
        return torch.cat([o, o2]), torch.cat([a, a2])

    real, acts = collect_demonstrations(env, prior, steps, noise=noise, seed=seed)
    obs, acts = with_copies(real, acts, 0)
    mse = fit_actor(ac, obs, acts, epochs=epochs, lr=lr, batch=batch, seed=seed, normalizer_obs=real)
    own_rms = []
    for r in range(dagger_rounds):
        new_obs, new_acts, rms = collect_on_policy(env, ac, prior, steps)
        own_rms.append(round(rms, 4))
        more_obs, more_acts = with_copies(new_obs, new_acts, r + 1)
        obs, acts = torch.cat([obs, more_obs]), torch.cat([acts, more_acts])
        mse = fit_actor(ac, obs, acts, epochs=epochs, lr=lr, batch=batch, seed=seed + 1 + r, normalizer_obs=new_obs)
    scale = env.core.cfg.action_scale
    return CloneReport(samples=int(obs.shape[0]), epochs=epochs, mse_action=mse,
                       rms_rad=float(np.sqrt(mse)) * scale, wall_s=time.perf_counter() - t0,
                       dagger_rounds=dagger_rounds, dagger_rms_rad=tuple(own_rms))
