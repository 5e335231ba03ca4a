"""EKF, RLS and constrained WLS on the planar2 paper model (synthetic recordings)."""

import numpy as np
import pytest

from dynid_env.identification.identify import build_data, identify
from dynid_env.processing.pipeline import ProcessingSettings, process_recording
from dynid_env.estimators.constrained_wls import ConstrainedWLS
from dynid_env.estimators.extended_kalman_filter import ExtendedKalmanFilter
from dynid_env.estimators.recursive_least_squares import RecursiveLeastSquares
from dynid_env.estimators.weighted_least_squares import WeightedLeastSquares
from dynid_env.errors import InfeasibleError, InputError

from identification_helpers import SIGMA2, paper_model, synthetic

PAPER = ProcessingSettings(period=20.0, skip_periods=1, cutoff_hz=5.0, derivative="reference")
EKF_SETTINGS = PAPER


@pytest.fixture(scope="module")
def pm():
    return paper_model()


@pytest.fixture(scope="module")
def data(pm):
    rec, _ = synthetic(seed=2, periods=4, model=pm)
    p = process_recording(rec, PAPER)
    return build_data(pm, p, np.tile(SIGMA2 / p.n_periods, p.n_samples))


@pytest.fixture(scope="module")
def ekf_data(pm):
    rec, _ = synthetic(seed=2, periods=4, model=pm)
    p = process_recording(rec, EKF_SETTINGS)
    return build_data(pm, p, np.tile(SIGMA2 / p.n_periods, p.n_samples))


def test_ekf_is_honest_and_converges_from_a_wrong_start(pm, ekf_data):
    data = ekf_data
    truth = pm.theta
    ekf = ExtendedKalmanFilter(theta0=truth * 1.5).fit(data)
    z = (ekf.theta_ - truth) / ekf.std_
    assert np.all(np.abs(z) < 3.5), z
    # the parameter std shrinks as data arrive
    assert np.all(ekf.std_history_[-1] < 0.5 * ekf.std_history_[10])
    # and it lands near the batch WLS estimate (same information)
    wls = WeightedLeastSquares().fit(data)
    assert np.all(np.abs(ekf.theta_ - wls.theta_) < 1.5 * wls.std_)


def test_ekf_classical_input_formulation_runs(pm):
    # Low torque noise: the errors-in-variables bias of torque-as-input is negligible.
    rec, _ = synthetic(seed=3, periods=2, model=pm, noise_std=[0.02, 0.002])
    p = process_recording(rec, ProcessingSettings(period=20.0, skip_periods=1, cutoff_hz=None))
    d = build_data(pm, p, np.tile(np.array([0.02, 0.002]) ** 2, p.n_samples))
    ekf = ExtendedKalmanFilter(torque="input").fit(d)
    rel = np.abs(ekf.theta_ - pm.theta) / pm.theta
    assert np.all(rel[[0, 1, 2, 3, 4]] < 0.05), rel
    with pytest.raises(InputError, match="torque"):
        ExtendedKalmanFilter(torque="both").fit(d)


def test_ekf_needs_the_time_series(data):
    from dynid_env.plugins.estimator import IdentificationData

    with pytest.raises(InputError, match="time series"):
        ExtendedKalmanFilter().fit(IdentificationData(W=data.W, tau=data.tau, n_dof=2))


def test_rls_partial_fit_equals_batch_and_forgetting_tracks_a_change(pm, data):
    wls = WeightedLeastSquares().fit(data)
    rls = RecursiveLeastSquares()
    for chunk in np.array_split(np.arange(data.n_samples), 5):
        rls.partial_fit(data.subset(chunk))
    np.testing.assert_allclose(rls.theta_, wls.theta_, rtol=1e-5, atol=1e-7)
    # A payload change half-way: p4 (gravity of link 1) jumps by 20 %.
    W, tau = data.W, data.tau.copy()
    half = data.n_rows // 2
    delta = np.zeros(9)
    delta[3] = 0.2 * pm.theta[3]
    tau[half:] += W[half:] @ delta
    from dynid_env.plugins.estimator import IdentificationData

    changed = IdentificationData(W=W, tau=tau, Sigma=data.Sigma, n_dof=2, param_names=data.param_names)
    slow = RecursiveLeastSquares().fit(changed)
    fast = RecursiveLeastSquares(forgetting=0.995).fit(changed)
    target = wls.theta_[3] + delta[3]
    assert abs(fast.theta_[3] - target) < 0.3 * abs(slow.theta_[3] - target)
    with pytest.raises(InputError, match="forgetting"):
        RecursiveLeastSquares(forgetting=1.5).fit(data)


def test_cwls_active_bound_and_projected_covariance(pm, data):
    wls = WeightedLeastSquares().fit(data)
    # force p7 (Coulomb 1) above its unconstrained estimate: the bound becomes active
    lo = wls.theta_[6] + 3 * wls.std_[6]
    c = ConstrainedWLS(bounds={"p7": (lo, None)}).fit(data)
    assert c.theta_[6] == pytest.approx(lo, rel=1e-6)
    assert c.active_constraints_ and "p7" in c.active_constraints_[0]
    assert c.cov_[6, 6] == pytest.approx(0.0, abs=1e-12)
    # the other parameters move by the conditional-mean shift: KKT of the QP
    F = data.W.T @ (data.W / data.Sigma[:, None])
    shift = np.linalg.solve(F, np.eye(9)[6]) * (lo - wls.theta_[6]) / np.linalg.inv(F)[6, 6]
    np.testing.assert_allclose(c.theta_, wls.theta_ + shift, rtol=1e-5, atol=1e-8)


def test_cwls_infeasible_names_the_constraints(data):
    with pytest.raises(InfeasibleError, match=r"p6 >= 0.*user inequality|user inequality.*p6 >= 0"):
        ConstrainedWLS(nonnegative=["p6"], A=[[0, 0, 0, 0, 0, 1.0, 0, 0, 0]], ub=[-0.5]).fit(data)
    with pytest.raises(InfeasibleError, match="empty"):
        ConstrainedWLS(bounds={"p1": (1.0, 0.0)}).fit(data)
    with pytest.raises(InputError, match="did you mean 'p1'"):
        ConstrainedWLS(bounds={"p11": (0.0, 1.0)}).fit(data)


def test_identify_with_cwls_uses_physical_signs(pm):
    rec, _ = synthetic(seed=2, periods=2, model=pm)
    res = identify(rec, pm, PAPER, "cwls", sigma2=SIGMA2)
    assert res.estimator_options["nonnegative"] == ["p1", "p3", "p6", "p7", "p8", "p9"]
    assert np.all(res.theta[[0, 2, 5, 6, 7, 8]] >= -1e-9)


def test_ekf_z_scores_are_calibrated_over_seeds(pm):
    # 3 averaged periods, 6 noise seeds: the reported std matches the scatter
    # (measured rms z 0.6-1.2 over 8 seeds).  A prior proportional to |theta0|
    # alone gave outliers of 5-13 std here on poorly excited friction terms.
    zs = []
    for s in range(6):
        rec, _ = synthetic(seed=300 + s, periods=4, model=pm, traj_seed=4)
        zs.append(identify(rec, pm, EKF_SETTINGS, "ekf", sigma2=SIGMA2).z_scores())
    zs = np.array(zs)
    assert np.all(np.abs(zs) < 3.5), zs
    assert np.all(np.sqrt(np.mean(zs**2, axis=0)) < 1.8), np.sqrt(np.mean(zs**2, axis=0))


def test_ekf_partial_fit_continues_the_filter(pm, ekf_data):
    whole = ExtendedKalmanFilter().fit(ekf_data)
    half = ekf_data.n_samples // 2
    online = ExtendedKalmanFilter()
    online.partial_fit(ekf_data.subset(slice(0, half)))
    assert online.partial_fit(ekf_data.subset(slice(half, None))) is online
    # Same samples, same order, same start? Not the same start: the first call's
    # initial fit sees only the first half.  Both end within their std of each other.
    assert np.all(np.abs(online.theta_ - whole.theta_) < 1.0 * whole.std_)
    assert online.theta_history_.shape == (ekf_data.n_samples, 9)
    with pytest.raises(InputError, match="partial_fit needs"):
        ExtendedKalmanFilter(torque="input").partial_fit(ekf_data)
