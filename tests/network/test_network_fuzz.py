"""Fuzzing both ends over real sockets: garbage never crashes the server or surprises the backend."""

from __future__ import annotations

import socket
import zlib

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dynid_env.errors import BackendError
from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.backends.network.server import RobotServer
from dynid_env.plugins.backend import Backend, BackendState


class Still(Backend):
    """A 1-joint backend that never moves (the fuzz target is the server, not physics)."""

    name = "still"
    n_dof = 1
    control_dt = 0.01

    def reset(self, q0, dq0=None, *, seed=None):
        self._t = 0.0
        return BackendState(0.0, [float(q0[0])], [0.0], [0.0])

    def step(self, tau):
        self._t += self.control_dt
        return BackendState(self._t, [0.0], [0.0], [float(tau[0])])


def framed(payload: bytes, msg_type: int, n: int, flags: int, seq: int) -> bytes:
    data = P.HEADER.pack(P.MAGIC, P.VERSION, msg_type, n, flags, 0, seq, 0, 0, 0, len(payload)) + payload
    return data + zlib.crc32(data).to_bytes(4, "little")


garbage = st.one_of(
    st.binary(max_size=200),
    st.builds(framed, st.binary(max_size=80), st.integers(0, 12), st.integers(0, 3), st.integers(0, 3),
              st.integers(1, 50)),
)


def test_server_survives_garbage_and_keeps_serving():
    with RobotServer(lambda: Still(), watchdog_s=5.0) as server:
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        raw.settimeout(0.01)  # garbage gets no reply (protocol v2): do not wait long for one
        raw.connect(server.address)
        owned = {"session": 0}  # a garbage HELLO may open a session: remember it to release it

        @given(st.lists(garbage, min_size=1, max_size=5))
        @settings(max_examples=80, deadline=None)
        def blast(datagrams):
            for data in datagrams:
                raw.send(data)
                try:
                    reply = P.decode(raw.recv(4096))  # whatever comes back is a valid message
                except TimeoutError:
                    continue
                if reply.type is P.MsgType.HELLO_ACK:
                    owned["session"] = reply.session
                assert reply.type in (P.MsgType.ERROR, P.MsgType.STATE, P.MsgType.HELLO_ACK,
                                      P.MsgType.HEARTBEAT, P.MsgType.BYE)

        try:
            blast()
            raw.settimeout(0.3)
            while True:  # drain late replies: the last HELLO_ACK names the session garbage may hold
                try:
                    reply = P.decode(raw.recv(4096))
                except TimeoutError:
                    break
                if reply.type is P.MsgType.HELLO_ACK:
                    owned["session"] = reply.session
            # release the controller if garbage owned it (garbage seqs are <= 50: 60 is inside the window)
            raw.send(P.encode(P.MsgType.BYE, seq=60, session=owned["session"]))
            try:
                raw.recv(4096)
            except TimeoutError:
                pass
        finally:
            raw.close()
        assert server.running and server.crash is None
        with NetworkBackend(address=server.address, connect_timeout=6.0) as net:
            net.reset([0.0])
            assert net.step([0.5]).tau_measured[0] == 0.5


@given(st.lists(garbage, min_size=1, max_size=3))
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_backend_turns_garbage_replies_into_backend_errors(fake_controller, replies):
    # Each example gets a fresh controller from the factory fixture, so sharing it is safe.
    holder = {}

    def script(msg, reply):
        if msg.type in (P.MsgType.RESET, P.MsgType.ENABLE):
            reply(P.MsgType.STATE, P.State(0.0, 0, (0.0,), (0.0,), (0.0,)))
        else:
            for data in replies:
                holder["ctrl"].send(data, holder["ctrl"].last_addr)

    holder["ctrl"] = ctrl = fake_controller(script)
    with NetworkBackend(address=ctrl.address, timeout=0.05, retries=0) as net:
        net.reset([0.0])
        try:
            state = net.step([0.0])
        except BackendError:  # ProtocolError, timeout or a refusal, each naming its cause
            return
        # Garbage that happens to be a well-formed, acknowledging STATE is a valid reply.
        assert isinstance(state, BackendState)
