"""The ``"network"`` backend: drive a robot's controller over the dynid wire protocol (UDP).

Each :meth:`NetworkBackend.step` is one request/reply exchange, in lock-step
with the controller: the backend sends a COMMAND with a fresh sequence number
and waits for the STATE that acknowledges it.  Every wait has a deadline
(``timeout``); a request whose reply is lost is re-sent with the *same* seq
up to ``retries`` times within that deadline (the controller answers a
re-sent request from its cache and never executes it twice).

What it raises (all :class:`~dynid_env.errors.BackendError`, so a supervisor
can stop safely and report the cause; each carries its
:class:`~dynid_env.errors.StopReason` in ``reason``, set here where it is
raised, which the supervisor reports -- it never reads the message):

* :class:`~dynid_env.errors.BackendTimeoutError` -- no reply within ``timeout``
  (packet loss beyond the retries, a dead or stalled controller);
* :class:`~dynid_env.errors.ProtocolError` -- a malformed datagram, a reply of
  the wrong type, non-finite sensor values, time going backwards, or (with
  ``on_stale="raise"``) a reply to an older request;
* :class:`~dynid_env.errors.BackendError` -- the controller refused
  (ERROR message: watchdog, drives disabled, bad command) or refused the
  connection (nothing listening).

Sessions and authentication (protocol version 2): the HELLO handshake gets a
random session id from the controller; replies of another session, with a
seq outside the window, or (with ``key``) without a valid HMAC-SHA256 tag are
dropped and counted in :attr:`stats` (``foreign``, ``out_of_window``,
``unauthenticated``), never taken for the controller's answer.  After a
failed exchange (timeout, refusal, the controller's watchdog) the next
:meth:`~NetworkBackend.reset` opens a new session with a new HELLO before its
RESET, as the controller requires.  A STATE with status bits this side does
not know is a :class:`~dynid_env.errors.ProtocolError`.

Duplicated replies (same seq twice) are dropped silently; replies to older
requests (delayed or reordered) are dropped and counted in :attr:`stats`.
A reply slower than ``stale_after`` seconds is returned with
:attr:`~dynid_env.plugins.backend.Status.STALE` set in its status.

The backend is not deterministic (a real robot is not), and its states carry
no ground truth (``state.truth is None``).
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np

from dynid_env.plugins.backend import Backend, BackendState, Status

from dynid_env.errors import BackendError, BackendTimeoutError, InputError, ProtocolError, ShapeError, StopReason
from dynid_env.input_checks import reject_unknown
from dynid_env.backends.network import protocol as P

__all__ = ["NetworkBackend", "parse_address"]

_KNOWN_STATUS = int(sum(int(flag) for flag in Status))


def parse_address(address) -> tuple[str, int]:
    """``"host:port"`` or ``(host, port)`` -> ``(host, port)``; a clear error otherwise."""
    if isinstance(address, str):
        host, sep, port = address.rpartition(":")
        if not sep or not host:
            raise InputError(f"expected address as 'host:port', got {address!r}")
        address = (host.strip("[]"), port)
    try:
        host, port = address
        port = int(port)
    except (TypeError, ValueError) as exc:
        raise InputError(f"expected address as 'host:port' or (host, port), got {address!r}") from exc
    if not 0 < port < 65536:
        raise InputError(f"port must be in 1..65535, got {port}")
    return str(host), port


class NetworkBackend(Backend):
    """A robot controller reached over UDP (see ``docs/real-robot.md``).

    Parameters (keyword-only)
    -------------------------
    address : str or (str, int)
        Controller address, ``"192.168.1.20:5555"`` or ``("127.0.0.1", port)``.
    model : RobotModel, optional
        If given, the controller's joint count must match ``model.n_dof``.
    timeout : float
        Seconds to wait for the reply to each COMMAND (default 0.25).
    retries : int
        Re-sends of an unanswered request within ``timeout`` (default 2).
    connect_timeout : float
        Seconds to wait for the HELLO handshake in the constructor (default 2).
    reset_timeout : float
        Seconds to wait for RESET (a real arm may have to move to ``q0``; default 30).
    stale_after : float
        Round-trip time (s) above which a state is flagged ``Status.STALE`` (default 0.05).
    on_stale : {"discard", "raise"}
        What to do with a reply to an older request (delayed or reordered).
    key, key_file, key_env : bytes, path, str, optional
        The controller's shared key (at least 16 bytes) for HMAC-SHA256
        authentication, given as bytes, as a file holding it, or as the name
        of an environment variable holding it (at most one).  Never put a key
        on a command line.

    Raises
    ------
    BackendError
        In the constructor if no controller answers the handshake.
    """

    name = "network"

    _OPTIONS = ("address", "model", "timeout", "retries", "connect_timeout", "reset_timeout",
                "stale_after", "on_stale", "key", "key_file", "key_env")

    def __init__(self, **options) -> None:
        reject_unknown(options, "NetworkBackend", self._OPTIONS)
        if "address" not in options:
            raise InputError("NetworkBackend needs address='host:port' of the robot's controller")
        self.address = parse_address(options["address"])
        self.timeout = float(options.get("timeout", 0.25))
        self.retries = int(options.get("retries", 2))
        self.connect_timeout = float(options.get("connect_timeout", 2.0))
        self.reset_timeout = float(options.get("reset_timeout", 30.0))
        self.stale_after = float(options.get("stale_after", 0.05))
        self.on_stale = options.get("on_stale", "discard")
        for key in ("timeout", "connect_timeout", "reset_timeout", "stale_after"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{key} must be a finite number of seconds > 0, got {value}")
        if self.retries < 0:
            raise InputError(f"retries must be >= 0, got {self.retries}")
        if self.on_stale not in ("discard", "raise"):
            raise InputError(f"on_stale must be 'discard' or 'raise', got {self.on_stale!r}")
        try:
            self._key = P.load_key(options.get("key"), options.get("key_file"), env=options.get("key_env"))
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        self.stats = {"sent": 0, "received": 0, "resent": 0, "duplicates": 0, "stale": 0, "foreign": 0,
                      "unauthenticated": 0, "out_of_window": 0, "sessions": 0,
                      "rtt_last": math.nan, "rtt_max": 0.0}
        self._session = 0
        self._needs_hello = True
        self._n = 0
        self._seq = 0
        self._last_rx_seq = 0
        self._t_offset = None  # controller time at the last reset; None = not reset
        self._t_last = None
        self._sock = None
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            # connect(): only the controller's datagrams reach us, and ICMP
            # "port unreachable" surfaces as ConnectionRefusedError.
            sock.connect(self.address)
        except OSError as exc:
            sock.close()
            raise BackendError(f"cannot reach controller at {self._where}: {exc}") from exc
        self._sock = sock
        try:
            reply = self._handshake()
        except BackendError:
            self.close()
            raise
        hello: P.HelloAck = reply.body
        self._n = reply.n_dof
        model = options.get("model")
        if model is not None and model.n_dof != self._n:
            self.close()
            raise ShapeError(f"the controller at {self._where} drives {self._n} joints, "
                             f"the model {getattr(model, 'name', '')!r} has {model.n_dof}")
        self.model = model
        self._control_dt = hello.control_dt
        self.watchdog_s = hello.watchdog_s
        self.robot = hello.robot
        self._effort = np.asarray(hello.effort, dtype=float)

    # -- Backend interface -------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return self._n

    @property
    def control_dt(self) -> float:
        return self._control_dt

    @property
    def deterministic(self) -> bool:
        return False

    @property
    def effort_limits(self) -> np.ndarray:
        """Torque limits (N*m) the controller reported, shape (n_dof,)."""
        return self._effort.copy()

    def _handshake(self) -> P.Message:
        """HELLO: open a new session (its id comes in the HELLO_ACK header)."""
        self._session = 0
        try:
            reply = self._request(P.MsgType.HELLO, expect=P.MsgType.HELLO_ACK, timeout=self.connect_timeout)
        except BackendTimeoutError as exc:
            raise BackendTimeoutError(f"{exc} (a controller configured with another key, or none, drops every "
                                      f"datagram of this one: check key=/key_file=)") from exc
        if reply.session == 0:
            raise ProtocolError(f"controller at {self._where} answered HELLO without a session id")
        if self._n and reply.n_dof != self._n:
            raise ProtocolError(f"controller at {self._where} now reports n_dof={reply.n_dof}, was {self._n}")
        if reply.n_dof < 1:
            raise ProtocolError(f"controller at {self._where} reports n_dof={reply.n_dof}")
        self._session = reply.session
        self._last_rx_seq = reply.seq
        self._needs_hello = False
        self.stats["sessions"] += 1
        return reply

    def reset(self, q0, dq0=None, *, seed=None) -> BackendState:
        """RESET the arm to ``(q0, dq0)`` (the controller may move there), then ENABLE the drives.

        Every reset but the first after the constructor's handshake opens a new session with a
        new HELLO first: the controller re-arms its drives after a watchdog trip or a lost
        session only after a new HELLO and RESET, and a fresh session costs one round trip.
        """
        q0 = self._vector(q0, "q0")
        dq0 = np.zeros(self._n) if dq0 is None else self._vector(dq0, "dq0")
        if seed is not None and not -2**63 <= int(seed) < 2**63:
            raise InputError(f"seed must fit in 64 bits, got {seed}")
        self._t_offset = None
        if self._needs_hello:
            self._handshake()
        body = P.Reset(tuple(q0.tolist()), tuple(dq0.tolist()), None if seed is None else int(seed))
        self._state_of(self._request(P.MsgType.RESET, body, timeout=self.reset_timeout))
        reply = self._request(P.MsgType.ENABLE)
        state = self._state_of(reply)
        if state.status & Status.DISABLED:
            raise BackendError(f"controller at {self._where} did not enable the drives (status {state.status!r})")
        self._t_offset = state.t
        self._t_last = state.t
        self._needs_hello = True  # the next reset starts from a new session
        return BackendState(0.0, state.q, state.dq, np.zeros(self._n), state.status & ~Status.DISABLED, None)

    def step(self, tau) -> BackendState:
        tau = self._vector(tau, "tau")
        return self._command(P.Command(P.CommandMode.TORQUE, tau=tuple(tau.tolist())))

    def step_reference(self, q, dq, ddq) -> BackendState:
        """Send a REFERENCE command: the controller tracks ``(q, dq, ddq)`` for one period."""
        vectors = [tuple(self._vector(v, name).tolist()) for v, name in ((q, "q"), (dq, "dq"), (ddq, "ddq"))]
        return self._command(P.Command(P.CommandMode.REFERENCE, q=vectors[0], dq=vectors[1], ddq=vectors[2]))

    def ping(self) -> float:
        """HEARTBEAT round trip; returns its time in seconds (also keeps the watchdog quiet)."""
        t0 = time.monotonic()
        self._request(P.MsgType.HEARTBEAT, expect=P.MsgType.HEARTBEAT)
        return time.monotonic() - t0

    def disable(self) -> BackendState:
        """Ask the controller to disable the drives (its safe stop); ``reset`` re-enables."""
        self._t_offset = None
        state = self._state_of(self._request(P.MsgType.DISABLE))
        return BackendState(state.t, state.q, state.dq, state.tau_measured, state.status, None)

    def close(self) -> None:
        """DISABLE and say BYE (best effort, short timeouts), then close the socket.  Idempotent."""
        sock = self._sock
        if sock is None:
            return
        try:
            if self._t_offset is not None:
                self._request(P.MsgType.DISABLE, timeout=min(self.timeout, 0.2))
            self._request(P.MsgType.BYE, expect=P.MsgType.BYE, timeout=min(self.timeout, 0.2))
        except BackendError:
            pass  # the controller is gone; its watchdog disables the drives
        finally:
            self._sock = None
            self._t_offset = None
            sock.close()

    def __del__(self) -> None:
        sock = getattr(self, "_sock", None)
        if sock is not None:
            sock.close()

    def __repr__(self) -> str:
        return f"<NetworkBackend {self._where} robot={getattr(self, 'robot', '?')!r} n_dof={getattr(self, '_n', '?')}>"

    # -- internals ------------------------------------------------------------------------
    @property
    def _where(self) -> str:
        return f"{self.address[0]}:{self.address[1]}"

    def _vector(self, x, name: str) -> np.ndarray:
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"expected {name} as {self._n} numbers, got {x!r}") from exc
        if arr.shape != (self._n,):
            raise ShapeError(f"expected {name} of shape ({self._n},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            bad = int(np.flatnonzero(~np.isfinite(arr))[0])
            raise InputError(f"{name} must be finite; joint {bad + 1} is {float(arr[bad])}")
        return arr

    def _command(self, cmd: P.Command) -> BackendState:
        if self._t_offset is None:
            raise BackendError("step() before reset() (or after a failure or disable()); call reset(q0) first")
        try:
            reply = self._request(P.MsgType.COMMAND, cmd)
            state = self._state_of(reply)
            if not state.t > self._t_last:
                raise ProtocolError(f"stale state from {self._where}: time went from {self._t_last} to "
                                    f"{state.t} (seq {reply.seq})", reason=StopReason.OUT_OF_ORDER)
        except BackendError:
            self._t_offset = None  # a failed link needs an explicit reset
            raise
        self._t_last = state.t
        status = state.status
        if self.stats["rtt_last"] > self.stale_after:
            status |= Status.STALE
        return BackendState(state.t - self._t_offset, state.q, state.dq, state.tau_measured, status, None)

    def _state_of(self, reply: P.Message) -> BackendState:
        s: P.State = reply.body
        if reply.n_dof != self._n:
            raise ProtocolError(f"STATE seq {reply.seq} has n_dof={reply.n_dof}, expected {self._n}")
        values = {"q": s.q, "tau_measured": s.tau_measured}
        if s.dq is not None:
            values["dq"] = s.dq
        for name, vec in values.items():
            bad = [j for j, v in enumerate(vec) if not math.isfinite(v)]
            if bad:
                raise ProtocolError(f"controller at {self._where} sent non-finite {name} "
                                    f"(joint {bad[0] + 1} = {vec[bad[0]]}) in STATE seq {reply.seq}")
        if not math.isfinite(s.t):
            raise ProtocolError(f"controller at {self._where} sent non-finite time {s.t} in STATE seq {reply.seq}")
        if s.status & ~_KNOWN_STATUS:  # IntFlag would keep unknown bits silently
            raise ProtocolError(f"STATE seq {reply.seq} from {self._where} has unknown status bits "
                                f"{s.status & ~_KNOWN_STATUS:#x} (status word {s.status:#x})")
        status = Status(s.status)
        dq = None if s.dq is None else np.array(s.dq)
        return BackendState(s.t, np.array(s.q), dq, np.array(s.tau_measured), status, None)

    def _request(self, msg_type: P.MsgType, body=None, *, expect: P.MsgType = P.MsgType.STATE,
                 timeout: float | None = None) -> P.Message:
        """Send one request and return the reply that acknowledges it (see the module docstring)."""
        try:
            return self._exchange(msg_type, body, expect, timeout)
        except BackendError:
            self._needs_hello = True  # the controller may have ended or tripped the session
            raise

    def _exchange(self, msg_type: P.MsgType, body, expect: P.MsgType, timeout: float | None) -> P.Message:
        if self._sock is None:
            raise BackendError(f"the network backend for {self._where} is closed; make a new one")
        timeout = self.timeout if timeout is None else timeout
        self._seq += 1
        seq = self._seq
        n = self._n if msg_type in (P.MsgType.RESET, P.MsgType.COMMAND) else 0
        t_send = time.monotonic_ns()
        data = P.encode(msg_type, body, seq=seq, n_dof=n, t_send_ns=t_send, session=self._session, key=self._key)
        hello = msg_type is P.MsgType.HELLO
        start = time.monotonic()
        deadline = start + timeout
        interval = timeout / (self.retries + 1)
        self._send(data)
        resends = 0
        next_send = start + interval
        while True:
            now = time.monotonic()
            if now >= deadline:
                raise BackendTimeoutError(
                    f"no reply to {msg_type.name} seq {seq} from the controller at {self._where} within "
                    f"{timeout:g} s ({resends} re-send(s)); the controller may have died or stalled, or "
                    f"the link is losing packets")
            if resends < self.retries and now >= next_send:
                self._send(data)  # same bytes, same seq: the controller answers from its cache
                resends += 1
                self.stats["resent"] += 1
                next_send += interval
            wait = (deadline if resends >= self.retries else min(deadline, next_send)) - now
            self._sock.settimeout(max(wait, 1e-4))
            try:
                raw = self._sock.recv(P.MAX_DATAGRAM + 64)
            except TimeoutError:
                continue
            except ConnectionRefusedError as exc:
                raise BackendError(f"the controller at {self._where} refused {msg_type.name} seq {seq} "
                                   f"(nothing listens there: not started, or it died)",
                                   reason=StopReason.CONNECTION_LOST) from exc
            except OSError as exc:
                raise BackendError(f"network error talking to {self._where}: {exc}") from exc
            self.stats["received"] += 1
            try:
                reply = P.decode(raw, key=self._key)
            except P.AuthenticationFailure:
                self.stats["unauthenticated"] += 1  # forged or keyed differently: not the controller's word
                continue
            except ProtocolError as exc:
                raise ProtocolError(f"malformed datagram from the controller at {self._where} while waiting "
                                    f"for the reply to {msg_type.name} seq {seq}: {exc}") from exc
            if not hello:
                if reply.session != self._session:
                    self.stats["foreign"] += 1
                    continue
                if reply.seq <= self._last_rx_seq:
                    self.stats["duplicates"] += 1
                    continue
                if reply.seq > self._last_rx_seq + P.WINDOW:
                    self.stats["out_of_window"] += 1
                    continue
            elif reply.ack != seq:
                self.stats["stale"] += 1  # a late answer to an earlier session's request
                continue
            if reply.ack != seq and not (reply.type is P.MsgType.ERROR and reply.ack == 0):
                self.stats["stale"] += 1
                self._last_rx_seq = reply.seq
                if self.on_stale == "raise":
                    raise ProtocolError(f"out-of-order reply from {self._where}: {reply.type.name} seq "
                                        f"{reply.seq} answers request {reply.ack}, expected {seq}",
                                        reason=StopReason.OUT_OF_ORDER)
                continue
            self._last_rx_seq = reply.seq
            if reply.type is P.MsgType.ERROR:
                err: P.Error = reply.body
                raise BackendError(f"the controller at {self._where} refused {msg_type.name} seq {seq}: "
                                   f"{P.error_name(err.code)}: {err.text}")
            if reply.type is not expect:
                raise ProtocolError(f"expected {expect.name} in reply to {msg_type.name} seq {seq}, got "
                                    f"{reply.type.name} from {self._where}")
            rtt = (time.monotonic_ns() - t_send) / 1e9
            self.stats["rtt_last"] = rtt
            self.stats["rtt_max"] = max(self.stats["rtt_max"], rtt)
            return reply

    def _send(self, data: bytes) -> None:
        try:
            self._sock.send(data)
        except ConnectionRefusedError as exc:
            raise BackendError(f"the controller at {self._where} refused the connection "
                               f"(nothing listens there: not started, or it died)",
                               reason=StopReason.CONNECTION_LOST) from exc
        except OSError as exc:
            raise BackendError(f"cannot send to the controller at {self._where}: {exc}") from exc
        self.stats["sent"] += 1
