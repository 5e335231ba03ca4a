"""Built-in parameter estimators, one module each (registered via :mod:`dynid_env.estimators._plugin`).

========  ==============================================  =========================================
name      class                                           idea
========  ==============================================  =========================================
``ols``   :class:`~.ordinary_least_squares.OrdinaryLeastSquares`   unweighted LS (sandwich covariance)
``wls``   :class:`~.weighted_least_squares.WeightedLeastSquares`   the paper's MLE, eq. 8 / 11
``cwls``  :class:`~.constrained_wls.ConstrainedWLS`                WLS with bounds / inequalities (OSQP)
``rls``   :class:`~.recursive_least_squares.RecursiveLeastSquares` Kalman/RLS with ``partial_fit``
``ekf``   :class:`~.extended_kalman_filter.ExtendedKalmanFilter`   EKF on (q, dq, theta) (filterpy)
========  ==============================================  =========================================

Importing this package imports no estimator module (plugins load lazily).
"""

__all__: list[str] = []
