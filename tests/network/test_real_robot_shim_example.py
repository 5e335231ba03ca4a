"""docs/examples/real_robot_shim.py: the controller-side shim of docs/real-robot.md works with NetworkBackend."""

from __future__ import annotations

import math
import runpy
import socket
import threading
from pathlib import Path

import pytest

from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.plugins.backend import Status
from dynid_env.plugins.checks_backend import check_backend

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "real_robot_shim.py"


@pytest.fixture
def shim():
    ns = runpy.run_path(str(EXAMPLE), run_name="real_robot_shim")
    server = ns["Shim"](ns["RobotIO"](), "127.0.0.1", 0, watchdog_s=0.3)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield server
    server.running = False
    thread.join(2.0)


def test_shim_passes_the_backend_conformance_checks(shim):
    check_backend(lambda: NetworkBackend(address=shim.address))


def test_shim_pendulum_follows_the_closed_form(shim):
    # Small oscillation under a constant torque: q(t) = tau/(m g l) * (1 - cos(w t)), w = sqrt(mgl / I).
    tau, mgl, inertia = 0.02, 0.5, 0.05
    with NetworkBackend(address=shim.address) as net:
        assert (net.n_dof, net.control_dt, net.robot) == (1, 0.001, "demo-pendulum")
        net.reset([0.0])
        for _ in range(1000):
            state = net.step([tau])
    expected = tau / mgl * (1.0 - math.cos(math.sqrt(mgl / inertia) * state.t))
    assert state.t == pytest.approx(1.0)
    assert state.q[0] == pytest.approx(expected, rel=2e-3)


def test_shim_clips_and_flags_saturation(shim):
    with NetworkBackend(address=shim.address) as net:
        net.reset([0.0])
        state = net.step([100.0])
        assert state.status & Status.TORQUE_SATURATED and state.tau_measured[0] == 5.0


def test_shim_drops_garbage_and_keeps_serving(shim):
    # protocol v2: garbage could come from anyone, so it is counted and dropped, never acted on
    # (it used to disable the drives: one datagram from any host stopped the experiment)
    with NetworkBackend(address=shim.address) as net:
        net.reset([0.0])
        raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            raw.settimeout(0.1)
            raw.sendto(b"not a dynid datagram at all, no", shim.address)
            with pytest.raises(TimeoutError):
                raw.recvfrom(4096)
        finally:
            raw.close()
        assert shim.gate.stats["garbage"] == 1
        assert net.step([0.0]).status & Status.DISABLED == 0
