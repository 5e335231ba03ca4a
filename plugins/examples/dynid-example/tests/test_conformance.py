"""The example plugin passes dynid-env's public conformance checks."""

import numpy as np

from dynid_example import AOptimality, HuberIRLS
from dynid_env.plugins.checks_estimator import check_estimator
from dynid_env.plugins.estimator import IdentificationData


def test_huber_irls_conforms():
    check_estimator(HuberIRLS)


def test_a_optimality_conforms():
    from dynid_env.plugins.checks_criterion import check_criterion

    check_criterion(AOptimality)


def test_huber_resists_outliers_where_least_squares_does_not():
    rng = np.random.default_rng(0)
    W = rng.standard_normal((400, 3))
    theta = np.array([1.0, -2.0, 0.5])
    tau = W @ theta + 0.01 * rng.standard_normal(400)
    tau[::40] += 5.0  # ten gross outliers
    data = IdentificationData(W=W, tau=tau)
    huber = HuberIRLS().fit(data).theta_
    ls = np.linalg.lstsq(W, tau, rcond=None)[0]
    assert np.abs(huber - theta).max() < 0.01 < np.abs(ls - theta).max()
