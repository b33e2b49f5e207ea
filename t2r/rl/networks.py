"""Actor and critic networks for PPO (torchrl modules).

Actor: observation → :class:`~t2r.rl.normalize.RunningMeanStd` → MLP → loc, with a
state-independent log-std (:class:`tensordict.nn.AddStateIndependentNormalScale`) → a
:class:`torchrl.modules.TanhNormal` bounded by the action spec. Critic: the *same* normaliser
instance → MLP → ``state_value``. The paper's networks are ELU MLPs of [512, 256, 128]
(``paper`` preset); smaller presets size them for a CPU.

With ``phase_harmonics`` K > 0 the actor is a **gait network plus a feedback network**, one
module that alone outputs the joint targets: ``loc = Σ_b basis_b(φ) · G(command)_b + F(observation)``.
G, an MLP of the (normalised) command only, outputs 2K + 1 coefficient vectors weighted by the gait
clock's Fourier basis 1, sin kφ, cos kφ (k ≤ K) — a phase-functioned network (Holden et al. 2017)
whose gait is a smooth function of the command, so a cloned periodic teacher that depends on the
command and the clock alone is fitted there exactly, whatever states the robot drives to. F, an MLP
of the whole observation with a zero output layer, is the state feedback that PPO learns on top
(as the policy modulating a trajectory generator of Iscen et al. 2018, here with the generator a
network too). Cloning fits G only (:func:`imitation_parameters`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Literal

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


class GaitFeedbackHead(nn.Module):
    """observation → ``loc`` = Σ_b basis_b(φ) · gait(command)_b + feedback(observation) (the module doc).

    ``basis`` = (1, sin φ, cos φ, sin 2φ, cos 2φ, …) up to ``harmonics``, built from the raw clock
    (sin φ, cos φ) at ``clock_index`` of the observation by the angle-addition recurrence; the gait
    MLP reads the 3 normalised commands at ``command_index``, the feedback MLP the whole normalised
    observation.
    """

    def __init__(self, norm: nn.Module, gait: nn.Module, feedback: nn.Module, act_dim: int, harmonics: int,
                 clock_index: int, command_index: int) -> None:
        super().__init__()
        self.norm, self.gait, self.feedback = norm, gait, feedback
        self.act_dim, self.harmonics = int(act_dim), int(harmonics)
        self.clock_index, self.command_index = int(clock_index), int(command_index)

    def with_norm(self, norm: nn.Module) -> GaitFeedbackHead:
        """The same head (shared MLPs) behind another normaliser (e.g. one folded to constants)."""
        return GaitFeedbackHead(norm, self.gait, self.feedback, self.act_dim, self.harmonics,
                                   self.clock_index, self.command_index)

    def basis(self, observation: torch.Tensor) -> torch.Tensor:
        """(…, 2K + 1) Fourier basis of the clock phase."""
        s1 = observation[..., self.clock_index : self.clock_index + 1]
        c1 = observation[..., self.clock_index + 1 : self.clock_index + 2]
        parts, s, c = [torch.ones_like(s1), s1, c1], s1, c1
        for _ in range(self.harmonics - 1):
            s, c = s * c1 + c * s1, c * c1 - s * s1
            parts += [s, c]
        return torch.cat(parts, dim=-1)

    def gait_loc(self, observation: torch.Tensor, normed: torch.Tensor | None = None) -> torch.Tensor:
        """The gait network's part of ``loc``: a function of the command and the clock only (``normed``: the
        observation already through ``norm``)."""
        x = self.norm(observation) if normed is None else normed
        coef = self.gait(x[..., self.command_index : self.command_index + 3])
        coef = coef.unflatten(-1, (2 * self.harmonics + 1, self.act_dim))
        return (self.basis(observation).unsqueeze(-1) * coef).sum(-2)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        x = self.norm(observation)
        return self.gait_loc(observation, x) + self.feedback(x)


class StateDependentScale(nn.Module):
    """gSDE's state-dependent std (the module doc): ``std_j = sqrt(Σ_i σ_ji² f_i²)``, ``σ = exp(log_sigma)``.

    ``log_sigma`` starts at ``init_log_std − ½ log(feat_dim)``, so that features of unit mean square (a
    normalised observation, and the constant 1) give the std ``exp(init_log_std)`` of a state-independent
    actor on average.
    """

    def __init__(self, act_dim: int, obs_dim: int, init_log_std: float) -> None:
        super().__init__()
        feat_dim = int(obs_dim) + 1
        self.log_sigma = nn.Parameter(torch.full((int(act_dim), feat_dim), float(init_log_std) - 0.5 * math.log(feat_dim)))

    def features(self, normed: torch.Tensor) -> torch.Tensor:
        """(…, obs_dim + 1): the normalised observation and a constant 1, without gradient."""
        return torch.cat([normed, torch.ones_like(normed[..., :1])], dim=-1).detach()

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        sigma_sq = (2.0 * self.log_sigma).exp()
        return (features.square() @ sigma_sq.transpose(0, 1)).clamp_min(1e-10).sqrt()

    def nominal_std(self) -> torch.Tensor:
        """(act_dim,): the std at features of unit square, ``sqrt(Σ_i σ_ji²)``."""
        return (2.0 * self.log_sigma).exp().sum(-1).sqrt()

    def noise(self, features: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """(…, act_dim): the exploration ``(σ ∘ eps) f`` for a noise matrix ``eps`` of shape (…, act_dim, feat_dim)."""
        return ((self.log_sigma.exp() * eps) @ features.unsqueeze(-1)).squeeze(-1)


class StateDependentBody(nn.Module):
    """observation → (``loc``, gSDE ``scale``): the loc layers (normaliser → MLP, or a gait + feedback
    head) and a :class:`StateDependentScale` of the normalised observation."""

    def __init__(self, loc_net: nn.Sequential, norm: nn.Module, scale: StateDependentScale) -> None:
        super().__init__()
        self.loc_net, self.norm, self.scale = loc_net, norm, scale

    def features(self, observation: torch.Tensor) -> torch.Tensor:
        """The scale's features of ``observation`` (:meth:`StateDependentScale.features`)."""
        return self.scale.features(self.norm(observation))

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.loc_net(observation), self.scale(self.features(observation))


def state_dependent_body(actor: nn.Module) -> StateDependentBody | None:
    """The actor's :class:`StateDependentBody` (``exploration="gsde"``), or None."""
    return next((m for m in actor.modules() if isinstance(m, StateDependentBody)), None)


def imitation_parameters(actor: nn.Module) -> list[nn.Parameter]:
    """The actor's parameters that behaviour cloning fits: all, except a gait + feedback actor's feedback
    network (it stays at zero output, so the clone is a function of the command and clock alone)."""
    skip = {id(p) for m in actor.modules() if isinstance(m, GaitFeedbackHead) for p in m.feedback.parameters()}
    return [p for p in actor.parameters() if p.requires_grad and id(p) not in skip]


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
    phase_harmonics: int = 0,
    gait_hidden: list[int] | None = None,
    clock_index: int | None = None,
    command_index: int | None = None,
    exploration: Literal["white", "gsde"] = "white",
) -> ActorCritic:
    """Build the actor (TanhNormal over the action spec's bounds) and critic for ``obs_dim`` inputs.

    ``action_spec`` is the env's (bounded) action spec; its last dimension is the action size and
    its ``space.low/high`` the tanh bounds (unbounded specs get ±1). ``phase_harmonics`` > 0 makes
    the actor a gait + feedback network on the clock at ``clock_index`` and the commands at
    ``command_index`` (the module doc), its gait network of ``gait_hidden`` (default ``hidden``).
    ``exploration="gsde"`` gives it a state-dependent std (:class:`StateDependentScale`). Must be
    called after ``torch.manual_seed`` for reproducible initial weights.
    """
    if obs_dim < 1:
        raise InputError(f"observation size {obs_dim}: the env must emit a flat, non-empty '{obs_key}'")
    act_dim = int(action_spec.shape[-1])
    norm: nn.Module = RunningMeanStd((obs_dim,), clip=obs_clip) if obs_norm else nn.Identity()

    if exploration not in ("white", "gsde"):
        raise InputError(f"ppo.exploration {exploration!r}: unknown; choose 'white' or 'gsde'")
    if phase_harmonics > 0:
        if clock_index is None or not 0 <= clock_index <= obs_dim - 2:
            raise InputError(f"ppo.phase_harmonics {phase_harmonics}: the env has no gait clock in its observation "
                             "(set sim.gait_clock_hz > 0, or ppo.phase_harmonics=0)")
        if command_index is None or not 0 <= command_index <= obs_dim - 3:
            raise InputError(f"ppo.phase_harmonics {phase_harmonics}: the env has no command in its observation "
                             "(a locomotion env; or ppo.phase_harmonics=0)")
        gait = _mlp(3, act_dim * (2 * phase_harmonics + 1), list(gait_hidden or hidden), activation)
        _init_orthogonal(gait, last_gain=0.01)
        feedback = _mlp(obs_dim, act_dim, hidden, activation)
        _init_orthogonal(feedback, last_gain=0.0)
        head = GaitFeedbackHead(norm, gait, feedback, act_dim, phase_harmonics, clock_index, command_index)
        loc_net: nn.Module = nn.Sequential(head)
    else:
        actor_mlp = _mlp(obs_dim, act_dim, hidden, activation)
        _init_orthogonal(actor_mlp, last_gain=0.01)
        loc_net = nn.Sequential(norm, actor_mlp)
    if exploration == "gsde":
        body: nn.Module = StateDependentBody(nn.Sequential(*loc_net), norm,
                                             StateDependentScale(act_dim, obs_dim, init_log_std))
    else:
        scale = AddStateIndependentNormalScale(act_dim, scale_mapping="exp", init_value=float(init_log_std))
        body = nn.Sequential(*loc_net, scale)
    actor_body = TensorDictModule(body, in_keys=[obs_key], out_keys=["loc", "scale"])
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
    """The mean over action dimensions of the actor's state-independent (pre-tanh) action std (gSDE: its
    std at features of unit square, :meth:`StateDependentScale.nominal_std`).

    None for an actor without either scale (e.g. a scripted one).
    """
    for m in actor.modules():
        if isinstance(m, StateDependentScale):
            with torch.no_grad():
                return float(m.nominal_std().mean())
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
