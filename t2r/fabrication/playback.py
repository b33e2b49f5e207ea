"""Stream a gait trajectory to bus servos with rate control and safety.

:func:`play` sends one SERVO_MOVE_TIME_WRITE per servo per frame (move time = the frame period,
so each servo interpolates to the next target) on an absolute schedule (frame k at t0 + k/rate; a
late frame is counted, never caught up in a burst). Safety:

- **joint-limit clamp**: every target is clipped to the joint's limits (the trajectory's, in units);
- **maximum step**: no servo moves more than ``max_step`` units in one frame (default: the servo
  speed the trajectory was made with × the frame period); a start pose far from the servos'
  is approached at that speed first (``approach_frames``);
- **torque off** (LOAD_OR_UNLOAD_WRITE 0, broadcast and per servo) on Ctrl-C (KeyboardInterrupt),
  on any error, and at the end unless ``hold``.

The summary counts ``frames_sent``, ``clamped`` (target values changed by a clamp or the step
limit; ``clamped_by`` splits them) and says ``torque_off``.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np

from t2r.errors import InputError, T2RError
from t2r.fabrication.gait_export import UNITS_PER_RAD, GaitTrajectory
from t2r.fabrication.servo_bus import BAUD, BROADCAST_ID, ServoBus

MOVE_FRAME_BITS = 100  # SERVO_MOVE_TIME_WRITE: 10 bytes (55 55 ID LEN CMD P1..P4 CHK), 10 bits each in 8N1
BUS_HEADROOM = 0.8  # share of the line's bit rate the move frames may take (position reads, gaps)


def max_rate_hz(n_servos: int, baud: int = BAUD) -> float:
    """The highest frame rate at which one move frame per servo fits the bus at ``baud``."""
    return BUS_HEADROOM * baud / (MOVE_FRAME_BITS * max(1, int(n_servos)))

DEFAULT_SERVO_SPEED = 5.4  # rad/s, the HTD-45H class (sim.velocity)


class PlaybackInterrupted(T2RError):
    """Ctrl-C during playback (the servos were switched off first)."""

    exit_code = 130


def default_max_step(traj: GaitTrajectory, rate_hz: float) -> int:
    """Units per frame a servo at the trajectory's speed limit covers in one frame period."""
    speed = float(traj.meta.get("servo_velocity_rad_s", DEFAULT_SERVO_SPEED))
    return max(1, math.ceil(speed * UNITS_PER_RAD / rate_hz))


def torque_off(bus: ServoBus, ids: list[int]) -> bool:
    """Unload every servo (broadcast, then each ID); True when every write went out."""
    ok = True
    for sid in [BROADCAST_ID, *ids]:
        try:
            bus.torque(sid, False)
        except Exception:  # noqa: BLE001 - best effort: the bus may be what failed
            ok = False
    return ok


def _step_towards(current: np.ndarray, target: np.ndarray, max_step: int) -> np.ndarray:
    return current + np.clip(target - current, -max_step, max_step)


def play(
    traj: GaitTrajectory,
    bus: ServoBus,
    *,
    rate_hz: float | None = None,
    max_step: int | None = None,
    hold: bool = False,
    clock: Callable[[], float] = time.monotonic,
    sleep: Callable[[float], None] = time.sleep,
    on_frame: Callable[[int, np.ndarray], None] | None = None,
    baud: int = BAUD,
) -> dict[str, Any]:
    """Play ``traj`` on ``bus`` at ``rate_hz`` (default: its own rate); returns the summary.

    ``rate_hz`` may not exceed what the bus carries at ``baud`` (:func:`max_rate_hz`).

    ``on_frame(k, positions)`` is called after frame k was sent (progress; an exception it raises
    stops playback like any error). On an error the servos are switched off and the error is
    raised again, its message saying so; Ctrl-C raises :class:`PlaybackInterrupted` (exit 130).
    """
    rate = float(rate_hz or traj.rate_hz)
    top = max_rate_hz(len(traj.servo_ids), baud)
    if not 0 < rate <= top:
        raise InputError(f"--rate {rate}: must be in (0, {top:.0f}] Hz: {len(traj.servo_ids)} move frames of "
                         f"{MOVE_FRAME_BITS} bits per step at {baud} baud, with {BUS_HEADROOM:.0%} of the bus")
    step = int(max_step if max_step is not None else default_max_step(traj, rate))
    if step < 1:
        raise InputError(f"--max-step {step}: must be ≥ 1 servo unit")
    ids = [int(i) for i in traj.servo_ids]
    lim = np.array(traj.limits_units(), dtype=np.int64)
    lo, hi = lim[:, 0], lim[:, 1]
    targets = traj.units()
    period = 1.0 / rate
    move_ms = int(round(1000 * period))
    n = {"frames": 0, "approach": 0, "limit": 0, "step": 0, "late": 0}
    t_start = clock()

    def send(pos: np.ndarray) -> None:
        for sid, p in zip(ids, pos):
            bus.move(sid, int(p), move_ms)

    def tick(t_next: float) -> float:
        t_next += period
        delay = t_next - clock()
        if delay > 0:
            sleep(delay)
        else:
            n["late"] += 1
            if delay < -period:
                t_next = clock()  # resynchronise instead of bursting frames
        return t_next

    try:
        current = np.clip(np.array([bus.read_position(i) for i in ids], dtype=np.int64), lo, hi)
        for sid in ids:
            bus.torque(sid, True)
        first = np.clip(targets[0], lo, hi) if len(targets) else current
        t_next = clock()
        while (current != first).any():  # approach the start pose at the step limit
            current = _step_towards(current, first, step)
            send(current)
            n["approach"] += 1
            t_next = tick(t_next)
        t_start = clock()
        for k, want in enumerate(targets):
            safe = np.clip(want, lo, hi)
            n["limit"] += int(np.count_nonzero(safe != want))
            new = _step_towards(current, safe, step)
            n["step"] += int(np.count_nonzero(new != safe))
            send(new)
            current = new
            n["frames"] += 1
            if on_frame is not None:
                on_frame(k, new)
            t_next = tick(t_next)
    except KeyboardInterrupt:
        off = torque_off(bus, ids)
        raise PlaybackInterrupted(f"interrupted after {n['frames']} frames; torque "
                                  + ("switched off on every servo" if off else "off could not be sent: UNPLUG POWER")
                                  ) from None
    except Exception as exc:
        off = torque_off(bus, ids)
        note = "torque switched off on every servo" if off else "torque off could not be sent: UNPLUG POWER"
        if isinstance(exc, T2RError):
            raise type(exc)(f"{exc}; {note}") from None
        raise RuntimeError(f"{type(exc).__name__}: {exc}; {note}") from exc
    wall = clock() - t_start
    off = False if hold else torque_off(bus, ids)
    return {
        "frames_sent": n["frames"],
        "approach_frames": n["approach"],
        "clamped": n["limit"] + n["step"],
        "clamped_by": {"joint_limit": n["limit"], "max_step": n["step"]},
        "torque_off": off,
        "rate_hz": rate,
        "measured_rate_hz": round(n["frames"] / wall, 2) if wall > 0 and n["frames"] else None,
        "late_frames": n["late"],
        "max_step_units": step,
        "move_time_ms": move_ms,
        "servo_ids": ids,
    }


def play_file(trajectory: str, *, port: str | None = None, dry_run: bool = False, rate_hz: float | None = None,
              max_step: int | None = None, hold: bool = False, baud: int = 115200,
              on_frame: Callable[[int, np.ndarray], None] | None = None) -> dict[str, Any]:
    """`t2r play`: load ``trajectory`` and play it on ``port`` — or, with ``dry_run``, on a
    :class:`~t2r.fabrication.bus_sim.SimulatedBus` (the summary then has ``simulated``: moves it
    recorded and frames it rejected)."""
    traj = GaitTrajectory.load(trajectory)
    if dry_run:
        from t2r.fabrication.bus_sim import SimulatedBus

        with SimulatedBus(traj.servo_ids) as sim, ServoBus.open(sim.port, baud=baud) as bus:
            summary = play(traj, bus, rate_hz=rate_hz, max_step=max_step, hold=hold, on_frame=on_frame, baud=baud)
            sim.wait_idle()
            summary["simulated"] = {"port": sim.port, "moves": len(sim.log.moves), "rejected_frames": sim.rejected}
        summary["port"] = "dry-run"
        return summary
    if not port:
        raise InputError("give --port (e.g. /dev/ttyUSB0, the Hiwonder TTL/USB board) or --dry-run")
    with ServoBus.open(port, baud=baud) as bus:
        summary = play(traj, bus, rate_hz=rate_hz, max_step=max_step, hold=hold, on_frame=on_frame, baud=baud)
    summary["port"] = port
    return summary
