"""check_trajectory: closed-form peaks, the fine grid, the torque check against PyBullet, refusal before motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from safety_helpers import Spy, excitation, single_harmonic

from dynid_env.backends.fake_backend import FakeBackend
from dynid_env.errors import InputError, SafetyStop
from dynid_env.backends.bullet.reference import pybullet_inverse_dynamics
from dynid_env.model.robots import load_robot
from dynid_env.experiment.supervised_run import run_supervised
from dynid_env.experiment.safety import SafetySupervisor, check_trajectory
from dynid_env.trajectory.fourier import TrajectoryLimits


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


W = 2.0 * math.pi  # omega_f of a 1 s period


def test_closed_form_peaks_of_one_harmonic():
    # joint 1: dq = 0.6 cos(wt) + 0.8 sin(wt) -> |dq| <= 1, |ddq| <= w, |q| <= 1/w
    traj = single_harmonic(2, [0.6, 0.3], [0.8, 0.0])
    report = check_trajectory(traj, TrajectoryLimits.symmetric(2, 1.0, 2.0, 10.0))
    np.testing.assert_allclose(report.peak["velocity"], [1.0, 0.3], rtol=1e-4)
    np.testing.assert_allclose(report.peak["acceleration"], [W, 0.3 * W], rtol=1e-4)
    np.testing.assert_allclose(report.peak["position_max"], [1.0 / W, 0.3 / W], rtol=1e-4)
    np.testing.assert_allclose(report.margin["velocity"], [1.0, 1.7], rtol=1e-4)
    assert report.n_samples == 1000 and report.dt == pytest.approx(1e-3)
    assert not report.torque_checked  # no model


@pytest.mark.parametrize("quantity, limits, joint, t_peak, value", [
    # joint 2: dq = cos(wt): peak 1 at t = 0
    ("velocity", TrajectoryLimits.symmetric(2, 1.0, 0.99, 100.0), 2, 0.0, 1.0),
    # ddq = -w sin(wt): peak w at t = 3/4 (value +w) and t = 1/4 (value -w); both are |ddq| = w
    ("acceleration", TrajectoryLimits.symmetric(2, 1.0, 2.0, 6.0), 2, None, W),
    # q = sin(wt)/w: below the lower limit -0.15 at t = 3/4 (q = -1/w = -0.159)
    ("position", TrajectoryLimits([-0.15, -0.15], [1.0, 1.0], [2.0, 2.0], [100.0, 100.0]), 2, 0.75, -1.0 / W),
])
def test_refusal_names_joint_quantity_time_and_value(quantity, limits, joint, t_peak, value):
    traj = single_harmonic(2, [0.1, 1.0], [0.0, 0.0])
    with pytest.raises(SafetyStop) as info:
        check_trajectory(traj, limits)
    exc = info.value
    assert exc.reason == "trajectory_limits"
    worst = exc.violations[0]
    assert (worst["joint"], worst["quantity"]) == (joint, quantity)
    assert worst["value"] == pytest.approx(abs(value) if quantity != "position" else value, rel=1e-4)
    if t_peak is not None:
        assert worst["t"] == pytest.approx(t_peak, abs=1e-3)
    msg = str(exc)
    assert f"joint {joint} {quantity}" in msg and f"t = {worst['t']:.4f} s" in msg and "before any motion" in msg


def test_the_fine_grid_catches_a_peak_between_coarse_samples():
    # |dq| = |cos(wt - pi/4)| peaks at t = 1/8 and 5/8; 4 samples per second see only 0.707
    c = math.cos(math.pi / 4)
    traj = single_harmonic(1, [c], [c])
    limits = TrajectoryLimits.symmetric(1, 1.0, 0.9, 100.0)
    check_trajectory(traj, limits, rate=4.0, oversample=1)  # passes: too coarse to see the peak
    with pytest.raises(SafetyStop, match="velocity") as info:
        check_trajectory(traj, limits, rate=4.0)  # 40 Hz
    assert info.value.violations[0]["t"] % 0.5 == pytest.approx(0.125, abs=0.025)


def test_torque_check_agrees_with_pybullet_inverse_dynamics(planar2):
    traj = excitation(2, 1.0, vmax=2.0, amax=4.4)
    t = np.arange(1000) / 1000.0
    q, dq, ddq = traj.sample(t)
    # independent: PyBullet's rigid-body inverse dynamics plus the model's friction law
    fv = np.asarray(planar2.friction_viscous)
    fc = np.asarray(planar2.friction_coulomb)
    tau = pybullet_inverse_dynamics(planar2, q, dq, ddq) + fv * dq + fc * np.sign(dq)
    peak = np.abs(tau).max(axis=0)
    report = check_trajectory(traj, planar2.limits, model=planar2)
    assert report.torque_checked
    np.testing.assert_allclose(report.peak["torque"], peak, rtol=1e-6)
    check_trajectory(traj, planar2.limits, model=planar2, effort=peak * 1.001)
    with pytest.raises(SafetyStop) as info:
        check_trajectory(traj, planar2.limits, model=planar2, effort=[peak[0] * 1.001, peak[1] * 0.99])
    worst = info.value.violations[0]
    assert (worst["joint"], worst["quantity"]) == (2, "torque")
    assert worst["value"] == pytest.approx(peak[1], rel=1e-6)
    assert "|tau|" in str(info.value) and "N*m" in str(info.value)


def test_all_violations_are_listed(planar2):
    traj = single_harmonic(2, [20.0, 8.0], [0.0, 0.0])  # far too fast and too strong
    with pytest.raises(SafetyStop) as info:
        check_trajectory(traj, planar2.limits, model=planar2)
    kinds = {(v["joint"], v["quantity"]) for v in info.value.violations}
    assert {(1, "velocity"), (2, "velocity"), (1, "acceleration"), (1, "torque")} <= kinds
    assert "also violated" in str(info.value)


def test_a_refused_trajectory_never_moves_the_arm(planar2, tmp_path):
    spy = Spy(FakeBackend(model=planar2))
    too_fast = single_harmonic(2, [6.0, 0.0], [0.0, 0.0])
    out = tmp_path / "run.npz"
    with pytest.raises(SafetyStop) as info:
        run_supervised(spy, too_fast, periods=1, out_path=out)
    assert info.value.reason == "trajectory_limits"
    assert spy.resets == [] and spy.commands == []
    assert not out.exists()
    sup = SafetySupervisor(Spy(FakeBackend(model=planar2)))
    with pytest.raises(SafetyStop):
        sup.check_trajectory(too_fast)
    assert sup.events[-1].reason == "trajectory_limits"


def test_bad_arguments():
    traj = single_harmonic(1, [0.1], [0.0])
    limits = TrajectoryLimits.symmetric(1, 1.0, 1.0, 1.0)
    with pytest.raises(InputError, match="oversample"):
        check_trajectory(traj, limits, oversample=0)
    with pytest.raises(InputError, match="limits"):
        check_trajectory(traj)
    with pytest.raises(InputError, match="grid point"):
        check_trajectory(traj, limits, rate=1.0, oversample=1)


@given(a=st.floats(-3.0, 3.0), b=st.floats(-3.0, 3.0), limit=st.floats(0.1, 5.0))
@settings(max_examples=60, deadline=None)
def test_refused_exactly_when_the_closed_form_speed_exceeds_the_limit(a, b, limit):
    # dq = a cos(wt) + b sin(wt) has peak |dq| = sqrt(a^2 + b^2); the 1 kHz grid misses at most
    # 1 - cos(pi/1000) ~ 5e-6 of it, so outside a 1e-4 band the verdict is certain
    amplitude = math.hypot(a, b)
    assume(abs(amplitude - limit) > 1e-4 * limit)
    traj = single_harmonic(1, [a], [b])
    limits = TrajectoryLimits.symmetric(1, 10.0, limit, 1e3)
    if amplitude > limit:
        with pytest.raises(SafetyStop, match="velocity"):
            check_trajectory(traj, limits)
    else:
        report = check_trajectory(traj, limits)
        assert report.peak["velocity"][0] == pytest.approx(amplitude, rel=1e-5, abs=1e-12)
