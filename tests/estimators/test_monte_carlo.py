"""Reduced Monte Carlo (the full 500-trial run is benchmarks/estimation_accuracy.py).

Data come from the model itself with the paper's per-joint noise.  The sample
standard deviation of ``n`` Gaussian estimates has relative standard error
``1/sqrt(2(n-1))`` (7.1 % at n = 100, 5.0 % at n = 200); with 200 trials a 20 %
band is 4 standard errors, so a correct WLS fails it with probability < 1e-3
even across 9 parameters, while a wrong weighting (OLS here: 2-6x the CRB on
some parameters) is caught.
"""

import numpy as np

from estimator_helpers import P_TRUE, PAPER_SIGMA2, fourier_motion

N_TRIALS = 200


def _estimates(model, weights):
    t = np.arange(2000) * 0.01
    q, dq, ddq = fourier_motion(t)
    W = model.regressor(q, dq, ddq).reshape(-1, 9)
    tau0 = W @ P_TRUE
    sig = np.tile(PAPER_SIGMA2, 2000)
    rng = np.random.default_rng(1234)
    noise = rng.normal(size=(N_TRIALS, tau0.size)) * np.sqrt(sig)
    Wn = W * np.sqrt(weights)[:, None]
    # All trials at once: theta = pinv(L^-1 W) L^-1 tau for each column.
    est = np.linalg.lstsq(Wn, ((tau0 + noise) * np.sqrt(weights)).T, rcond=None)[0].T
    crb = np.sqrt(np.diag(np.linalg.inv(W.T @ (W / sig[:, None]))))
    return est, crb


def test_wls_reaches_the_cramer_rao_bound(paper_model):
    from dynid_env.estimators.weighted_least_squares import WeightedLeastSquares
    from dynid_env.plugins.estimator import IdentificationData

    t = np.arange(2000) * 0.01
    q, dq, ddq = fourier_motion(t)
    W = paper_model.regressor(q, dq, ddq).reshape(-1, 9)
    sig = np.tile(PAPER_SIGMA2, 2000)
    est, crb = _estimates(paper_model, 1.0 / sig)
    emp = est.std(axis=0, ddof=1)
    assert np.all(np.abs(emp / crb - 1) < 0.20), emp / crb
    assert np.all(np.abs(est.mean(axis=0) - P_TRUE) < 4 * crb / np.sqrt(N_TRIALS))
    # The estimator's reported covariance is that bound.
    wls = WeightedLeastSquares().fit(IdentificationData(W=W, tau=W @ P_TRUE, Sigma=sig, n_dof=2))
    np.testing.assert_allclose(wls.std_, crb, rtol=1e-8)


def test_ols_is_worse_where_joint_noise_differs(paper_model):
    t = np.arange(2000) * 0.01
    W = paper_model.regressor(*fourier_motion(t)).reshape(-1, 9)
    sig = np.tile(PAPER_SIGMA2, 2000)
    wls, crb = _estimates(paper_model, 1.0 / sig)
    ols, _ = _estimates(paper_model, np.ones_like(sig))
    ratio = ols.std(axis=0, ddof=1) / wls.std(axis=0, ddof=1)
    # Theory: the OLS sandwich covariance over the CRB.
    A = np.linalg.pinv(W)
    theory = np.sqrt(np.diag(A @ (A.T * sig[:, None]))) / crb
    np.testing.assert_allclose(ratio, theory, rtol=0.2)
    assert np.all(theory >= 1 - 1e-9)
    # Joint 2 is 100x quieter; the parameters it shares with joint 1 (p2, p3, p5)
    # are where ignoring that costs most (a 3-5x larger std here).
    assert ratio[[1, 2, 4]].min() > 2.5, ratio
