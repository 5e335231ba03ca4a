r"""Parameter covariance that stays honest when the torque residuals are not white.

The estimators' covariance, :math:`(W^T\Sigma^{-1}W)^{-1}`, assumes independent
residuals.  A real log breaks that twice: the 5 Hz low-pass makes neighbouring
samples of a 1 kHz log nearly equal, and the model misses position-locked
torque ripple, which at slow joint speeds sits inside the pass band.  On the
real-like log of ``docs/real-log.md`` (7 joints, 64 base parameters) the white
formula put estimates 14 of its standard deviations from the truth.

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


def autocorrelation_robust_cov(Y, residuals, sigma2, bandwidth: int) -> np.ndarray:
    """Newey-West covariance of a weighted least-squares estimate (see the module docstring).

    Parameters
    ----------
    Y : (M, n_dof, N) regressor of the samples the estimate was fitted on, in time order;
        or a list of such arrays, one per recording (the kernel does not reach across them).
    residuals : (M, n_dof) torque residuals of that fit (a list like ``Y``).
    sigma2 : (n_dof,) per-joint variances that weighted the fit (only their ratios matter).
    bandwidth : Bartlett kernel half-width ``L`` in samples (>= 0; 0 gives the
        heteroscedasticity-robust sandwich of independent samples).
    """
    Ys = list(Y) if isinstance(Y, (list, tuple)) else [Y]
    rs = list(residuals) if isinstance(residuals, (list, tuple)) else [residuals]
    L = int(bandwidth)
    if L < 0:
        raise InputError(f"bandwidth must be >= 0 samples, got {bandwidth!r}")
    if len(Ys) != len(rs) or not Ys:
        raise InputError(f"expected one residual array per regressor array, got {len(Ys)} and {len(rs)}")
    kernel = 1.0 - np.abs(np.arange(-L, L + 1)) / (L + 1)
    A = S = 0.0
    for Yi, ri in zip(Ys, rs):
        Yi, ri = np.asarray(Yi, dtype=float), np.asarray(ri, dtype=float)
        if Yi.ndim != 3 or ri.shape != Yi.shape[:2]:
            raise InputError(f"expected Y of shape (M, n_dof, N) and residuals (M, n_dof), got {Yi.shape} and "
                             f"{ri.shape}")
        w = 1.0 / np.broadcast_to(np.asarray(sigma2, dtype=float), (Yi.shape[1],))
        A = A + np.einsum("kjp,j,kjq->pq", Yi, w, Yi)
        G = np.einsum("kjp,j,kj->kp", Yi, w, ri)
        S = S + G.T @ ss.fftconvolve(G, kernel[:, None], mode="same", axes=0)
    S = 0.5 * (S + S.T)
    A_inv = np.linalg.pinv(A, hermitian=True)
    return A_inv @ S @ A_inv
