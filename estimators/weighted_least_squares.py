r"""Weighted least squares: the paper's maximum-likelihood estimate (equations 8 and 11).

With noise-free positions and Gaussian torque noise of covariance ``Sigma``
(the paper: :math:`\Sigma = \operatorname{diag}(\sigma_1^2 I_M, \dots, \sigma_n^2 I_M)`,
here in sample-major row order, ``np.tile(sigma2_per_joint, M)``):

.. math::

    \hat p_{ml} = (F^T\Sigma^{-1}F)^{-1}F^T\Sigma^{-1}\Gamma, \qquad
    \operatorname{cov}\hat p_{ml} = (F^T\Sigma^{-1}F)^{-1},

the Cramér–Rao bound of the linear Gaussian model.  When ``Sigma`` is not given
the estimator is *feasible* WLS: an OLS fit gives per-joint residual variances
(the paper's section 4.2 procedure, on the same data), which become the weights.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError
from dynid_env.plugins.estimator import Estimator, per_joint_variance

from dynid_env.estimators._weighted_lstsq import weighted_lstsq

__all__ = ["WeightedLeastSquares"]


class WeightedLeastSquares(Estimator):
    """Maximum-likelihood WLS (paper eq. 8), covariance eq. 11, relative std in %.

    Parameters
    ----------
    n_iter : int, default 1
        Re-weighting passes when ``Sigma`` is unknown (1 = the paper's two-step
        procedure: OLS residual variances, then WLS).  Ignored when ``Sigma`` is given.
    """

    name = "wls"
    sigma_weighted = True
    _defaults = {"n_iter": 1}

    def _fit(self, data) -> None:
        if not isinstance(self.n_iter, int) or self.n_iter < 1:
            raise InputError(f"wls: n_iter must be a positive int, got {self.n_iter!r}")
        Sigma = data.Sigma
        if Sigma is None:
            theta, _ = weighted_lstsq(data.W, data.tau, None, data.param_names, "wls")
            for _ in range(self.n_iter):
                s2 = per_joint_variance(data.tau - data.W @ theta, data.n_dof, data.n_params)
                # A joint the model explains exactly would get infinite weight; floor it.
                s2 = np.maximum(s2, 1e-12 * max(float(s2.max()), 1e-300))
                Sigma = np.tile(s2, data.n_samples)
                theta, cov = weighted_lstsq(data.W, data.tau, Sigma, data.param_names, "wls")
            self.Sigma_ = Sigma
        else:
            theta, cov = weighted_lstsq(data.W, data.tau, Sigma, data.param_names, "wls")
            self.Sigma_ = Sigma
        self._finish(data, theta, cov)
