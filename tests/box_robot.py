"""Test fixtures shared by several test files: a mesh-free quadruped of boxes and a `t2r train`-like
policy folder for it (an untrained network saved through the same code as a trained one)."""

from __future__ import annotations

import json
from pathlib import Path

import torch

from t2r.config import Config, PPOConfig

LEGS_XY = [(0.1, 0.08), (-0.1, 0.08), (0.1, -0.08), (-0.1, -0.08)]


def box_quadruped_urdf(path: Path) -> Path:
    """A quadruped of boxes (hip + knee per leg, URDF order hip0, knee0, hip1, …) with visual and
    collision geometry: loads in the task in milliseconds."""
    def box(size: str, z: float = 0.0) -> str:
        geo = f'<origin xyz="0 0 {z}"/><geometry><box size="{size}"/></geometry>'
        return f"<visual>{geo}</visual><collision>{geo}</collision>"

    inertia = '<inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/>'
    legs = []
    for i, (x, y) in enumerate(LEGS_XY):
        legs.append(f"""
  <link name="upper{i}"><inertial><mass value="0.05"/>{inertia}</inertial>{box("0.02 0.02 0.08", -0.04)}</link>
  <link name="lower{i}"><inertial><origin xyz="0 0 -0.04"/><mass value="0.05"/>{inertia}</inertial>{box("0.02 0.02 0.08", -0.04)}</link>
  <joint name="hip{i}" type="revolute"><parent link="base"/><child link="upper{i}"/><origin xyz="{x} {y} 0"/>
    <axis xyz="0 1 0"/><limit effort="3.8" velocity="5.4" lower="-1.2" upper="1.2"/></joint>
  <joint name="knee{i}" type="revolute"><parent link="upper{i}"/><child link="lower{i}"/><origin xyz="0 0 -0.08"/>
    <axis xyz="0 1 0"/><limit effort="3.8" velocity="5.4" lower="-1.2" upper="1.2"/></joint>""")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"""<robot name="boxbot">
  <link name="base"><inertial><mass value="1.0"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/></inertial>
    {box("0.3 0.2 0.05")}</link>{''.join(legs)}
</robot>""")
    return path


def make_policy_run(folder: Path, urdf: Path | None = None, *, seed: int = 0, cfg: Config | None = None,
                    gain: float = 100.0, observe: bool = True, phase_harmonics: int = 0) -> Path:
    """What `t2r train` leaves in its folder (``policy.pt``, ``config.json``, ``metrics.json`` naming
    the robot) for an untrained network of the box robot (or ``urdf``). The output layer is scaled
    by ``gain`` (orthogonal init with gain 0.01 makes near-zero actions) so the robot moves; with
    ``observe`` the normaliser gets statistics of real observations (count > 0, mean ≠ 0, var ≠ 1);
    ``phase_harmonics`` > 0 makes the actor a gait + feedback network (both made non-zero here)."""
    from t2r.rl.checkpoint import save_policy
    from t2r.rl.ppo import build_actor_critic_from_meta, network_meta
    from t2r.sim.batched import BatchedLocomotionEnv

    folder.mkdir(parents=True, exist_ok=True)
    urdf = urdf or box_quadruped_urdf(folder / "boxbot.urdf")
    cfg = cfg or Config()
    torch.manual_seed(seed)
    env = BatchedLocomotionEnv(urdf, cfg.sim, 4, seed=seed, nthreads=1)
    meta = network_meta(PPOConfig(hidden=[16, 16], phase_harmonics=phase_harmonics), env.core.obs_dim,
                        int(env.action_spec.shape[-1]), env.clock_index, env.command_index)
    ac = build_actor_critic_from_meta(meta, env.action_spec)
    if observe:
        td = env.reset()
        obs = [td["observation"]]
        for _ in range(10):
            td = env.step(td.set("action", 0.3 * torch.randn(4, meta["act_dim"])))
            obs.append(td["next", "observation"])
            td = td["next"].exclude("reward")
        ac.normalizer.update(torch.cat(obs) * 1.5 + 0.2)
    env.close()
    with torch.no_grad():
        heads = [m for m in ac.actor.modules() if hasattr(m, "feedback")]
        if heads:  # the gait network's output layer scaled, the feedback network's (zero at init) drawn
            [m for m in heads[0].gait.modules() if isinstance(m, torch.nn.Linear)][-1].weight.mul_(gain)
            [m for m in heads[0].feedback.modules() if isinstance(m, torch.nn.Linear)][-1].weight.normal_(0, 0.3)
        else:
            last = [m for m in ac.actor.modules() if isinstance(m, torch.nn.Linear)][-1]
            last.weight.mul_(gain)
    save_policy(folder / "policy.pt", ac.actor.state_dict(), meta)
    (folder / "config.json").write_text(json.dumps(cfg.model_dump(mode="json")))
    (folder / "metrics.json").write_text(json.dumps({"robot": str(urdf)}))
    return folder / "policy.pt"
