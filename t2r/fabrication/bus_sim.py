"""A simulated bus of Hiwonder/LewanSoul servos on a pseudo-terminal (for tests and dry runs).

:class:`SimulatedBus` opens a pty pair (``os.openpty``): clients open :attr:`SimulatedBus.port`
(e.g. ``/dev/pts/7``) with pyserial exactly like a real ``/dev/ttyUSB0``; a thread reads the other
end, parses frames with :class:`~t2r.fabrication.servo_bus.FrameParser` (a bad checksum is
rejected and counted, never obeyed), records every frame and every move, keeps each servo's
position, torque state, ID and angle limits, and answers reads as a servo would. A move
is taken to complete at once; a servo that is not loaded still reports where it was left.
``fail_after`` makes the bus stop answering after that many frames (a cable pulled mid-run).
"""

from __future__ import annotations

import os
import select
import struct
import threading
import time
import tty
from dataclasses import dataclass, field

from t2r.fabrication.servo_bus import BROADCAST_ID, POS_CENTRE, Cmd, Frame, FrameParser


@dataclass
class SimServo:
    """State of one simulated servo."""

    servo_id: int
    position: int = POS_CENTRE
    loaded: bool = False
    limits: tuple[int, int] = (0, 1000)


@dataclass(frozen=True)
class Move:
    """One recorded SERVO_MOVE_TIME_WRITE: when (monotonic s), which servo, where to, in how long."""

    t: float
    servo_id: int
    position: int
    time_ms: int


@dataclass
class BusLog:
    """Everything the simulated bus saw."""

    frames: list[Frame] = field(default_factory=list)
    moves: list[Move] = field(default_factory=list)
    torque: list[tuple[int, bool]] = field(default_factory=list)  # (servo id, on) per LOAD_OR_UNLOAD_WRITE


class SimulatedBus:
    """Servos ``ids`` on a pty; use as a context manager (``with SimulatedBus([1, 2]) as bus: bus.port``)."""

    def __init__(self, ids: list[int] | range = range(1, 9), *, positions: dict[int, int] | None = None,
                 fail_after: int | None = None) -> None:
        self.servos = {int(i): SimServo(int(i)) for i in ids}
        for i, p in (positions or {}).items():
            self.servos[int(i)].position = int(p)
        self.log = BusLog()
        self.parser = FrameParser()
        self.fail_after = fail_after
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master = self._slave = -1
        self.port = ""

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> SimulatedBus:
        """Open the pty and start answering."""
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no newline translation: a byte-exact line like a USB serial port
        tty.setraw(self._master)
        self.port = os.ttyname(self._slave)
        self._thread = threading.Thread(target=self._serve, name="simulated-servo-bus", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and close the pty."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            if fd >= 0:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = -1

    def __enter__(self) -> SimulatedBus:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def rejected(self) -> int:
        """Frames dropped for a bad checksum or length."""
        return self.parser.rejected

    def wait_idle(self, quiet_s: float = 0.05, timeout: float = 2.0) -> None:
        """Wait until no frame arrived for ``quiet_s`` (the thread has processed what was sent)."""
        end = time.monotonic() + timeout
        last = -1
        while time.monotonic() < end:
            n = len(self.log.frames) + self.parser.rejected
            if n == last:
                return
            last = n
            time.sleep(quiet_s)

    # ------------------------------------------------------------------ the servo side
    def _serve(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.02)
            if not ready:
                continue
            try:
                data = os.read(self._master, 1024)
            except OSError:
                return
            for frame in self.parser.feed(data):
                self._handle(frame)

    def _reply(self, servo_id: int, cmd: Cmd, params: bytes) -> None:
        os.write(self._master, Frame(servo_id, cmd, params).encode())

    def _handle(self, f: Frame) -> None:
        with self._lock:
            self.log.frames.append(f)
            if self.fail_after is not None and len(self.log.frames) > self.fail_after:
                return  # the cable is gone: nothing answers, nothing moves
            targets = list(self.servos.values()) if f.servo_id == BROADCAST_ID else (
                [self.servos[f.servo_id]] if f.servo_id in self.servos else [])
            for s in targets:
                self._apply(s, f, broadcast=f.servo_id == BROADCAST_ID)

    def _apply(self, s: SimServo, f: Frame, broadcast: bool) -> None:
        cmd, p = f.cmd, f.params
        if cmd == Cmd.MOVE_TIME_WRITE and len(p) == 4:
            pos, ms = struct.unpack("<HH", p)
            self.log.moves.append(Move(time.monotonic(), s.servo_id, pos, ms))
            s.position = min(max(pos, s.limits[0]), s.limits[1])
            s.loaded = True  # a move loads the servo
        elif cmd == Cmd.LOAD_OR_UNLOAD_WRITE and len(p) == 1:
            s.loaded = bool(p[0])
            self.log.torque.append((s.servo_id, s.loaded))
        elif cmd == Cmd.ANGLE_LIMIT_WRITE and len(p) == 4:
            s.limits = struct.unpack("<HH", p)
        elif cmd == Cmd.ID_WRITE and len(p) == 1:
            self.servos.pop(s.servo_id, None)
            s.servo_id = p[0]
            self.servos[s.servo_id] = s
        elif not p and not broadcast:  # reads: a servo answers only when addressed by its own ID
            if cmd == Cmd.POS_READ:
                self._reply(s.servo_id, Cmd.POS_READ, struct.pack("<h", s.position))
            elif cmd == Cmd.LOAD_OR_UNLOAD_READ:
                self._reply(s.servo_id, Cmd.LOAD_OR_UNLOAD_READ, bytes([int(s.loaded)]))
            elif cmd == Cmd.ANGLE_LIMIT_READ:
                self._reply(s.servo_id, Cmd.ANGLE_LIMIT_READ, struct.pack("<HH", *s.limits))
            elif cmd == Cmd.ID_READ:
                self._reply(s.servo_id, Cmd.ID_READ, bytes([s.servo_id]))
        elif not p and broadcast and cmd == Cmd.ID_READ and len(self.servos) == 1:
            self._reply(s.servo_id, Cmd.ID_READ, bytes([s.servo_id]))
