r"""The dynid wire protocol, version 1: one message per UDP datagram, little-endian.

This module is the byte-level specification in code (``docs/real-robot.md``
is the same in prose).  It imports only the standard library so that a
controller-side shim can copy it verbatim.

Message layout
--------------
::

    offset  size  type     field
    0       4     bytes    magic = b"DYID"
    4       1     uint8    protocol version (1)
    5       1     uint8    message type (MsgType)
    6       1     uint8    n_dof (number of joints in the payload vectors; 0 if none)
    7       1     uint8    flags (bit 0: STATE has dq, bit 1: RESET has a seed)
    8       4     uint32   seq: the sender's sequence number, 1, 2, ... per message sent
    12      4     uint32   ack: seq of the peer message this one answers (0 = none)
    16      8     int64    t_send_ns: sender's monotonic clock (ns) when sent
    24      8     int64    t_echo_ns: t_send_ns of the message answered (0 = none)
    32      2     uint16   payload length P in bytes
    34      P     ...      payload (per type, below)
    34+P    4     uint32   CRC-32 (zlib.crc32) of bytes 0 .. 34+P-1

Payloads (``d`` = float64, ``n`` = n_dof)::

    HELLO      (1)  empty                                         backend -> controller
    HELLO_ACK  (2)  d control_dt, d watchdog_s, 32s robot name,    controller -> backend
                    n*d effort limits (N*m)
    RESET      (3)  q seed (valid if flag bit 1), n*d q0, n*d dq0  backend -> controller
    ENABLE     (4)  empty                                         backend -> controller
    DISABLE    (5)  empty                                         backend -> controller
    COMMAND    (6)  B mode (0 torque, 1 reference), 3x pad,       backend -> controller
                    torque: n*d tau; reference: n*d q, n*d dq, n*d ddq
    STATE      (7)  d t, I status word, 4x pad, n*d q, n*d dq,    controller -> backend
                    n*d tau_measured
    HEARTBEAT  (8)  empty                                         either way, answered in kind
    ERROR      (9)  H code, then UTF-8 text (<= 512 bytes)        controller -> backend
    BYE        (10) empty                                         either way

Every request (HELLO, RESET, ENABLE, DISABLE, COMMAND, HEARTBEAT, BYE) gets
exactly one reply whose ``ack`` is the request's ``seq``: HELLO_ACK to HELLO,
HEARTBEAT to HEARTBEAT, BYE to BYE, STATE to the others, or ERROR.  A request
re-sent with the *same* seq (after a lost reply) must not be executed twice:
the controller answers it with the reply it sent the first time.
"""

from __future__ import annotations

import enum
import math
import struct
import time
import zlib
from dataclasses import dataclass, field

try:
    from dynid_env.errors import ProtocolError
except ImportError:  # pragma: no cover - this file copied alone to a controller PC (see docs/real-robot.md)
    class ProtocolError(ValueError):
        """A malformed or inconsistent datagram."""

MAGIC = b"DYID"
VERSION = 1
MAX_DOF = 64
MAX_ERROR_TEXT = 512
NAME_BYTES = 32

HEADER = struct.Struct("<4sBBBBIIqqH")
TRAILER = struct.Struct("<I")
HEADER_SIZE = HEADER.size  # 34
TRAILER_SIZE = TRAILER.size  # 4
MAX_DATAGRAM = HEADER_SIZE + max(48 + 8 * MAX_DOF, 16 + 24 * MAX_DOF, 2 + MAX_ERROR_TEXT) + TRAILER_SIZE

FLAG_HAS_DQ = 0x01
FLAG_HAS_SEED = 0x02
_KNOWN_FLAGS = FLAG_HAS_DQ | FLAG_HAS_SEED
_UINT32 = 2**32


class MsgType(enum.IntEnum):
    HELLO = 1
    HELLO_ACK = 2
    RESET = 3
    ENABLE = 4
    DISABLE = 5
    COMMAND = 6
    STATE = 7
    HEARTBEAT = 8
    ERROR = 9
    BYE = 10


class CommandMode(enum.IntEnum):
    TORQUE = 0
    REFERENCE = 1


class ErrorCode(enum.IntEnum):
    MALFORMED = 1      #: the controller could not decode a message
    VERSION = 2        #: unsupported protocol version
    NOT_ENABLED = 3    #: COMMAND while the drives are disabled
    WATCHDOG = 4       #: the controller disabled the drives: no message for watchdog_s
    BAD_COMMAND = 5    #: non-finite values or wrong n_dof
    BUSY = 6           #: another client owns the controller
    INTERNAL = 7       #: the controller (or simulator) failed
    NOT_RESET = 8      #: ENABLE or COMMAND before the first RESET


_EMPTY = (MsgType.HELLO, MsgType.ENABLE, MsgType.DISABLE, MsgType.HEARTBEAT, MsgType.BYE)
_HELLO_ACK = struct.Struct(f"<dd{NAME_BYTES}s")
_RESET = struct.Struct("<q")
_COMMAND = struct.Struct("<B3x")
_STATE = struct.Struct("<dI4x")
_ERROR = struct.Struct("<H")


# -- message bodies ---------------------------------------------------------------------
@dataclass(frozen=True)
class HelloAck:
    control_dt: float
    watchdog_s: float
    robot: str
    effort: tuple[float, ...]


@dataclass(frozen=True)
class Reset:
    q0: tuple[float, ...]
    dq0: tuple[float, ...]
    seed: int | None = None


@dataclass(frozen=True)
class Command:
    mode: CommandMode
    tau: tuple[float, ...] = ()
    q: tuple[float, ...] = ()
    dq: tuple[float, ...] = ()
    ddq: tuple[float, ...] = ()


@dataclass(frozen=True)
class State:
    t: float
    status: int
    q: tuple[float, ...]
    dq: tuple[float, ...] | None
    tau_measured: tuple[float, ...]


@dataclass(frozen=True)
class Error:
    code: int
    text: str


@dataclass(frozen=True)
class Message:
    """A decoded datagram: header fields plus a typed ``body`` (None for empty payloads)."""

    type: MsgType
    seq: int
    ack: int = 0
    n_dof: int = 0
    t_send_ns: int = 0
    t_echo_ns: int = 0
    body: HelloAck | Reset | Command | State | Error | None = field(default=None)


# -- encoding -----------------------------------------------------------------------------
def _vec(values, n: int, name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ProtocolError(f"{name} must have n_dof={n} values, got {len(out)}")
    return out


def _pack_doubles(*vectors) -> bytes:
    flat = [v for vec in vectors for v in vec]
    return struct.pack(f"<{len(flat)}d", *flat)


def encode(msg_type: MsgType, body=None, *, seq: int, ack: int = 0, n_dof: int = 0,
           t_send_ns: int | None = None, t_echo_ns: int = 0) -> bytes:
    """Serialise one message; ``t_send_ns`` defaults to ``time.monotonic_ns()``.

    Raises :class:`ProtocolError` if the body does not fit the type or ``n_dof``.
    """
    msg_type = MsgType(msg_type)
    if not 0 <= n_dof <= MAX_DOF:
        raise ProtocolError(f"n_dof must be in 0..{MAX_DOF}, got {n_dof}")
    if not (0 < seq < _UINT32 and 0 <= ack < _UINT32):
        raise ProtocolError(f"seq must be in 1..2**32-1 and ack in 0..2**32-1, got seq={seq}, ack={ack}")
    flags = 0
    n = n_dof
    if msg_type in _EMPTY:
        if body is not None:
            raise ProtocolError(f"{msg_type.name} has no payload, got {body!r}")
        payload = b""
    elif msg_type is MsgType.HELLO_ACK:
        name = body.robot.encode("utf-8")[:NAME_BYTES]
        payload = _HELLO_ACK.pack(body.control_dt, body.watchdog_s, name) + _pack_doubles(
            _vec(body.effort, n, "effort"))
    elif msg_type is MsgType.RESET:
        if body.seed is not None:
            flags |= FLAG_HAS_SEED
        payload = _RESET.pack(0 if body.seed is None else int(body.seed)) + _pack_doubles(
            _vec(body.q0, n, "q0"), _vec(body.dq0, n, "dq0"))
    elif msg_type is MsgType.COMMAND:
        mode = CommandMode(body.mode)
        vectors = ((_vec(body.tau, n, "tau"),) if mode is CommandMode.TORQUE else
                   (_vec(body.q, n, "q"), _vec(body.dq, n, "dq"), _vec(body.ddq, n, "ddq")))
        payload = _COMMAND.pack(mode) + _pack_doubles(*vectors)
    elif msg_type is MsgType.STATE:
        if body.dq is not None:
            flags |= FLAG_HAS_DQ
        dq = (0.0,) * n if body.dq is None else _vec(body.dq, n, "dq")
        payload = _STATE.pack(body.t, int(body.status)) + _pack_doubles(
            _vec(body.q, n, "q"), dq, _vec(body.tau_measured, n, "tau_measured"))
    else:  # ERROR
        text = body.text.encode("utf-8")[:MAX_ERROR_TEXT]
        payload = _ERROR.pack(int(body.code)) + text
    if t_send_ns is None:
        t_send_ns = time.monotonic_ns()
    head = HEADER.pack(MAGIC, VERSION, msg_type, n, flags, seq, ack, t_send_ns, t_echo_ns, len(payload))
    data = head + payload
    return data + TRAILER.pack(zlib.crc32(data))


# -- decoding -----------------------------------------------------------------------------
def _expected_payload(msg_type: MsgType, n: int, payload_len: int) -> int | None:
    """Payload size a type needs (None: variable, checked by the caller)."""
    if msg_type in _EMPTY:
        return 0
    if msg_type is MsgType.HELLO_ACK:
        return _HELLO_ACK.size + 8 * n
    if msg_type is MsgType.RESET:
        return _RESET.size + 16 * n
    if msg_type is MsgType.STATE:
        return _STATE.size + 24 * n
    return None


def decode(data: bytes) -> Message:
    """Parse one datagram.  Anything invalid raises :class:`ProtocolError` saying what.

    Checks, in order: minimum length, magic, version, CRC, message type,
    flags, n_dof, payload length against the type.  Float values are *not*
    checked for finiteness here (a NaN encoder reading is data; the backend
    decides what to do with it).
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"expected bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) < HEADER_SIZE + TRAILER_SIZE:
        raise ProtocolError(f"datagram of {len(data)} bytes is shorter than the "
                            f"{HEADER_SIZE + TRAILER_SIZE}-byte header and CRC")
    magic, version, raw_type, n, flags, seq, ack, t_send, t_echo, plen = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ProtocolError(f"bad magic {magic!r}, expected {MAGIC!r} (not a dynid datagram)")
    if version != VERSION:
        raise ProtocolError(f"unsupported protocol version {version}; this side speaks version {VERSION}")
    if len(data) != HEADER_SIZE + plen + TRAILER_SIZE:
        raise ProtocolError(f"header says {plen} payload bytes, datagram has "
                            f"{len(data) - HEADER_SIZE - TRAILER_SIZE}")
    (crc,) = TRAILER.unpack_from(data, HEADER_SIZE + plen)
    if crc != zlib.crc32(data[:HEADER_SIZE + plen]):
        raise ProtocolError("CRC mismatch: the datagram was corrupted")
    try:
        msg_type = MsgType(raw_type)
    except ValueError:
        raise ProtocolError(f"unknown message type {raw_type}") from None
    if flags & ~_KNOWN_FLAGS:
        raise ProtocolError(f"unknown flag bits {flags & ~_KNOWN_FLAGS:#04x} in {msg_type.name}")
    if n > MAX_DOF:
        raise ProtocolError(f"n_dof={n} exceeds the maximum {MAX_DOF}")
    if seq == 0:
        raise ProtocolError(f"{msg_type.name} has seq 0; sequence numbers start at 1")
    payload = data[HEADER_SIZE:HEADER_SIZE + plen]
    want = _expected_payload(msg_type, n, plen)
    if want is not None and plen != want:
        raise ProtocolError(f"{msg_type.name} with n_dof={n} needs a {want}-byte payload, got {plen}")
    body = _decode_body(msg_type, n, flags, payload)
    return Message(msg_type, seq, ack, n, t_send, t_echo, body)


def _doubles(payload: bytes, offset: int, n: int) -> tuple[float, ...]:
    return struct.unpack_from(f"<{n}d", payload, offset)


def _decode_body(msg_type: MsgType, n: int, flags: int, payload: bytes):
    if msg_type in _EMPTY:
        return None
    if msg_type is MsgType.HELLO_ACK:
        dt, watchdog, name = _HELLO_ACK.unpack_from(payload)
        if not (math.isfinite(dt) and dt > 0 and math.isfinite(watchdog) and watchdog > 0):
            raise ProtocolError(f"HELLO_ACK needs control_dt > 0 and watchdog_s > 0, got {dt}, {watchdog}")
        try:
            robot = name.rstrip(b"\0").decode("utf-8")
        except UnicodeDecodeError:
            raise ProtocolError("HELLO_ACK robot name is not UTF-8") from None
        return HelloAck(dt, watchdog, robot, _doubles(payload, _HELLO_ACK.size, n))
    if msg_type is MsgType.RESET:
        (seed,) = _RESET.unpack_from(payload)
        off = _RESET.size
        return Reset(_doubles(payload, off, n), _doubles(payload, off + 8 * n, n),
                     seed if flags & FLAG_HAS_SEED else None)
    if msg_type is MsgType.COMMAND:
        if len(payload) < _COMMAND.size:
            raise ProtocolError(f"COMMAND payload of {len(payload)} bytes has no mode byte")
        (raw_mode,) = _COMMAND.unpack_from(payload)
        try:
            mode = CommandMode(raw_mode)
        except ValueError:
            raise ProtocolError(f"unknown COMMAND mode {raw_mode}") from None
        k = 1 if mode is CommandMode.TORQUE else 3
        want = _COMMAND.size + 8 * k * n
        if len(payload) != want:
            raise ProtocolError(f"COMMAND {mode.name} with n_dof={n} needs a {want}-byte payload, "
                                f"got {len(payload)}")
        off = _COMMAND.size
        if mode is CommandMode.TORQUE:
            return Command(mode, tau=_doubles(payload, off, n))
        return Command(mode, q=_doubles(payload, off, n), dq=_doubles(payload, off + 8 * n, n),
                       ddq=_doubles(payload, off + 16 * n, n))
    if msg_type is MsgType.STATE:
        t, status = _STATE.unpack_from(payload)
        off = _STATE.size
        dq = _doubles(payload, off + 8 * n, n) if flags & FLAG_HAS_DQ else None
        return State(t, status, _doubles(payload, off, n), dq, _doubles(payload, off + 16 * n, n))
    # ERROR
    if not _ERROR.size <= len(payload) <= _ERROR.size + MAX_ERROR_TEXT:
        raise ProtocolError(f"ERROR payload must be {_ERROR.size}..{_ERROR.size + MAX_ERROR_TEXT} bytes, "
                            f"got {len(payload)}")
    (code,) = _ERROR.unpack_from(payload)
    text = payload[_ERROR.size:].decode("utf-8", errors="replace")
    return Error(code, text)


def error_name(code: int) -> str:
    """``ErrorCode`` name of ``code``, or ``"code N"`` for unknown codes."""
    try:
        return ErrorCode(code).name
    except ValueError:
        return f"code {code}"
