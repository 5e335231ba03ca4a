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

    The rank is judged on the column-equilibrated matrix (each column scaled to
    unit norm), so parameters of very different magnitude (an inertia next to
    a gravity term) do not look dependent.  Returns ``(U, s, Vt, norms)``: the
    thin SVD of ``Wn / norms`` and the column norms, for :func:`solve_svd`.
    """
    norms = np.linalg.norm(Wn, axis=0)
    zero = np.flatnonzero(norms == 0)
    if zero.size:
        raise RankDeficientError(
            f"{where}: the trajectory does not excite {', '.join(names[i] for i in zero)} at all (zero column); "
            "use base parameters (dynid_env.base_parameters) or a richer excitation trajectory"
        )
    U, s_eq, Vt_eq = np.linalg.svd(Wn / norms, full_matrices=False)
    null = s_eq < RANK_RTOL * s_eq[0]
    if null.any():
        parts = []
        for v in Vt_eq[null]:
            v = v / norms  # back to the parameters' own units
            order = np.argsort(-np.abs(v))
            v = v / v[order[0]]
            terms = [f"{v[i]:+.3g}*{names[i]}" for i in order[:4] if abs(v[i]) > 1e-3]
            parts.append(" ".join(terms))
        raise RankDeficientError(
            f"{where}: the observation matrix has rank {int((~null).sum())} < {Wn.shape[1]} parameters; "
            f"unidentifiable direction(s): {'; '.join(parts)}. Use base parameters "
            "(dynid_env.base_parameters) or a richer excitation trajectory"
        )
    return U, s_eq, Vt_eq, norms


def solve_svd(U, s, Vt, norms, tn):
    """``(theta, (Wn^T Wn)^{-1})`` from the equilibrated SVD of :func:`check_rank`."""
    theta = (Vt.T @ ((U.T @ tn) / s)) / norms
    inv = ((Vt.T / s**2) @ Vt) / np.outer(norms, norms)
    return theta, inv


def weighted_lstsq(W, tau, Sigma, names, where):
    """Solve the (weighted) LS problem; return ``(theta, inv_fisher)`` with ``inv_fisher = (W^T Σ^-1 W)^-1``."""
    check_enough_rows(W.shape[0], W.shape[1], where)
    Wn, tn = whiten(W, tau, Sigma)
    return solve_svd(*check_rank(Wn, names, where), tn)
