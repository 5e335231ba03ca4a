"""Controllers against closed forms: error dynamics of computed torque, PID on a double integrator."""

from __future__ import annotations

import numpy as np
import pytest

from dynid_env.backends.fake_backend import FakeBackend
from dynid_env.experiment.controllers import PID, ComputedTorque
from dynid_env.errors import InputError, ShapeError


def _hold(n_dof, q, k=400, dt=1e-3):
    """A constant reference q over k steps."""
    t = np.arange(k) * dt
    return t, np.tile(q, (k, 1)), np.zeros((k, n_dof)), np.zeros((k, n_dof))


@pytest.mark.parametrize("mode, tol", [("state", 1e-9), ("reference", 1.5e-3)])
def test_computed_torque_gives_the_designed_error_dynamics(planar2, mode, tol):
    """e'' + kd e' + kp e = 0 (critically damped at 30 rad/s), integrated like the plant.

    The plant is integrated by semi-implicit Euler, so in "state" mode the error follows
    de_{k+1} = de_k - dt (kp e_k + kd de_k), e_{k+1} = e_k + dt de_{k+1} to rounding; in "reference" mode the model is
    evaluated on the reference, so gravity's change over the error perturbs it by a few percent.
    Friction is removed from plant and model: sgn(dq) at rest would make the error stall.
    """
    theta = planar2.theta.copy()
    theta[[planar2.param_names.index(p) for p in ("FV1", "FC1", "FV2", "FC2")]] = 0.0
    arm = planar2.with_theta(theta)
    ctrl = ComputedTorque(arm, mode=mode)
    ref = _hold(2, [0.5, -0.3])
    ctrl.plan(*ref, 1e-3)
    backend = FakeBackend(model=arm)
    s = backend.reset([0.5 - 0.01, -0.3 + 0.02])
    errs = []
    for k in range(300):
        s = backend.step(ctrl(k, s.q, s.dq))
        errs.append(ref[1][0] - s.q)
    e, de, expected = np.array([0.01, -0.02]), np.zeros(2), []
    for _ in range(300):
        de = de - 1e-3 * (900.0 * e + 60.0 * de)
        e = e + 1e-3 * de
        expected.append(e)
    assert np.max(np.abs(np.array(errs) - np.array(expected))) < tol
    assert np.max(np.abs(expected[-1])) < 1e-3  # and it does decay (critically damped, 30 rad/s)


def test_pid_on_a_double_integrator_settles_without_steady_error():
    ctrl = PID(kp=400.0, ki=800.0, kd=40.0, n_dof=1, integral_limit=50.0)
    ref = _hold(1, [1.0], k=3000)
    ctrl.plan(*ref, 1e-3)
    backend = FakeBackend(n_dof=1, inertia=1.0)
    s = backend.reset([0.0])
    for k in range(3000):
        s = backend.step(ctrl(k, s.q, s.dq) + np.array([-2.0]))  # a constant disturbance torque
    assert abs(s.q[0] - 1.0) < 1e-3  # the integral removes it


def test_velocity_from_position_differences_when_dq_is_missing():
    ctrl = PID(kp=0.0, ki=0.0, kd=1.0, n_dof=1)
    ctrl.plan(*_hold(1, [0.0]), 1e-3)
    ctrl(0, np.array([0.0]), None)
    tau = ctrl(1, np.array([0.002]), None)  # moved 2 mrad in 1 ms: dq = 2 rad/s
    np.testing.assert_allclose(tau, [-2.0])


def test_gain_and_mode_checks(planar2):
    with pytest.raises(ShapeError):
        ComputedTorque(planar2, kp=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match=">= 0"):
        PID(kp=-1.0)
    with pytest.raises(InputError, match="mode"):
        ComputedTorque(planar2, mode="adaptive")
    ctrl = ComputedTorque(planar2)
    with pytest.raises(ShapeError, match=r"\(K, 2\)"):
        ctrl.plan(np.zeros(3), np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 3)), 1e-3)


def test_state_mode_matches_reference_mode_on_the_reference(planar2):
    ref = _hold(2, [0.2, 0.4], k=3)
    a, b = ComputedTorque(planar2), ComputedTorque(planar2, mode="state")
    a.plan(*ref, 1e-3)
    b.plan(*ref, 1e-3)
    q, dq = np.array([0.2, 0.4]), np.zeros(2)
    np.testing.assert_allclose(a(0, q, dq), b(0, q, dq), atol=1e-10)


def test_coulomb_feedforward_is_smoothed_like_the_simulated_arm(planar2):
    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.experiment.controllers import smooth_coulomb
    from dynid_env.experiment.runner import run_experiment
    from dynid_env.paper.identification_study import random_trajectory

    # at rest to rounding (a trajectory's start), the exact sign would push the full Coulomb torque
    q = np.zeros((1, 2))
    dq = np.array([[1e-17, -1e-17]])
    exact = planar2.inverse_dynamics(q, dq, q)
    np.testing.assert_allclose(np.abs(exact[0] - planar2.inverse_dynamics(q, 0 * dq, q)[0]),
                               planar2.friction_coulomb)
    smooth = smooth_coulomb(planar2, None, dq, exact, [0.005, 0.008])
    np.testing.assert_allclose(smooth, planar2.inverse_dynamics(q, 0 * dq, q), atol=1e-12)
    fast = np.array([[2.0, -3.0]])  # far from zero velocity both agree
    tau = planar2.inverse_dynamics(q, fast, q)
    np.testing.assert_allclose(smooth_coulomb(planar2, None, fast, tau, [0.005, 0.008]), tau, atol=1e-12)
    assert smooth_coulomb(planar2, None, dq, exact, None) is exact  # None: exact sign

    # run_experiment gives an "auto" controller the simulated arm's own smoothing
    ctrl = ComputedTorque(planar2)
    assert ctrl.coulomb_eps == "auto"
    with PyBulletBackend(model=planar2) as backend:
        run_experiment(backend, random_trajectory(planar2.limits, seed=1, period=2.0), controller=ctrl)
        np.testing.assert_array_equal(ctrl.coulomb_eps, backend.coulomb_eps_per_joint)
    fake = ComputedTorque(planar2)
    run_experiment(FakeBackend(model=planar2), random_trajectory(planar2.limits, seed=1, period=2.0), controller=fake)
    assert fake.coulomb_eps is None  # no simulated smoothing known: the exact sign, as for a real arm
