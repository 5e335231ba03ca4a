"""OLS / WLS against closed forms and the paper's equations 8 and 11."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynid_env.estimators.ordinary_least_squares import OrdinaryLeastSquares
from dynid_env.estimators.weighted_least_squares import WeightedLeastSquares
from dynid_env.errors import InputError, NonFiniteError, NotFittedError, RankDeficientError, ShapeError, UnknownOptionError
from dynid_env.plugins.estimator import IdentificationData

from estimator_helpers import P_TRUE, PAPER_SIGMA2, make_data


def test_wls_equals_equation_8_and_11(paper_model):
    d = make_data(paper_model, seed=1)
    est = WeightedLeastSquares().fit(d)
    Si = 1.0 / d.Sigma
    F = d.W
    info = F.T @ (F * Si[:, None])
    p_ml = np.linalg.solve(info, F.T @ (Si * d.tau))
    np.testing.assert_allclose(est.theta_, p_ml, rtol=1e-9)
    np.testing.assert_allclose(est.cov_, np.linalg.inv(info), rtol=1e-8)
    np.testing.assert_allclose(est.rel_std_, 100 * np.sqrt(np.diag(np.linalg.inv(info))) / np.abs(p_ml), rtol=1e-8)
    np.testing.assert_allclose(est.residuals_, d.tau - F @ p_ml, atol=1e-9)


def test_wls_with_full_sigma_matches_diagonal(paper_model):
    d = make_data(paper_model, seed=2, n_samples=300)
    full = IdentificationData(W=d.W, tau=d.tau, Sigma=np.diag(d.Sigma), n_dof=2)
    a = WeightedLeastSquares().fit(d)
    b = WeightedLeastSquares().fit(full)
    np.testing.assert_allclose(a.theta_, b.theta_, rtol=1e-9)
    np.testing.assert_allclose(a.cov_, b.cov_, rtol=1e-8)


def test_feasible_wls_recovers_per_joint_variances(paper_model):
    d = make_data(paper_model, seed=3, with_sigma=False)
    est = WeightedLeastSquares().fit(d)
    # 2000 samples: the variance estimate has relative std sqrt(2/2000) ~ 3 %.
    np.testing.assert_allclose(est.sigma2_, PAPER_SIGMA2, rtol=0.12)
    assert np.all(np.abs(est.theta_ - P_TRUE) < 4 * est.std_)


def test_ols_equals_lstsq_and_sandwich_covariance(paper_model):
    d = make_data(paper_model, seed=4)
    est = OrdinaryLeastSquares().fit(d)
    ref = np.linalg.lstsq(d.W, d.tau, rcond=None)[0]
    np.testing.assert_allclose(est.theta_, ref, rtol=1e-9)
    A = np.linalg.pinv(d.W)
    np.testing.assert_allclose(est.cov_, A @ (A.T * d.Sigma[:, None]), rtol=1e-7)
    # Gauss-Markov: OLS variance >= WLS variance for every parameter.
    wls = WeightedLeastSquares().fit(d)
    assert np.all(np.diag(est.cov_) >= np.diag(wls.cov_) * (1 - 1e-9))


def test_ols_without_sigma_uses_residual_variance(paper_model):
    d = make_data(paper_model, seed=5, with_sigma=False, sigma2=np.array([0.5, 0.5]))
    est = OrdinaryLeastSquares().fit(d)
    r = d.tau - d.W @ est.theta_
    s2 = r @ r / (d.n_rows - 9)
    np.testing.assert_allclose(est.cov_, s2 * np.linalg.inv(d.W.T @ d.W), rtol=1e-7)


def test_predict_before_fit_and_unknown_kwarg():
    with pytest.raises(NotFittedError, match="not fitted"):
        WeightedLeastSquares().predict(np.zeros((4, 2)))
    with pytest.raises(UnknownOptionError, match="n_iter"):
        WeightedLeastSquares(n_itr=2)


def test_rank_deficient_names_the_direction(paper_model):
    d = make_data(paper_model, seed=6, n_samples=200)
    W = np.hstack([d.W, d.W[:, [3]] * 2.0])  # an extra column = 2 x p4
    bad = IdentificationData(W=W, tau=d.tau, Sigma=d.Sigma, n_dof=2, param_names=d.param_names + ("dup",))
    with pytest.raises(RankDeficientError, match=r"rank 9 < 10.*p4.*dup|rank 9 < 10.*dup.*p4"):
        WeightedLeastSquares().fit(bad)


def test_fewer_rows_than_parameters():
    rng = np.random.default_rng(0)
    d = IdentificationData(W=rng.normal(size=(4, 9)), tau=rng.normal(size=4), n_dof=2)
    with pytest.raises(InputError, match="4 equation rows for 9 parameters"):
        OrdinaryLeastSquares().fit(d)


def test_nan_and_bad_sigma_are_clear():
    W = np.ones((10, 2))
    W[3, 1] = np.nan
    with pytest.raises(NonFiniteError, match="row 3, column 1"):
        IdentificationData(W=W, tau=np.zeros(10))
    with pytest.raises(InputError, match="positive variances"):
        IdentificationData(W=np.ones((10, 2)), tau=np.zeros(10), Sigma=np.r_[np.ones(9), -1.0])
    with pytest.raises(InputError, match="positive definite"):
        IdentificationData(W=np.ones((2, 1)), tau=np.zeros(2), Sigma=np.array([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(ShapeError, match=r"np.tile"):
        IdentificationData(W=np.ones((10, 2)), tau=np.zeros(10), Sigma=np.ones(5), n_dof=2)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), scale=st.floats(0.1, 10.0))
def test_wls_laws_row_order_and_linearity(paper_model, seed, scale):
    # Laws of the estimator: invariant to the order of the samples; linear in tau.
    d = make_data(paper_model, seed=seed % 1000, n_samples=120)
    perm = np.random.default_rng(seed).permutation(d.n_samples)
    rows = (perm[:, None] * 2 + np.arange(2)).ravel()
    a = WeightedLeastSquares().fit(d)
    b = WeightedLeastSquares().fit(IdentificationData(W=d.W[rows], tau=d.tau[rows], Sigma=d.Sigma[rows], n_dof=2))
    np.testing.assert_allclose(b.theta_, a.theta_, rtol=1e-8, atol=1e-10)
    c = WeightedLeastSquares().fit(IdentificationData(W=d.W, tau=scale * d.tau, Sigma=d.Sigma, n_dof=2))
    np.testing.assert_allclose(c.theta_, scale * a.theta_, rtol=1e-8, atol=1e-10)


def test_cwls_matches_scipy_bounded_least_squares(paper_model):
    # Independent solver: scipy's lsq_linear (trust-region reflective) on the whitened problem.
    from scipy.optimize import lsq_linear

    from dynid_env.estimators.constrained_wls import ConstrainedWLS

    d = make_data(paper_model, seed=7, n_samples=400)
    wls = WeightedLeastSquares().fit(d)
    lo = np.full(9, -np.inf)
    hi = np.full(9, np.inf)
    lo[[0, 6]] = wls.theta_[[0, 6]] + 2 * wls.std_[[0, 6]]   # two active lower bounds
    hi[2] = wls.theta_[2] - 2 * wls.std_[2]                   # one active upper bound
    bounds = {d.param_names[i]: (None if np.isinf(lo[i]) else lo[i], None if np.isinf(hi[i]) else hi[i])
              for i in (0, 2, 6)}
    est = ConstrainedWLS(positive_friction=False, bounds=bounds).fit(d)
    s = 1 / np.sqrt(d.Sigma)
    ref = lsq_linear(d.W * s[:, None], d.tau * s, bounds=(lo, hi), tol=1e-14, lsmr_tol="auto", method="bvls")
    np.testing.assert_allclose(est.theta_, ref.x, rtol=1e-6, atol=1e-9)
    assert len(est.active_constraints_) == 3
