"""ONNX export of a trained policy: the exported graph reproduces the torch actor's deterministic actions."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from t2r.errors import InputError

from box_robot import box_quadruped_urdf, make_policy_run

torch.set_num_threads(1)


@pytest.fixture(scope="module")
def policy_run(tmp_path_factory) -> Path:
    return make_policy_run(tmp_path_factory.mktemp("run"))


def test_load_and_play_a_trained_policy(policy_run):
    from t2r.rl.export_onnx import load_trained, parse_command, play_policy, torch_actions

    tp = load_trained(policy_run.parent)  # the folder works as well as the file
    assert tp.urdf.name == "boxbot.urdf" and tp.act_dim == 8 and tp.prior is None
    rec = play_policy(tp, parse_command("0.1,0,0"), 20)
    assert rec.observations.shape == (20, tp.obs_dim) and rec.setpoints.shape == (20, 8)
    assert np.abs(rec.actions).max() > 0.05  # the network is not a constant zero
    # a batch replay of the recorded observations gives the played actions (float32 summation order aside)
    np.testing.assert_allclose(torch_actions(tp.actor, rec.observations), rec.actions, atol=1e-5, rtol=0)
    # the servo set-point moves at most velocity × control period per step, inside the joint range
    step = np.abs(np.diff(rec.setpoints, axis=0)).max()
    assert step <= tp.sim.velocity * rec.dt + 1e-9 and np.abs(rec.setpoints).max() <= tp.sim.joint_range + 1e-9
    with pytest.raises(InputError, match="three numbers"):
        parse_command("0.1,0")


def test_exported_onnx_equals_torch_policy(policy_run, tmp_path):
    import onnx

    from t2r.rl.export_onnx import export_onnx, load_trained, onnx_actions, torch_actions

    s = export_onnx(policy_run, tmp_path / "policy.onnx", steps=50)
    assert s["max_abs_diff"] <= 1e-5 and s["observations_checked"] == 50
    model = onnx.load(tmp_path / "policy.onnx")
    assert [i.name for i in model.graph.input] == ["observation"]
    ops = {n.op_type for n in model.graph.node}
    assert {"Sub", "Div", "Clip", "Tanh"} <= ops  # normaliser and action squashing live in the graph
    # also off the recorded states: wide random observations that saturate the normaliser's clip
    tp = load_trained(policy_run)
    rng = np.random.default_rng(0)
    obs = rng.normal(0, 5, (64, tp.obs_dim)).astype(np.float32)
    np.testing.assert_allclose(onnx_actions(tmp_path / "policy.onnx", obs), torch_actions(tp.actor, obs),
                               atol=1e-5, rtol=0)
    side = json.loads((tmp_path / "policy.json").read_text())
    assert side["output"]["shape"] == ["batch", 8] and len(side["default_joint_pos"]) == 8


def test_phase_functioned_policy_exports_and_replays(tmp_path):
    """A gait + feedback actor (both networks non-zero) loads, plays and exports like the MLP."""
    import onnx

    from t2r.config import Config
    from t2r.rl.export_onnx import export_onnx, load_trained, onnx_actions, torch_actions
    from t2r.rl.networks import GaitFeedbackHead

    cfg = Config.model_validate({"sim": {"gait_clock_hz": 1.8}})
    policy = make_policy_run(tmp_path / "run", cfg=cfg, gain=30.0, phase_harmonics=2)
    tp = load_trained(policy)
    assert any(isinstance(m, GaitFeedbackHead) for m in tp.actor.modules())
    s = export_onnx(policy, tmp_path / "policy.onnx", steps=30)
    assert s["max_abs_diff"] <= 1e-5 and s["observations_checked"] == 30
    assert {"Sin", "Cos"}.isdisjoint({n.op_type for n in onnx.load(tmp_path / "policy.onnx").graph.node})
    rng = np.random.default_rng(1)
    obs = rng.normal(0, 2, (32, tp.obs_dim)).astype(np.float32)
    np.testing.assert_allclose(onnx_actions(tmp_path / "policy.onnx", obs), torch_actions(tp.actor, obs),
                               atol=1e-5, rtol=0)


def test_bad_inputs_are_one_line_errors(policy_run, tmp_path):
    from t2r.rl.export_onnx import export_onnx, load_trained

    with pytest.raises(InputError, match="policy not found"):
        load_trained(tmp_path / "nothing")
    with pytest.raises(InputError, match=r"\.onnx"):
        export_onnx(policy_run, tmp_path / "policy.bin")
    other = box_quadruped_urdf(tmp_path / "other.urdf")
    other.write_text(other.read_text().replace('name="knee3" type="revolute"', 'name="knee3" type="fixed"'))
    with pytest.raises(InputError, match="observations"):
        load_trained(policy_run, robot=other)


def test_cli_export_json(policy_run, tmp_path):
    from typer.testing import CliRunner

    from t2r.cli import app

    out = tmp_path / "p.onnx"
    r = CliRunner().invoke(app, ["export", str(policy_run), "--out", str(out), "--steps", "20", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["max_abs_diff"] <= 1e-5 and Path(s["out"]) == out.resolve() and out.stat().st_size > 1000
    r = CliRunner().invoke(app, ["export", str(tmp_path / "none.pt"), "--out", str(out)])
    assert r.exit_code == 2 and len(r.stderr.strip().splitlines()) == 1 and "policy not found" in r.stderr
