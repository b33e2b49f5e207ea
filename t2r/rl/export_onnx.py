"""A trained policy off the trainer: load it with its robot, play it, export it to ONNX.

**Loading** (:func:`load_trained`): a ``policy.pt`` written by `t2r train` (or its output folder)
plus what the folder holds beside it — ``config.json`` (the sim config it was trained with) and
``metrics.json`` (``robot``: the URDF) — rebuilds the actor (:func:`~t2r.rl.ppo.build_actor_critic_from_meta`)
and the env it acts in, the gait prior of a residual policy included (``meta["gait_prior"]``).

**Playing** (:func:`play_policy`): one deterministic episode at a fixed command (vx, vy, yaw rate),
recording per 50 Hz control step the observation the policy saw, its action, the servo set-point
the simulated servos tracked and the measured joint positions.

**Export** (:func:`export_onnx`): the deterministic policy as one ONNX graph
``observation (B, obs_dim) float32 → action (B, act_dim) float32`` with the observation normaliser
folded in — ``clip((obs − mean)/√(var + eps), ±clip)`` as graph constants (the clip keeps it out of
the first layer's weights) — then the MLP (for a gait + feedback actor, its two networks) and the
TanhNormal's deterministic action
``mid + half·tanh(loc)`` over the action bounds. ``action`` is what the env takes: the joint target
is ``sim.action_scale · action + default pose`` (+ the gait prior's offsets for a residual policy).
The file is checked with onnxruntime against the torch actor on observations recorded by playing
the policy; ``max_abs_diff`` must stay ≤ ``tolerance`` (1e-5).
Uses torch's TorchScript-based exporter (``dynamo=False``): it needs no onnxscript and handles this
small static graph exactly.
"""

from __future__ import annotations

import io
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from t2r.config import Config, SimConfig
from t2r.errors import InputError, PipelineError

TOLERANCE = 1e-5


# --------------------------------------------------------------------------- loading
@dataclass
class TrainedPolicy:
    """A policy file loaded with the robot and sim config it was trained for."""

    path: Path
    actor: nn.Module  # the ProbabilisticActor (call under ExplorationType.DETERMINISTIC)
    meta: dict[str, Any]
    urdf: Path
    sim: SimConfig
    prior: Any = None  # GaitPrior of a residual policy, else None

    @property
    def obs_dim(self) -> int:
        return int(self.meta["obs_dim"])

    @property
    def act_dim(self) -> int:
        return int(self.meta["act_dim"])

    def make_env(self, n: int = 1, seed: int = 0):
        """A batched env of ``n`` envs of this robot as the policy was trained in (its gait prior included)."""
        from t2r.sim.batched import BatchedLocomotionEnv

        return BatchedLocomotionEnv(self.urdf, self.sim, n, seed=seed, gait_prior=self.prior, nthreads=1)


def policy_file(policy: str | Path) -> Path:
    """The ``policy.pt`` of ``policy``: the file itself, ``policy/policy.pt`` (a `t2r train` folder) or
    ``policy/best/policy.pt`` (a `t2r evolve` folder); :class:`InputError` when there is none."""
    p = Path(policy)
    if p.is_file():
        return p
    for cand in (p / "policy.pt", p / "best" / "policy.pt"):
        if cand.is_file():
            return cand
    if p.is_dir():
        raise InputError(f"{p}: no policy.pt there (nor in best/); pass a policy file from `t2r train` "
                         "or `t2r evolve` (with the PPO evaluator)")
    raise InputError(f"{p}: policy not found; pass the policy.pt (or folder) written by `t2r train`")


def _read_json(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: unreadable ({exc}); re-run `t2r train` or pass --robot") from None


def load_trained(policy: str | Path, robot: str | Path | None = None, cfg: Config | None = None) -> TrainedPolicy:
    """Load ``policy`` (a ``policy.pt`` or the `t2r train` folder holding it) with its robot and sim config.

    The robot is ``robot`` when given, else ``metrics.json``'s ``robot`` beside the policy (or the
    ``robot/`` folder of an evolution's ``best/``); the sim config is ``config.json``'s beside it
    (or ``../evolve.json``'s), else ``cfg.sim`` (default config). :class:`InputError`
    when the robot cannot be found or its observation/action sizes differ from the policy's.
    """
    from t2r.rl.checkpoint import load_policy
    from t2r.rl.ppo import build_actor_critic_from_meta
    from t2r.rl.runner import resolve_robot

    path = policy_file(policy)
    state = load_policy(path)
    meta = dict(state.get("meta") or {})
    missing = [k for k in ("obs_dim", "act_dim", "hidden") if k not in meta]
    if missing:
        raise InputError(f"{path}: policy file lacks {', '.join(missing)} in its meta; re-run `t2r train`")
    folder = path.parent
    cfg_file = folder / "config.json"
    saved = _read_json(cfg_file)
    if saved is None:  # an evolution's best/: the run's config is in ../evolve.json
        cfg_file = folder.parent / "evolve.json"
        saved = (_read_json(cfg_file) or {}).get("config")
    if saved is not None:
        try:
            sim = Config.model_validate(saved).sim
        except Exception as exc:  # pydantic ValidationError: a config of another version
            raise InputError(f"{cfg_file}: not a config this t2r reads ({type(exc).__name__})") from None
    else:
        sim = (cfg or Config()).sim
    if "observe_weights" in meta:
        sim = sim.model_copy(update={"gait_prior": sim.gait_prior.model_copy(
            update={"observe_weights": bool(meta["observe_weights"])})})
    if robot is None:
        trained = (_read_json(folder / "metrics.json") or {}).get("robot")
        if trained:
            robot = Path(trained)
            if not robot.is_absolute() and not robot.exists():
                robot = folder / robot
        elif (folder / "robot").is_dir():  # an evolution's best/ holds its robot's URDF folder
            robot = folder / "robot"
        else:
            raise InputError(f"{path}: no metrics.json (or robot/ folder) with the robot beside it; pass --robot URDF")
    urdf = resolve_robot(robot)
    prior = None
    if meta.get("gait_prior"):
        from t2r.sim.gait_prior import GaitPrior

        prior = GaitPrior.from_dict(meta["gait_prior"], source=f"{path} gait prior")
    tp = TrainedPolicy(path, nn.Identity(), meta, urdf, sim, prior)
    env = tp.make_env(1)
    try:
        obs_dim, act_dim = env.core.obs_dim, int(env.action_spec.shape[-1])
        if (obs_dim, act_dim) != (tp.obs_dim, tp.act_dim):
            raise InputError(f"{path}: policy takes {tp.obs_dim} observations → {tp.act_dim} actions, robot {urdf} "
                             f"gives {obs_dim} → {act_dim}; pass the robot (and config) it was trained on")
        ac = build_actor_critic_from_meta(meta, env.action_spec)
    finally:
        env.close()
    try:
        ac.actor.load_state_dict(state["actor"])
    except (RuntimeError, KeyError) as exc:
        raise InputError(f"{path}: actor weights do not fit its own network meta ({exc}); re-run `t2r train`") from None
    ac.actor.eval()
    tp.actor = ac.actor
    return tp


# --------------------------------------------------------------------------- playing
@dataclass
class PlayRecord:
    """One deterministic episode at the control rate (T steps, J joints)."""

    dt: float
    observations: np.ndarray  # (T, obs_dim) float32: what the policy saw before each step
    actions: np.ndarray  # (T, J) float32: its deterministic actions
    setpoints: np.ndarray  # (T, J) rad: the servo set-points at the end of each step
    joint_pos: np.ndarray  # (T, J) rad: measured joint positions at the end of each step
    fell: bool  # an episode ended by a fall (base contact)
    joint_names: tuple[str, ...]
    default_pos: np.ndarray  # (J,) rad: the default (standing) joint pose actions are offsets from


def parse_command(text: str | Any) -> np.ndarray:
    """``"vx,vy,yaw"`` (m/s, m/s, rad/s) → (3,) array; :class:`InputError` otherwise."""
    if not isinstance(text, str):
        arr = np.asarray(text, dtype=float).reshape(-1)
    else:
        try:
            arr = np.array([float(v) for v in text.split(",")])
        except ValueError:
            arr = np.zeros(0)
    if arr.shape != (3,) or not np.isfinite(arr).all():
        raise InputError(f"--command {text!r}: give three numbers vx,vy,yaw-rate (m/s, m/s, rad/s), e.g. 0.1,0,0")
    return arr


def play_policy(tp: TrainedPolicy, command: np.ndarray, steps: int, *, seed: int = 0,
                stop_at_end: bool = True) -> PlayRecord:
    """Play ``tp`` deterministically for ``steps`` control steps at the fixed ``command`` (one env).

    Stops early at the episode's end (a fall or the time limit) with ``stop_at_end``, else starts a
    new episode and goes on to ``steps`` samples (``fell`` then says whether any episode fell). The set-point is the policy's joint target clipped to the joint range
    and rate-limited to the servo speed (``t2r.sim.core.LocomotionCore.controls``): what the
    simulated servo was told at that instant.
    """
    from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

    from t2r.rl.evaluate import _without_log_prob
    from t2r.sim.observations import BaseState

    if steps < 1:
        raise InputError(f"play_policy(): steps {steps} must be ≥ 1")
    env = tp.make_env(1, seed=seed)
    obs, act, setp, qpos_rec = [], [], [], []
    fell = False
    try:
        td = env.reset()
        td["observation"] = env.set_commands(np.asarray(command, dtype=float)[None]).to(td["observation"].dtype)
        with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC), _without_log_prob(tp.actor):
            for _ in range(steps):
                o = td["observation"].clone()
                td = tp.actor(td)
                obs.append(o.numpy()[0].astype(np.float32))
                act.append(td["action"].numpy()[0].astype(np.float32))
                td = env.step(td)
                setp.append(env.core.setpoint[0].copy())
                qpos, qvel = env.qpos_qvel()
                qpos_rec.append(BaseState.from_qpos_qvel(qpos, qvel, env.index).joint_pos[0].copy())
                if bool(td["next", "done"].reshape(-1)[0]):
                    fell = fell or bool(td["next", "terminated"].reshape(-1)[0])
                    if stop_at_end:
                        break
                    td = env.reset()  # the held command applies to the new episode too
                    continue
                td = step_mdp(td)
        names = tuple(env.index.joint_names)
        dt = float(env.core.control_dt)
        default = np.asarray(env.index.default_joint_pos, dtype=float).copy()
    finally:
        env.close()
    return PlayRecord(dt, np.stack(obs), np.stack(act), np.stack(setp), np.stack(qpos_rec), fell, names, default)


# --------------------------------------------------------------------------- export
def _actor_parts(actor: nn.Module) -> tuple[nn.Module, nn.Module, torch.Tensor, torch.Tensor]:
    """(normaliser, loc network after it, action low, action high) of a
    :func:`~t2r.rl.networks.make_actor_critic` actor. The loc network is the MLP, or for a gait +
    feedback actor its head (which reads the raw clock itself, so it comes back whole, with the
    normaliser it holds)."""
    from tensordict.nn import AddStateIndependentNormalScale

    from t2r.rl.networks import GaitFeedbackHead, StateDependentBody

    body = None  # the loc layers: (normaliser, MLP) or (gait + feedback head,)
    for m in actor.modules():
        if isinstance(m, StateDependentBody):
            body = list(m.loc_net)
            break
        if isinstance(m, nn.Sequential) and len(m) in (2, 3) and isinstance(m[-1], AddStateIndependentNormalScale):
            body = list(m)[:-1]
            break
    kwargs = None
    for m in actor.modules():
        if getattr(m, "distribution_kwargs", None) and "low" in m.distribution_kwargs:
            kwargs = m.distribution_kwargs
            break
    if body is None or kwargs is None or (len(body) == 1 and not isinstance(body[0], GaitFeedbackHead)):
        raise InputError("export: the actor is not a t2r PPO actor (normaliser → MLP → scale, TanhNormal)")
    low = torch.as_tensor(kwargs["low"], dtype=torch.float32).reshape(-1)
    high = torch.as_tensor(kwargs["high"], dtype=torch.float32).reshape(-1)
    if len(body) == 1:
        return body[0].norm, body[0], low, high
    return body[0], body[1], low, high


class FoldedNormalizer(nn.Module):
    """A :class:`~t2r.rl.normalize.RunningMeanStd`'s transform with its statistics as constants."""

    def __init__(self, norm: nn.Module) -> None:
        super().__init__()
        from t2r.rl.normalize import RunningMeanStd

        self.active = isinstance(norm, RunningMeanStd) and float(norm.count) > 0
        if self.active:
            self.register_buffer("mean", norm.mean.to(torch.float32).clone())
            self.register_buffer("std", (norm.var + norm.eps).sqrt().to(torch.float32).clone())
            self.clip = float(norm.clip)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return ((x - self.mean) / self.std).clamp(-self.clip, self.clip) if self.active else x


class DeterministicPolicy(nn.Module):
    """observation → action of the deterministic actor, normaliser folded in as constants (exportable)."""

    def __init__(self, actor: nn.Module) -> None:
        super().__init__()
        from t2r.rl.networks import GaitFeedbackHead

        norm, loc, low, high = _actor_parts(actor)
        folded = FoldedNormalizer(norm)
        if isinstance(loc, GaitFeedbackHead):
            self.loc: nn.Module = loc.with_norm(folded)
        else:
            self.loc = nn.Sequential(folded, loc)
        self.register_buffer("a_mid", (high + low) / 2)
        self.register_buffer("a_half", (high - low) / 2)
        self.lim = 1.0 - float(torch.finfo(torch.float32).resolution)  # torchrl's safe tanh bound

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return torch.tanh(self.loc(observation)).clamp(-self.lim, self.lim) * self.a_half + self.a_mid


def torch_actions(actor: nn.Module, observations: np.ndarray) -> np.ndarray:
    """The actor's deterministic actions (the way the env is played) for (B, obs_dim) observations."""
    from tensordict import TensorDict
    from torchrl.envs.utils import ExplorationType, set_exploration_type

    obs = torch.as_tensor(np.asarray(observations, dtype=np.float32))
    td = TensorDict({"observation": obs}, [obs.shape[0]])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        return actor(td)["action"].numpy()


def onnx_bytes(actor: nn.Module, obs_dim: int, opset: int = 17) -> bytes:
    """The ONNX model (bytes) of :class:`DeterministicPolicy` with a dynamic batch axis."""
    model = DeterministicPolicy(actor).eval()
    buf = io.BytesIO()
    with warnings.catch_warnings(), torch.no_grad():
        warnings.simplefilter("ignore")  # the TorchScript exporter announces its deprecation
        torch.onnx.export(model, (torch.zeros(1, obs_dim),), buf, dynamo=False, opset_version=opset,
                          input_names=["observation"], output_names=["action"],
                          dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}})
    return buf.getvalue()


def onnx_actions(model: bytes | str | Path, observations: np.ndarray) -> np.ndarray:
    """Run an exported policy with onnxruntime on (B, obs_dim) observations."""
    import onnxruntime as ort

    src = model if isinstance(model, bytes) else str(model)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = opts.inter_op_num_threads = 1
    sess = ort.InferenceSession(src, opts, providers=["CPUExecutionProvider"])
    return sess.run(["action"], {"observation": np.asarray(observations, dtype=np.float32)})[0]


def export_onnx(policy: str | Path, out: str | Path, *, robot: str | Path | None = None, steps: int = 100,
                command: Any = (0.1, 0.0, 0.0), tolerance: float = TOLERANCE, cfg: Config | None = None,
                ) -> dict[str, Any]:
    """Export ``policy`` to ONNX at ``out`` and check it against torch on observations recorded by playing it.

    Plays ``steps`` control steps at ``command`` (a fallen robot starts again), compares onnxruntime's
    actions with the torch actor's on those observations and writes ``out`` only when
    ``max_abs_diff ≤ tolerance`` (else :class:`PipelineError`). Returns the summary.
    """
    import onnx

    from t2r.util.atomic import write_bytes_atomic, write_json_atomic

    out = Path(out)
    if out.suffix.lower() != ".onnx":
        raise InputError(f"--out {out}: give a .onnx file name")
    tp = load_trained(policy, robot, cfg)
    rec = play_policy(tp, parse_command(command), steps, stop_at_end=False)
    model = onnx_bytes(tp.actor, tp.obs_dim)
    onnx.checker.check_model(onnx.load_model_from_string(model))
    ref = torch_actions(tp.actor, rec.observations)
    got = onnx_actions(model, rec.observations)
    diff = float(np.max(np.abs(ref - got)))
    played = float(np.max(np.abs(ref - rec.actions)))  # the batch replay equals what was played
    if not diff <= tolerance:
        raise PipelineError(f"ONNX export of {tp.path}: actions differ from torch by {diff:.3g} > {tolerance:g}")
    write_bytes_atomic(out, model)
    summary = {
        "out": str(out.resolve()),
        "policy": str(tp.path.resolve()),
        "robot": str(tp.urdf),
        "input": {"name": "observation", "shape": ["batch", tp.obs_dim], "dtype": "float32"},
        "output": {"name": "action", "shape": ["batch", tp.act_dim], "dtype": "float32"},
        "joint_target": f"sim.action_scale ({tp.sim.action_scale}) × action + default joint pose"
                        + (" + gait prior offsets" if tp.prior is not None else ""),
        "joints": list(rec.joint_names),
        "default_joint_pos": [float(v) for v in rec.default_pos],
        "action_scale": float(tp.sim.action_scale),
        "observations_checked": int(len(rec.observations)),
        "max_abs_diff": diff,
        "replay_diff": played,
        "tolerance": tolerance,
        "bytes": len(model),
    }
    write_json_atomic(out.with_suffix(".json"), summary)
    return summary
