r"""Huber M-estimation by iteratively re-weighted least squares.

Robust to outliers in the torque measurements (a glitching sensor, a
collision during the experiment).  Each pass computes standardised residuals
:math:`u_i = r_i / s_j` (``s_j`` the noise std of row i's joint: from
``Sigma`` when given, else a robust scale, 1.4826 x MAD, of that joint's
residuals) and weights

.. math:: w_i = 1 \text{ if } |u_i| \le k, \qquad w_i = k / |u_i| \text{ otherwise},

then solves the weighted least-squares problem with variances ``s_j^2 / w_i``.
The covariance reported is that of the last weighted solve,
:math:`(W^T \operatorname{diag}(w/s^2) W)^{-1}` (the usual approximation).
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError
from dynid_env.plugins.estimator import Estimator


class HuberIRLS(Estimator):
    """IRLS with Huber weights.

    Parameters
    ----------
    k : float, default 1.345
        Huber threshold in standard deviations (95 % efficiency under Gaussian noise).
    max_iter : int, default 50
    tol : float, default 1e-10
        Stop when the relative change of the estimate is below ``tol``.
    """

    name = "huber"
    _defaults = {"k": 1.345, "max_iter": 50, "tol": 1e-10}

    def _fit(self, data) -> None:
        if not self.k > 0 or int(self.max_iter) < 1:
            raise InputError(f"huber: k must be > 0 and max_iter >= 1, got k={self.k!r}, max_iter={self.max_iter!r}")
        W, tau, n = data.W, data.tau, data.n_dof
        rows_joint = np.arange(W.shape[0]) % n
        if data.Sigma is not None and np.ndim(data.Sigma) == 1:
            scale2 = np.asarray(data.Sigma, dtype=float)
        elif data.Sigma is not None:
            scale2 = np.diag(np.asarray(data.Sigma, dtype=float)).copy()
        else:
            scale2 = None
        w = np.ones(W.shape[0])
        theta = np.linalg.lstsq(W, tau, rcond=None)[0]
        for self.n_iter_ in range(1, int(self.max_iter) + 1):
            r = tau - W @ theta
            if scale2 is None:
                mad = np.array([np.median(np.abs(r[rows_joint == j] - np.median(r[rows_joint == j]))) for j in range(n)])
                s2 = (1.4826 * np.maximum(mad, 1e-300)) ** 2
                var = s2[rows_joint]
            else:
                var = scale2
            u = np.abs(r) / np.sqrt(var)
            w = np.where(u <= self.k, 1.0, self.k / np.maximum(u, 1e-300))
            sw = np.sqrt(w / var)
            new = np.linalg.lstsq(W * sw[:, None], tau * sw, rcond=None)[0]
            done = np.linalg.norm(new - theta) <= self.tol * max(np.linalg.norm(theta), 1e-300)
            theta = new
            if done:
                break
        A = (W * (w / var)[:, None]).T @ W
        self.weights_ = w
        self._finish(data, theta, np.linalg.inv(A))
