"""Sensor models, saturation, options and isolation of the PyBullet backend."""

from __future__ import annotations

import numpy as np
import pytest

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.errors import InputError, ShapeError, UnknownOptionError
from dynid_env.plugins.backend import Status


def _run(backend, n, tau=(0.5, 0.1), q0=(0.3, -0.2)):
    states = [backend.reset(q0)]
    for _ in range(n):
        states.append(backend.step(np.asarray(tau)))
    return states


def test_torque_noise_is_seeded_gaussian_with_bias(planar2):
    sigma, bias = np.array([0.5, 0.05]), np.array([0.2, -0.01])
    with PyBulletBackend(model=planar2, torque_noise_std=sigma, torque_bias=bias, seed=3) as b:
        states = _run(b, 4000)
    err = np.array([s.tau_measured - s.truth["tau_joint"] for s in states[1:]])
    assert np.all(np.abs(err.mean(axis=0) - bias) <= 4 * sigma / np.sqrt(4000))
    np.testing.assert_allclose(err.std(axis=0), sigma, rtol=0.05)
    assert abs(np.corrcoef(err.T)[0, 1]) < 0.05  # independent per joint
    with PyBulletBackend(model=planar2, torque_noise_std=sigma, torque_bias=bias, seed=3) as b:
        again = _run(b, 50)
    np.testing.assert_array_equal(again[50].tau_measured, states[50].tau_measured)
    with PyBulletBackend(model=planar2, torque_noise_std=sigma, torque_bias=bias) as b:
        other = b.reset([0.3, -0.2], seed=4)
        other = b.step([0.5, 0.1])
    assert not np.array_equal(other.tau_measured, states[1].tau_measured)


def test_encoder_quantisation_from_counts_and_gear_ratio(planar2):
    with PyBulletBackend(model=planar2, encoder_counts=4096, gear_ratio=80) as b:
        res = 2 * np.pi / (4096 * 80)
        np.testing.assert_allclose(b._resolution, res)
        for s in _run(b, 300):
            counts = s.q / res
            np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
            assert np.all(np.abs(s.q - s.truth["q"]) <= res / 2 + 1e-15)
    # the built-in planar2 declares its encoder; ideal sensors unless asked
    with PyBulletBackend(model=planar2, encoder_counts="model") as b:
        assert b.encoder_counts == 4096 and np.allclose(b.gear_ratio, 80)
    with PyBulletBackend(model=planar2) as b:
        assert b.encoder_counts is None


def test_position_noise_and_encoder_velocity(planar2):
    with PyBulletBackend(model=planar2, encoder_counts=None, position_noise_std=1e-3, velocity="encoder", seed=0) as b:
        states = _run(b, 2000)
    q_err = np.array([s.q - s.truth["q"] for s in states])
    np.testing.assert_allclose(q_err.std(axis=0), 1e-3, rtol=0.07)
    for prev, cur in zip(states[1:], states[2:]):
        np.testing.assert_allclose(cur.dq, (cur.q - prev.q) / b.control_dt)
    with PyBulletBackend(model=planar2, velocity="none") as b:
        assert all(s.dq is None for s in _run(b, 3))


def test_torque_saturation_at_effort_limits(planar2):
    with PyBulletBackend(model=planar2, encoder_counts=None) as b:
        start = b.reset([0.0, 0.0])
        s = b.step([100.0, -3.0])
        assert s.status & Status.TORQUE_SATURATED
        np.testing.assert_array_equal(s.truth["tau_applied"], [15.0, -3.0])
        # the sensor reads the model's torque for the motion the saturated torque caused (the step's
        # mean velocity: friction included)
        mid = 0.5 * (start.truth["dq"] + s.truth["dq"])
        tau = planar2.inverse_dynamics(start.truth["q"][None], mid[None], s.truth["ddq"][None])[0]
        np.testing.assert_allclose(s.tau_measured, tau, atol=1e-9)
        assert not b.step([1.0, 1.0]).status & Status.TORQUE_SATURATED


def test_velocity_limit_flag(planar2):
    with PyBulletBackend(model=planar2) as b:
        b.reset([0.0, 0.0], [6.0, 0.0])
        assert b.step([0.0, 0.0]).status & Status.VELOCITY_LIMIT


def test_two_backends_in_one_process_do_not_interfere(planar2):
    with PyBulletBackend(model=planar2) as alone:
        ref_a = _run(alone, 100, tau=(1.0, 0.3))
    with PyBulletBackend(model=planar2) as alone:
        ref_b = _run(alone, 100, tau=(-2.0, 0.1), q0=(1.0, 0.5))
    with PyBulletBackend(model=planar2) as a, PyBulletBackend(model=planar2) as b:
        sa, sb = a.reset([0.3, -0.2]), b.reset([1.0, 0.5])
        for _ in range(100):
            sa, sb = a.step([1.0, 0.3]), b.step([-2.0, 0.1])
    np.testing.assert_array_equal(sa.q, ref_a[-1].q)
    np.testing.assert_array_equal(sb.q, ref_b[-1].q)


def test_locked_off_chain_joints_stay_at_zero():
    from dynid_env.model.robots import load_robot

    panda = load_robot("franka_panda")
    with PyBulletBackend(model=panda) as b:
        assert len(b._locked) == 2  # the two fingers
        b.reset(np.zeros(panda.n_dof))
        for _ in range(50):
            b.step(np.zeros(panda.n_dof))
        fingers = [b._client.getJointState(b._body, j)[0] for j in b._locked]
        np.testing.assert_allclose(fingers, 0.0, atol=1e-4)


def test_bad_options_and_inputs(planar2):
    with pytest.raises(UnknownOptionError, match="did you mean 'torque_noise_std'"):
        PyBulletBackend(model=planar2, torque_noise=0.1)
    with pytest.raises(InputError, match="whole multiple"):
        PyBulletBackend(model=planar2, control_dt=1.5e-3, physics_dt=1e-3)
    with pytest.raises(ShapeError, match=r"shape \(2,\)"):
        PyBulletBackend(model=planar2, torque_noise_std=[0.1, 0.2, 0.3])
    with pytest.raises(InputError, match="velocity"):
        PyBulletBackend(model=planar2, velocity="tachometer")
    with PyBulletBackend(model=planar2) as b:
        b.reset([0.0, 0.0])
        with pytest.raises(InputError, match="joint 2 is nan"):
            b.step([0.0, float("nan")])
        with pytest.raises(ShapeError):
            b.step([0.0, 0.0, 0.0])
    b.close()  # idempotent


def test_coulomb_friction_does_not_chatter_at_rest(planar2):
    """Holding a pose with gravity compensation from a small velocity: the motion dies out smoothly.

    With the floor eps = 0.003 rad/s alone, joint 2 (effective inertia down to 1/88 kg m^2) would
    flip its velocity sign every millisecond forever; the per-joint scale prevents that.
    """
    with PyBulletBackend(model=planar2, coulomb_eps=0.003) as b:
        eps = b.coulomb_eps_per_joint
        np.testing.assert_allclose(eps, [0.0051, 0.0083], atol=2e-4)
        q0 = np.array([0.8, 0.6])
        hold = planar2.inverse_dynamics(q0, np.zeros(2), np.zeros(2))[0]
        b.reset(q0, [0.0, 0.05])
        dq = np.array([b.step(hold).truth["dq"] for _ in range(2000)])
    assert np.sqrt(np.mean(dq[-500:] ** 2)) < 1e-4
    assert (np.diff(np.sign(dq[-500:, 1])) != 0).sum() < 5
    with PyBulletBackend(model=planar2, coulomb_eps=0.05) as b:  # a larger floor is kept
        np.testing.assert_allclose(b.coulomb_eps_per_joint, 0.05)
    # the floor alone chatters (this is what the raised scale is for)
    with PyBulletBackend(model=planar2) as b:
        b.coulomb_eps_per_joint[:] = b._eps_l[:] = [0.003, 0.003]
        b.reset(q0, [0.0, 0.05])
        dq = np.array([b.step(hold).truth["dq"] for _ in range(1000)])
    assert (np.diff(np.sign(dq[-500:, 1])) != 0).sum() > 100


def test_the_physics_period_divides_the_control_period_and_keeps_friction_stable(planar2):
    import warnings

    from dynid_env.model.robots import load_robot

    with PyBulletBackend(model=planar2, control_dt=1.5e-3) as b:  # at most 1 ms, dividing 1.5 ms
        assert b.physics_dt == pytest.approx(0.75e-3)
    with PyBulletBackend(model=planar2) as b:
        assert b.physics_dt == pytest.approx(1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # xarm6's inertia warnings
        xarm = load_robot("xarm6")
    # the 0.11 kg wrist with Fv = 1: dt * Fv / I is far above 2 at 1 ms.  The explicit update needs
    # sub-steps to be stable; the implicit one (chosen by default for such an arm) does not.
    hold = xarm.inverse_dynamics(np.zeros((1, 6)), np.zeros((1, 6)), np.zeros((1, 6)))[0]
    hold[5] += 0.05  # a small push on the wrist
    with PyBulletBackend(model=xarm, friction_update="explicit") as b:
        assert b.friction_update == "explicit" and b.physics_dt < 1e-4
        b.reset(np.zeros(6))
        for _ in range(200):
            state = b.step(hold)
        assert np.all(np.abs(state.dq) < 50.0)  # bounded (without sub-steps it reaches 1e2 rad/s in 10 ms)
    with PyBulletBackend(model=xarm) as b:
        assert b.friction_update == "implicit" and b.physics_dt == pytest.approx(1e-3)
        b.reset(np.zeros(6))
        for _ in range(200):
            state = b.step(hold)
        assert np.all(np.abs(state.dq) < 50.0)
    with pytest.raises(InputError, match=r"too long for this arm's viscous friction .*; use physics_dt <="):
        PyBulletBackend(model=xarm, physics_dt=1e-3, friction_update="explicit")
    with PyBulletBackend(model=xarm, physics_dt=1e-3) as b:  # auto: implicit, which takes any period
        assert b.friction_update == "implicit"
    with pytest.raises(InputError, match="friction_update must be one of"):
        PyBulletBackend(model=xarm, friction_update="exact")
