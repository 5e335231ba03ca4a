"""Protocol v2 fault matrix (issue 14 §1): sessions, the sequence window, authentication, re-arming.

(a) a datagram spoofed from the client's address with seq = 2**32 - 1 is not executed, later genuine
    requests (DISABLE included) still are, and ignored datagrams do not feed the watchdog;
(b) a silent owner's controller cannot be taken over, and after a watchdog trip only a new HELLO and
    RESET re-arm the drives (server and shim);
(c) garbage from any address is dropped and counted, never acted on (server and shim);
(d) a STATE with unknown status bits is refused by the client;
plus wrong key, replay, and "no key beyond loopback".  Every socket binds 127.0.0.1; a spoofed
datagram "from the client's address" is sent through the client's own socket.
"""

from __future__ import annotations

import runpy
import socket
import threading
import time
from pathlib import Path

import pytest

from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.backends.network.server import RobotServer, main
from dynid_env.errors import BackendError, BackendTimeoutError, InputError, ProtocolError
from dynid_env.plugins.backend import Backend, BackendState, Status

Q0 = [0.3, -0.4]
KEY = b"0123456789abcdef-shared-secret"
SHIM = Path(__file__).resolve().parents[2] / "docs" / "examples" / "real_robot_shim.py"


class StillArm(Backend):
    """A 2-joint arm that does not move (fast to serve; the tests are about the protocol)."""

    name = "still"

    @property
    def n_dof(self):
        return 2

    @property
    def control_dt(self):
        return 0.01

    def reset(self, q0, dq0=None, *, seed=None):
        self._t = 0.0
        return BackendState(0.0, list(q0), [0.0, 0.0], [0.0, 0.0])

    def step(self, tau):
        self._t += self.control_dt
        return BackendState(self._t, [0.0, 0.0], [0.0, 0.0], [float(v) for v in tau])


def serve(**options):
    return RobotServer(StillArm, **options)


def raw_socket(address, timeout=0.3):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(timeout)
    sock.connect(address)
    return sock


def no_reply(sock) -> bool:
    try:
        sock.recv(4096)
    except TimeoutError:
        return True
    return False


def torque(seq, session, tau=(50.0, 0.0), key=None):
    return P.encode(P.MsgType.COMMAND, P.Command(P.CommandMode.TORQUE, tau=tau), seq=seq, n_dof=2, session=session,
                    key=key)


# -- (a) spoofed seq = 2**32 - 1 ---------------------------------------------------------------------
@pytest.mark.parametrize("knows_session", [False, True], ids=["blind-spoofer", "sniffed-session"])
def test_a_spoofed_max_seq_is_not_executed_and_later_requests_still_are(knows_session):
    with serve(watchdog_s=2.0) as server, NetworkBackend(address=server.address, timeout=1.0) as net:
        net.reset(Q0)
        net.step([0.1, 0.0])
        session = net._session if knows_session else net._session ^ 0xDEAD
        net._sock.send(torque(2**32 - 1, session))  # from the client's own address and port
        time.sleep(0.1)
        assert server.stats["commands"] == 1
        assert server.stats["out_of_window" if knows_session else "foreign"] == 1
        for _ in range(3):
            assert net.step([0.1, 0.0]).tau_measured[0] == 0.1  # genuine requests are executed
        state = net.disable()  # ... the supervisor's DISABLE included
        assert state.status & Status.DISABLED and not server._enabled
        assert server.stats["commands"] == 4


def test_a_ignored_datagrams_do_not_feed_the_watchdog():
    with serve(watchdog_s=0.3) as server, NetworkBackend(address=server.address, timeout=1.0) as net:
        net.reset(Q0)
        net.step([0.1, 0.0])
        stale = torque(1, net._session)  # an old seq of the live session, and foreign ones
        for k in range(12):  # 0.6 s of junk, never 0.3 s of silence
            net._sock.send(stale if k % 2 else torque(2**32 - 1, 12345))
            time.sleep(0.05)
        assert not server._enabled and server.disabled_reason.startswith("watchdog")
        stats = server.stats  # the old seq is answered from the reply cache at most, never executed
        assert stats["old"] + stats["resent"] >= 5 and stats["foreign"] >= 5 and stats["commands"] == 1


# -- (b) takeover and re-arming ------------------------------------------------------------------------
def test_b_a_silent_owner_is_not_taken_over_and_only_hello_plus_reset_rearms():
    with serve(watchdog_s=0.2, session_timeout=30.0) as server:
        owner = NetworkBackend(address=server.address, timeout=0.5)
        owner.reset(Q0)
        owner.step([0.1, 0.0])
        time.sleep(0.45)  # silent for more than the watchdog: the drives are off
        assert server.disabled_reason.startswith("watchdog")
        with pytest.raises(BackendError, match="BUSY"):  # ... but the session is not up for grabs
            NetworkBackend(address=server.address, connect_timeout=0.5)
        session, seq = owner._session, owner._seq
        sock = owner._sock
        for k, kind in enumerate((P.MsgType.ENABLE, P.MsgType.RESET), start=1):  # the old session cannot re-arm
            body = P.Reset(tuple(Q0), (0.0, 0.0)) if kind is P.MsgType.RESET else None
            sock.send(P.encode(kind, body, seq=seq + k, n_dof=2 if body else 0, session=session))
            reply = P.decode(sock.recv(4096))
            assert reply.type is P.MsgType.ERROR and reply.body.code == P.ErrorCode.WATCHDOG
        owner._seq += 2
        assert not server._enabled and server.stats["commands"] == 1
        with pytest.raises(BackendError, match="NOT_ENABLED"):
            owner.step([0.1, 0.0])
        owner.reset(Q0)  # a new HELLO (new session) + RESET + ENABLE
        assert owner._session != session and owner.step([0.1, 0.0]).tau_measured[0] == 0.1
        owner.close()


def test_b_after_the_session_expires_a_new_client_must_reset_before_enabling():
    with serve(watchdog_s=0.1, session_timeout=0.3) as server:
        owner = NetworkBackend(address=server.address, timeout=0.5)
        owner.reset(Q0)
        time.sleep(0.5)
        assert not server.gate.active
        sock = raw_socket(server.address)
        sock.send(P.encode(P.MsgType.HELLO, seq=1))
        session = P.decode(sock.recv(4096)).session
        sock.send(P.encode(P.MsgType.ENABLE, seq=2, session=session))
        reply = P.decode(sock.recv(4096))
        assert reply.type is P.MsgType.ERROR and reply.body.code == P.ErrorCode.NOT_RESET
        sock.send(torque(3, session))
        assert P.decode(sock.recv(4096)).body.code in (P.ErrorCode.NOT_RESET, P.ErrorCode.NOT_ENABLED)
        assert server.stats["commands"] == 0
        sock.close()
        owner._sock.close()
        owner._sock = None


# -- (c) garbage ----------------------------------------------------------------------------------------
def test_c_garbage_from_any_address_is_dropped_and_counted_by_the_server():
    with serve(watchdog_s=2.0) as server, NetworkBackend(address=server.address, timeout=1.0) as net:
        net.reset(Q0)
        stranger = raw_socket(server.address)
        for junk in (b"not a dynid datagram", b"DYID" + bytes(60), torque(2, 99)):
            stranger.send(junk)
        net._sock.send(b"\xff" * 50)  # from the client's address too
        assert no_reply(stranger)
        stranger.close()
        assert server._enabled and net.step([0.2, 0.0]).tau_measured[0] == 0.2
        assert server.stats["garbage"] == 3 and server.stats["foreign"] == 1


@pytest.fixture
def make_shim():
    started = []

    def make(watchdog_s):
        ns = runpy.run_path(str(SHIM), run_name="real_robot_shim")
        server = ns["Shim"](ns["RobotIO"](), "127.0.0.1", 0, watchdog_s=watchdog_s)
        thread = threading.Thread(target=server.serve_forever, daemon=True)
        thread.start()
        started.append((server, thread))
        return server

    yield make
    for server, thread in started:
        server.running = False
        thread.join(2.0)


def test_c_garbage_does_not_disable_the_shims_drives(make_shim):
    shim = make_shim(watchdog_s=2.0)
    with NetworkBackend(address=shim.address, timeout=1.0) as net:
        net.reset([0.0])
        stranger = raw_socket(shim.address)
        stranger.send(b"not a dynid datagram at all, no")
        stranger.send(P.encode(P.MsgType.DISABLE, seq=5, session=1))  # well formed, foreign
        assert no_reply(stranger)
        stranger.close()
        assert shim.enabled and net.step([0.1]).tau_measured[0] == 0.1
        assert shim.gate.stats["garbage"] == 1 and shim.gate.stats["foreign"] == 1


def test_b_the_shim_rearms_only_after_hello_and_reset(make_shim):
    shim = make_shim(watchdog_s=0.2)
    net = NetworkBackend(address=shim.address, timeout=0.5)
    net.reset([0.0])
    net.step([0.1])
    time.sleep(0.4)  # watchdog trip
    assert not shim.enabled and shim.tripped
    net._sock.send(P.encode(P.MsgType.ENABLE, seq=net._seq + 1, session=net._session))
    reply = P.decode(net._sock.recv(4096))
    net._seq += 1
    assert reply.body.code == P.ErrorCode.WATCHDOG and not shim.enabled
    net.reset([0.0])  # new HELLO + RESET + ENABLE
    assert shim.enabled and net.step([0.1]).tau_measured[0] == 0.1
    net.close()


# -- (d) unknown status bits ---------------------------------------------------------------------------------
def test_d_a_state_with_unknown_status_bits_is_refused(fake_controller, one_joint_state):
    def script(msg, reply):
        status = 0x80 if msg.type is P.MsgType.COMMAND else 0
        reply(P.MsgType.STATE, one_joint_state(0.01 if status else 0.0, status=status))

    ctrl = fake_controller(script)
    with NetworkBackend(address=ctrl.address, timeout=1.0) as net:
        net.reset([0.0])
        with pytest.raises(ProtocolError, match="unknown status bits 0x80"):
            net.step([0.0])


# -- keys ----------------------------------------------------------------------------------------------------
def test_the_right_key_works_and_a_wrong_or_missing_one_has_no_effect(tmp_path):
    key_file = tmp_path / "dynid.key"
    key_file.write_bytes(KEY + b"\n")
    with serve(watchdog_s=2.0, key_file=key_file) as server:
        for options in ({"key": b"another key of 16+ bytes"}, {}):
            with pytest.raises(BackendTimeoutError, match="another key, or none"):
                NetworkBackend(address=server.address, connect_timeout=0.3, **options)
        assert server.stats["unauthenticated"] >= 2 and server.stats["sessions"] == 0
        with NetworkBackend(address=server.address, key_file=key_file, timeout=1.0) as net:
            net.reset(Q0)
            assert net.step([0.3, 0.0]).tau_measured[0] == 0.3
            forged = torque(net._seq + 1, net._session, key=b"another key of 16+ bytes")
            net._sock.send(forged)
            time.sleep(0.1)
            assert server.stats["commands"] == 1 and server.stats["unauthenticated"] >= 3


def test_key_from_an_environment_variable_and_key_rules(monkeypatch):
    monkeypatch.setenv("DYNID_TEST_KEY", KEY.decode())
    assert P.load_key(env="DYNID_TEST_KEY") == KEY
    with pytest.raises(InputError, match="at least 16 bytes"):
        RobotServer(StillArm, key=b"short")
    with pytest.raises(InputError, match="give one of"):
        NetworkBackend(address="127.0.0.1:9", key=KEY, key_env="DYNID_TEST_KEY")
    with pytest.raises(InputError, match="beyond loopback"):
        RobotServer(StillArm, host="0.0.0.0")
    RobotServer(StillArm, host="0.0.0.0", key=KEY)  # allowed with a key (not started)
    assert main(["--host", "0.0.0.0", "--port", "0"]) == 2  # the CLI refuses too, with one line


def test_the_shim_refuses_to_listen_beyond_loopback_without_a_key():
    ns = runpy.run_path(str(SHIM), run_name="real_robot_shim")
    with pytest.raises(ValueError, match="beyond loopback needs a shared key"):
        ns["Shim"](ns["RobotIO"](), "0.0.0.0", 0)


# -- replay ----------------------------------------------------------------------------------------------------
def test_a_replayed_datagram_has_no_effect():
    with serve(watchdog_s=2.0, key=KEY) as server:
        sock = raw_socket(server.address, timeout=1.0)
        sock.send(P.encode(P.MsgType.HELLO, seq=1, key=KEY))
        session = P.decode(sock.recv(4096), key=KEY).session
        sock.send(P.encode(P.MsgType.RESET, P.Reset(tuple(Q0), (0.0, 0.0)), seq=2, n_dof=2, session=session, key=KEY))
        sock.recv(4096)
        sock.send(P.encode(P.MsgType.ENABLE, seq=3, session=session, key=KEY))
        sock.recv(4096)
        captured = torque(4, session, key=KEY)
        sock.send(captured)
        first = sock.recv(4096)
        for seq in range(5, 80):  # the session goes on; the cache forgets seq 4
            sock.send(torque(seq, session, tau=(0.0, 0.0), key=KEY))
            sock.recv(4096)
        executed = server.stats["commands"]
        other = raw_socket(server.address)
        other.send(captured)  # replayed from another address: foreign
        sock.send(captured)   # replayed from the client's address: too old
        assert no_reply(other) and no_reply(sock)
        assert server.stats["commands"] == executed == 76 and first != b""
        assert server.stats["foreign"] == 1 and server.stats["old"] == 1
        other.close()
        sock.close()


# -- version 1 peers -------------------------------------------------------------------------------------------
def _v1_datagram(msg_type: int, seq: int, ack: int = 0) -> bytes:
    import zlib

    head = b"DYID" + bytes([1, msg_type, 0, 0]) + seq.to_bytes(4, "little") + ack.to_bytes(4, "little") + bytes(18)
    return head + zlib.crc32(head).to_bytes(4, "little")


def test_a_version_1_client_is_told_and_nothing_else_happens():
    with serve(watchdog_s=2.0) as server:
        sock = raw_socket(server.address, timeout=1.0)
        sock.send(_v1_datagram(1, seq=1))  # an old backend's HELLO
        data = sock.recv(4096)
        reply = P.decode(data)  # an old backend refuses it as "unsupported protocol version 2"
        assert data[4] == 2 and reply.type is P.MsgType.ERROR and reply.body.code == P.ErrorCode.VERSION
        assert "unsupported protocol version 1" in reply.body.text and reply.session == 0
        assert no_reply(sock)  # one answer, no session, nothing executed
        assert server.stats["version"] == 1 and server.stats["sessions"] == 0
        sock.close()


def test_a_version_1_controller_gives_a_clear_error():
    ctrl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ctrl.bind(("127.0.0.1", 0))
    ctrl.settimeout(2.0)

    def answer():
        try:
            data, addr = ctrl.recvfrom(4096)
            ctrl.sendto(_v1_datagram(9, seq=1), addr)  # an old controller's ERROR MALFORMED
        except OSError:
            pass

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        with pytest.raises(ProtocolError, match="unsupported protocol version 1; this side speaks version 2"):
            NetworkBackend(address=ctrl.getsockname(), connect_timeout=2.0)
    finally:
        thread.join(3.0)
        ctrl.close()
