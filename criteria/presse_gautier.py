"""Pressé and Gautier's weighted criterion: condition number plus 1/lambda_min."""

from __future__ import annotations

from dynid_env.criteria._linalg import as_w, cond_and_grad, lambda_min_and_grad
from dynid_env.criteria._weighted import WeightedCondition

__all__ = ["PresseGautier"]


class PresseGautier(WeightedCondition):
    r"""Condition number plus the inverse smallest eigenvalue (Table 1 row 4).

    .. math:: F(W) = \omega_1\,\operatorname{cond}(W) + \omega_2 / \lambda_{\min}(W^T W)

    Lower is better.  Hyperparameters ``omega1`` (default 1) and ``omega2``
    (default 1), both ``>= 0``.  ``Sigma`` is ignored.  Rank-deficient ``W`` gives ``+inf``.
    """

    name = "presse_gautier"
    aliases = ("cond_lambda_min",)
    summary = "omega1 cond(W) + omega2/lambda_min(W^T W) (Presse-Gautier)"

    def evaluate(self, W, *, Sigma=None) -> float:
        W = as_w(W)
        lam, _ = lambda_min_and_grad(W, False)
        if lam <= 0:
            return float("inf")
        return self.omega1 * cond_and_grad(W, False)[0] + self.omega2 / lam

    def gradient(self, W, *, Sigma=None):
        W = as_w(W)
        lam, gl = lambda_min_and_grad(W, True)
        if lam <= 0:
            return gl
        return self.omega1 * cond_and_grad(W, True)[1] - self.omega2 * gl / lam**2
