"""The PPO update (rsl_rl's ``PPO.update``): advantages, epochs of clipped-surrogate steps, the lr rule.

:class:`PPOUpdate` owns what changes the networks — :class:`torchrl.objectives.value.GAE`, the
:class:`~torchrl.objectives.ClipPPOLoss`, the Adam optimizer (the critic in a group of its own
with ``ppo.critic_lr``), the minibatch sampler and the learning-rate rule — and returns CleanRL's
diagnostics of each update as :class:`UpdateStats`. One call of :meth:`PPOUpdate.update` on a
collected batch:

1. **advantages** once per batch (as rsl_rl): GAE(γ, λ) bootstraps from ``V(next obs)`` unless
   ``("next", "terminated")``, so time-outs that are only ``truncated`` bootstrap;
2. **epochs** × minibatches drawn without replacement; per minibatch: the loss (clipped surrogate,
   optional value clipping, entropy bonus, critic × ``critic_coeff``, per-minibatch advantage
   normalisation), gradient-norm clipping, and — with ``lr_schedule="adaptive"`` — rsl_rl's KL
   rule applied before the step (lr ÷ 1.5 when KL > 2·target, × 1.5 when KL < target/2, within
   [lr_min, lr_max]; KL is the exact Gaussian KL between behaviour and current policy, or
   torchrl's sample estimate with ``kl_estimator="sample"``);
3. during the **critic warm-up** (the first ``critic_warmup_iters`` iterations) only the critic's
   loss is stepped: the actor and its log-std get no gradient and the lr rule rests.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

from t2r.config import PPOConfig
from t2r.errors import InputError
from t2r.rl.networks import ActorCritic, gaussian_kl

OBS_KEY = "observation"


@dataclass(frozen=True)
class UpdateStats:
    """CleanRL's per-update diagnostics (means over the update's minibatches; NaN when not measured)."""

    policy_loss: float  # clipped-surrogate loss
    value_loss: float  # critic loss × critic_coeff
    entropy: float  # policy entropy (estimate)
    approx_kl: float  # torchrl's sample KL estimate (CleanRL's approx_kl)
    clip_fraction: float  # share of the last minibatch whose ratio left 1 ± clip_epsilon after the update
    explained_variance: float  # 1 − Var(target − V) / Var(target) of the batch, before the update
    lr: float  # the actor's lr after the update
    kl: float  # mean KL the lr rule saw (NaN with a fixed lr or during the critic warm-up)
    #: exact KL(behaviour ‖ learner) before the update, on a strided subset of the batch
    #: (:func:`lag_kl_estimate`): 0 in line, the policy lag of one update with ``ppo.async_collection``
    lag_kl: float = float("nan")

    def as_dict(self) -> dict[str, float]:
        """The stats as a plain dict (the learning curve's columns)."""
        return asdict(self)


# --------------------------------------------------------------------------- building blocks
def make_advantage(critic, cfg: PPOConfig) -> GAE:
    """GAE(γ, λ) on ``critic``: writes ``advantage`` and ``value_target`` into a batch.

    torchrl's GAE zeroes the bootstrap only where ``("next", "terminated")`` and cuts the λ-trace
    where ``("next", "done")``: a truncated step bootstraps from ``V(next observation)``.
    """
    return GAE(gamma=cfg.gamma, lmbda=cfg.lmbda, value_network=critic, average_gae=False)


def make_loss(ac: ActorCritic, cfg: PPOConfig) -> ClipPPOLoss:
    """The clipped-surrogate PPO loss with the config's coefficients (critic × critic_coeff)."""
    return ClipPPOLoss(
        ac.actor,
        ac.critic,
        clip_epsilon=cfg.clip_epsilon,
        entropy_coeff=cfg.entropy_coeff,
        critic_coeff=cfg.critic_coeff,
        loss_critic_type=cfg.loss_critic_type,
        normalize_advantage=cfg.normalize_advantage,
        clip_value=cfg.value_clip if cfg.value_clip > 0 else None,
    )


def make_optimizer(loss_module: ClipPPOLoss, cfg: PPOConfig) -> torch.optim.Adam:
    """Adam over actor and critic; the critic in a group of its own at ``cfg.critic_lr`` when set.

    rsl_rl steps both with the one KL-adapted lr. With a small action noise the KL rule drives that
    lr to ~1e-5 and the critic stops learning, so advantages rest on a stale value function; a
    fixed critic lr keeps the baseline current while the actor's step stays KL-limited.
    """
    actor, critic = [], []
    for name, param in loss_module.named_parameters():
        (critic if name.startswith("critic") else actor).append(param)
    if cfg.critic_lr is None:
        return torch.optim.Adam(actor + critic, lr=cfg.lr)
    return torch.optim.Adam([{"params": actor, "lr": cfg.lr, "name": "actor"},
                             {"params": critic, "lr": cfg.critic_lr, "name": "critic"}])


def set_actor_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
    """Set the (adaptive) lr of every group but a separate critic group."""
    for group in optimizer.param_groups:
        if group.get("name") != "critic":
            group["lr"] = lr


def adapt_lr(lr: float, kl: float, cfg: PPOConfig) -> float:
    """rsl_rl's KL rule: ÷1.5 when kl > 2·target, ×1.5 when kl < target/2, clipped to [lr_min, lr_max]."""
    if cfg.lr_schedule != "adaptive" or not math.isfinite(kl):
        return lr
    if kl > 2.0 * cfg.kl_target:
        lr = lr / 1.5
    elif kl < 0.5 * cfg.kl_target:
        lr = lr * 1.5
    return float(min(max(lr, cfg.lr_min), cfg.lr_max))


def minibatch_size(cfg: PPOConfig, frames_per_batch: int) -> int:
    """``cfg.minibatch_size`` or ``frames_per_batch // cfg.minibatches``; InputError when out of range."""
    size = cfg.minibatch_size or frames_per_batch // cfg.minibatches
    if not 1 <= size <= frames_per_batch:
        raise InputError(
            f"ppo.minibatch_size {size}: must be in 1..{frames_per_batch} (= envs × steps_per_env)"
        )
    return size


# --------------------------------------------------------------------------- diagnostics
def explained_variance(data: TensorDictBase) -> float:
    """1 − Var(value target − value) / Var(value target) of a batch after GAE (1 = perfect critic)."""
    target = data.get("value_target", None)
    value = data.get("state_value", None)
    if target is None or value is None:
        return float("nan")
    var = float(target.var())
    return float("nan") if var == 0 else 1.0 - float((target - value).var()) / var


@torch.no_grad()
def clip_fraction(ac: ActorCritic, batch: TensorDictBase, eps: float) -> float:
    """Share of samples whose probability ratio new/old policy lies outside 1 ± ``eps``."""
    old = batch.get("action_log_prob", None)
    if old is None:
        old = batch.get("sample_log_prob", None)
    if old is None:
        return float("nan")
    dist = ac.actor.get_dist(batch.select(OBS_KEY).clone(False))
    ratio = (dist.log_prob(batch["action"]) - old).exp()
    return float(((ratio - 1.0).abs() > eps).float().mean())


def policy_kl(ac: ActorCritic, batch: TensorDictBase) -> float:
    """Exact KL(behaviour ‖ current) of the pre-tanh Gaussians on a minibatch (no gradient)."""
    body = ac.actor.module[0]  # TensorDictModule: observation -> loc, scale
    with torch.no_grad():
        cur = body(batch.select(OBS_KEY).clone(False))
        return float(gaussian_kl(batch["loc"], batch["scale"], cur["loc"], cur["scale"]))


#: samples of a batch that :func:`lag_kl_estimate` reads (a whole batch's actor forward cost ~50 ms per iteration)
LAG_KL_SAMPLES = 512


def lag_kl_estimate(ac: ActorCritic, data: TensorDictBase) -> float:
    """:func:`policy_kl` on an evenly strided subset of ``LAG_KL_SAMPLES`` of the batch (no RNG drawn):
    the behaviour policy's distance from the learner's before an update."""
    flat = data.reshape(-1)
    return policy_kl(ac, flat[:: max(1, flat.numel() // LAG_KL_SAMPLES)])


def _mean(values: list[float]) -> float:
    return float(np.mean(values)) if values else float("nan")


# --------------------------------------------------------------------------- the update
class PPOUpdate:
    """Loss, optimizer and lr rule of one PPO run; :meth:`update` trains on a collected batch.

    Args:
        ac: the actor-critic (moved to ``device`` by the caller).
        cfg: the PPO config (coefficients, epochs, minibatches, lr rule, critic warm-up).
        frames_per_batch: samples per collected batch (envs × ``steps_per_env``).
        device: where the minibatch storage lives.
    """

    def __init__(self, ac: ActorCritic, cfg: PPOConfig, frames_per_batch: int, device: torch.device | str = "cpu"):
        self.ac, self.cfg = ac, cfg
        self.advantage = make_advantage(ac.critic, cfg)
        self.loss = make_loss(ac, cfg)
        self.optimizer = make_optimizer(self.loss, cfg)
        mb_size = minibatch_size(cfg, frames_per_batch)
        self.n_minibatches = frames_per_batch // mb_size
        self.buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(frames_per_batch, device=device),
            sampler=SamplerWithoutReplacement(drop_last=True),
            batch_size=mb_size,
        )
        self.lr = float(cfg.lr)

    def set_lr(self, lr: float) -> None:
        """Set the actor's lr (e.g. the adapted one of a resumed run)."""
        self.lr = float(lr)
        set_actor_lr(self.optimizer, self.lr)

    def actor_trains(self, iteration: int) -> bool:
        """Whether the actor gets gradients in ``iteration`` (1-based): not during the critic warm-up."""
        return iteration > self.cfg.critic_warmup_iters

    def update(self, data: TensorDictBase, iteration: int) -> UpdateStats:
        """Advantages of ``data`` (envs × steps), then ``epochs`` passes of minibatch steps; the diagnostics."""
        cfg, ac = self.cfg, self.ac
        with torch.no_grad():
            self.advantage(data)  # once per iteration, as rsl_rl
        explained = explained_variance(data)
        lag_kl = lag_kl_estimate(ac, data) if "loc" in data.keys() else float("nan")
        self.buffer.empty()
        self.buffer.extend(data.reshape(-1))
        actor_on = self.actor_trains(iteration)
        adaptive = cfg.lr_schedule == "adaptive" and actor_on
        kls: list[float] = []
        diag: dict[str, list[float]] = {"policy_loss": [], "value_loss": [], "entropy": [], "approx_kl": []}
        batch = None
        for _epoch in range(cfg.epochs):
            for _ in range(self.n_minibatches):
                batch = self.buffer.sample()
                losses = self.loss(batch)
                total = losses["loss_critic"]
                if actor_on:  # during the critic warm-up the actor (and its std) gets no gradient
                    total = total + losses["loss_objective"] + losses.get("loss_entropy", 0.0)
                diag["policy_loss"].append(float(losses["loss_objective"].detach()))
                diag["value_loss"].append(float(losses["loss_critic"].detach()))
                diag["approx_kl"].append(float(losses["kl_approx"]))
                if "entropy" in losses.keys():
                    diag["entropy"].append(float(losses["entropy"]))
                self.optimizer.zero_grad(set_to_none=True)
                total.backward()
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), cfg.max_grad_norm)
                if adaptive:  # KL of the pre-step policy, as rsl_rl, sets this step's lr
                    kl = policy_kl(ac, batch) if cfg.kl_estimator == "analytic" else float(losses["kl_approx"])
                    kls.append(kl)
                    self.set_lr(adapt_lr(self.lr, kl, cfg))
                self.optimizer.step()
        clipped = clip_fraction(ac, batch, cfg.clip_epsilon) if batch is not None else float("nan")
        return UpdateStats(
            policy_loss=_mean(diag["policy_loss"]), value_loss=_mean(diag["value_loss"]),
            entropy=_mean(diag["entropy"]), approx_kl=_mean(diag["approx_kl"]), clip_fraction=clipped,
            explained_variance=explained, lr=self.lr, kl=_mean(kls),
            lag_kl=lag_kl,
        )

    def state_dict(self) -> dict[str, Any]:
        """Optimizer state and lr (the networks are saved by the trainer)."""
        return {"optimizer": self.optimizer.state_dict(), "lr": self.lr}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` output (the optimizer first, then the lr on top of it)."""
        self.optimizer.load_state_dict(state["optimizer"])
        self.set_lr(state["lr"])
