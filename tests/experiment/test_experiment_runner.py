"""run_experiment: tracking quality, recording layout and metadata, progress, partial recordings."""

from __future__ import annotations

import numpy as np
import pytest
from trajectory_helpers import excitation

from dynid_env import __version__
from dynid_env.backends.fake_backend import FakeBackend
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.controllers import PID, ComputedTorque
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import BackendError, InputError
from dynid_env.experiment.runner import run_experiment


@pytest.fixture(scope="module")
def paper_like():
    """The paper's shape: 5 harmonics, 0.05 Hz, |dq| <= 5.2 rad/s, |ddq| <= 4.5 rad/s^2."""
    return excitation(2, 20.0, vmax=3.0, amax=4.5, qmax=2.0)


@pytest.mark.slow
@pytest.mark.parametrize("controller, tol", [("computed_torque", 1e-3), ("pid", 3e-3)])
def test_default_controllers_track_the_paper_trajectory_within_mrad(planar2, paper_like, controller, tol):
    ctrl = ComputedTorque(planar2) if controller == "computed_torque" else PID()
    with PyBulletBackend(model=planar2) as backend:
        rec = run_experiment(backend, paper_like, periods=1, controller=ctrl)
    err = np.abs(rec.q - rec.q_ref).max(axis=0)
    assert np.all(err < tol), err


def test_recording_layout_metadata_and_progress(planar2):
    traj = excitation(2, 1.0)
    calls = []
    with PyBulletBackend(model=planar2, torque_noise_std=[0.3, 0.05], seed=1) as backend:
        rec = run_experiment(backend, traj, periods=3, log_rate=100.0, seed=5,
                             progress=lambda done, total: calls.append((done, total)))
    assert calls == [(1, 3), (2, 3), (3, 3)]
    assert rec.n_samples == 300 and rec.n_periods == 3 and rec.period_boundaries.tolist() == [0, 100, 200, 300]
    np.testing.assert_allclose(rec.t, np.arange(300) / 100.0)
    assert rec.by_period("q").shape == (3, 100, 2)
    m = rec.metadata
    assert m["robot"] == "planar2" and m["backend"] == "pybullet" and m["control_rate"] == 1000.0
    assert m["log_rate"] == 100.0 and m["seed"] == 5 and m["version"] == __version__
    assert m["torque_noise_std"] == [0.3, 0.05] and m["complete"] is True
    assert m["trajectory"]["format"] == "dynid-env/fourier-trajectory"
    # the reference repeats period after period; measured torque = ideal + noise of the declared size
    np.testing.assert_allclose(rec.by_period("q_ref")[0], rec.by_period("q_ref")[2])
    noise = rec.tau_measured - rec.extras["truth_tau"]
    np.testing.assert_allclose(noise.std(axis=0), [0.3, 0.05], rtol=0.2)
    # row k: the noise-free reading is the model's torque at state k's position with the step's mean
    # velocity and acceleration (the sensor model of pybullet_backend.py)
    x = rec.extras
    mid = x["truth_dq"] + 0.5 * backend.control_dt * x["truth_ddq"]
    np.testing.assert_allclose(x["truth_tau"], planar2.inverse_dynamics(x["truth_q"], mid, x["truth_ddq"]), atol=1e-9)
    # and, away from velocity reversals, the torque commanded at row k moved from the step's start
    # velocity (where PyBullet evaluated the friction and velocity products) to its mean velocity
    moving = np.abs(x["truth_dq"]) > 0.05  # |dq| > 6 eps: Fc (sgn - tanh) < 2e-6 N m
    assert moving.sum() > 100
    shift = (planar2.inverse_dynamics(x["truth_q"], mid, x["truth_ddq"])
             - planar2.inverse_dynamics(x["truth_q"], x["truth_dq"], x["truth_ddq"]))
    assert np.abs(shift[moving]).max() > 1e-5  # the correction is there, and is what differs
    np.testing.assert_allclose(x["truth_tau"][moving], rec.tau_commanded[moving] + shift[moving], atol=2e-6)


def test_same_seed_same_recording(planar2):
    traj = excitation(2, 0.5)
    recs = []
    for seed in (3, 3, 4):
        with PyBulletBackend(model=planar2, torque_noise_std=0.2) as backend:
            recs.append(run_experiment(backend, traj, periods=1, seed=seed))
    np.testing.assert_array_equal(recs[0].tau_measured, recs[1].tau_measured)
    assert not np.array_equal(recs[0].tau_measured, recs[2].tau_measured)


def test_runs_on_an_env_and_on_kuka(kuka):
    env = TorqueArmEnv(robot="kuka_iiwa")
    rec = run_experiment(env, excitation(7, 0.5, vmax=1.0, qmax=0.8), periods=1, log_rate=1000.0)
    assert rec.q.shape == (500, 7) and rec.metadata["robot"] == "kuka_iiwa"
    assert np.abs(rec.q - rec.q_ref).max() < 1e-3
    env.close()


def test_pid_without_velocity_uses_position_differences(planar2):
    with PyBulletBackend(model=planar2, velocity="none") as backend:
        rec = run_experiment(backend, excitation(2, 2.0), periods=1, controller=PID(feedforward=planar2))
    assert rec.dq is None and np.abs(rec.q - rec.q_ref).max() < 3e-3


class _DiesAfter(FakeBackend):
    name = "dies-after"

    def __init__(self, n_steps, **kw):
        super().__init__(**kw)
        self.left = n_steps

    def step(self, tau):
        self.left -= 1
        if self.left < 0:
            raise BackendError("link lost")
        return super().step(tau)


def test_a_failure_keeps_the_partial_recording(planar2):
    backend = _DiesAfter(1500, n_dof=2)  # a double integrator: fast
    with pytest.raises(BackendError, match="link lost") as info:
        run_experiment(backend, excitation(2, 1.0), periods=3, log_rate=100.0, controller=PID(n_dof=2))
    part = info.value.partial_recording
    assert part.n_samples == 150 and part.n_periods == 1
    assert part.metadata["complete"] is False and "link lost" in part.metadata["stop_reason"]


def test_bad_rates_and_targets(planar2):
    traj = excitation(2, 1.0)
    with PyBulletBackend(model=planar2) as backend:
        with pytest.raises(InputError, match="whole number"):
            run_experiment(backend, traj, log_rate=300.0)
        with pytest.raises(InputError, match="positive integer"):
            run_experiment(backend, traj, periods=0)
        with pytest.raises(InputError, match="joints"):
            run_experiment(backend, excitation(3, 1.0))
    with pytest.raises(InputError, match="Backend or a TorqueArmEnv"):
        run_experiment(object(), traj)
