"""Registers the built-in estimators through the public hook, exactly like a third-party plugin."""

from __future__ import annotations

from dynid_env.plugins.hookspecs import hookimpl


@hookimpl
def dynid_add_estimators() -> list:
    """Return the built-in estimator classes: ols, wls, cwls, rls, ekf, sdp."""
    from dynid_env.estimators.constrained_wls import ConstrainedWLS
    from dynid_env.estimators.extended_kalman_filter import ExtendedKalmanFilter
    from dynid_env.estimators.ordinary_least_squares import OrdinaryLeastSquares
    from dynid_env.estimators.physically_consistent import PhysicallyConsistentWLS
    from dynid_env.estimators.recursive_least_squares import RecursiveLeastSquares
    from dynid_env.estimators.weighted_least_squares import WeightedLeastSquares

    return [OrdinaryLeastSquares, WeightedLeastSquares, ConstrainedWLS, RecursiveLeastSquares, ExtendedKalmanFilter,
            PhysicallyConsistentWLS]
