"""Gautier and Khalil's weighted criterion: condition number plus column balance."""

from __future__ import annotations

from dynid_env.criteria._linalg import as_w, column_norm_ratio_and_grad, cond_and_grad
from dynid_env.criteria._weighted import WeightedCondition

__all__ = ["GautierKhalil"]


class GautierKhalil(WeightedCondition):
    r"""Condition number plus the ratio of the largest to the smallest column norm (Table 1 row 3).

    .. math:: F(W) = \omega_1\,\operatorname{cond}(W) + \omega_2\,\frac{\max_g \lVert W_{:,g}\rVert_2}{\min_g \lVert W_{:,g}\rVert_2}

    The paper writes :math:`F_{\max}/F_{\min}` without defining it; this is the
    usual reading (Gautier and Khalil's "equilibrating" term): the ratio of the
    largest to the smallest Euclidean norm among ``W``'s columns, which is 1 when
    every parameter is excited with the same energy.  Lower is better.
    Hyperparameters ``omega1`` (default 1) and ``omega2`` (default 1), both ``>= 0``.
    ``Sigma`` is ignored.  The column-ratio gradient is that of the current
    arg-max/arg-min columns (a sub-gradient where norms tie).
    """

    name = "gautier_khalil"
    aliases = ("cond_balance",)
    summary = "omega1 cond(W) + omega2 max/min column norm (Gautier-Khalil)"

    def evaluate(self, W, *, Sigma=None) -> float:
        W = as_w(W)
        return self.omega1 * cond_and_grad(W, False)[0] + self.omega2 * column_norm_ratio_and_grad(W, False)[0]

    def gradient(self, W, *, Sigma=None):
        W = as_w(W)
        return self.omega1 * cond_and_grad(W, True)[1] + self.omega2 * column_norm_ratio_and_grad(W, True)[1]
