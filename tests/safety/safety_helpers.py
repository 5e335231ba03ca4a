"""Test doubles for the safety tests: a spying backend, a scriptable backend, a scripted UDP controller.

Every socket binds 127.0.0.1 and every thread polls with a short timeout, so nothing can hang.
"""

from __future__ import annotations

import math
import socket
import threading
import time

import numpy as np

from dynid_env.backends.network import protocol as P
from dynid_env.trajectory.fourier import FourierTrajectory
from dynid_env.plugins.backend import Backend, BackendState


class Spy(Backend):
    """Pass-through backend recording every reset and every command it is given."""

    name = "spy"

    def __init__(self, inner: Backend):
        self.inner = inner
        self.model = getattr(inner, "model", None)
        self.resets: list = []
        self.commands: list[np.ndarray] = []
        self.states: list[BackendState] = []

    @property
    def n_dof(self):
        return self.inner.n_dof

    @property
    def control_dt(self):
        return self.inner.control_dt

    def reset(self, q0, dq0=None, *, seed=None):
        self.resets.append(np.array(q0, dtype=float))
        state = self.inner.reset(q0, dq0, seed=seed)
        self.states.append(state)
        return state

    def step(self, tau):
        self.commands.append(np.array(tau, dtype=float))
        state = self.inner.step(tau)
        self.states.append(state)
        return state

    def close(self):
        self.inner.close()


class Scripted(Backend):
    """A 2-joint double integrator whose k-th step can be replaced by ``script(k, state)``.

    ``script`` returns a BackendState to hand back instead, raises, or returns None
    (normal physics).  ``disable()`` is offered and counted, like the network backend's.
    """

    name = "scripted"

    def __init__(self, script=None, *, n_dof: int = 2, dt: float = 0.01, dq_none: bool = False):
        self.script = script or (lambda k, state: None)
        self._n, self._dt, self.dq_none = n_dof, dt, dq_none
        self.commands: list[np.ndarray] = []
        self.disabled = 0
        self.k = None

    @property
    def n_dof(self):
        return self._n

    @property
    def control_dt(self):
        return self._dt

    def reset(self, q0, dq0=None, *, seed=None):
        self.q = np.array(q0, dtype=float)
        self.dq = np.zeros(self._n) if dq0 is None else np.array(dq0, dtype=float)
        self.k = 0
        return BackendState(0.0, self.q.copy(), None if self.dq_none else self.dq.copy(), np.zeros(self._n))

    def step(self, tau):
        tau = np.array(tau, dtype=float)
        self.commands.append(tau)
        self.dq = self.dq + self._dt * tau
        self.q = self.q + self._dt * self.dq
        self.k += 1
        normal = BackendState(self.k * self._dt, self.q.copy(), None if self.dq_none else self.dq.copy(), tau.copy())
        replaced = self.script(self.k, normal)
        return normal if replaced is None else replaced

    def disable(self):
        self.disabled += 1


def single_harmonic(n_dof: int, a, b, period: float = 1.0, q0=None) -> FourierTrajectory:
    """A one-harmonic trajectory: ``dq_j = a_j cos(w t) + b_j sin(w t)``, amplitudes known in closed form."""
    a = np.asarray(a, dtype=float).reshape(n_dof, 1)
    b = np.asarray(b, dtype=float).reshape(n_dof, 1)
    return FourierTrajectory(a, b, np.zeros(n_dof) if q0 is None else q0, period)


def excitation(n_dof: int = 2, period: float = 1.0, *, seed: int = 1, vmax: float = 1.5, amax: float = 4.0,
               qmax: float = 0.8) -> FourierTrajectory:
    """A 3-harmonic trajectory starting at rest at q = 0, scaled inside the given bounds."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n_dof, 3)), rng.normal(size=(n_dof, 3))
    traj = FourierTrajectory(a, b, np.zeros(n_dof), period)
    t = np.arange(int(period * 1000)) / 1000.0
    q, dq, ddq = traj.sample(t)
    s = min(vmax / np.abs(dq).max(), amax / np.abs(ddq).max(), qmax / np.abs(q).max())
    return FourierTrajectory(a * s, b * s, np.zeros(n_dof), period)


class ScriptedController:
    """A UDP controller on 127.0.0.1 that plays a 1-joint arm and lets a test corrupt replies.

    ``on_command(k, request, state_reply)`` is called for the k-th COMMAND (1-based) with
    the encoded normal STATE reply; it returns the datagrams to send instead (a list of bytes,
    possibly empty).  Time advances by ``control_dt`` per command.
    """

    def __init__(self, on_command=None, *, control_dt: float = 0.01):
        self.on_command = on_command or (lambda k, msg, reply: [reply])
        self.control_dt = control_dt
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.address = self.sock.getsockname()
        self.seq = 0
        self.commands = 0
        self.t = 0.0
        self.q = 0.0
        self.requests: list[P.Message] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ScriptedController", daemon=True)
        self._thread.start()

    def _encode(self, msg, msg_type, body=None, n_dof=0):
        self.seq += 1
        return P.encode(msg_type, body, seq=self.seq, ack=msg.seq, n_dof=n_dof, t_echo_ns=msg.t_send_ns,
                        **self.wire)

    #: extra keyword arguments of P.encode for this controller's datagrams (its session id)
    wire: dict = {"session": 0x5E55_1011}
    #: NetworkBackend options a client needs to talk to it
    client_options: dict = {}

    def encode_state_for(self, msg, *, ack, t=None):
        """A STATE acknowledging request ``ack`` (not necessarily ``msg``), with the current seq."""
        body = P.State(self.t if t is None else t, 0, (self.q,), (0.0,), (0.0,))
        return P.encode(P.MsgType.STATE, body, seq=self.seq, ack=ack, n_dof=1, t_echo_ns=msg.t_send_ns,
                        **self.wire)

    def state_reply(self, msg, t=None):
        body = P.State(self.t if t is None else t, 0, (self.q,), (0.0,), (0.0,))
        return self._encode(msg, P.MsgType.STATE, body, n_dof=1)

    def _run(self):
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(4096)
            except (TimeoutError, OSError):
                continue
            try:
                msg = P.decode(data)
            except Exception:
                continue
            self.requests.append(msg)
            out = []
            if msg.type is P.MsgType.HELLO:
                out = [self._encode(msg, P.MsgType.HELLO_ACK, P.HelloAck(self.control_dt, 1.0, "scripted", (10.0,)),
                                    n_dof=1)]
            elif msg.type in (P.MsgType.BYE, P.MsgType.HEARTBEAT):
                out = [self._encode(msg, msg.type)]
            elif msg.type is P.MsgType.RESET:
                self.t, self.q = 0.0, float(msg.body.q0[0])
                out = [self.state_reply(msg)]
            elif msg.type in (P.MsgType.ENABLE, P.MsgType.DISABLE):
                out = [self.state_reply(msg)]
            elif msg.type is P.MsgType.COMMAND:
                self.commands += 1
                self.t += self.control_dt
                out = self.on_command(self.commands, msg, self.state_reply(msg))
            for datagram in out:
                try:
                    self.sock.sendto(datagram, addr)
                except OSError:
                    pass

    def close(self):
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def bounded(seconds: float):
    """Context manager asserting the block finished within ``seconds`` of wall-clock time."""

    class _Bound:
        def __enter__(self):
            self.start = time.monotonic()
            return self

        def __exit__(self, *exc):
            self.elapsed = time.monotonic() - self.start
            if exc[0] is None and self.elapsed > seconds:
                raise AssertionError(f"took {self.elapsed:.3f} s, more than {seconds} s")
            return False

    return _Bound()


def finite(x) -> bool:
    return all(math.isfinite(float(v)) for v in np.ravel(x))
