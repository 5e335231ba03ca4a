"""Every discovered estimator passes the public conformance checker, one test per check, and the
checker catches each deliberately wrong variant."""

import numpy as np
import pytest

from dynid_env.estimators.weighted_least_squares import WeightedLeastSquares
from dynid_env.plugins import PluginHost
from dynid_env.plugins.checks_estimator import CheckFailure, check_estimator, parametrize_with_checks
from dynid_env.plugins.estimator import Estimator

HOST = PluginHost()
NAMES = HOST.estimators.names()


def test_builtins_are_discovered():
    assert {"ols", "wls", "cwls", "rls", "ekf"} <= set(NAMES)


@parametrize_with_checks([HOST.estimators.get(name) for name in NAMES])
def test_discovered_estimator_conforms(estimator, check):
    check()


def test_an_instance_is_checked_with_its_hyperparameters():
    check_estimator(WeightedLeastSquares(n_iter=2))


def _wls(W, tau, S):
    Wt = W / S[:, None]
    A = W.T @ Wt
    return np.linalg.solve(A, Wt.T @ tau), np.linalg.inv(A)


class _Broken(Estimator):
    name = "broken"

    def _fit(self, data):
        self._finish(data, data.W[0] * 0 + 1.0, np.eye(data.n_params))


class _NoSelf(Estimator):
    name = "noself"

    def fit(self, data):
        super().fit(data)
        return np.zeros(1)

    def _fit(self, data):
        theta = np.linalg.lstsq(data.W, data.tau, rcond=None)[0]
        self._finish(data, theta, np.eye(data.n_params))


class _IgnoresSigma(Estimator):
    """Declares a Sigma-weighted fit but fits unweighted (reporting the WLS covariance)."""

    name = "ignores_sigma"
    sigma_weighted = True

    def _fit(self, data):
        S = np.ones(data.n_rows) if data.Sigma is None else data.Sigma
        theta = np.linalg.lstsq(data.W, data.tau, rcond=None)[0]
        self._finish(data, theta, _wls(data.W, data.tau, S)[1])


class _SigmaNotInverse(Estimator):
    name = "sigma_not_inverse"
    sigma_weighted = True

    def _fit(self, data):
        S = np.ones(data.n_rows) if data.Sigma is None else data.Sigma
        theta, cov = _wls(data.W, data.tau, 1.0 / S)  # weights Sigma instead of Sigma^-1
        self._finish(data, theta, _wls(data.W, data.tau, S)[1])


class _OverConfident(Estimator):
    """Right estimate, covariance 100 times too small (std 10 times too small)."""

    name = "over_confident"

    def _fit(self, data):
        S = np.ones(data.n_rows) if data.Sigma is None else data.Sigma
        theta, cov = _wls(data.W, data.tau, S)
        self._finish(data, theta, cov / 100.0)


class _NaNWithSigma(Estimator):
    name = "nan_with_sigma"

    def _fit(self, data):
        S = np.ones(data.n_rows) if data.Sigma is None else data.Sigma
        theta, cov = _wls(data.W, data.tau, S)
        if data.Sigma is not None:
            theta = theta * np.nan
        self._finish(data, theta, cov)


class _MutatesInput(Estimator):
    name = "mutates_input"

    def _fit(self, data):
        theta = np.linalg.lstsq(data.W, data.tau, rcond=None)[0]
        self._finish(data, theta, np.eye(data.n_params) * 1e-6)
        data.tau[:] = 0.0  # "cleans up" after fitting: the next estimator would see zeros


@pytest.mark.parametrize("cls, match", [
    (_Broken, "'recovery'"),
    (_NoSelf, "'fit'.*fit returned ndarray"),
    (_IgnoresSigma, r"'sigma'.*Sigma is ignored"),
    (_SigmaNotInverse, "'sigma'.*differs from the fit of rows scaled"),
    (_OverConfident, r"'monte carlo'.*empirical std / reported std = 1\d\.\d"),
    (_OverConfident, r"cover the truth in [0-9.]+ % of"),
    (_NaNWithSigma, r"'recovery': non-finite theta_ on noise-free data with Sigma"),
    (_MutatesInput, r"'immutability'.*writes into its input data"),
])
def test_checker_catches_wrong_estimators(cls, match):
    with pytest.raises(CheckFailure, match=match):
        check_estimator(cls)


def test_every_check_reports_not_only_the_first():
    with pytest.raises(CheckFailure) as info:
        check_estimator(_OverConfident)
    assert "check(s) failed" in str(info.value)
    with pytest.raises(CheckFailure) as info:
        check_estimator(_SigmaNotInverse)
    assert "'sigma'" in str(info.value) and "'monte carlo'" in str(info.value)
