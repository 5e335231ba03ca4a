r"""The dynid wire protocol, version 2: one message per UDP datagram, little-endian.

Longer than 500 lines because it also holds :class:`ControllerGate`, the
controller's admission rules (session, sequence window, authentication), which
every controller -- the loopback RobotServer and the shim of a real arm --
must apply identically: one stdlib-only file a shim can copy is the point.

This module is the byte-level specification in code (``docs/real-robot.md``
is the same in prose).  It imports only the standard library so that a
controller-side shim can copy it verbatim.

Message layout
--------------
::

    offset  size  type     field
    0       4     bytes    magic = b"DYID"
    4       1     uint8    protocol version (2)
    5       1     uint8    message type (MsgType)
    6       1     uint8    n_dof (number of joints in the payload vectors; 0 if none)
    7       1     uint8    flags (bit 0: STATE has dq, bit 1: RESET has a seed,
                                  bit 2: authenticated, a tag follows the payload)
    8       8     uint64   session id: 0 in HELLO and in replies outside a session;
                           chosen at random by the controller in HELLO_ACK, then
                           carried by every message of the session, both ways
    16      4     uint32   seq: the sender's sequence number, 1, 2, ... per message sent
    20      4     uint32   ack: seq of the peer message this one answers (0 = none)
    24      8     int64    t_send_ns: sender's monotonic clock (ns) when sent
    32      8     int64    t_echo_ns: t_send_ns of the message answered (0 = none)
    40      2     uint16   payload length P in bytes
    42      P     ...      payload (per type, below)
    42+P    T     bytes    tag, T = 16 if flag bit 2 else 0: the first 16 bytes of
                           HMAC-SHA256(key, bytes 0 .. 42+P-1)
    42+P+T  4     uint32   CRC-32 (zlib.crc32) of bytes 0 .. 42+P+T-1

The CRC catches corruption; the tag (with a shared key) proves the sender
holds the key.  A side configured with a key rejects datagrams without a
valid tag; a side without one rejects tagged datagrams (the peers disagree).
A datagram of version 1 is refused with an error saying so.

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

Sessions and the sequence window (see :class:`ControllerGate`): a HELLO opens
a session; only datagrams from that peer's address carrying that session id
(and, with a key, a valid tag) count.  A request is new if its seq is in
``(last, last + WINDOW]``; an older one is answered from the reply cache or
dropped, one further ahead is dropped.  Dropped datagrams are counted, never
acted on, and do not feed the watchdog.
"""

from __future__ import annotations

import enum
import hashlib
import hmac
import math
import os
import secrets
import struct
import time
import zlib
from collections import OrderedDict
from dataclasses import dataclass, field

try:
    from dynid_env.errors import ProtocolError
except ImportError:  # pragma: no cover - this file copied alone to a controller PC (see docs/real-robot.md)
    class ProtocolError(ValueError):
        """A malformed or inconsistent datagram."""

        def __init__(self, *args, reason=None):
            super().__init__(*args)


class VersionMismatch(ProtocolError):
    """The datagram is a dynid datagram of another protocol version."""


class AuthenticationFailure(ProtocolError):
    """The datagram's tag is missing, wrong, or present while this side has no key."""


__all__ = ["MAGIC", "VERSION", "WINDOW", "TAG_SIZE", "MIN_KEY_BYTES", "HEADER", "HEADER_SIZE", "MAX_DATAGRAM",
           "MsgType", "CommandMode", "ErrorCode", "HelloAck", "Reset", "Command", "State", "Error", "Message",
           "encode", "decode", "error_name", "load_key", "ControllerGate", "Admission", "Verdict",
           "ProtocolError", "VersionMismatch", "AuthenticationFailure", "KNOWN_STATUS_BITS"]

MAGIC = b"DYID"
VERSION = 2
#: how far ahead of the last accepted seq a new message may be
WINDOW = 1024
TAG_SIZE = 16
MIN_KEY_BYTES = 16
#: the status bits a STATE may carry (dynid_env.plugins.backend.Status); others are refused
KNOWN_STATUS_BITS = 0x7F
MAX_DOF = 64
MAX_ERROR_TEXT = 512
NAME_BYTES = 32

HEADER = struct.Struct("<4sBBBBQIIqqH")
TRAILER = struct.Struct("<I")
HEADER_SIZE = HEADER.size  # 42
TRAILER_SIZE = TRAILER.size  # 4
MAX_DATAGRAM = (HEADER_SIZE + max(48 + 8 * MAX_DOF, 16 + 24 * MAX_DOF, 2 + MAX_ERROR_TEXT) + TAG_SIZE
                + TRAILER_SIZE)

FLAG_HAS_DQ = 0x01
FLAG_HAS_SEED = 0x02
FLAG_AUTH = 0x04
_KNOWN_FLAGS = FLAG_HAS_DQ | FLAG_HAS_SEED | FLAG_AUTH
_UINT32 = 2**32
_UINT64 = 2**64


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
    NOT_RESET = 8      #: ENABLE or COMMAND before the first RESET (of this session, after a DISABLE)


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
    session: int = 0
    authenticated: bool = False


# -- encoding -----------------------------------------------------------------------------
def _vec(values, n: int, name: str) -> tuple[float, ...]:
    out = tuple(float(v) for v in values)
    if len(out) != n:
        raise ProtocolError(f"{name} must have n_dof={n} values, got {len(out)}")
    return out


def _pack_doubles(*vectors) -> bytes:
    flat = [v for vec in vectors for v in vec]
    return struct.pack(f"<{len(flat)}d", *flat)


def load_key(key=None, key_file=None, *, env: str | None = None) -> bytes | None:
    """The shared key from ``key`` (bytes), a file (its bytes, surrounding whitespace stripped) or an
    environment variable named ``env`` (its UTF-8 bytes); ``None`` if none is given.

    Never take a key on a command line: other users see it in the process list.
    Raises :class:`ValueError` if more than one source is given or the key is shorter than
    :data:`MIN_KEY_BYTES`.
    """
    given = [name for name, v in (("key", key), ("key_file", key_file), ("key_env", env)) if v is not None]
    if len(given) > 1:
        raise ValueError(f"give one of key=, key_file= or an environment variable, got {given}")
    if key_file is not None:
        try:
            with open(key_file, "rb") as fh:
                key = fh.read().strip()
        except OSError as exc:
            raise ValueError(f"cannot read the key file {key_file}: {exc}") from exc
    elif env is not None:
        value = os.environ.get(env)
        if value is None:
            raise ValueError(f"the environment variable {env} holding the key is not set")
        key = value.strip().encode("utf-8")
    if key is None:
        return None
    if not isinstance(key, (bytes, bytearray)):
        raise ValueError(f"key must be bytes (read it from a file or an environment variable), "
                         f"got {type(key).__name__}")
    if len(key) < MIN_KEY_BYTES:
        raise ValueError(f"key must have at least {MIN_KEY_BYTES} bytes, got {len(key)}")
    return bytes(key)


def _tag(key: bytes, data: bytes) -> bytes:
    return hmac.new(key, data, hashlib.sha256).digest()[:TAG_SIZE]


def encode(msg_type: MsgType, body=None, *, seq: int, ack: int = 0, n_dof: int = 0,
           t_send_ns: int | None = None, t_echo_ns: int = 0, session: int = 0, key: bytes | None = None) -> bytes:
    """Serialise one message; ``t_send_ns`` defaults to ``time.monotonic_ns()``.

    With ``key`` the datagram is authenticated (flag bit 2 and a 16-byte HMAC-SHA256 tag).
    Raises :class:`ProtocolError` if the body does not fit the type or ``n_dof``.
    """
    msg_type = MsgType(msg_type)
    if not 0 <= n_dof <= MAX_DOF:
        raise ProtocolError(f"n_dof must be in 0..{MAX_DOF}, got {n_dof}")
    if not (0 < seq < _UINT32 and 0 <= ack < _UINT32):
        raise ProtocolError(f"seq must be in 1..2**32-1 and ack in 0..2**32-1, got seq={seq}, ack={ack}")
    if not 0 <= session < _UINT64:
        raise ProtocolError(f"session must be in 0..2**64-1, got {session}")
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
    if key is not None:
        flags |= FLAG_AUTH
    head = HEADER.pack(MAGIC, VERSION, msg_type, n, flags, session, seq, ack, t_send_ns, t_echo_ns, len(payload))
    data = head + payload
    if key is not None:
        data += _tag(key, data)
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


def decode(data: bytes, *, key: bytes | None = None) -> Message:
    """Parse one datagram.  Anything invalid raises :class:`ProtocolError` saying what.

    Checks, in order: minimum length, magic, version (:class:`VersionMismatch`),
    length, CRC, authentication (:class:`AuthenticationFailure`: with ``key`` a
    valid tag is required, without one a tagged datagram is refused), message
    type, flags, n_dof, payload length against the type.  Float values are
    *not* checked for finiteness here (a NaN encoder reading is data; the
    backend decides what to do with it).
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise ProtocolError(f"expected bytes, got {type(data).__name__}")
    data = bytes(data)
    if len(data) < 5:
        raise ProtocolError(f"datagram of {len(data)} bytes is shorter than the "
                            f"{HEADER_SIZE + TRAILER_SIZE}-byte header and CRC")
    if data[:4] != MAGIC:
        raise ProtocolError(f"bad magic {data[:4]!r}, expected {MAGIC!r} (not a dynid datagram)")
    if data[4] != VERSION:
        raise VersionMismatch(f"unsupported protocol version {data[4]}; this side speaks version {VERSION} "
                              "(sessions and authentication, see docs/real-robot.md): update the peer")
    if len(data) < HEADER_SIZE + TRAILER_SIZE:
        raise ProtocolError(f"datagram of {len(data)} bytes is shorter than the "
                            f"{HEADER_SIZE + TRAILER_SIZE}-byte header and CRC")
    magic, version, raw_type, n, flags, session, seq, ack, t_send, t_echo, plen = HEADER.unpack_from(data)
    tag_len = TAG_SIZE if flags & FLAG_AUTH else 0
    if len(data) != HEADER_SIZE + plen + tag_len + TRAILER_SIZE:
        raise ProtocolError(f"header says {plen} payload bytes, datagram has "
                            f"{len(data) - HEADER_SIZE - tag_len - TRAILER_SIZE}")
    end = HEADER_SIZE + plen + tag_len
    (crc,) = TRAILER.unpack_from(data, end)
    if crc != zlib.crc32(data[:end]):
        raise ProtocolError("CRC mismatch: the datagram was corrupted")
    if key is not None:
        if not tag_len:
            raise AuthenticationFailure("unauthenticated datagram: this side requires a tag (shared key)")
        if not hmac.compare_digest(data[end - TAG_SIZE:end], _tag(key, data[:end - TAG_SIZE])):
            raise AuthenticationFailure("bad authentication tag: wrong key, or the datagram was forged")
    elif tag_len:
        raise AuthenticationFailure("the peer authenticates its datagrams but this side has no key; "
                                    "configure the same key= / key_file= on both sides")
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
    return Message(msg_type, seq, ack, n, t_send, t_echo, body, session, bool(tag_len))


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


# -- the controller's admission rules ----------------------------------------------------------
class Verdict(enum.Enum):
    EXECUTE = "execute"  #: a new request of the session (or a HELLO opening one): execute it, then reply
    RESEND = "resend"    #: a re-sent request already executed: send ``reply`` (the cached answer) again
    REPLY = "reply"      #: not executed, but answer ``reply`` (BUSY to a second client, VERSION to an old one)
    DROP = "drop"        #: garbage, foreign, unauthenticated, replayed or out-of-window: ignore (it is counted)


@dataclass(frozen=True)
class Admission:
    verdict: Verdict
    message: Message | None = None
    reply: bytes | None = None


def _intact_old_datagram(data: bytes) -> bool:
    """A datagram of an older version whose own CRC-32 trailer checks out (not random bytes)."""
    return (len(data) >= 38 and data[4] < VERSION
            and zlib.crc32(data[:-TRAILER_SIZE]) == int.from_bytes(data[-TRAILER_SIZE:], "little"))


class ControllerGate:
    """Which datagrams a controller acts on: one session, a sequence window, optional authentication.

    Stdlib only, shared by :class:`~dynid_env.backends.network.server.RobotServer` and the shim
    (``docs/examples/real_robot_shim.py``).  Rules (``docs/real-robot.md`` has them in prose):

    * a datagram that does not decode (garbage, corruption, wrong or missing tag with a key) is
      dropped and counted (``garbage``, ``unauthenticated``); an intact datagram of an older
      protocol version (its CRC checks out) gets one ERROR VERSION reply (``version``);
    * a HELLO opens a new session with a random 64-bit id, returned in the HELLO_ACK header --
      unless another peer holds a live session (ERROR BUSY, ``busy``).  A HELLO re-sent by the
      peer (same seq) is answered from the cache, not opened twice;
    * any other datagram counts only if it comes from the session's peer address with the session
      id (else ``foreign``) and its seq is in ``(last, last + window]`` (a re-sent one is answered
      from the cache, ``resent``; an older one is ``old``; one too far ahead ``out_of_window``);
    * only accepted new requests feed :attr:`last_accepted` (the controller's watchdog);
    * a session ends with :meth:`end` (after BYE) or when idle for ``session_timeout`` seconds
      (:meth:`expire`); until then no other peer can take the controller over.
    """

    def __init__(self, *, key: bytes | None = None, window: int = WINDOW, session_timeout: float = 10.0,
                 cache: int = 64, clock=time.monotonic) -> None:
        if key is not None and len(key) < MIN_KEY_BYTES:
            raise ValueError(f"key must have at least {MIN_KEY_BYTES} bytes, got {len(key)}")
        if not 1 <= int(window) < _UINT32 // 2:
            raise ValueError(f"window must be in 1..2**31-1, got {window}")
        self.key = key
        self.window = int(window)
        self.session_timeout = float(session_timeout)
        self._cache_size = int(cache)
        self._clock = clock
        self.stats = {"accepted": 0, "resent": 0, "garbage": 0, "version": 0, "unauthenticated": 0,
                      "foreign": 0, "old": 0, "out_of_window": 0, "busy": 0, "sessions": 0}
        self.peer = None
        self.session = 0
        self.last_accepted = clock()
        self._reset_state()

    def _reset_state(self) -> None:
        self.peer_seq = 0
        self._tx_seq = 0
        self._hello = None
        self._cache: OrderedDict[int, bytes] = OrderedDict()

    @property
    def active(self) -> bool:
        """True while a session is open."""
        return self.session != 0

    def end(self) -> None:
        """Close the session (after BYE, or when it expired): the next HELLO may come from anyone."""
        self.peer = None
        self.session = 0
        self._reset_state()

    def expire(self, now: float | None = None) -> bool:
        """End a session idle for ``session_timeout`` s; True if it did."""
        now = self._clock() if now is None else now
        if self.session and now - self.last_accepted > self.session_timeout:
            self.end()
            return True
        return False

    def admit(self, data: bytes, addr) -> Admission:
        """Decide what to do with one datagram from ``addr`` (see the class docstring)."""
        try:
            msg = decode(data, key=self.key)
        except VersionMismatch as exc:
            if not _intact_old_datagram(data):
                self.stats["garbage"] += 1
                return Admission(Verdict.DROP)
            self.stats["version"] += 1  # a genuine older peer: tell it why nothing will work
            return Admission(Verdict.REPLY, None, self._encode(None, MsgType.ERROR,
                                                               Error(ErrorCode.VERSION, str(exc)), session=0))
        except AuthenticationFailure:
            self.stats["unauthenticated"] += 1
            return Admission(Verdict.DROP)
        except ProtocolError:
            self.stats["garbage"] += 1
            return Admission(Verdict.DROP)
        if msg.type is MsgType.HELLO:
            return self._hello_admission(msg, addr)
        if not self.session or addr != self.peer or msg.session != self.session:
            self.stats["foreign"] += 1
            return Admission(Verdict.DROP, msg)
        return self._in_window(msg)

    def _in_window(self, msg: Message) -> Admission:
        if msg.seq <= self.peer_seq:
            cached = self._cache.get(msg.seq)
            if cached is not None:
                self.stats["resent"] += 1
                return Admission(Verdict.RESEND, msg, cached)
            self.stats["old"] += 1
            return Admission(Verdict.DROP, msg)
        if msg.seq > self.peer_seq + self.window:
            self.stats["out_of_window"] += 1
            return Admission(Verdict.DROP, msg)
        self.peer_seq = msg.seq
        self.last_accepted = self._clock()
        self.stats["accepted"] += 1
        return Admission(Verdict.EXECUTE, msg)

    def _hello_admission(self, msg: Message, addr) -> Admission:
        if self.session and addr == self.peer and self._hello == (msg.seq, msg.t_send_ns):
            return self._in_window(msg)  # the peer re-sent its HELLO: the cached HELLO_ACK, no new session
        if self.session and addr == self.peer and msg.seq <= self.peer_seq:
            self.stats["old"] += 1  # a late copy of an earlier HELLO must not restart the session
            return Admission(Verdict.DROP, msg)
        if self.session and addr != self.peer:
            self.stats["busy"] += 1
            return Admission(Verdict.REPLY, msg, self._encode(msg, MsgType.ERROR, Error(
                ErrorCode.BUSY, f"the controller is in use by another client (session open); it ends with that "
                                f"client's BYE or after {self.session_timeout:g} s of silence"), session=0))
        self.end()
        self.peer = addr
        self.session = secrets.randbits(64) or 1
        self.peer_seq = msg.seq
        self._hello = (msg.seq, msg.t_send_ns)
        self.last_accepted = self._clock()
        self.stats["sessions"] += 1
        self.stats["accepted"] += 1
        return Admission(Verdict.EXECUTE, msg)

    def _encode(self, request: Message | None, msg_type: MsgType, body=None, *, n_dof: int = 0,
                session: int | None = None) -> bytes:
        self._tx_seq = self._tx_seq % (_UINT32 - 1) + 1
        return encode(msg_type, body, seq=self._tx_seq, ack=0 if request is None else request.seq, n_dof=n_dof,
                      t_echo_ns=0 if request is None else request.t_send_ns,
                      session=self.session if session is None else session, key=self.key)

    def reply(self, request: Message, msg_type: MsgType, body=None, *, n_dof: int = 0) -> bytes:
        """Encode the answer to an executed ``request`` in this session and cache it for re-sends."""
        data = self._encode(request, msg_type, body, n_dof=n_dof)
        self._cache[request.seq] = data
        while len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return data
