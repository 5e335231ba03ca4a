"""F1: the condition number of the observation matrix (Gautier and Khalil)."""

from __future__ import annotations

from plugins.criterion import Criterion

from ._linalg import as_w, cond_and_grad


class Condition(Criterion):
    r"""Condition number of ``W`` (paper Table 1 row 2, the paper's F1).

    .. math:: F_1(W) = \operatorname{cond}(W) = \sigma_{\max}(W) / \sigma_{\min}(W) \ge 1

    Lower is better (1 = orthogonal columns of equal norm).  ``Sigma`` is
    ignored (deterministic criterion).  Gradient through the SVD:
    :math:`\partial\sigma_i/\partial W = u_i v_i^T`.  Rank-deficient ``W`` gives ``+inf``.
    """

    name = "cond"
    aliases = ("F1", "condition")
    summary = "cond(W) = sigma_max/sigma_min (F1, Gautier-Khalil)"

    def evaluate(self, W, *, Sigma=None) -> float:
        return cond_and_grad(as_w(W), False)[0]

    def gradient(self, W, *, Sigma=None):
        return cond_and_grad(as_w(W), True)[1]
