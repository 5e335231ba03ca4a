"""Armstrong's criterion: the inverse of the smallest eigenvalue of W^T W."""

from __future__ import annotations

from dynid_env.plugins.criterion import Criterion

from dynid_env.criteria._linalg import as_w, lambda_min_and_grad

__all__ = ["Armstrong"]


class Armstrong(Criterion):
    r"""Inverse smallest eigenvalue of the (unweighted) information matrix (Table 1 row 1).

    .. math:: F(W) = 1/\lambda_{\min}(W^T W) = 1/\sigma_{\min}(W)^2

    Lower is better (maximises the weakest excitation direction).  ``Sigma`` is
    ignored.  Gradient: :math:`-2\,u_n v_n^T / \sigma_{\min}^3`.  Rank-deficient ``W`` gives ``+inf``.
    """

    name = "armstrong"
    aliases = ("inv_lambda_min",)
    summary = "1/lambda_min(W^T W) (Armstrong)"

    def evaluate(self, W, *, Sigma=None) -> float:
        lam, _ = lambda_min_and_grad(as_w(W), False)
        return float("inf") if lam <= 0 else 1.0 / lam

    def gradient(self, W, *, Sigma=None):
        lam, g = lambda_min_and_grad(as_w(W), True)
        return g * 0.0 if lam <= 0 else -g / lam**2
