"""`dynid collect` under SIGTERM and Ctrl-C: a safe stop, a saved partial recording, exit 128 + signal (issue 14 §2).

Each test runs `dynid collect` in a subprocess and signals it mid-run: on the loopback network
bridge (the server runs in this process, so its log of executed requests shows the zero torque and
the DISABLE) and on the PyBullet backend with two SIGINTs 5 ms apart.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
from trajectory_helpers import excitation

from dynid_env.backends.network import protocol as P
from dynid_env.backends.network.server import RobotServer
from dynid_env.cli._signals import SignalStop
from dynid_env.experiment.recording import Recording


class LoggingServer(RobotServer):
    """The loopback server, keeping the requests it executed: ``(type name, torque or None)``."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.log: list[tuple[str, tuple | None]] = []

    def _execute(self, msg):
        body = msg.body if msg.type is P.MsgType.COMMAND else None
        self.log.append((msg.type.name, tuple(body.tau) if body is not None else None))
        return super()._execute(msg)


def collect(args, **kw):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    return subprocess.Popen([sys.executable, "-m", "dynid_env.cli", "collect", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kw)


def finish(proc):
    """Kill ``proc`` if a failed assertion left it running, and close its pipes."""
    if proc.poll() is None:
        proc.kill()
    proc.communicate()


def wait_for(predicate, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


def test_sigterm_on_the_network_backend_saves_a_partial_recording_and_sends_disable(tmp_path):
    traj = excitation(2, 2.0, seed=3).save_json(tmp_path / "traj.json")
    out = tmp_path / "rec.npz"
    with LoggingServer(watchdog_s=5.0) as server:
        host, port = server.address
        proc = collect([str(traj), "-o", str(out), "--periods", "20", "--backend", "network",
                        "--address", f"{host}:{port}", "--quiet"])
        try:
            wait_for(lambda: server.stats["commands"] >= 400 or proc.poll() is not None, 60, "the run to start")
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=30)
        finally:
            finish(proc)
        assert proc.returncode == 128 + signal.SIGTERM, err
        log = list(server.log)
    assert "SIGTERM" in err and "saved to" in err and len(err.strip().splitlines()) == 1
    rec = Recording.load(out)
    assert rec.metadata["complete"] is False and "signal SIGTERM" in rec.metadata["stop_reason"]
    assert rec.metadata["safety"]["reason"] == "interrupted"
    assert 40 <= rec.n_samples < 20 * 200
    # the server executed a zero-torque COMMAND, then DISABLE, and no motion command after it
    kinds = [k for k, _ in log]
    first_disable = kinds.index("DISABLE")
    commands = [tau for k, tau in log[:first_disable] if k == "COMMAND"]
    assert len(commands) >= 400 and commands[-1] == (0.0, 0.0) and any(any(t) for t in commands)
    assert all(k != "COMMAND" for k in kinds[first_disable:])
    assert not list(tmp_path.glob(".*part*"))  # the temporary file of the atomic save is gone


def test_two_sigints_5_ms_apart_on_pybullet_stop_safely(tmp_path):
    traj = excitation(2, 2.0, seed=4).save_json(tmp_path / "traj.json")
    out = tmp_path / "rec.csv"
    proc = collect([str(traj), "-o", str(out), "--periods", "200"])
    try:
        seen = []
        while not (seen and "period 1/200 done" in seen[-1]):  # pybullet prints its build time first
            seen.append(proc.stderr.readline())
            assert seen[-1], "".join(seen)
        proc.send_signal(signal.SIGINT)
        time.sleep(0.005)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        finish(proc)
    assert proc.returncode == 130, err
    assert "SIGINT" in err and "Traceback" not in err
    rec = Recording.load(out)
    assert rec.metadata["complete"] is False and "signal SIGINT" in rec.metadata["stop_reason"]
    stop = [e for e in rec.metadata["safety"]["events"] if e["reason"] == "interrupted"]
    assert len(stop) == 1 and "commanded zero torque" in stop[0]["detail"]
    assert 200 <= rec.n_samples < 200 * 200 and rec.n_periods >= 1


@pytest.mark.parametrize("signame", ["SIGTERM", "SIGHUP", "SIGINT"])
def test_signal_stop_notes_every_signal_and_restores_the_handlers(signame):
    sig = getattr(signal, signame)
    before = signal.getsignal(sig)
    with SignalStop() as stop:
        os.kill(os.getpid(), sig)
        os.kill(os.getpid(), sig)
        wait_for(lambda: stop.count == 2, 5, "the handler")
    assert stop.signum == sig and stop.name == signame
    assert signal.getsignal(sig) is before
