"""F1: the condition number of the observation matrix (Gautier and Khalil)."""

from __future__ import annotations

import numpy as np

from dynid_env.plugins.criterion import Criterion, Formulation

from dynid_env.criteria import _eigen_bounds as eb
from dynid_env.criteria._linalg import as_w, cond_and_grad

__all__ = ["Condition", "CondEpigraph"]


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

    def formulation(self, *, Sigma=None) -> Formulation:
        return CondEpigraph(self, Sigma=Sigma)


class CondEpigraph(Formulation):
    """``min (alpha - beta)/2`` s.t. ``beta <= log lambda_i(W^T W) <= alpha`` (see :mod:`dynid_env.criteria._eigen_bounds`).

    Subclasses append further constraints after the ``2 N_b`` eigenvalue bounds.
    """

    n_aux = 2
    aux_names = ("alpha", "beta")
    i_alpha, i_beta = 0, 1

    def initial_aux(self, W):
        a, b = eb.initial_bounds(W)
        return np.array([a, b])

    def objective(self, W, aux) -> float:
        return 0.5 * float(aux[self.i_alpha] - aux[self.i_beta])

    def objective_gradient(self, W, aux):
        g = np.zeros(self.n_aux)
        g[self.i_alpha], g[self.i_beta] = 0.5, -0.5
        return np.zeros_like(W), g

    def constraints(self, W, aux):
        return eb.bound_constraints(W, aux[self.i_alpha], aux[self.i_beta])

    def constraints_jacobian(self, W, aux):
        return eb.bound_jacobian(W, self.n_aux, self.i_alpha, self.i_beta)

    def report(self, W, aux) -> dict:
        # the eigenvalue bounds are artefacts of the reformulation, not constraints of the user's problem
        return {}
