r"""Ordinary least squares on the inverse dynamic identification model.

.. math:: \hat\theta_{LS} = (W^T W)^{-1} W^T \tau

The covariance is honest about the noise the data actually carry: with a known
``Sigma`` it is the sandwich

.. math:: \operatorname{cov}\hat\theta_{LS} = (W^TW)^{-1} W^T \Sigma W (W^TW)^{-1},

which is never smaller than the WLS covariance :math:`(W^T\Sigma^{-1}W)^{-1}`
(Gauss-Markov); without ``Sigma`` it is the textbook
:math:`\hat s^2 (W^TW)^{-1}` with :math:`\hat s^2 = \lVert r\rVert^2/(nM - N)`.
"""

from __future__ import annotations

from dynid_env.plugins.estimator import Estimator

from dynid_env.estimators._weighted_lstsq import weighted_lstsq

__all__ = ["OrdinaryLeastSquares"]


class OrdinaryLeastSquares(Estimator):
    """Unweighted least squares (the paper's ``p_ls``); see the module docstring for the covariance."""

    name = "ols"
    _defaults: dict = {}

    def _fit(self, data) -> None:
        theta, inv_wtw = weighted_lstsq(data.W, data.tau, None, data.param_names, "ols")
        if data.Sigma is None:
            r = data.tau - data.W @ theta
            s2 = float(r @ r) / max(data.n_rows - data.n_params, 1)
            cov = s2 * inv_wtw
        else:
            S = data.Sigma
            WtSW = data.W.T @ (data.W * S[:, None]) if S.ndim == 1 else data.W.T @ S @ data.W
            cov = inv_wtw @ WtSW @ inv_wtw
        self._finish(data, theta, cov)
