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

from dynid_env.errors import InputError, RankDeficientError

#: Singular values below ``RANK_RTOL * s_max`` count as zero.
RANK_RTOL = 1e-10
#: Columns whose norm is below ``ZERO_COLUMN_RTOL * max norm`` count as zero.
ZERO_COLUMN_RTOL = 1e-12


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
    # Columns at rounding level (a regressor entry like 1e-17 from cos(pi/2)) count as
    # zero; equilibrating them to unit norm would turn rounding noise into a direction.
    zero = norms <= ZERO_COLUMN_RTOL * max(float(norms.max()), 1e-300)
    safe = np.where(zero, 1.0, norms)
    Weq = np.where(zero, 0.0, Wn / safe)
    U, s_eq, Vt_eq = np.linalg.svd(Weq, full_matrices=False)
    null = s_eq < RANK_RTOL * max(s_eq[0], 1e-300)
    if null.any():
        live = np.flatnonzero(~zero)
        parts = []
        if zero.any():
            parts.append(f"not excited at all (zero column): {', '.join(names[i] for i in np.flatnonzero(zero))}")
        # Dependent combinations among the excited columns only.
        _, s_l, Vt_l = np.linalg.svd(Weq[:, live], full_matrices=False)
        dep = Vt_l[s_l < RANK_RTOL * max(s_l[0], 1e-300)] if live.size else np.zeros((0, 0))
        for k, v in enumerate(dep):
            if k == 6:
                parts.append(f"... ({len(dep) - 6} more)")
                break
            v = v / safe[live]  # back to the parameters' own units
            order = np.argsort(-np.abs(v))
            v = v / v[order[0]]
            parts.append(" ".join(f"{v[i]:+.3g}*{names[live[i]]}" for i in order[:4] if abs(v[i]) > 1e-3))
        raise RankDeficientError(
            f"{where}: the observation matrix has rank {int((~null).sum())} < {Wn.shape[1]} parameters; "
            f"unidentifiable direction(s): {'; '.join(parts)}. Use base parameters "
            "(dynid_env.model.base_parameters) or a richer excitation trajectory"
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
