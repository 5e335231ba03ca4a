"""NetworkBackend against the loopback RobotServer (PyBullet planar2) and a scripted fake controller.

Independent reference: the same torques sent to a PyBulletBackend directly must
give bit-identical states, also through a link that loses, duplicates and
reorders datagrams (each command is executed exactly once).
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.model.robots import load_robot
from dynid_env.errors import (
    BackendError,
    BackendTimeoutError,
    InputError,
    ProtocolError,
    ShapeError,
    UnknownOptionError,
)
from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.backend import NetworkBackend, parse_address
from dynid_env.backends.network.lossy_link import LossyLink
from dynid_env.backends.network.server import RobotServer
from dynid_env.plugins.backend import Status
from dynid_env.plugins.checks_backend import check_backend

Q0 = [0.3, -0.4]


def torques(k: int) -> list[float]:
    t = 1e-3 * k
    return [2.0 * math.sin(6.0 * t) + 1.0, 0.8 * math.cos(9.0 * t)]


def run(backend, n_steps: int) -> list:
    states = [backend.reset(Q0, seed=3)]
    states += [backend.step(torques(k)) for k in range(n_steps)]
    return states


def assert_same_states(a, b, ignore=Status.OK):
    assert len(a) == len(b)
    for sa, sb in zip(a, b):
        assert sa.t == pytest.approx(sb.t, abs=1e-12)
        np.testing.assert_array_equal(sa.q, sb.q)
        np.testing.assert_array_equal(sa.dq, sb.dq)
        np.testing.assert_array_equal(sa.tau_measured, sb.tau_measured)
        assert int(sa.status & ~ignore) == int(sb.status & ~ignore)


@pytest.fixture(scope="module")
def direct_states():
    with PyBulletBackend() as direct:
        return run(direct, 300)


def test_conformance(server):
    check_backend(lambda: NetworkBackend(address=server.address))


def test_same_states_as_the_direct_backend(server, direct_states):
    with NetworkBackend(address=f"127.0.0.1:{server.address[1]}") as net:
        assert (net.n_dof, net.control_dt, net.robot) == (2, 1e-3, "planar2")
        assert net.deterministic is False
        assert_same_states(run(net, 300), direct_states)
        assert all(s.truth is None for s in run(net, 2))
    assert server.stats["commands"] == 302


def test_bad_link_still_executes_each_command_once(server, direct_states):
    with LossyLink(server.address, drop=0.05, duplicate=0.05, reorder=0.05, seed=11) as link:
        with NetworkBackend(address=link.address, timeout=0.2, retries=4) as net:
            states = run(net, 300)
            stats = dict(net.stats)
    # A reply that needed a re-send arrives late and is flagged STALE; nothing else differs.
    assert_same_states(states, direct_states, ignore=Status.STALE)
    assert server.stats["commands"] == 300
    assert stats["resent"] > 0 and stats["duplicates"] > 0
    assert server.stats["replayed"] > 0
    faults = link.stats["up"]["dropped"] + link.stats["down"]["dropped"]
    assert faults > 0


def test_nothing_listening_is_reported_quickly():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    t0 = time.monotonic()
    with pytest.raises(BackendError, match=f"127.0.0.1:{port}"):
        NetworkBackend(address=("127.0.0.1", port), connect_timeout=0.5)
    assert time.monotonic() - t0 < 1.5


def test_server_dying_mid_trajectory_stops_with_the_cause():
    with RobotServer(die_after=20) as srv:
        net = NetworkBackend(address=srv.address, timeout=0.2)
        net.reset(Q0)
        for k in range(20):
            net.step(torques(k))
        t0 = time.monotonic()
        with pytest.raises(BackendError) as excinfo:
            net.step(torques(20))
        assert time.monotonic() - t0 < 1.0  # bounded by the 0.2 s timeout, with slack for a busy CI
        assert "not started, or it died" in str(excinfo.value) or isinstance(excinfo.value, BackendTimeoutError)
        with pytest.raises(BackendError, match="before reset"):
            net.step(torques(21))  # a failed link needs an explicit reset
        net.close()


def test_total_packet_loss_times_out(server):
    with LossyLink(server.address, seed=0) as link:
        net = NetworkBackend(address=link.address, timeout=0.15, retries=2)
        net.reset(Q0)
        net.step(torques(0))
        link.drop = 1.0  # pull the cable
        t0 = time.monotonic()
        with pytest.raises(BackendTimeoutError, match=r"no reply to COMMAND seq \d+ .* within 0.15 s \(2 re-send"):
            net.step(torques(1))
        assert 0.14 < time.monotonic() - t0 < 1.0
        net.close()


def test_corrupted_reply_is_a_protocol_error(server):
    with LossyLink(server.address, seed=0) as link:
        net = NetworkBackend(address=link.address)
        net.reset(Q0)
        link.directions, link.corrupt = "down", 1.0
        with pytest.raises(ProtocolError, match="malformed datagram .* CRC mismatch"):
            net.step(torques(0))
        net.close()


def test_corrupted_command_is_dropped_and_counted_never_acted_on(server):
    # protocol v2: garbage is dropped (it could come from anyone); the client times out and the
    # controller's watchdog -- fed only by accepted messages -- or the client's DISABLE stops the arm
    with LossyLink(server.address, seed=0) as link:
        net = NetworkBackend(address=link.address, timeout=0.3)
        net.reset(Q0)
        link.directions, link.corrupt = "up", 1.0
        with pytest.raises(BackendTimeoutError, match="no reply to COMMAND"):
            net.step(torques(0))
        assert server.stats["garbage"] >= 3 and server.stats["commands"] == 0
        link.corrupt = 0.0
        net.reset(Q0)  # a new HELLO + RESET re-arms
        net.step(torques(0))
        assert server.stats["commands"] == 1
        net.close()


def test_watchdog_disables_a_silent_client_and_ping_keeps_it_alive():
    with RobotServer(watchdog_s=0.3) as srv:
        net = NetworkBackend(address=srv.address)
        net.reset(Q0)
        for _ in range(10):  # 0.5 s, longer than the watchdog, but never silent for 0.3 s
            time.sleep(0.05)
            assert net.ping() < 0.2
        net.step(torques(0))
        time.sleep(0.6)
        with pytest.raises(BackendError, match=r"NOT_ENABLED: drives are disabled \(watchdog"):
            net.step(torques(1))
        net.reset(Q0)  # RESET + ENABLE recovers
        net.step(torques(0))
        net.close()


def test_one_client_at_a_time(server):
    first = NetworkBackend(address=server.address)
    with pytest.raises(BackendError, match="BUSY"):
        NetworkBackend(address=server.address, connect_timeout=0.3)
    first.close()
    with NetworkBackend(address=server.address) as second:
        second.reset(Q0)


def test_bad_input(server):
    with pytest.raises(UnknownOptionError, match="did you mean 'timeout'"):
        NetworkBackend(address=server.address, timeuot=1)
    with pytest.raises(InputError, match="needs address"):
        NetworkBackend()
    with pytest.raises(InputError, match="'host:port'"):
        parse_address("localhost")
    assert parse_address("[::1]:80") == ("::1", 80)
    with pytest.raises(InputError, match="must be a finite number of seconds"):
        NetworkBackend(address=server.address, timeout=0)

    class ThreeJoints:
        n_dof, name = 3, "arm3"

    with pytest.raises(ShapeError, match="drives 2 joints, the model 'arm3' has 3"):
        NetworkBackend(address=server.address, model=ThreeJoints())
    with NetworkBackend(address=server.address) as net:
        with pytest.raises(BackendError, match="before reset"):
            net.step([0.0, 0.0])
        net.reset(Q0)
        with pytest.raises(InputError, match="joint 2 is nan"):
            net.step([0.0, math.nan])
        with pytest.raises(ShapeError, match=r"shape \(2,\)"):
            net.step([0.0])
    with pytest.raises(BackendError, match="is closed"):
        net.reset(Q0)


def test_server_binds_loopback_only():
    with pytest.raises(InputError, match="loopback only"):
        RobotServer(host="8.8.8.8")


def test_saturation_is_flagged(server):
    with NetworkBackend(address=server.address) as net:
        net.reset(Q0)
        state = net.step([1e3, 0.0])
        assert state.status & Status.TORQUE_SATURATED
        # the simulated sensor reads the saturated torque plus the bearing friction at the step's
        # mean velocity (the server simulates planar2)
        planar2 = load_robot("planar2")
        fc, fv = planar2.friction_coulomb[0], planar2.friction_viscous[0]
        mid = 0.5 * state.dq[0]  # from rest
        assert state.tau_measured[0] == pytest.approx(net.effort_limits[0] + fc + fv * mid, abs=0.02)


def test_reference_mode_holds_the_arm(server):
    with NetworkBackend(address=server.address) as net:
        net.reset(Q0)
        zeros = [0.0, 0.0]
        for _ in range(200):
            state = net.step_reference(Q0, zeros, zeros)
        # Gravity is compensated by the feed-forward: the arm stays put.
        np.testing.assert_allclose(state.q, Q0, atol=2e-3)
        assert abs(state.tau_measured[0]) > 0.5  # it is really holding against gravity


def test_slow_replies_are_flagged_stale(server):
    with LossyLink(server.address, delay=0.02, directions="down") as link:
        with NetworkBackend(address=link.address, timeout=0.5, stale_after=0.01) as net:
            net.reset(Q0)
            assert net.step(torques(0)).status & Status.STALE


def test_duplicate_request_is_answered_from_the_cache(server):
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.settimeout(1.0)
    sock.connect(server.address)
    try:
        session = {"id": 0}

        def ask(msg_type, body=None, seq=1, n=0):
            sock.send(P.encode(msg_type, body, seq=seq, n_dof=n, session=session["id"]))
            return P.decode(sock.recv(4096))

        session["id"] = ask(P.MsgType.HELLO).session
        ask(P.MsgType.RESET, P.Reset(tuple(Q0), (0.0, 0.0)), seq=2, n=2)
        ask(P.MsgType.ENABLE, seq=3)
        cmd = P.encode(P.MsgType.COMMAND, P.Command(P.CommandMode.TORQUE, tau=(1.0, 0.0)), seq=4, n_dof=2,
                       session=session["id"])
        sock.send(cmd)
        first = sock.recv(4096)
        sock.send(cmd)
        again = sock.recv(4096)
        assert first == again and server.stats["commands"] == 1 and server.stats["replayed"] == 1
        assert ask(P.MsgType.BYE, seq=5).type is P.MsgType.BYE
    finally:
        sock.close()


# -- scripted controller: protocol violations ----------------------------------------------------
def _standard(one_joint_state, on_command):
    clock = {"t": 0.0}

    def script(msg, reply):
        if msg.type in (P.MsgType.RESET, P.MsgType.ENABLE, P.MsgType.DISABLE):
            reply(P.MsgType.STATE, one_joint_state(clock["t"]))
        elif msg.type is P.MsgType.HEARTBEAT:
            reply(P.MsgType.HEARTBEAT)
        else:
            clock["t"] += 0.01
            on_command(msg, reply, clock["t"])

    return script


def test_time_going_backwards_is_stale_data(fake_controller, one_joint_state):
    ctrl = fake_controller(_standard(one_joint_state, lambda m, reply, t: reply(P.MsgType.STATE, one_joint_state(-1.0))))
    with NetworkBackend(address=ctrl.address) as net:
        net.reset([0.0])
        with pytest.raises(ProtocolError, match="stale state .* time went from 0.0 to -1.0"):
            net.step([0.0])


def test_nan_from_the_controller_is_refused(fake_controller, one_joint_state):
    ctrl = fake_controller(_standard(one_joint_state,
                                     lambda m, reply, t: reply(P.MsgType.STATE, one_joint_state(t, q=math.nan))))
    with NetworkBackend(address=ctrl.address) as net:
        net.reset([0.0])
        with pytest.raises(ProtocolError, match="non-finite q \\(joint 1 = nan\\)"):
            net.step([0.0])


def test_wrong_reply_type(fake_controller, one_joint_state):
    ctrl = fake_controller(_standard(one_joint_state, lambda m, reply, t: reply(P.MsgType.HEARTBEAT)))
    with NetworkBackend(address=ctrl.address) as net:
        net.reset([0.0])
        with pytest.raises(ProtocolError, match="expected STATE in reply to COMMAND"):
            net.step([0.0])


@pytest.mark.parametrize("on_stale", ["discard", "raise"])
def test_out_of_order_reply(fake_controller, one_joint_state, on_stale):
    def command(msg, reply, t):
        reply(P.MsgType.STATE, one_joint_state(t), ack=msg.seq - 1)  # answers an older request
        reply(P.MsgType.STATE, one_joint_state(t))

    ctrl = fake_controller(_standard(one_joint_state, command))
    with NetworkBackend(address=ctrl.address, on_stale=on_stale) as net:
        net.reset([0.0])
        if on_stale == "raise":
            with pytest.raises(ProtocolError, match="out-of-order reply"):
                net.step([0.0])
        else:
            assert net.step([0.0]).t == pytest.approx(0.01)
            assert net.stats["stale"] == 1


def test_controller_error_is_reported_with_its_code(fake_controller, one_joint_state):
    ctrl = fake_controller(_standard(one_joint_state, lambda m, reply, t: reply(
        P.MsgType.ERROR, P.Error(P.ErrorCode.INTERNAL, "drive 1 over-temperature"))))
    with NetworkBackend(address=ctrl.address) as net:
        net.reset([0.0])
        with pytest.raises(BackendError, match="refused COMMAND seq \\d+: INTERNAL: drive 1 over-temperature"):
            net.step([0.0])


def test_silent_controller_times_out_in_time(fake_controller, one_joint_state):
    ctrl = fake_controller(_standard(one_joint_state, lambda m, reply, t: None))
    with NetworkBackend(address=ctrl.address, timeout=0.1, retries=3) as net:
        net.reset([0.0])
        t0 = time.monotonic()
        with pytest.raises(BackendTimeoutError):
            net.step([0.0])
        assert time.monotonic() - t0 < 1.0
    commands = [m for m in ctrl.received if m.type is P.MsgType.COMMAND]
    assert len(commands) == 4 and len({m.seq for m in commands}) == 1  # 3 re-sends of the same seq


def test_server_process_killed_mid_trajectory():
    import queue
    import subprocess
    import sys
    import threading

    proc = subprocess.Popen([sys.executable, "-m", "dynid_env.backends.network.server", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    # A reader thread + queue.get(timeout) bound the wait: a server that never
    # prints cannot hang the test (select() would miss lines already buffered).
    lines: queue.Queue = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True)
    reader.start()
    try:
        line = ""
        deadline = time.monotonic() + 30
        while not line.startswith("listening on"):
            try:
                line = lines.get(timeout=max(deadline - time.monotonic(), 0.01))
            except queue.Empty:
                break
        assert line.startswith("listening on 127.0.0.1:"), line
        port = int(line.rsplit(":", 1)[1])
        net = NetworkBackend(address=("127.0.0.1", port), timeout=0.2)
        net.reset(Q0)
        for k in range(50):
            net.step(torques(k))
        proc.kill()
        proc.wait(5)
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="not started, or it died|no reply"):
            for k in range(50, 60):
                net.step(torques(k))
        assert time.monotonic() - t0 < 1.5
        net.close()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        reader.join(5)  # EOF once the process is gone
        proc.stdout.close()
