"""F4, the paper's proposal: minimise cond(W) subject to F2(W) <= omega2."""

from __future__ import annotations

import math

import numpy as np

from dynid_env.plugins.criterion import Criterion, Formulation, check_option

from dynid_env.criteria._linalg import as_w, cond_and_grad, neg_logdet_and_grad
from dynid_env.criteria.condition import CondEpigraph

__all__ = ["CondDOptimality"]


class CondDOptimality(Criterion):
    r"""Multi-criteria embedded design, the paper's F4 (eqs. 13-14).

    .. math::

        \min_x \operatorname{cond}(W(x)) \quad\text{s.t.}\quad
        F_2(W) = -\log\det(W^T\Sigma^{-1}W) \le \omega_2

    :meth:`evaluate` returns the objective ``cond(W)`` (lower is better) when the
    embedded constraint holds and ``+inf`` when it is violated by more than
    ``tol`` (so a ranking by value never prefers an infeasible trajectory).
    :meth:`formulation` hands the optimizer the smooth pieces: objective cond and
    the constraint ``omega2 - F2(W) >= 0``.  Hyperparameters: ``omega2`` (default
    -75, the paper's value) and ``tol`` (default 1e-6).
    """

    name = "cond_dopt"
    aliases = ("F4", "embedded")
    defaults = {"omega2": -75.0, "tol": 1e-6}
    needs_sigma = True
    summary = "min cond(W) s.t. -log det(W^T Sigma^-1 W) <= omega2 (F4, the paper's proposal)"

    def _validate(self) -> None:
        for key in ("omega2", "tol"):
            v = self.options[key]
            check_option(isinstance(v, (int, float)) and math.isfinite(v),
                         f"expected a finite number for {key} of criterion {self.name!r}, got {v!r}")
        check_option(self.tol >= 0, f"expected tol >= 0, got {self.tol!r}")

    def evaluate(self, W, *, Sigma=None) -> float:
        W = as_w(W)
        f2 = neg_logdet_and_grad(W, Sigma, False)[0]
        if not f2 <= self.omega2 + self.tol:
            return float("inf")
        return cond_and_grad(W, False)[0]

    def gradient(self, W, *, Sigma=None):
        # Gradient of the objective where it is finite (the constraint is in the formulation).
        return cond_and_grad(as_w(W), True)[1]

    def formulation(self, *, Sigma=None) -> Formulation:
        return _EmbeddedFormulation(self, Sigma=Sigma)


class _EmbeddedFormulation(CondEpigraph):
    """Epigraph of cond (see :class:`~dynid_env.criteria.condition.CondEpigraph`) plus ``omega2 - F2(W) >= 0`` (last row)."""

    def constraints(self, W, aux):
        f2 = neg_logdet_and_grad(W, self.Sigma, False)[0]
        return np.concatenate([super().constraints(W, aux), [self.criterion.omega2 - f2]])

    def constraints_jacobian(self, W, aux):
        rank1, Ja = super().constraints_jacobian(W, aux)
        g = neg_logdet_and_grad(W, self.Sigma, True)[1]
        return [rank1, -g[None]], np.vstack([Ja, np.zeros((1, self.n_aux))])

    def report(self, W, aux) -> dict:
        return {"F2 <= omega2": float(self.criterion.omega2 - neg_logdet_and_grad(W, self.Sigma, False)[0])}
