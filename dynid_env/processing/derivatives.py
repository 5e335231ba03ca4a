r"""Velocities and accelerations that need no differencing: the exact frequency-domain derivative
of one averaged period, and the analytic derivative of the reference trajectory.
(Re-exported by :mod:`dynid_env.processing.pipeline`.)"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError
from dynid_env.input_checks import as_float_array, check_finite

__all__ = ["differentiate_fft", "reference_derivatives"]


def _as_signal(x, name, m=None) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    x = as_float_array(x, name, shape=(m, None))
    check_finite(x, name, [f"joint {j + 1}" for j in range(x.shape[1])])
    return x


def differentiate_fft(x, period: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Exact derivatives of one period of a periodic signal, by FFT.

    With :math:`X_k` the DFT of ``x`` (M, n) over one period ``T`` and
    :math:`\omega_k = 2\pi k / T`:
    :math:`\dot x = \mathcal F^{-1}(i\omega_k X_k)`, :math:`\ddot x = \mathcal F^{-1}(-\omega_k^2 X_k)`.
    Exact (to rounding) for band-limited signals such as a Fourier trajectory
    with fewer than M/2 harmonics.  The Nyquist bin of an even M is dropped
    from the first derivative (its derivative is not real).
    """
    x = np.asarray(x, dtype=float)
    m = x.shape[0]
    X = np.fft.rfft(x, axis=0)
    w = 2 * np.pi * np.fft.rfftfreq(m, d=period / m)
    iw = 1j * w
    if m % 2 == 0:
        iw[-1] = 0.0
    d1 = np.fft.irfft(iw[:, None] * X, n=m, axis=0)
    d2 = np.fft.irfft((-(w**2))[:, None] * X, n=m, axis=0)
    return d1, d2


def reference_derivatives(reference, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(q, dq, ddq)`` of a reference trajectory at ``t``; accepts ``sample(t)`` or ``evaluate(t)``."""
    for meth in ("sample", "evaluate"):
        f = getattr(reference, meth, None)
        if callable(f):
            q, dq, ddq = f(np.asarray(t, dtype=float))
            return tuple(np.asarray(a, dtype=float).reshape(len(t), -1) for a in (q, dq, ddq))
    if isinstance(reference, (tuple, list)) and len(reference) == 3:
        return tuple(_as_signal(a, n, len(t)) for a, n in zip(reference, ("q_ref", "dq_ref", "ddq_ref")))
    raise InputError(
        "derivative='reference' needs the reference trajectory: an object with sample(t) or evaluate(t) "
        f"returning (q, dq, ddq), or a (q, dq, ddq) tuple of arrays; got {type(reference).__name__}"
    )
