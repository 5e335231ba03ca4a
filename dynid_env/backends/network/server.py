"""A loopback robot controller: any :class:`~dynid_env.plugins.backend.Backend` behind the wire protocol.

:class:`RobotServer` plays the part of a real arm's controller (the C++ loop
on an EtherCAT master in the paper's rig) so that the whole pipeline can be
tested through :class:`~dynid_env.backends.network.backend.NetworkBackend` without
hardware.  By default it runs the PyBullet arm.  It behaves as a controller
shim must (see ``docs/real-robot.md``):

* admission by :class:`~dynid_env.backends.network.protocol.ControllerGate`:
  a HELLO opens a session (random id); only that peer's datagrams with that
  id, inside the sequence window and (with ``key``) carrying a valid
  HMAC-SHA256 tag count.  Everything else -- garbage, foreign, forged,
  replayed, out-of-window datagrams -- is dropped and counted in
  :attr:`RobotServer.stats`, never acted on, and does not feed the watchdog;
* one client at a time: others get ``BUSY`` until the owner says BYE or its
  session expires (``session_timeout``, default ten watchdog periods);
* requests are executed once: a request re-sent with a seq already seen is
  answered with the cached reply, never stepped twice;
* COMMAND is refused (``NOT_RESET`` / ``NOT_ENABLED``) unless the arm was
  RESET and ENABLEd in this session since the last DISABLE; torques beyond the
  effort limits are saturated by the backend and flagged in the status word;
* a watchdog disables the drives when no accepted message arrived for
  ``watchdog_s`` while enabled; after that (or a lost session) only a new
  HELLO and RESET re-arm them.  The reason is kept in
  :attr:`RobotServer.disabled_reason`.

It binds to a loopback address unless a ``key`` (or ``key_file``) is given:
listening beyond loopback without authentication is refused.  The serving
thread polls its socket with a short timeout, so :meth:`stop` returns within
about ``poll_s``.
"""

from __future__ import annotations

import ipaddress
import math
import socket
import threading
import time
from collections.abc import Callable

from dynid_env.plugins.backend import Backend, Status
from dynid_env.errors import InputError, ProtocolError

from dynid_env.backends.network import protocol as P

__all__ = ["RobotServer", "main"]

_CACHE = 64  # replies kept for retransmitted requests


def _loopback(host: str) -> str:
    """``host`` resolved, if it is a loopback address (else InputError)."""
    addr = _resolve(host)
    if not ipaddress.ip_address(addr).is_loopback:
        raise InputError(f"binds to loopback only, got {host!r} = {addr}; use 127.0.0.1")
    return addr


def _resolve(host: str) -> str:
    try:
        return str(ipaddress.ip_address(socket.gethostbyname(host)))
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot resolve server host {host!r}: {exc}") from exc


def _bind_host(host: str, key) -> str:
    """Loopback always; any other address only with a key (refuse to serve the network unauthenticated)."""
    if key is None:
        addr = _resolve(host)
        if not ipaddress.ip_address(addr).is_loopback:
            raise InputError(f"RobotServer binds to loopback only without a key: got {host!r} = {addr}; use "
                             "127.0.0.1, or give key= / key_file= (HMAC authentication is required to listen "
                             "beyond loopback)")
        return addr
    return _resolve(host)


class RobotServer:
    """Serve a backend over UDP on 127.0.0.1.

    Parameters
    ----------
    backend_factory : callable returning a Backend, optional
        Builds the arm once, in :meth:`start`.  Default:
        ``PyBulletBackend(**backend_options)``.
    host : str
        Loopback address to bind (default ``"127.0.0.1"``).
    port : int
        UDP port; 0 (default) picks a free one, see :attr:`address`.
    watchdog_s : float
        Disable the drives when no message arrives for this long while enabled.
    kp, kd : float or sequence of float
        PD gains of the REFERENCE command mode, which applies
        :math:`\\tau = \\mathrm{ID}(q_r, \\dot q_r, \\ddot q_r) + K_p (q_r - q) + K_d (\\dot q_r - \\dot q)`
        (the inverse-dynamics feed-forward only if the backend has a ``model``).
    key, key_file : bytes, path, optional
        Shared key (at least 16 bytes) for HMAC-SHA256 authentication of every
        datagram, or a file holding it.  Required to listen beyond loopback.
        Never put a key on a command line.
    session_timeout : float, optional
        Seconds of silence after which a session ends and another client may
        HELLO (default ``10 * watchdog_s``).
    die_after : int, optional
        Fault injection: after this many executed COMMANDs the server stops
        answering and closes its socket, as if the controller had crashed.
    poll_s : float
        Socket poll period of the serving thread.
    **backend_options
        Passed to the default PyBullet backend (e.g. ``torque_noise_std``).
    """

    def __init__(self, backend_factory: Callable[[], Backend] | None = None, *, host: str = "127.0.0.1",
                 port: int = 0, watchdog_s: float = 1.0, kp=100.0, kd=20.0, die_after: int | None = None,
                 poll_s: float = 0.02, key: bytes | None = None, key_file=None,
                 session_timeout: float | None = None, **backend_options) -> None:
        if backend_factory is not None and backend_options:
            raise InputError(f"give backend options to your backend_factory, not to RobotServer: "
                             f"{sorted(backend_options)}")
        if not (watchdog_s > 0 and poll_s > 0):
            raise InputError(f"watchdog_s and poll_s must be > 0, got {watchdog_s}, {poll_s}")
        self._factory = backend_factory
        self._backend_options = backend_options
        try:
            key = P.load_key(key, key_file)
        except ValueError as exc:
            raise InputError(str(exc)) from exc
        self._host = _bind_host(host, key)
        self.session_timeout = 10.0 * float(watchdog_s) if session_timeout is None else float(session_timeout)
        if not self.session_timeout > 0:
            raise InputError(f"session_timeout must be > 0, got {session_timeout}")
        self.gate = P.ControllerGate(key=key, session_timeout=self.session_timeout, cache=_CACHE)
        self._port = int(port)
        self.watchdog_s = float(watchdog_s)
        self._gains = (kp, kd)
        self.die_after = die_after
        self.poll_s = float(poll_s)
        self.backend: Backend | None = None
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._stats = {"received": 0, "commands": 0, "errors_sent": 0}
        #: Why the drives are disabled (None while enabled or never enabled).
        self.disabled_reason: str | None = "not enabled yet"
        #: Exception that ended the serving thread, if any.
        self.crash: BaseException | None = None
        self._new_session_state("not enabled yet")

    @property
    def stats(self) -> dict:
        """Counters: ``received``, ``commands`` (executed), ``errors_sent``, and the gate's
        ``accepted``, ``resent`` (also as ``replayed``), ``garbage`` (also ``malformed``),
        ``version``, ``unauthenticated``, ``foreign``, ``old``, ``out_of_window``, ``busy``,
        ``sessions``; ``ignored`` sums the dropped ones."""
        g = self.gate.stats
        out = dict(self._stats)
        out.update(g)
        out["replayed"] = g["resent"]
        out["malformed"] = g["garbage"]
        out["ignored"] = g["garbage"] + g["unauthenticated"] + g["foreign"] + g["old"] + g["out_of_window"]
        return out

    # -- lifecycle --------------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """``(host, port)`` the server listens on (after :meth:`start`)."""
        if self._sock is None:
            raise InputError("the server is not started; call start() first")
        return self._sock.getsockname()[:2]

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> "RobotServer":
        """Build the backend, bind the socket and serve in a daemon thread."""
        if self._thread is not None:
            raise InputError("the server is already started")
        if self._factory is None:
            from dynid_env.backends.pybullet_backend import PyBulletBackend

            self.backend = PyBulletBackend(**self._backend_options)
        else:
            self.backend = self._factory()
        n = self.backend.n_dof
        kp, kd = self._gains
        self._kp = [float(kp)] * n if isinstance(kp, (int, float)) else [float(v) for v in kp]
        self._kd = [float(kd)] * n if isinstance(kd, (int, float)) else [float(v) for v in kd]
        if len(self._kp) != n or len(self._kd) != n:
            self.backend.close()
            raise InputError(f"kp and kd must be scalars or have n_dof={n} values")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind((self._host, self._port))
        except OSError as exc:
            sock.close()
            self.backend.close()
            raise InputError(f"cannot bind UDP {self._host}:{self._port}: {exc}") from exc
        sock.settimeout(self.poll_s)
        self._sock = sock
        self._thread = threading.Thread(target=self._serve, name=f"RobotServer:{self.address[1]}", daemon=True)
        self._thread.start()
        return self

    def stop(self, timeout: float = 2.0) -> None:
        """Stop serving, close the socket and the backend.  Idempotent; bounded by ``timeout``."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout)
        if self._sock is not None:
            self._sock.close()
        if self.backend is not None:
            self.backend.close()

    def __enter__(self) -> "RobotServer":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    # -- serving ------------------------------------------------------------------------
    def _new_session_state(self, reason: str) -> None:
        self._enabled = False
        self._armed = False    # RESET in this session since the last DISABLE / trip
        self._tripped = False  # the watchdog fired: only a new HELLO (and RESET) re-arms
        self._state = None
        self.disabled_reason = reason

    def _serve(self) -> None:
        sock = self._sock
        try:
            while not self._stop.is_set():
                try:
                    data, addr = sock.recvfrom(P.MAX_DATAGRAM + 64)
                except TimeoutError:
                    self._check_watchdog()
                    continue
                except OSError:
                    if self._stop.is_set():
                        break
                    continue
                self._stats["received"] += 1
                self._handle(data, addr)
                self._check_watchdog()
                if self.die_after is not None and self._stats["commands"] >= self.die_after:
                    break  # simulated crash: no goodbye, socket closed below
        except BaseException as exc:  # keep the reason; the client will time out and say so
            self.crash = exc
        finally:
            self._stop.set()
            sock.close()

    def _check_watchdog(self) -> None:
        now = time.monotonic()
        if self._enabled and now - self.gate.last_accepted > self.watchdog_s:
            self._disable(f"watchdog: no message for {self.watchdog_s:g} s")
            self._tripped = True
        if self.gate.expire(now):  # an abandoned client no longer owns the controller
            self._new_session_state("session expired (HELLO, RESET and ENABLE to move)")

    def _disable(self, reason: str) -> None:
        self._enabled = False
        self._armed = False
        self.disabled_reason = reason

    def _send(self, data: bytes, addr) -> None:
        try:
            self._sock.sendto(data, addr)
        except OSError:
            pass  # the client is gone; its own timeout reports it

    def _reply(self, request: P.Message, msg_type: P.MsgType, body=None) -> bytes:
        n = self.backend.n_dof if msg_type in (P.MsgType.STATE, P.MsgType.HELLO_ACK) else 0
        return self.gate.reply(request, msg_type, body, n_dof=n)

    def _error(self, request: P.Message, code: P.ErrorCode, text: str) -> bytes:
        self._stats["errors_sent"] += 1
        return self.gate.reply(request, P.MsgType.ERROR, P.Error(code, text))

    def _handle(self, data: bytes, addr) -> None:
        admission = self.gate.admit(data, addr)
        if admission.verdict is P.Verdict.DROP:
            return  # counted by the gate; never acted on, the watchdog is not fed
        if admission.verdict is not P.Verdict.EXECUTE:
            self._send(admission.reply, addr)
            return
        msg = admission.message
        if msg.type is P.MsgType.HELLO:  # a new session: the drives start disabled and un-armed
            self._new_session_state("new session (RESET and ENABLE to move)")
        self._send(self._execute(msg), addr)
        if msg.type is P.MsgType.BYE:
            self.gate.end()
            self._new_session_state("client said BYE")

    def _state_reply(self, msg: P.Message) -> bytes:
        s = self._state
        status = int(s.status) | (0 if self._enabled else int(Status.DISABLED))
        dq = None if s.dq is None else [float(v) for v in s.dq]
        body = P.State(float(s.t), status, [float(v) for v in s.q], dq, [float(v) for v in s.tau_measured])
        return self._reply(msg, P.MsgType.STATE, body)

    def _execute(self, msg: P.Message) -> bytes:
        n = self.backend.n_dof
        kind = msg.type
        if kind is P.MsgType.HELLO:
            effort = self.backend.effort_limits
            if effort is None:
                effort = [math.inf] * n
            model = self.backend.model
            robot = getattr(model, "name", None) or type(self.backend).__name__
            return self._reply(msg, P.MsgType.HELLO_ACK,
                               P.HelloAck(self.backend.control_dt, self.watchdog_s, str(robot),
                                          [float(v) for v in effort]))
        if kind in (P.MsgType.HEARTBEAT, P.MsgType.BYE):
            if kind is P.MsgType.BYE:
                self._disable("client said BYE")
            return self._reply(msg, kind)
        if kind not in (P.MsgType.RESET, P.MsgType.ENABLE, P.MsgType.DISABLE, P.MsgType.COMMAND):
            return self._error(msg, P.ErrorCode.MALFORMED, f"{kind.name} is not a request")
        if self._tripped and kind is not P.MsgType.DISABLE:
            code = P.ErrorCode.NOT_ENABLED if kind is P.MsgType.COMMAND else P.ErrorCode.WATCHDOG
            return self._error(msg, code, f"drives are disabled ({self.disabled_reason}); only a new HELLO, "
                                          "RESET and ENABLE re-arm them")
        if kind is not P.MsgType.RESET and self._state is None:
            return self._error(msg, P.ErrorCode.NOT_RESET, f"{kind.name} before the first RESET of this session")
        if kind in (P.MsgType.RESET, P.MsgType.COMMAND) and msg.n_dof != n:
            self._disable(f"{kind.name} for {msg.n_dof} joints")
            return self._error(msg, P.ErrorCode.BAD_COMMAND, f"{kind.name} has n_dof={msg.n_dof}, the arm has {n}")
        try:
            if kind is P.MsgType.RESET:
                self._disable("reset (ENABLE to move)")
                self._state = self.backend.reset(list(msg.body.q0), list(msg.body.dq0), seed=msg.body.seed)
                self._armed = True
            elif kind is P.MsgType.ENABLE:
                if not self._armed:
                    return self._error(msg, P.ErrorCode.NOT_RESET,
                                       f"ENABLE needs a RESET first ({self.disabled_reason})")
                self._enabled = True
                self.disabled_reason = None
            elif kind is P.MsgType.DISABLE:
                self._disable("client sent DISABLE")
            else:
                if not self._enabled:
                    return self._error(msg, P.ErrorCode.NOT_ENABLED,
                                       f"drives are disabled ({self.disabled_reason}); RESET and ENABLE first")
                tau = self._torque(msg.body)
                if not all(math.isfinite(v) for v in tau):
                    self._disable("non-finite command")
                    return self._error(msg, P.ErrorCode.BAD_COMMAND, f"non-finite command values {list(tau)}")
                self._state = self.backend.step(tau)
                self._stats["commands"] += 1
        except Exception as exc:  # the simulator failed: disable and tell the client why
            self._disable(f"backend error: {exc}")
            return self._error(msg, P.ErrorCode.INTERNAL, f"{type(exc).__name__}: {exc}")
        return self._state_reply(msg)

    def _torque(self, cmd: P.Command) -> list[float]:
        if cmd.mode is P.CommandMode.TORQUE:
            return list(cmd.tau)
        s = self._state
        q = [float(v) for v in s.q]
        dq = [0.0] * len(q) if s.dq is None else [float(v) for v in s.dq]
        values = list(cmd.q) + list(cmd.dq) + list(cmd.ddq)
        if not all(math.isfinite(v) for v in values):
            return [math.nan] * len(q)
        ff = [0.0] * len(q)
        model = self.backend.model
        if model is not None:
            import numpy as np

            ff = model.inverse_dynamics(np.array([cmd.q]), np.array([cmd.dq]), np.array([cmd.ddq]),
                                        model.theta)[0].tolist()
        return [ff[j] + self._kp[j] * (cmd.q[j] - q[j]) + self._kd[j] * (cmd.dq[j] - dq[j])
                for j in range(len(q))]


def main(argv=None) -> int:
    """``python -m dynid_env.backends.network.server``: serve the PyBullet arm until interrupted.

    On 127.0.0.1 by default; ``--host`` beyond loopback needs ``--key-file`` or ``--key-env``
    (the key never appears on the command line).

    Prints one line ``listening on HOST:PORT`` (flushed) so scripts can read the port.
    """
    import argparse
    import json
    import sys

    parser = argparse.ArgumentParser(prog="python -m dynid_env.backends.network.server",
                                     description="Loopback robot controller: the PyBullet arm behind the dynid "
                                                 "wire protocol (see docs/real-robot.md).")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to bind (beyond loopback only with a key)")
    parser.add_argument("--port", type=int, default=5555, help="UDP port (0: any free port)")
    parser.add_argument("--key-file", default=None, help="file holding the shared HMAC key (>= 16 bytes)")
    parser.add_argument("--key-env", default=None, metavar="VAR",
                        help="name of an environment variable holding the shared HMAC key")
    parser.add_argument("--session-timeout", type=float, default=None,
                        help="seconds of silence before a session ends (default 10 x watchdog)")
    parser.add_argument("--robot", default="planar2", help="built-in robot name or URDF path")
    parser.add_argument("--watchdog", type=float, default=1.0, help="seconds of silence before drives disable")
    parser.add_argument("--backend-options", default="{}",
                        help='JSON object of PyBulletBackend options, e.g. \'{"torque_noise_std": [2.25, 0.22]}\'')
    args = parser.parse_args(argv)
    try:
        options = json.loads(args.backend_options)
        key = P.load_key(key_file=args.key_file, env=args.key_env)
        with RobotServer(host=args.host, port=args.port, watchdog_s=args.watchdog, urdf=args.robot, key=key,
                         session_timeout=args.session_timeout, **options) as server:
            host, port = server.address
            print(f"listening on {host}:{port}", flush=True)
            while server.running:
                server._thread.join(0.5)
    except KeyboardInterrupt:
        return 130
    except (InputError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0 if server.crash is None else 1


if __name__ == "__main__":  # pragma: no cover - exercised by a subprocess test
    import sys

    sys.exit(main())
