"""Registers the built-in estimators through the public hook, exactly like a third-party plugin."""

from __future__ import annotations

from plugins.hookspecs import hookimpl


@hookimpl
def dynid_add_estimators() -> list:
    """Return the built-in estimator classes: ols, wls, cwls, rls, ekf."""
    from .constrained_wls import ConstrainedWLS
    from .extended_kalman_filter import ExtendedKalmanFilter
    from .ordinary_least_squares import OrdinaryLeastSquares
    from .recursive_least_squares import RecursiveLeastSquares
    from .weighted_least_squares import WeightedLeastSquares

    return [OrdinaryLeastSquares, WeightedLeastSquares, ConstrainedWLS, RecursiveLeastSquares, ExtendedKalmanFilter]
