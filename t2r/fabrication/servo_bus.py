"""The Hiwonder / LewanSoul bus-servo serial protocol (HTD-45H, LX-16A, LX-224, ...) over pyserial.

Frame (both directions)::

    0x55 0x55  ID  LEN  CMD  PARAM_1 … PARAM_N  CHECKSUM

``ID`` 0–253 (254 = broadcast: every servo obeys, none answers), ``LEN`` = N + 3 (the bytes from
LEN to CHECKSUM), ``CHECKSUM = ~(ID + LEN + CMD + ΣPARAM) & 0xFF``; 16-bit values are little
endian. UART 115200 baud 8N1, half duplex (the Hiwonder TTL/USB debug board or BusLinker turns it
into a USB serial port). Positions are 0–1000 over 240° (0.24° a unit), 500 = centre.

The command numbers are those of Hiwonder's "LewanSoul Bus Servo Communication Protocol" manual
(the same table ships in Hiwonder's Python and Arduino SDKs); :class:`Cmd` lists them all, and the
builders below cover moving with a time, reading the position, torque (load/unload), ID and angle
limits. Nothing here keeps global state: a :class:`ServoBus` owns one port.
"""

from __future__ import annotations

import struct
import time
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, Protocol

from t2r.errors import InputError, T2RError

HEADER = b"\x55\x55"
BROADCAST_ID = 254
BAUD = 115200
POS_MIN, POS_MAX, POS_CENTRE = 0, 1000, 500
RANGE_DEG = 240.0
MAX_MOVE_TIME_MS = 30000


class Cmd(IntEnum):
    """Command numbers of the LewanSoul/Hiwonder bus-servo protocol (``LEN`` of the request in the comment)."""

    MOVE_TIME_WRITE = 1  # 7: pos L,H; time L,H (ms) — move now
    MOVE_TIME_READ = 2  # 3 → 7
    MOVE_TIME_WAIT_WRITE = 7  # 7: like MOVE_TIME_WRITE, starts on MOVE_START
    MOVE_TIME_WAIT_READ = 8  # 3 → 7
    MOVE_START = 11  # 3
    MOVE_STOP = 12  # 3
    ID_WRITE = 13  # 4: new id (stored)
    ID_READ = 14  # 3 → 4
    ANGLE_OFFSET_ADJUST = 17  # 4: signed char, −125…125 (not stored)
    ANGLE_OFFSET_WRITE = 18  # 3: store the offset
    ANGLE_OFFSET_READ = 19  # 3 → 4
    ANGLE_LIMIT_WRITE = 20  # 7: min L,H; max L,H (0–1000, stored)
    ANGLE_LIMIT_READ = 21  # 3 → 7
    VIN_LIMIT_WRITE = 22  # 7: min L,H; max L,H (mV)
    VIN_LIMIT_READ = 23  # 3 → 7
    TEMP_MAX_LIMIT_WRITE = 24  # 4: °C
    TEMP_MAX_LIMIT_READ = 25  # 3 → 4
    TEMP_READ = 26  # 3 → 4
    VIN_READ = 27  # 3 → 5 (mV)
    POS_READ = 28  # 3 → 5 (signed 16-bit position)
    OR_MOTOR_MODE_WRITE = 29  # 7: mode, 0, speed L,H
    OR_MOTOR_MODE_READ = 30  # 3 → 7
    LOAD_OR_UNLOAD_WRITE = 31  # 4: 0 = unload (torque off), 1 = load (torque on)
    LOAD_OR_UNLOAD_READ = 32  # 3 → 4
    LED_CTRL_WRITE = 33  # 4
    LED_CTRL_READ = 34  # 3 → 4
    LED_ERROR_WRITE = 35  # 4
    LED_ERROR_READ = 36  # 3 → 4


#: number of parameter bytes of the servo's reply to each read command
REPLY_PARAMS = {Cmd.MOVE_TIME_READ: 4, Cmd.MOVE_TIME_WAIT_READ: 4, Cmd.ID_READ: 1, Cmd.ANGLE_OFFSET_READ: 1,
                Cmd.ANGLE_LIMIT_READ: 4, Cmd.VIN_LIMIT_READ: 4, Cmd.TEMP_MAX_LIMIT_READ: 1, Cmd.TEMP_READ: 1,
                Cmd.VIN_READ: 2, Cmd.POS_READ: 2, Cmd.OR_MOTOR_MODE_READ: 4, Cmd.LOAD_OR_UNLOAD_READ: 1,
                Cmd.LED_CTRL_READ: 1, Cmd.LED_ERROR_READ: 1}


class FrameError(T2RError):
    """A malformed frame: bad header, length or checksum."""


class BusError(T2RError):
    """The bus failed: a port that cannot be opened or written, a servo that does not answer."""


@dataclass(frozen=True)
class Frame:
    """One decoded frame: servo ``servo_id``, command ``cmd`` and its parameter bytes."""

    servo_id: int
    cmd: int
    params: bytes = b""

    def encode(self) -> bytes:
        """The bytes on the wire."""
        return encode_frame(self.servo_id, self.cmd, self.params)


def checksum(servo_id: int, length: int, cmd: int, params: bytes) -> int:
    """``~(ID + LEN + CMD + ΣPARAM) & 0xFF``."""
    return ~(servo_id + length + cmd + sum(params)) & 0xFF


def encode_frame(servo_id: int, cmd: int, params: bytes = b"") -> bytes:
    """``0x55 0x55 ID LEN CMD PARAMS CHECKSUM`` for servo ``servo_id`` (0–254)."""
    if not 0 <= servo_id <= BROADCAST_ID:
        raise InputError(f"servo ID {servo_id}: must be 0–253 (254 = broadcast)")
    params = bytes(params)
    length = len(params) + 3
    return HEADER + bytes([servo_id, length, int(cmd)]) + params + bytes([checksum(servo_id, length, cmd, params)])


def decode_frame(data: bytes) -> Frame:
    """Decode exactly one frame; :class:`FrameError` on a bad header, length or checksum."""
    data = bytes(data)
    if len(data) < 6 or data[:2] != HEADER:
        raise FrameError(f"not a bus-servo frame: {data.hex(' ')}")
    servo_id, length, cmd = data[2], data[3], data[4]
    if length < 3 or len(data) != length + 3:
        raise FrameError(f"frame length byte {length} does not match {len(data)} bytes: {data.hex(' ')}")
    params = data[5:-1]
    want = checksum(servo_id, length, cmd, params)
    if data[-1] != want:
        raise FrameError(f"checksum 0x{data[-1]:02x} != 0x{want:02x} in frame {data.hex(' ')}")
    return Frame(servo_id, cmd, params)


class FrameParser:
    """Incremental decoder of a byte stream: :meth:`feed` returns the complete, valid frames.

    Bytes before a header are skipped; a frame with a bad checksum is dropped (counted in
    :attr:`rejected`) and the search resumes one byte after its header.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.rejected = 0

    def feed(self, data: bytes) -> list[Frame]:
        """Append ``data``; return every frame completed by it."""
        self._buf += data
        out: list[Frame] = []
        buf = self._buf
        while True:
            start = buf.find(HEADER)
            if start < 0:
                del buf[: max(len(buf) - 1, 0)]  # keep a trailing 0x55: it may start a header
                return out
            del buf[:start]
            if len(buf) < 4:
                return out
            length = buf[3]
            if length < 3 or length > 32:  # the longest frame of the protocol has LEN 7
                self.rejected += 1
                del buf[:1]
                continue
            if len(buf) < length + 3:
                return out
            raw = bytes(buf[: length + 3])
            try:
                out.append(decode_frame(raw))
                del buf[: length + 3]
            except FrameError:
                self.rejected += 1
                del buf[:1]


# --------------------------------------------------------------------------- request builders
def _u16(v: int) -> bytes:
    return struct.pack("<H", int(v) & 0xFFFF)


def move_time_write(servo_id: int, position: int, time_ms: int) -> bytes:
    """SERVO_MOVE_TIME_WRITE: go to ``position`` (0–1000) in ``time_ms`` (0–30000) ms."""
    if not POS_MIN <= position <= POS_MAX:
        raise InputError(f"servo {servo_id}: position {position} outside {POS_MIN}–{POS_MAX}")
    if not 0 <= time_ms <= MAX_MOVE_TIME_MS:
        raise InputError(f"servo {servo_id}: move time {time_ms} ms outside 0–{MAX_MOVE_TIME_MS}")
    return encode_frame(servo_id, Cmd.MOVE_TIME_WRITE, _u16(position) + _u16(time_ms))


def read_request(servo_id: int, cmd: Cmd) -> bytes:
    """A read command (no parameters), e.g. ``read_request(3, Cmd.POS_READ)``."""
    if cmd not in REPLY_PARAMS:
        raise InputError(f"{Cmd(cmd).name}: not a read command")
    return encode_frame(servo_id, cmd)


def load_or_unload_write(servo_id: int, on: bool) -> bytes:
    """SERVO_LOAD_OR_UNLOAD_WRITE: torque on (load) or off (unload: the shaft turns freely)."""
    return encode_frame(servo_id, Cmd.LOAD_OR_UNLOAD_WRITE, bytes([1 if on else 0]))


def id_write(servo_id: int, new_id: int) -> bytes:
    """SERVO_ID_WRITE: renumber servo ``servo_id`` (254 = the only servo on the bus) as ``new_id`` (0–253)."""
    if not 0 <= new_id < BROADCAST_ID:
        raise InputError(f"new servo ID {new_id}: must be 0–253")
    return encode_frame(servo_id, Cmd.ID_WRITE, bytes([new_id]))


def angle_limit_write(servo_id: int, low: int, high: int) -> bytes:
    """SERVO_ANGLE_LIMIT_WRITE: the servo refuses positions outside ``low``–``high`` (0–1000, low < high)."""
    if not POS_MIN <= low < high <= POS_MAX:
        raise InputError(f"servo {servo_id}: angle limits {low}–{high} must satisfy 0 ≤ low < high ≤ 1000")
    return encode_frame(servo_id, Cmd.ANGLE_LIMIT_WRITE, _u16(low) + _u16(high))


def move_stop(servo_id: int) -> bytes:
    """SERVO_MOVE_STOP: stop where it is."""
    return encode_frame(servo_id, Cmd.MOVE_STOP)


# --------------------------------------------------------------------------- the bus
class SerialLike(Protocol):
    """What :class:`ServoBus` needs of a port (a ``serial.Serial`` has it)."""

    def write(self, data: bytes) -> Any: ...
    def read(self, size: int = 1) -> bytes: ...
    def reset_input_buffer(self) -> None: ...
    def close(self) -> None: ...


class ServoBus:
    """One serial port with bus servos on it.

    Writes are fire-and-forget (the servos do not acknowledge); reads wait up to ``timeout`` s for
    the reply and skip the echo of the request that some half-duplex adapters return. Open with
    :meth:`open` (pyserial; ``port`` is a device such as ``/dev/ttyUSB0`` or a pyserial URL) or wrap
    any :class:`SerialLike`.
    """

    def __init__(self, port: SerialLike, *, timeout: float = 0.05, name: str = "servo bus") -> None:
        self.port, self.timeout, self.name = port, float(timeout), name
        self._parser = FrameParser()

    @classmethod
    def open(cls, port: str, *, baud: int = BAUD, timeout: float = 0.05) -> ServoBus:
        """Open ``port`` at ``baud`` 8N1 with pyserial; :class:`BusError` when it cannot be opened."""
        import serial

        try:
            ser = serial.serial_for_url(port, baudrate=baud, timeout=timeout, write_timeout=1.0)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise BusError(f"servo bus {port}: cannot open ({exc}); check the cable and the port name") from None
        return cls(ser, timeout=timeout, name=port)

    def __enter__(self) -> ServoBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the port."""
        self.port.close()

    # ------------------------------------------------------------------ raw I/O
    def send(self, frame: bytes) -> None:
        """Write one encoded frame; :class:`BusError` when the port fails."""
        try:
            self.port.write(frame)
        except Exception as exc:  # pyserial raises SerialException / SerialTimeoutException / OSError
            raise BusError(f"{self.name}: write failed ({type(exc).__name__}: {exc})") from None

    def request(self, servo_id: int, cmd: Cmd) -> Frame:
        """Send read command ``cmd`` to ``servo_id`` and return its reply; :class:`BusError` on silence."""
        if servo_id == BROADCAST_ID:
            raise InputError("a read needs one servo's ID, not the broadcast ID 254")
        reply = self._ask(servo_id, cmd, lambda f: f.servo_id == servo_id)
        if reply is None:
            raise BusError(f"{self.name}: servo {servo_id} did not answer {cmd.name} within "
                           f"{self.timeout * 1000:.0f} ms (check power, wiring and the servo's ID)")
        return reply

    def _ask(self, servo_id: int, cmd: Cmd, accept) -> Frame | None:
        """Send a read and wait up to ``timeout`` for a reply of the right command and length that
        ``accept`` takes (the request's own echo has no parameters and is skipped)."""
        want = REPLY_PARAMS[cmd]
        try:
            self.port.reset_input_buffer()
        except Exception:  # noqa: BLE001 - some ports cannot; stale replies are filtered below
            pass
        self.send(read_request(servo_id, cmd))
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            try:
                chunk = self.port.read(want + 6)
            except Exception as exc:
                raise BusError(f"{self.name}: read failed ({type(exc).__name__}: {exc})") from None
            for f in self._parser.feed(chunk):
                if f.cmd == cmd and len(f.params) == want and accept(f):
                    return f
        return None

    # ------------------------------------------------------------------ commands
    def move(self, servo_id: int, position: int, time_ms: int = 0) -> None:
        """Move servo ``servo_id`` to ``position`` (0–1000) in ``time_ms`` ms."""
        self.send(move_time_write(servo_id, int(position), int(time_ms)))

    def read_position(self, servo_id: int) -> int:
        """The servo's position (units; may be slightly negative or above 1000 near the ends)."""
        return struct.unpack("<h", self.request(servo_id, Cmd.POS_READ).params)[0]

    def torque(self, servo_id: int, on: bool) -> None:
        """Torque on (load) or off (unload) for ``servo_id`` (254: every servo)."""
        self.send(load_or_unload_write(servo_id, on))

    def read_torque(self, servo_id: int) -> bool:
        """Whether the servo is loaded (torque on)."""
        return bool(self.request(servo_id, Cmd.LOAD_OR_UNLOAD_READ).params[0])

    def set_id(self, servo_id: int, new_id: int) -> None:
        """Renumber a servo (254: the only one on the bus). Stored in the servo."""
        self.send(id_write(servo_id, new_id))

    def read_id(self, servo_id: int = BROADCAST_ID) -> int:
        """The ID of ``servo_id``; with 254 (the default) the ID of the only servo on the bus."""
        reply = self._ask(servo_id, Cmd.ID_READ, lambda f: True)
        if reply is None:
            raise BusError(f"{self.name}: no servo answered ID_READ (is exactly one servo connected and powered?)")
        return reply.params[0]

    def set_angle_limits(self, servo_id: int, low: int, high: int) -> None:
        """Store angle limits ``low``–``high`` (units) in the servo."""
        self.send(angle_limit_write(servo_id, low, high))

    def read_angle_limits(self, servo_id: int) -> tuple[int, int]:
        """The stored angle limits (units)."""
        lo, hi = struct.unpack("<HH", self.request(servo_id, Cmd.ANGLE_LIMIT_READ).params)
        return lo, hi

    def stop(self, servo_id: int) -> None:
        """Stop a moving servo where it is."""
        self.send(move_stop(servo_id))
