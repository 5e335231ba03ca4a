r"""Whitening, rank checks and the weighted least-squares solve shared by the linear estimators.

With ``Sigma = L L^T`` (Cholesky; for per-row variances ``L = diag(sqrt(Sigma))``)
the whitened problem ``L^{-1} W theta ~ L^{-1} tau`` has unit noise, so

.. math:: \hat\theta = (W^T\Sigma^{-1}W)^{-1} W^T\Sigma^{-1}\tau,
          \qquad \operatorname{cov}\hat\theta = (W^T\Sigma^{-1}W)^{-1}

are computed from a QR/SVD of the whitened matrix (never by forming the normal
equations, which squares the condition number).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from plugins.errors import InputError, RankDeficientError

#: Singular values below ``RANK_RTOL * s_max`` count as zero.
RANK_RTOL = 1e-10


def whiten(W: np.ndarray, tau: np.ndarray, Sigma) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(L^{-1} W, L^{-1} tau)`` for ``Sigma = L L^T`` (identity if ``Sigma`` is None)."""
    if Sigma is None:
        return W, tau
    if Sigma.ndim == 1:
        s = 1.0 / np.sqrt(Sigma)
        return W * s[:, None], tau * s
    L = np.linalg.cholesky(Sigma)
    return sla.solve_triangular(L, W, lower=True), sla.solve_triangular(L, tau, lower=True)


def check_enough_rows(n_rows: int, n_params: int, where: str) -> None:
    if n_rows < n_params:
        raise InputError(
            f"{where}: {n_rows} equation rows for {n_params} parameters; record more samples "
            "(at least as many torque rows as parameters, in practice hundreds of times more)"
        )


def check_rank(Wn: np.ndarray, names, where: str):
    """SVD of ``Wn``; raise :class:`RankDeficientError` naming the null-space directions.

    Returns ``(U, s, Vt)`` of the thin SVD for reuse.
    """
    U, s, Vt = np.linalg.svd(Wn, full_matrices=False)
    if s.size == 0 or s[0] == 0:
        raise RankDeficientError(f"{where}: the observation matrix is zero; the trajectory excites nothing")
    null = s < RANK_RTOL * s[0]
    if null.any():
        parts = []
        for v in Vt[null]:
            order = np.argsort(-np.abs(v))
            v = v / v[order[0]]
            terms = [f"{v[i]:+.3g}*{names[i]}" for i in order[:4] if abs(v[i]) > 1e-3]
            parts.append(" ".join(terms))
        raise RankDeficientError(
            f"{where}: the observation matrix has rank {int((~null).sum())} < {Wn.shape[1]} parameters; "
            f"unidentifiable direction(s): {'; '.join(parts)}. Use base parameters "
            "(dynid_env.base_parameters) or a richer excitation trajectory"
        )
    return U, s, Vt


def weighted_lstsq(W, tau, Sigma, names, where):
    """Solve the (weighted) LS problem; return ``(theta, inv_fisher)`` with ``inv_fisher = (W^T Σ^-1 W)^-1``."""
    check_enough_rows(W.shape[0], W.shape[1], where)
    Wn, tn = whiten(W, tau, Sigma)
    U, s, Vt = check_rank(Wn, names, where)
    theta = Vt.T @ ((U.T @ tn) / s)
    inv_fisher = (Vt.T / s**2) @ Vt
    return theta, inv_fisher
