"""`t2r gait`, `t2r play` and `t2r export`: from a trained policy to bus servos and on-robot inference.

Registered on :data:`t2r.cli.app` when t2r/cli.py imports this module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Optional

import typer

from t2r.cli import (
    Common,
    ConfigOpt,
    DebugOpt,
    JsonOpt,
    PresetOpt,
    SetOpt,
    ShowOpt,
    app,
    execute,
    info,
)
from t2r.config import Config

PolicyArg = Annotated[Path, typer.Argument(help="policy.pt written by `t2r train` (or its output folder)")]
RobotOpt = Annotated[Optional[Path], typer.Option("--robot", help="robot URDF (default: the one in metrics.json beside the policy)")]


@app.command()
def gait(
    policy: PolicyArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="trajectory file: .csv or .json")] = Path("gait.csv"),
    command: Annotated[str, typer.Option("--command", help="vx,vy,yaw-rate (m/s, m/s, rad/s); the paper walked 0.1,0,0")] = "0.1,0,0",
    seconds: Annotated[float, typer.Option("--seconds", help="length of the recorded gait (s)")] = 10.0,
    robot: RobotOpt = None,
    first_id: Annotated[int, typer.Option("--first-id", help="servo ID of the first joint (joints in URDF order get consecutive IDs)")] = 1,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Play a trained policy in simulation and record its 50 Hz joint targets in radians and servo units."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.fabrication.gait_export import export_gait

        s = export_gait(policy, out, command=command, seconds=seconds, robot=robot, first_id=first_id, cfg=cfg)
        ids = ", ".join(f"{n}→{i}" for n, i in s["servo_ids"].items())
        info(common, f"{s['frames']} frames at {s['rate_hz']:g} Hz ({s['seconds']:g} s) of {len(s['joints'])} joints "
                     f"→ {s['out']}" + ("  (the robot fell: trajectory ends there)" if s["fell"] else ""))
        info(common, f"  servo IDs: {ids}; units {s['units_range'][0]}–{s['units_range'][1]} (500 = centre)")
        return s

    execute(common, body)


@app.command()
def play(
    trajectory: Annotated[Path, typer.Argument(help="trajectory file from `t2r gait` (.csv or .json)")],
    port: Annotated[Optional[str], typer.Option("--port", help="serial port of the bus-servo board, e.g. /dev/ttyUSB0")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="play on a simulated servo bus (a pseudo-terminal) instead")] = False,
    rate: Annotated[Optional[float], typer.Option("--rate", help="frames per second (default: the trajectory's, 50)")] = None,
    max_step: Annotated[Optional[int], typer.Option("--max-step", help="largest move of a servo in one frame (units; default: servo speed × frame period)")] = None,
    hold: Annotated[bool, typer.Option("--hold", help="keep torque on at the end (it is always switched off on Ctrl-C or an error)")] = False,
    baud: Annotated[int, typer.Option("--baud", help="bus baud rate")] = 115200,
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Stream a gait trajectory to Hiwonder/LewanSoul bus servos: limit clamps, step limit, torque off on Ctrl-C."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.fabrication.playback import play_file

        s = play_file(str(trajectory), port=port, dry_run=dry_run, rate_hz=rate, max_step=max_step, hold=hold,
                      baud=baud)
        info(common, f"{s['frames_sent']} frames at {s['rate_hz']:g} Hz (measured {s['measured_rate_hz']}) on {s['port']}"
                     f", {s['clamped']} values clamped, torque {'off' if s['torque_off'] else 'held on'}")
        return s

    execute(common, body)


@app.command("export")
def export_cmd(
    policy: PolicyArg,
    out: Annotated[Path, typer.Option("--out", "-o", help="ONNX file to write (a .json beside it describes inputs/outputs)")] = Path("policy.onnx"),
    robot: RobotOpt = None,
    steps: Annotated[int, typer.Option("--steps", help="control steps played to record the observations checked")] = 100,
    command: Annotated[str, typer.Option("--command", help="vx,vy,yaw-rate played while recording")] = "0.1,0,0",
    preset: PresetOpt = None, config: ConfigOpt = None, set: SetOpt = None,
    show_config: ShowOpt = False, json_out: JsonOpt = False, debug: DebugOpt = False,
) -> None:
    """Export a trained policy to ONNX (normaliser folded in), checked against torch to 1e-5."""
    common = Common(preset, config, set, show_config, json_out, debug)

    def body(cfg: Config) -> dict[str, Any]:
        from t2r.rl.export_onnx import export_onnx

        s = export_onnx(policy, out, robot=robot, steps=steps, command=command, cfg=cfg)
        info(common, f"ONNX policy ({s['input']['shape'][1]} → {s['output']['shape'][1]}) → {s['out']}; "
                     f"max |onnx − torch| = {s['max_abs_diff']:.2e} on {s['observations_checked']} recorded observations")
        return s

    execute(common, body)
