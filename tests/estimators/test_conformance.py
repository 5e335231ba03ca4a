"""Every discovered estimator passes the public conformance checker."""

import pytest

from dynid_env.plugins import PluginHost
from dynid_env.plugins.checks_estimator import CheckFailure, check_estimator
from dynid_env.plugins.estimator import Estimator

HOST = PluginHost()
NAMES = HOST.estimators.names()


def test_builtins_are_discovered():
    assert {"ols", "wls", "cwls", "rls", "ekf"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_check_estimator(name):
    check_estimator(HOST.estimators.get(name))


def test_checker_catches_a_broken_estimator():
    class Broken(Estimator):
        name = "broken"

        def _fit(self, data):
            self._finish(data, data.W[0] * 0 + 1.0, __import__("numpy").eye(data.n_params))

    with pytest.raises(CheckFailure, match="exact recovery"):
        check_estimator(Broken)


def test_checker_catches_fit_not_returning_self():
    import numpy as np

    class NoSelf(Estimator):
        name = "noself"

        def fit(self, data):
            super().fit(data)
            return np.zeros(1)

        def _fit(self, data):
            theta = np.linalg.lstsq(data.W, data.tau, rcond=None)[0]
            self._finish(data, theta, np.eye(data.n_params))

    with pytest.raises(CheckFailure, match="fit returns self"):
        check_estimator(NoSelf)
