"""Actor and critic networks for PPO (torchrl modules).

Actor: observation → :class:`~t2r.rl.normalize.RunningMeanStd` → MLP → loc, with a
state-independent log-std (:class:`tensordict.nn.AddStateIndependentNormalScale`) → a
:class:`torchrl.modules.TanhNormal` bounded by the action spec. Critic: the *same* normaliser
instance → MLP → ``state_value``. The paper's networks are ELU MLPs of [512, 256, 128]
(``paper`` preset); smaller presets size them for a CPU.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import torch
from tensordict.nn import AddStateIndependentNormalScale, TensorDictModule
from torch import nn
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator

from t2r.errors import InputError
from t2r.rl.normalize import RunningMeanStd

#: Hidden activations by config name.
ACTIVATIONS: dict[str, Callable[[], type[nn.Module]]] = {
    "elu": lambda: nn.ELU,
    "relu": lambda: nn.ReLU,
    "tanh": lambda: nn.Tanh,
}


@dataclass
class ActorCritic:
    """The modules PPO trains: ``actor`` (a ProbabilisticActor), ``critic`` and their shared normaliser."""

    actor: ProbabilisticActor
    critic: ValueOperator
    normalizer: nn.Module  # RunningMeanStd, or nn.Identity when observation normalisation is off
    obs_key: str = "observation"


def _mlp(in_dim: int, out_dim: int, hidden: list[int], activation: str) -> MLP:
    if activation not in ACTIVATIONS:
        raise InputError(f"ppo.activation {activation!r}: unknown; choose one of {sorted(ACTIVATIONS)}")
    act = ACTIVATIONS[activation]()
    return MLP(in_features=in_dim, out_features=out_dim, num_cells=list(hidden), activation_class=act)


def _init_orthogonal(mlp: MLP, last_gain: float) -> None:
    """Orthogonal weights (gain √2 hidden, ``last_gain`` output), zero biases (CleanRL/rsl_rl practice)."""
    linears = [m for m in mlp.modules() if isinstance(m, nn.Linear)]
    for i, lin in enumerate(linears):
        nn.init.orthogonal_(lin.weight, gain=last_gain if i == len(linears) - 1 else 2**0.5)
        nn.init.zeros_(lin.bias)


def make_actor_critic(
    obs_dim: int,
    action_spec,
    *,
    hidden: list[int],
    critic_hidden: list[int] | None = None,
    activation: str = "elu",
    obs_norm: bool = True,
    obs_clip: float = 10.0,
    init_log_std: float = 0.0,
    obs_key: str = "observation",
) -> ActorCritic:
    """Build the actor (TanhNormal over the action spec's bounds) and critic for ``obs_dim`` inputs.

    ``action_spec`` is the env's (bounded) action spec; its last dimension is the action size and
    its ``space.low/high`` the tanh bounds (unbounded specs get ±1). Must be called after
    ``torch.manual_seed`` for reproducible initial weights.
    """
    if obs_dim < 1:
        raise InputError(f"observation size {obs_dim}: the env must emit a flat, non-empty '{obs_key}'")
    act_dim = int(action_spec.shape[-1])
    norm: nn.Module = RunningMeanStd((obs_dim,), clip=obs_clip) if obs_norm else nn.Identity()

    actor_mlp = _mlp(obs_dim, act_dim, hidden, activation)
    _init_orthogonal(actor_mlp, last_gain=0.01)
    scale = AddStateIndependentNormalScale(act_dim, scale_mapping="exp", init_value=float(init_log_std))
    actor_body = TensorDictModule(
        nn.Sequential(norm, actor_mlp, scale), in_keys=[obs_key], out_keys=["loc", "scale"]
    )
    space = getattr(action_spec, "space", None)
    low = getattr(space, "low", None)
    high = getattr(space, "high", None)
    low = -torch.ones(act_dim) if low is None else torch.as_tensor(low, dtype=torch.float32).reshape(-1)[-act_dim:]
    high = torch.ones(act_dim) if high is None else torch.as_tensor(high, dtype=torch.float32).reshape(-1)[-act_dim:]
    actor = ProbabilisticActor(
        actor_body,
        in_keys=["loc", "scale"],
        spec=action_spec,
        distribution_class=TanhNormal,
        distribution_kwargs={"low": low, "high": high, "tanh_loc": False},
        return_log_prob=True,
    )

    critic_mlp = _mlp(obs_dim, 1, critic_hidden or hidden, activation)
    _init_orthogonal(critic_mlp, last_gain=1.0)
    critic = ValueOperator(nn.Sequential(norm, critic_mlp), in_keys=[obs_key])
    return ActorCritic(actor=actor, critic=critic, normalizer=norm, obs_key=obs_key)


def policy_std(actor: nn.Module) -> float | None:
    """The mean over action dimensions of the actor's state-independent (pre-tanh) action std.

    None for an actor without an :class:`AddStateIndependentNormalScale` (e.g. a scripted one).
    """
    for m in actor.modules():
        if isinstance(m, AddStateIndependentNormalScale):
            with torch.no_grad():
                _, scale = m(torch.zeros(m.scale_shape))
            return float(scale.mean())
    return None


def gaussian_kl(
    loc0: torch.Tensor, scale0: torch.Tensor, loc1: torch.Tensor, scale1: torch.Tensor
) -> torch.Tensor:
    """Mean over samples of KL(N(loc0, scale0) ‖ N(loc1, scale1)), summed over action dims.

    For TanhNormal policies this is the exact KL of the squashed distributions too (KL is
    invariant under the same invertible transform of both); rsl_rl adapts its lr on this value.
    """
    var0, var1 = scale0.square(), scale1.square()
    kl = torch.log(scale1 / scale0) + (var0 + (loc0 - loc1).square()) / (2.0 * var1) - 0.5
    return kl.sum(-1).mean()
