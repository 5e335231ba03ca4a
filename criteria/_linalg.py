"""Linear-algebra pieces shared by the built-in criteria (private).

``W`` is the stacked observation matrix, shape ``(rows, N_b)``; ``Sigma`` the
noise covariance: ``None`` (identity), a 1-D array of per-row variances
(length ``rows``) or a 2-D ``(rows, rows)`` symmetric positive-definite matrix.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError, NonFiniteError, ShapeError

#: below this ratio sigma_min/sigma_max a matrix counts as rank deficient (value +inf)
RANK_TOL = 1e-14


def as_w(W) -> np.ndarray:
    """Validate ``W``: real 2-D, finite, at least as many rows as columns."""
    W = np.asarray(W, dtype=float)
    if W.ndim != 2:
        raise ShapeError(f"expected W of shape (rows, N_b), got {W.shape}")
    if W.shape[0] < W.shape[1] or W.shape[1] == 0:
        raise ShapeError(f"expected W with at least as many rows as columns (rows >= N_b >= 1), got {W.shape}; "
                         f"use more samples")
    if not np.isfinite(W).all():
        row, col = np.argwhere(~np.isfinite(W))[0]
        raise NonFiniteError(f"W has a non-finite value in column {col} at row {row}")
    return W


def sigma_inv_times(W: np.ndarray, Sigma) -> np.ndarray:
    """``Sigma^{-1} W`` (shape of ``W``), validating ``Sigma``."""
    if Sigma is None:
        return W
    S = np.asarray(Sigma, dtype=float)
    rows = W.shape[0]
    if S.ndim == 1:
        if S.shape[0] != rows:
            raise ShapeError(f"expected Sigma of shape ({rows},) (per-row variances), got {S.shape}; "
                             f"expand per-joint variances with np.tile(sigma2, M)")
        if not (np.isfinite(S).all() and (S > 0).all()):
            raise InputError("expected Sigma variances to be finite and > 0")
        return W / S[:, None]
    if S.ndim == 2:
        if S.shape != (rows, rows):
            raise ShapeError(f"expected Sigma of shape ({rows}, {rows}), got {S.shape}")
        import scipy.linalg

        try:
            factor = scipy.linalg.cho_factor(S)
        except np.linalg.LinAlgError as exc:
            raise InputError("expected Sigma to be symmetric positive definite") from exc
        return scipy.linalg.cho_solve(factor, W)
    raise ShapeError(f"expected Sigma 1-D (rows,) or 2-D (rows, rows), got shape {S.shape}")


#: use the Gram-matrix route while lambda_min/lambda_max of W^T W exceeds this (cond(W) < 1e4)
GRAM_RATIO = 1e-8


def singular(W: np.ndarray):
    """Thin SVD ``(U, s, Vt)`` with singular values descending.

    For a tall ``W`` that is not too ill-conditioned the eigen-decomposition of
    the small ``W^T W`` is several times cheaper than an SVD of ``W``; its
    relative error in ``s`` is about ``1e-16 * cond(W)^2``, so it is used only
    while ``cond(W) < 1e4`` (error < 1e-8), and the SVD otherwise.
    """
    if W.shape[0] >= 4 * W.shape[1]:
        lam, V = np.linalg.eigh(W.T @ W)
        if lam[0] > GRAM_RATIO * lam[-1] > 0:
            s = np.sqrt(lam[::-1])
            V = V[:, ::-1]
            return (W @ V) / s, s, V.T
    return np.linalg.svd(W, full_matrices=False)


def cond_and_grad(W: np.ndarray, want_grad: bool):
    """``cond(W) = s_max/s_min`` and its gradient ``(u1 v1^T)/s_min - s_max/s_min^2 un vn^T``."""
    U, s, Vt = singular(W)
    if s[-1] <= RANK_TOL * s[0]:
        return np.inf, (np.zeros_like(W) if want_grad else None)
    c = s[0] / s[-1]
    if not want_grad:
        return float(c), None
    g = np.outer(U[:, 0], Vt[0]) / s[-1] - c / s[-1] * np.outer(U[:, -1], Vt[-1])
    return float(c), g


def info_matrix(W: np.ndarray, Sigma):
    """``A = W^T Sigma^{-1} W`` and ``Sigma^{-1} W``."""
    SiW = sigma_inv_times(W, Sigma)
    A = W.T @ SiW
    return 0.5 * (A + A.T), SiW


def neg_logdet_and_grad(W: np.ndarray, Sigma, want_grad: bool):
    """``-log det(W^T Sigma^{-1} W)`` and its gradient ``-2 Sigma^{-1} W A^{-1}``."""
    A, SiW = info_matrix(W, Sigma)
    try:
        L = np.linalg.cholesky(A)
    except np.linalg.LinAlgError:
        return np.inf, (np.zeros_like(W) if want_grad else None)
    d = np.diag(L)
    if d.min() <= np.sqrt(RANK_TOL) * d.max():
        return np.inf, (np.zeros_like(W) if want_grad else None)
    val = -2.0 * float(np.sum(np.log(d)))
    if not want_grad:
        return val, None
    # the rank was checked above; invert through the Cholesky factor already at hand
    import scipy.linalg

    Ainv = scipy.linalg.cho_solve((L, True), np.eye(A.shape[0]))
    return val, -2.0 * SiW @ Ainv


def lambda_min_and_grad(W: np.ndarray, want_grad: bool):
    """``lambda_min(W^T W) = s_min^2`` and its gradient ``2 s_min un vn^T``."""
    U, s, Vt = singular(W)
    lam = float(s[-1] ** 2)
    if s[-1] <= RANK_TOL * s[0]:
        return 0.0, (np.zeros_like(W) if want_grad else None)
    if not want_grad:
        return lam, None
    return lam, 2.0 * s[-1] * np.outer(U[:, -1], Vt[-1])


def column_norm_ratio_and_grad(W: np.ndarray, want_grad: bool):
    """``max_g ||W_g|| / min_g ||W_g||`` over the columns ``W_g`` and its gradient."""
    norms = np.linalg.norm(W, axis=0)
    imax, imin = int(np.argmax(norms)), int(np.argmin(norms))
    if norms[imin] <= RANK_TOL * norms[imax]:
        return np.inf, (np.zeros_like(W) if want_grad else None)
    r = norms[imax] / norms[imin]
    if not want_grad:
        return float(r), None
    g = np.zeros_like(W)
    g[:, imax] += W[:, imax] / (norms[imax] * norms[imin])
    g[:, imin] -= r * W[:, imin] / norms[imin] ** 2
    return float(r), g
