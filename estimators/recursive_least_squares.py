r"""Recursive (Kalman) least squares on the inverse dynamic model, for online use.

Each sample ``k`` brings the rows :math:`W_k` (n_dof × N) and torques
:math:`\tau_k` with noise covariance :math:`R_k` (its block of ``Sigma``).  The
parameters are a random walk observed through the inverse dynamic model,
giving the Kalman / RLS update

.. math::

    K_k &= P_{k-1} W_k^T (\lambda R_k + W_k P_{k-1} W_k^T)^{-1} \\
    \theta_k &= \theta_{k-1} + K_k(\tau_k - W_k\theta_{k-1}) \\
    P_k &= (P_{k-1} - K_k W_k P_{k-1}) / \lambda

with forgetting factor :math:`0 < \lambda \le 1` (1 = no forgetting: then
``theta_`` tends to the WLS estimate and ``P`` to :math:`(W^T\Sigma^{-1}W)^{-1}`
as the prior ``P0`` grows).  ``partial_fit`` continues from the current state,
so the estimator can follow slowly drifting parameters in adaptive control.

Initialisation: ``theta0`` (default zeros) with ``P0 = p0 * I``; a large
``p0`` (default 1e8) makes the prior negligible.  Without ``Sigma`` the rows get
unit weight and ``cov_`` is ``P`` scaled by the running residual variance.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError, ShapeError
from dynid_env.plugins.estimator import Estimator

__all__ = ["RecursiveLeastSquares"]


class RecursiveLeastSquares(Estimator):
    """Kalman/RLS estimator with ``partial_fit`` and a forgetting factor.

    Parameters
    ----------
    forgetting : float, default 1.0
        :math:`\\lambda` in (0, 1]; the effective memory is about ``1/(1-λ)`` samples.
    p0 : float, default 1e8
        Prior variance of each parameter (``P0 = p0 * I``).
    theta0 : array_like or None
        Prior mean (zeros if None).
    """

    name = "rls"
    recovery_rtol = 1e-6
    sigma_weighted = True
    _defaults = {"forgetting": 1.0, "p0": 1e8, "theta0": None}

    def _validate(self, n_params):
        lam = float(self.forgetting)
        if not 0.0 < lam <= 1.0:
            raise InputError(f"rls: forgetting must be in (0, 1], got {self.forgetting!r}")
        if not float(self.p0) > 0:
            raise InputError(f"rls: p0 must be positive, got {self.p0!r}")
        theta0 = np.zeros(n_params) if self.theta0 is None else np.asarray(self.theta0, dtype=float)
        if theta0.shape != (n_params,):
            raise ShapeError(f"rls: expected theta0 of shape ({n_params},), got {theta0.shape}")
        return lam, theta0

    def _fit(self, data) -> None:
        for attr in ("_P", "theta_"):
            if hasattr(self, attr):
                delattr(self, attr)
        self._update(data)

    def partial_fit(self, data) -> "RecursiveLeastSquares":
        """Process the samples of ``data`` starting from the current state; return ``self``."""
        data = self._check_data(data)
        if hasattr(self, "_P") and data.n_params != self._P.shape[0]:
            raise ShapeError(f"rls: partial_fit got {data.n_params} parameters, the state has {self._P.shape[0]}")
        self._update(data)
        self.param_names_ = data.param_names
        self.n_dof_ = data.n_dof
        return self

    def _update(self, data) -> None:
        lam, theta0 = self._validate(data.n_params)
        if not hasattr(self, "_P"):
            self._P = float(self.p0) * np.eye(data.n_params)
            self._theta = theta0.copy()
            self._n_seen = 0
        n = data.n_dof
        P, theta = self._P, self._theta
        S = data.Sigma
        for k in range(data.n_samples):
            rows = slice(k * n, (k + 1) * n)
            Wk = data.W[rows]
            if S is None:
                Rk = np.eye(n)
            elif S.ndim == 1:
                Rk = np.diag(S[rows])
            else:
                Rk = S[rows, rows]
            PWt = P @ Wk.T
            innov = data.tau[rows] - Wk @ theta
            G = lam * Rk + Wk @ PWt
            K = np.linalg.solve(G, PWt.T).T
            theta = theta + K @ innov
            # Joseph-free form, symmetrised: cheap and stable enough for λ close to 1.
            P = (P - K @ PWt.T) / lam
            P = 0.5 * (P + P.T)
        self._n_seen += data.n_samples
        self._P, self._theta = P, theta
        cov = P.copy()
        if S is None:
            # Unit weights were used: scale P by the residual variance of this batch.
            r = data.tau - data.W @ theta
            cov *= float(r @ r) / max(data.n_rows - data.n_params, 1)
        self._finish(data, theta, cov)
