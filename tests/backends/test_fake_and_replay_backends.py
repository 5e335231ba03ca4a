"""The test double (closed forms) and the replay backend (timing contract, end of data)."""

from __future__ import annotations

import numpy as np
import pytest

from dynid_env.backends.fake_backend import FakeBackend
from dynid_env.backends.replay_backend import ReplayBackend
from dynid_env.errors import BackendError, InputError, UnknownOptionError
from dynid_env.experiment.recording import Recording
from dynid_env.plugins.backend import Status


def test_double_integrator_closed_form():
    """Semi-implicit Euler from rest under constant u: q_k = dt^2 u k (k + 1) / 2 / I."""
    dt, u, inertia = 1e-2, np.array([2.0, -1.0]), 0.5
    b = FakeBackend(n_dof=2, control_dt=dt, inertia=inertia)
    b.reset([0.0, 0.0])
    for k in range(1, 51):
        s = b.step(u)
    np.testing.assert_allclose(s.q, dt**2 * u / inertia * 50 * 51 / 2, rtol=1e-12)
    np.testing.assert_allclose(s.dq, dt * u / inertia * 50, rtol=1e-12)
    assert s.t == pytest.approx(0.5)


def test_model_dynamics_inverts_to_the_applied_torque(planar2):
    b = FakeBackend(model=planar2)
    prev = b.reset([0.3, -0.4], [0.5, 1.0])
    for k in range(20):
        tau = np.array([4.0 + np.sin(k), 0.5 * np.cos(k)])
        s = b.step(tau)
        tau_id = planar2.inverse_dynamics(prev.q, prev.dq, (s.dq - prev.dq) / b.control_dt)[0]
        np.testing.assert_allclose(tau_id, tau, atol=1e-9)
        np.testing.assert_allclose(s.tau_measured, tau)
        prev = s


def test_fake_saturates_at_model_effort(planar2):
    b = FakeBackend(model=planar2)
    b.reset([0.0, 0.0])
    s = b.step([50.0, 0.0])
    assert s.status & Status.TORQUE_SATURATED and s.tau_measured[0] == 15.0


def test_fake_bad_options():
    with pytest.raises(UnknownOptionError):
        FakeBackend(n_dofs=2)
    with pytest.raises(InputError, match="needs model"):
        FakeBackend(dynamics="model")


def _recording(m=50):
    t = np.arange(m) * 1e-2
    q = np.column_stack([np.sin(t), t])
    return Recording(t=t, q=q, dq=np.column_stack([np.cos(t), np.ones(m)]), tau_measured=q * 3.0,
                     extras={"truth_q": q})


def test_replay_follows_the_timing_contract():
    rec = _recording()
    b = ReplayBackend(recording=rec)
    assert b.n_dof == 2 and b.control_dt == pytest.approx(1e-2)
    s = b.reset([0.0, 0.0])
    np.testing.assert_array_equal(s.q, rec.q[0])
    np.testing.assert_array_equal(s.tau_measured, [0.0, 0.0])
    for k in range(1, 10):
        s = b.step([1.0, 1.0])
        np.testing.assert_array_equal(s.q, rec.q[k])
        np.testing.assert_array_equal(s.tau_measured, rec.tau_measured[k - 1])  # torque that led here
        np.testing.assert_array_equal(s.truth["q"], rec.q[k])
        assert s.t == pytest.approx(rec.t[k])


def test_replay_flags_end_of_data_and_keeps_time_running(tmp_path):
    path = _recording(5).save_npz(tmp_path / "log.npz")
    b = ReplayBackend(recording=path)
    b.reset([0.0, 0.0])
    states = [b.step([0.0, 0.0]) for _ in range(6)]
    assert all(not s.status & Status.END_OF_DATA for s in states[:4])
    assert states[4].status & Status.END_OF_DATA and states[5].status & Status.END_OF_DATA
    assert states[5].t > states[4].t > states[3].t


def test_replay_checks_start_when_asked():
    b = ReplayBackend(recording=_recording(), check_start=1e-3)
    with pytest.raises(BackendError, match="first sample"):
        b.reset([1.0, 1.0])
    b.reset([0.0, 0.0])
    with pytest.raises(InputError):
        ReplayBackend()
