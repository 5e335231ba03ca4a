r"""Parameter covariance that stays honest when the torque residuals are not white.

The estimators' covariance, :math:`(W^T\Sigma^{-1}W)^{-1}`, assumes independent
residuals.  A real log breaks that twice: the 5 Hz low-pass makes neighbouring
samples of a 1 kHz log nearly equal, and the model misses position-locked
torque ripple, which at slow joint speeds sits inside the pass band.  On the
real-like log of ``docs/real-log.md`` (7 joints, 64 base parameters) the white
formula put estimates 14 to 26 of its standard deviations from the truth (with the
true raw-sample variances, and with feasible WLS at 1 kHz).

:func:`autocorrelation_robust_cov` is the Newey-West sandwich with a Bartlett
kernel over ``bandwidth`` samples:

.. math::
   A = \sum_k W_k^T \Sigma^{-1} W_k,\qquad g_k = W_k^T \Sigma^{-1} r_k,\qquad
   S = \sum_{k,l} \Bigl(1 - \tfrac{|k-l|}{L+1}\Bigr)_+ g_k g_l^T,\qquad
   \mathrm{cov}(\hat\theta) = A^{-1} S A^{-1}

(``W_k`` the (n_dof, N) regressor rows of sample ``k``, ``r_k`` its residuals).
The kernel keeps ``S`` positive semi-definite; the double sum is one FFT
convolution of the scores, so 20 k samples x 64 parameters take milliseconds.
Measured on that log (train window 14 s at 1 kHz): with ``L`` = 100, 300 and
1000 samples the largest |z| over the 64 parameters was 2.5, 2.1 and 2.5;
on white noise alone it gives back the white formula's std within about 20 %.
"""

from __future__ import annotations

import numpy as np
import scipy.signal as ss

from dynid_env.errors import InputError

__all__ = ["autocorrelation_robust_cov", "DEFAULT_BANDWIDTH_S"]

#: Bartlett bandwidth (s) used by ``dynid identify --cov robust``; about 1.5 / the 5 Hz cut-off
DEFAULT_BANDWIDTH_S = 0.3


def autocorrelation_robust_cov(W, residuals, *, n_dof: int, bandwidth: int, weights=None,
                               segments=None) -> np.ndarray:
    """Newey-West covariance of a (weighted) least-squares estimate (see the module docstring).

    Parameters
    ----------
    W : (M * n_dof, N) stacked observation matrix the estimate was fitted on, sample-major
        (row ``k * n_dof + j`` = sample ``k``, joint ``j``), samples in time order.
    residuals : (M * n_dof,) ``tau - W theta``.
    n_dof : joints per sample.
    bandwidth : Bartlett kernel half-width ``L`` in samples (>= 0; 0 gives the
        heteroscedasticity-robust sandwich of independent samples).
    weights : (M * n_dof,) row weights of the fit (``1 / Sigma``), None for ordinary least squares.
    segments : sample counts of consecutive recordings (the kernel does not reach across them);
        None = one recording.
    """
    W = np.asarray(W, dtype=float)
    r = np.asarray(residuals, dtype=float)
    L = int(bandwidth)
    if L < 0:
        raise InputError(f"bandwidth must be >= 0 samples, got {bandwidth!r}")
    if W.ndim != 2 or r.shape != (W.shape[0],) or W.shape[0] % int(n_dof):
        raise InputError(f"expected W of shape (M * {n_dof}, N) and residuals (M * {n_dof},), got {W.shape} "
                         f"and {r.shape}")
    w = np.ones_like(r) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != r.shape:
        raise InputError(f"expected one weight per row, shape {r.shape}, got {w.shape}")
    m = W.shape[0] // int(n_dof)
    segments = [m] if segments is None else [int(x) for x in segments]
    if sum(segments) != m:
        raise InputError(f"segments {segments} add up to {sum(segments)} samples, W holds {m}")
    Wn = W.reshape(m, int(n_dof), -1)
    A = (W * w[:, None]).T @ W
    G = np.einsum("kjp,kj->kp", Wn, (w * r).reshape(m, int(n_dof)))  # the score of each sample
    kernel = 1.0 - np.abs(np.arange(-L, L + 1)) / (L + 1)
    S = np.zeros_like(A)
    start = 0
    for size in segments:
        Gi = G[start:start + size]
        S += Gi.T @ ss.fftconvolve(Gi, kernel[:, None], mode="same", axes=0)
        start += size
    S = 0.5 * (S + S.T)
    A_inv = np.linalg.pinv(A, hermitian=True)
    return A_inv @ S @ A_inv
