"""The supervisor over the network bridge: lost, delayed, duplicated, reordered and malformed packets, a dying server.

Each fault must end in a safe stop whose reason names the cause, with the partial recording
saved, marked incomplete and loadable.  Servers bind 127.0.0.1; every wait is bounded.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from safety_helpers import ScriptedController, bounded, excitation

from dynid_env.errors import SafetyStop
from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.backends.network.lossy_link import LossyLink
from dynid_env.backends.network.server import RobotServer
from dynid_env.experiment.recording import Recording
from dynid_env.model.robots import load_robot
from dynid_env.experiment.supervised_run import run_supervised
from dynid_env.experiment.safety import SafetySupervisor
from dynid_env.trajectory.fourier import TrajectoryLimits


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="module")
def traj():
    return excitation(2, 1.0)


@pytest.fixture
def server():
    with RobotServer(watchdog_s=2.0) as srv:
        yield srv


def after_first_period(action):
    def progress(done, total):
        if done == 1:
            action()
    return progress


def assert_partial_saved(path, reason, n_rows):
    rec = Recording.load(path)
    assert rec.metadata["complete"] is False
    assert rec.metadata["stop_reason"].startswith(f"{reason}: ")
    assert rec.metadata["safety"]["reason"] == reason
    assert rec.metadata["safety"]["events"][-1]["reason"] == reason
    assert rec.n_samples == n_rows
    assert np.all(np.isfinite(rec.q)) and np.all(np.isfinite(rec.tau_measured))
    return rec


def test_packet_loss_beyond_the_timeout_stops_and_keeps_the_first_period(server, planar2, traj, tmp_path):
    out = tmp_path / "lost.npz"
    with LossyLink(server.address, seed=0) as link:
        net = NetworkBackend(address=link.address, model=planar2, timeout=0.3, retries=2)
        try:
            with bounded(8.0), pytest.raises(SafetyStop) as info:
                run_supervised(net, traj, periods=3, out_path=out,
                               progress=after_first_period(lambda: setattr(link, "drop", 1.0)))
        finally:
            net.close()
    exc = info.value
    assert exc.reason == "timeout" and "no reply to COMMAND" in str(exc)
    assert exc.saved_path == out
    rec = assert_partial_saved(out, "timeout", 100)  # one period at 100 Hz, nothing lost
    assert rec.period_boundaries.tolist() == [0, 100]


def test_delay_makes_the_data_stale(server, planar2, traj, tmp_path):
    out = tmp_path / "stale.csv"
    with LossyLink(server.address, directions="down", seed=0) as link:
        # generous thresholds: a loaded CI machine must not look stale before the delay starts
        net = NetworkBackend(address=link.address, model=planar2, stale_after=0.04, timeout=1.0, retries=0)
        try:
            with bounded(8.0), pytest.raises(SafetyStop) as info:
                run_supervised(net, traj, periods=2, out_path=out,
                               progress=after_first_period(lambda: setattr(link, "delay", 0.08)))
        finally:
            net.close()
    assert info.value.reason == "stale" and "STALE" in str(info.value)
    assert_partial_saved(out, "stale", 100)
    assert "disabled the drives" in str(info.value)  # the link still worked: the supervisor switched them off


def test_corrupted_replies_stop_as_protocol_errors(server, planar2, traj, tmp_path):
    out = tmp_path / "corrupt.npz"
    with LossyLink(server.address, directions="down", seed=4) as link:
        net = NetworkBackend(address=link.address, model=planar2, timeout=0.5)
        try:
            with bounded(8.0), pytest.raises(SafetyStop) as info:
                run_supervised(net, traj, periods=2, out_path=out,
                               progress=after_first_period(lambda: setattr(link, "corrupt", 1.0)))
        finally:
            net.close()
    assert info.value.reason == "protocol_error" and "malformed datagram" in str(info.value)
    assert_partial_saved(out, "protocol_error", 100)


def test_duplicated_and_reordered_packets_are_harmless(server, planar2, traj, tmp_path):
    with LossyLink(server.address, duplicate=0.2, reorder=0.1, reorder_delay=0.002, seed=3) as link:
        net = NetworkBackend(address=link.address, model=planar2, timeout=1.0, stale_after=1.0)
        try:
            with bounded(10.0):
                rec = run_supervised(net, traj, periods=1, out_path=tmp_path / "ok.npz")
        finally:
            net.close()
        assert link.stats["up"]["duplicated"] + link.stats["down"]["duplicated"] > 0
        assert link.stats["up"]["reordered"] + link.stats["down"]["reordered"] > 0
    assert rec.metadata["complete"] is True and rec.metadata["safety"]["reason"] is None
    assert server.stats["commands"] == 1000  # every command executed exactly once
    assert net.stats["duplicates"] > 0
    assert Recording.load(tmp_path / "ok.npz").n_samples == 100


def test_server_dying_mid_trajectory(planar2, traj, tmp_path):
    out = tmp_path / "died.npz"
    with RobotServer(die_after=1500, watchdog_s=2.0) as srv:
        net = NetworkBackend(address=srv.address, model=planar2, timeout=0.5)
        try:
            with bounded(8.0), pytest.raises(SafetyStop) as info:
                run_supervised(net, traj, periods=3, out_path=out, on_stop="hold")
        finally:
            net.close()
    exc = info.value
    assert exc.reason in ("connection_lost", "timeout")
    assert "died" in str(exc) or "no reply" in str(exc)
    assert "sent nothing more" in str(exc).lower()  # a failed link cannot hold the arm: the controller's watchdog must
    assert_partial_saved(out, exc.reason, 150)


def one_joint_supervisor(controller, **net_options):
    net_options.setdefault("timeout", 0.1)
    # these tests script one defect each: a round trip slowed by a busy machine (the default
    # stale_after is 50 ms) must not stop the arm first and pass for it
    net_options.setdefault("stale_after", 1.0)
    net = NetworkBackend(address=controller.address, retries=0, **net_options)
    sup = SafetySupervisor(net, limits=TrajectoryLimits.symmetric(1, 2.0, 5.0, 50.0))
    sup.reset([0.0])
    return sup


def test_time_going_backwards_is_out_of_order():
    def older(k, msg, reply):
        return [ctrl.state_reply(msg, t=ctrl.t - 0.05)] if k == 4 else [reply]

    with ScriptedController(older) as ctrl:
        sup = one_joint_supervisor(ctrl, timeout=1.0)  # generous: a slow reply must not pass for the defect
        with bounded(2.0), pytest.raises(SafetyStop) as info:
            for _ in range(10):
                sup.step([0.1])
        sup.close()
    assert info.value.reason == "out_of_order" and "time went from" in str(info.value)
    assert ctrl.commands == 4  # nothing commanded after the bad reply


def test_reply_to_an_older_request_is_out_of_order_when_asked_to_raise():
    def reordered(k, msg, reply):
        if k == 4:  # a STATE acknowledging the previous request arrives instead of the current one
            ctrl.seq += 1
            return [P.encode(P.MsgType.STATE, P.State(ctrl.t, 0, (0.0,), (0.0,), (0.0,)), seq=ctrl.seq,
                             ack=msg.seq - 1, n_dof=1, t_echo_ns=msg.t_send_ns, **ctrl.wire)]
        return [reply]

    with ScriptedController(reordered) as ctrl:
        sup = one_joint_supervisor(ctrl, on_stale="raise", timeout=1.0)  # generous, as above
        with bounded(2.0), pytest.raises(SafetyStop) as info:
            for _ in range(10):
                sup.step([0.1])
        sup.close()
    assert info.value.reason == "out_of_order" and "out-of-order reply" in str(info.value)


def _framed(payload: bytes, msg_type: int, n: int) -> bytes:
    """A valid header and CRC around ``payload``: gets past the first checks of the decoder."""
    import zlib

    data = P.HEADER.pack(P.MAGIC, P.VERSION, msg_type, n, 0, 0x5E55_1011, 10_000, 0, 0, 0, len(payload)) + payload
    return data + zlib.crc32(data).to_bytes(4, "little")


garbage = st.one_of(st.binary(max_size=120),
                    st.builds(_framed, st.binary(max_size=80), st.integers(0, 12), st.integers(0, 3)))


@given(junk=garbage, at=st.integers(1, 4))
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_malformed_replies_stop_safely_and_name_the_cause(junk, at):
    with ScriptedController(lambda k, msg, reply: [junk] if k == at else [reply]) as ctrl:
        sup = one_joint_supervisor(ctrl)
        try:
            with bounded(2.0), pytest.raises(SafetyStop) as info:
                for _ in range(at + 2):
                    sup.step([0.1])
        finally:
            sup.close()
    exc = info.value
    assert exc.reason in ("protocol_error", "timeout", "backend_error", "out_of_order")
    assert sup.stop_reason == exc.reason and exc.__cause__ is not None
    assert str(exc.__cause__) in str(exc)  # the backend's own words name the defect
    assert ctrl.commands == at  # the supervisor sent nothing after the bad reply
