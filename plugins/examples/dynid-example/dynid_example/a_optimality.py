r"""A-optimality: the log of the trace of the parameter covariance.

.. math:: F_A(W) = \log \operatorname{tr}\big((W^T \Sigma^{-1} W)^{-1}\big)

Lower is better (smaller average parameter variance).  With
:math:`A = W^T\Sigma^{-1}W`, :math:`dF = -\operatorname{tr}(A^{-2}\,dA)/\operatorname{tr}(A^{-1})`,
so :math:`\partial F/\partial W = -2\,\Sigma^{-1} W A^{-2} / \operatorname{tr}(A^{-1})`.
"""

from __future__ import annotations

import numpy as np

from dynid_env.plugins.criterion import Criterion
from dynid_env.errors import InputError


def _weighted(W, Sigma):
    """Sigma^-1 W for per-row variances (1-D) or a full matrix (2-D); identity if None."""
    if Sigma is None:
        return W
    S = np.asarray(Sigma, dtype=float)
    if S.ndim == 1:
        if S.shape[0] != W.shape[0] or np.any(S <= 0):
            raise InputError(f"a_opt: expected {W.shape[0]} positive per-row variances, got shape {S.shape}")
        return W / S[:, None]
    if S.shape != (W.shape[0], W.shape[0]):
        raise InputError(f"a_opt: expected Sigma of shape ({W.shape[0]}, {W.shape[0]}), got {S.shape}")
    return np.linalg.solve(S, W)


class AOptimality(Criterion):
    """``log tr((W' Sigma^-1 W)^-1)``; +inf when W is rank deficient."""

    name = "a_opt"
    aliases = ("A-optimality",)
    needs_sigma = True
    summary = "A-optimality: log trace of the parameter covariance"

    def _parts(self, W, Sigma):
        W = np.asarray(W, dtype=float)
        if W.ndim != 2 or not np.all(np.isfinite(W)):
            raise InputError(f"a_opt: expected a finite 2-D W, got shape {W.shape}")
        SW = _weighted(W, Sigma)
        A = W.T @ SW
        A = 0.5 * (A + A.T)
        # Rank check before any inverse: eigvalsh never raises on a finite symmetric matrix, so an
        # exactly singular A gives +inf on every machine's floating point (Cholesky of a singular
        # matrix may succeed on one BLAS and fail on another).
        lam, V = np.linalg.eigh(A)
        if not lam.size or lam[0] <= max(A.shape) * np.finfo(float).eps * lam[-1] or lam[-1] <= 0:
            return None
        Ainv = (V / lam) @ V.T
        return SW, Ainv

    def evaluate(self, W, *, Sigma=None) -> float:
        parts = self._parts(W, Sigma)
        if parts is None:
            return float("inf")
        return float(np.log(np.trace(parts[1])))

    def gradient(self, W, *, Sigma=None):
        parts = self._parts(W, Sigma)
        if parts is None:
            return None
        SW, Ainv = parts
        return -2.0 * SW @ (Ainv @ Ainv) / np.trace(Ainv)
