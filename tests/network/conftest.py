"""Loopback fixtures: a RobotServer over PyBullet planar2 and a scripted fake controller.

Every socket binds 127.0.0.1, every thread polls with a short timeout, and every
fixture stops what it started, so no test can hang or leak a server.
"""

from __future__ import annotations

import socket
import threading

import pytest

from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.server import RobotServer


@pytest.fixture
def server():
    with RobotServer(watchdog_s=2.0) as srv:
        yield srv


SESSION = 0x5E55_1011  # the fake controllers' session id (a real one draws it at random)


class FakeController:
    """A hand-driven controller: answers HELLO like a 1-joint arm, then calls ``script``.

    ``script(msg, reply)`` gets each decoded request and a ``reply(type, body, **header)``
    helper that encodes an answer with the right ack/echo; return value ignored.
    ``send(raw_bytes, last_addr)`` sends anything at all to the client.
    """

    def __init__(self, script, n_dof: int = 1, control_dt: float = 0.01):
        self.script, self.n_dof, self.control_dt = script, n_dof, control_dt
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.02)
        self.address = self.sock.getsockname()
        self.seq = 0
        self.received: list[P.Message] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def send(self, data: bytes, addr) -> None:
        self.sock.sendto(data, addr)

    def _run(self):
        while not self._stop.is_set():
            try:
                data, addr = self.sock.recvfrom(4096)
            except (TimeoutError, OSError):
                continue
            msg = P.decode(data)
            self.received.append(msg)
            self.last_addr = addr

            def reply(msg_type, body=None, *, seq=None, ack=None, n_dof=None):
                self.seq += 1
                n = self.n_dof if n_dof is None else n_dof
                if msg_type not in (P.MsgType.STATE, P.MsgType.HELLO_ACK) and n_dof is None:
                    n = 0
                self.send(P.encode(msg_type, body, seq=self.seq if seq is None else seq,
                                   ack=msg.seq if ack is None else ack, n_dof=n,
                                   t_echo_ns=msg.t_send_ns, session=SESSION), addr)

            if msg.type is P.MsgType.HELLO:
                reply(P.MsgType.HELLO_ACK, P.HelloAck(self.control_dt, 1.0, "fake", (10.0,) * self.n_dof))
            elif msg.type is P.MsgType.BYE:
                reply(P.MsgType.BYE)
            else:
                self.script(msg, reply)

    def close(self):
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()


@pytest.fixture
def fake_controller():
    made = []

    def make(script, **kwargs):
        ctrl = FakeController(script, **kwargs)
        made.append(ctrl)
        return ctrl

    yield make
    for ctrl in made:
        ctrl.close()


def state(t: float, q: float = 0.0, status: int = 0) -> P.State:
    return P.State(t, status, (q,), (0.0,), (0.0,))


@pytest.fixture
def one_joint_state():
    """``state(t, q=0, status=0)`` -> a 1-joint STATE body."""
    return state
