"""The bus-servo protocol, the pty-simulated bus and safe trajectory playback."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from t2r.errors import InputError
from t2r.fabrication import servo_bus as sb
from t2r.fabrication.bus_sim import SimulatedBus
from t2r.fabrication.gait_export import GaitTrajectory, ServoMap
from t2r.fabrication.playback import PlaybackInterrupted, play
from t2r.fabrication.servo_bus import BusError, Cmd, FrameError, FrameParser, ServoBus


# --------------------------------------------------------------------------- frames
def test_frames_match_the_protocol_manual():
    # move servo 1 to 500 in 1000 ms: 55 55 01 07 01 F4 01 E8 03 16 (checksum by hand: ~0x1E9 & 0xFF)
    assert sb.move_time_write(1, 500, 1000) == bytes.fromhex("55 55 01 07 01 f4 01 e8 03 16")
    assert sb.read_request(1, Cmd.POS_READ) == bytes.fromhex("55 55 01 03 1c df")
    assert sb.load_or_unload_write(254, False) == bytes.fromhex("55 55 fe 04 1f 00 de")
    f = sb.decode_frame(sb.angle_limit_write(3, 214, 786))
    assert (f.servo_id, f.cmd, struct.unpack("<HH", f.params)) == (3, Cmd.ANGLE_LIMIT_WRITE, (214, 786))
    assert sb.decode_frame(sb.id_write(254, 7)) == sb.Frame(254, Cmd.ID_WRITE, b"\x07")
    assert (Cmd.MOVE_TIME_WRITE, Cmd.ID_WRITE, Cmd.ID_READ, Cmd.ANGLE_LIMIT_WRITE, Cmd.POS_READ,
            Cmd.LOAD_OR_UNLOAD_WRITE) == (1, 13, 14, 20, 28, 31)


def test_bad_checksums_and_lengths_are_rejected():
    good = sb.move_time_write(2, 600, 20)
    bad = good[:-1] + bytes([good[-1] ^ 0xFF])
    with pytest.raises(FrameError, match="checksum"):
        sb.decode_frame(bad)
    with pytest.raises(FrameError, match="length"):
        sb.decode_frame(good[:-2])
    p = FrameParser()
    frames = p.feed(b"\x00\x13" + bad + good[:5]) + p.feed(good[5:] + sb.read_request(4, Cmd.POS_READ))
    assert [f.servo_id for f in frames] == [2, 4] and p.rejected == 1
    with pytest.raises(InputError, match="position"):
        sb.move_time_write(1, 1001, 20)
    with pytest.raises(InputError, match="angle limits"):
        sb.angle_limit_write(1, 700, 300)


# --------------------------------------------------------------------------- the pty bus
def test_servo_bus_over_a_pty_simulator():
    with SimulatedBus([1, 2, 3], positions={2: 123}) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        assert bus.read_position(2) == 123
        bus.move(1, 640, 100)
        assert bus.read_position(1) == 640 and bus.read_torque(1)  # a move loads the servo
        bus.torque(1, False)
        assert not bus.read_torque(1)
        bus.set_angle_limits(3, 200, 800)
        assert bus.read_angle_limits(3) == (200, 800)
        bus.move(3, 900, 0)
        assert bus.read_position(3) == 800  # the servo itself refuses positions past its limits
        bus.port.write(sb.move_time_write(2, 999, 0)[:-1] + b"\x00")  # corrupted on the wire: not obeyed
        assert bus.read_position(2) == 123
        sim.wait_idle()
        assert sim.rejected == 1 and [m.position for m in sim.log.moves] == [640, 900]
        with pytest.raises(BusError, match="servo 9 did not answer"):
            bus.read_position(9)
    with SimulatedBus([5]) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        assert bus.read_id() == 5  # broadcast ID read with one servo on the bus
        bus.set_id(254, 7)
        assert bus.read_id() == 7


# --------------------------------------------------------------------------- playback
def _traj(positions_rad, rate=50.0, speed=5.4) -> GaitTrajectory:
    q = np.asarray(positions_rad, dtype=float)
    j = q.shape[1]
    return GaitTrajectory(rate, [f"j{i}" for i in range(j)], q, list(range(1, j + 1)), [(-1.2, 1.2)] * j,
                          ServoMap.default(j), {"servo_velocity_rad_s": speed})


def _moves(sim, sid):
    return [m.position for m in sim.log.moves if m.servo_id == sid]


def test_playback_clamps_limits_and_steps_at_the_rate():
    t = np.arange(50) / 50.0
    q = np.stack([0.3 * np.sin(2 * np.pi * t), np.full(50, 2.0)], axis=1)  # joint 2 asks for 2 rad > 1.2 limit
    q[25, 0] = -1.0  # one 1.3 rad jump within a frame
    traj = _traj(q)
    lim_hi = traj.limits_units()[1][1]
    clock = FakeClock()
    sent_at = []
    with SimulatedBus([1, 2], positions={1: 500, 2: lim_hi}) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        s = play(traj, bus, clock=clock, sleep=clock.sleep, on_frame=lambda k, pos: sent_at.append(clock()))
        sim.wait_idle()
        m1, m2 = _moves(sim, 1), _moves(sim, 2)
    assert s["frames_sent"] == 50 and s["approach_frames"] == 0 and s["torque_off"]
    assert s["max_step_units"] == 26  # 5.4 rad/s × 20 ms × 238.7 units/rad
    assert s["clamped_by"] == {"joint_limit": 50, "max_step": 1}  # joint 2 every frame; joint 1 at the jump
    assert s["clamped"] == s["clamped_by"]["joint_limit"] + s["clamped_by"]["max_step"]
    assert max(m2) == lim_hi == 786 and np.abs(np.diff(m1)).max() <= 26 and m1[25] == m1[24] - 26
    assert all(m.time_ms == 20 for m in sim.log.moves)
    # the schedule, on a clock the test controls (no wall-time assertion): one frame every 20 ms
    np.testing.assert_allclose(np.diff(sent_at), 0.02, atol=1e-12)
    assert s["late_frames"] == 0 and s["measured_rate_hz"] == 50.0
    # torque on at the start, off at the end: broadcast (both servos obey) then per servo
    assert sim.log.torque == [(1, True), (2, True)] + [(1, False), (2, False)] * 2
    assert not any(s_.loaded for s_ in sim.servos.values())


class FakeClock:
    """A monotonic clock that only ``sleep`` (or the test) moves."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


def test_a_late_frame_is_counted_and_the_schedule_resynchronises():
    clock = FakeClock()
    traj = _traj(np.zeros((6, 1)))

    def slow(k, pos):  # frame 2 takes 50 ms (2.5 periods) to send
        if k == 2:
            clock.t += 0.05

    with SimulatedBus([1], positions={1: 500}) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        s = play(traj, bus, clock=clock, sleep=clock.sleep, on_frame=slow)
        sim.wait_idle()
    assert s["frames_sent"] == 6 and s["late_frames"] == 1  # resynchronised: no burst of late frames after it


def test_the_rate_is_capped_by_what_the_bus_carries():
    from t2r.fabrication.playback import max_rate_hz

    assert max_rate_hz(8) == pytest.approx(0.8 * 115200 / 800)  # 8 move frames of 100 bits per step: 115 Hz
    with SimulatedBus([1, 2, 3, 4, 5, 6, 7, 8]) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        with pytest.raises(InputError, match="115"):
            play(_traj(np.zeros((3, 8))), bus, rate_hz=150.0)


def test_start_pose_is_approached_at_the_step_limit():
    traj = _traj(np.zeros((3, 1)) + 0.5, rate=100.0)  # 0.5 rad = 619 units; servo starts at 300
    with SimulatedBus([1], positions={1: 300}) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        s = play(traj, bus, max_step=40)
        sim.wait_idle()
        m = _moves(sim, 1)
    assert s["approach_frames"] == 8 and m[:8] == [340, 380, 420, 460, 500, 540, 580, 619]
    assert m[8:] == [619] * 3 and s["frames_sent"] == 3


def test_torque_off_on_an_injected_error_and_on_ctrl_c():
    traj = _traj(np.zeros((40, 2)), rate=100.0)

    def boom(k, pos):
        if k == 5:
            raise RuntimeError("encoder glitch")

    with SimulatedBus([1, 2]) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        with pytest.raises(RuntimeError, match="encoder glitch; torque switched off"):
            play(traj, bus, on_frame=boom)
        sim.wait_idle()
        assert len(_moves(sim, 1)) == 6 and not any(s.loaded for s in sim.servos.values())
        assert sim.log.torque[-4:] == [(1, False), (2, False)] * 2

    calls = []

    def ctrl_c(dt):
        calls.append(dt)
        if len(calls) == 10:
            raise KeyboardInterrupt

    with SimulatedBus([1, 2]) as sim, ServoBus.open(sim.port, timeout=0.5) as bus:
        with pytest.raises(PlaybackInterrupted, match="after 10 frames; torque switched off") as ei:
            play(traj, bus, sleep=ctrl_c)
        assert ei.value.exit_code == 130
        sim.wait_idle()
        assert len(_moves(sim, 2)) == 10 and not any(s.loaded for s in sim.servos.values())


def test_a_silent_servo_stops_playback_with_torque_off():
    traj = _traj(np.zeros((5, 2)))
    with SimulatedBus([1]) as sim, ServoBus.open(sim.port, timeout=0.2) as bus:  # servo 2 is missing
        with pytest.raises(BusError, match="servo 2 did not answer.*torque switched off"):
            play(traj, bus)
        sim.wait_idle()
        assert sim.log.moves == [] and (1, False) in sim.log.torque


def test_cli_play_dry_run(tmp_path):
    from typer.testing import CliRunner

    from t2r.cli import app

    path = _traj(0.2 * np.sin(np.linspace(0, 6, 30))[:, None] * np.ones((1, 8))).save(tmp_path / "gait.csv")
    r = CliRunner().invoke(app, ["play", str(path), "--dry-run", "--rate", "100", "--json"])
    assert r.exit_code == 0, r.output
    s = json.loads(r.stdout.strip().splitlines()[-1])
    assert s["frames_sent"] == 30 and s["torque_off"] is True and s["clamped"] == 0
    assert s["simulated"]["moves"] == 8 * (30 + s["approach_frames"]) and s["simulated"]["rejected_frames"] == 0
    r = CliRunner().invoke(app, ["play", str(path)])
    assert r.exit_code == 2 and "--port" in r.stderr and len(r.stderr.strip().splitlines()) == 1
