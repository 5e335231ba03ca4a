"""Smooth epigraph form of cond(W) through bounds on the information eigenvalues (private).

cond(W) = sqrt(lambda_max/lambda_min) of ``A = W^T W`` is not differentiable
where extreme eigenvalues coincide -- exactly where a condition-number optimum
tends to sit.  With two auxiliary variables ``alpha``, ``beta`` the problem

    min (alpha - beta)/2   s.t.   alpha - log lambda_i(A) >= 0,  log lambda_i(A) - beta >= 0  (all i)

has the same solution (log cond at the optimum) with smooth objective and one
smooth constraint per eigenvalue branch, which SQP handles like a minimax
problem.  Gradient of each constraint: ``d log lambda_i / dW = 2 W v_i v_i^T / lambda_i``.
"""

from __future__ import annotations

import numpy as np

from dynid_env.plugins.criterion import RankOneRows


def eigh_gram(W: np.ndarray):
    lam, V = np.linalg.eigh(W.T @ W)
    return lam, V


def initial_bounds(W: np.ndarray):
    lam, _ = eigh_gram(W)
    lam = np.maximum(lam, 1e-300)
    return float(np.log(lam[-1])) + 1e-9, float(np.log(lam[0])) - 1e-9


def bound_constraints(W: np.ndarray, alpha: float, beta: float):
    lam, _ = eigh_gram(W)
    loglam = np.log(np.maximum(lam, 1e-300))
    return np.concatenate([alpha - loglam, loglam - beta])


def bound_jacobian(W: np.ndarray, n_aux: int, i_alpha: int, i_beta: int):
    """``(RankOneRows, dg/daux)`` for the ``2 N_b`` constraints of :func:`bound_constraints`."""
    lam, V = eigh_gram(W)
    lam = np.maximum(lam, 1e-300)
    WV = W @ V  # columns W v_i
    nb = V.shape[1]
    left = (2.0 / lam)[:, None] * WV.T
    # rows 0..nb-1 are alpha - log lambda_i (coefficient -1), rows nb.. are log lambda_i - beta (+1)
    index = np.concatenate([np.arange(nb), np.arange(nb)])
    coef = np.concatenate([-np.ones(nb), np.ones(nb)])
    Ja = np.zeros((2 * nb, n_aux))
    Ja[:nb, i_alpha] = 1.0
    Ja[nb:, i_beta] = -1.0
    return RankOneRows(left, V.T, index=index, coef=coef), Ja
