r"""Time windows of a processed log, and how much of its ends the filter spoils.

A zero-phase Butterworth (``sosfiltfilt``) and a numerical derivative need
samples on both sides; at the ends of a signal they have none, and the first
and last few tenths of a second carry transients (on a 7-joint log cut in
two and processed per half: spikes of +-40 N m and 16 % relative torque error,
against 1.28 % for the same halves sliced from the log processed once).
Hence the rule this module serves: **process a log once, as a whole, then
slice it** (:meth:`~dynid_env.processing.pipeline.ProcessedData.window`), and
drop from its true ends the filter's settling time, computed here from the
filter itself:

.. math:: t_s = \min\{t : |s(t') - 1| \le \epsilon \ \forall t' \ge t\}

with :math:`s` the step response of the (forward) Butterworth filter and
:math:`\epsilon` = ``tol`` (1e-3), plus the half-width of the derivative's
stencil.  For the paper's 2nd-order 5 Hz filter at 1 kHz :math:`t_s` = 0.326 s.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.signal as ss

from dynid_env.errors import InputError

__all__ = ["settling_time", "edge_time", "parse_window", "holdout_windows"]


def settling_time(fs: float, cutoff_hz: float, order: int = 2, *, tol: float = 1e-3) -> float:
    """Time (s) after which the step response of the Butterworth low-pass stays within ``tol`` of 1."""
    if not 0 < cutoff_hz < 0.5 * fs:
        raise InputError(f"cutoff_hz must be in (0, {0.5 * fs:g}) Hz, got {cutoff_hz!r}")
    sos = ss.butter(int(order), cutoff_hz, btype="low", fs=fs, output="sos")
    n = int(math.ceil(fs * 40.0 * order / cutoff_hz)) + 16  # far beyond any settling of a Butterworth
    s = ss.sosfilt(sos, np.ones(n))
    outside = np.flatnonzero(np.abs(s - 1.0) > tol)
    return 0.0 if outside.size == 0 else float(outside[-1] + 1) / fs


def edge_time(settings, fs: float) -> float:
    """Seconds spoiled at each true end of a log processed with ``settings`` without averaging.

    The Butterworth's settling time when a signal that feeds the regressor or
    the torque is filtered, plus the derivative stencil's half-width
    (``savgol_window // 2`` samples, else 2 samples for the central
    differences of ``"numerical"`` and ``"measured"``); 0 for periodic
    (averaged) data, which has no ends.
    """
    if settings.average:
        return 0.0
    t = 0.0
    if settings.cutoff_hz is not None and (settings.filter_position or settings.filter_torque) \
            and settings.cutoff_hz < 0.5 * fs:
        t += settling_time(fs, settings.cutoff_hz, settings.filter_order)
    if settings.derivative in ("numerical", "measured"):
        t += (settings.savgol_window // 2 if settings.savgol_window else 2) / fs
    return t


def parse_window(text: str | None) -> tuple[float | None, float | None] | None:
    """``"START:END"`` (seconds; either side may be empty) -> ``(start, end)``; None passes through."""
    if text is None:
        return None
    if isinstance(text, (tuple, list)):
        a, b = text
        return (None if a is None else float(a), None if b is None else float(b))
    head, sep, tail = str(text).partition(":")
    if not sep:
        raise InputError(f"expected a window START:END in seconds (e.g. 0:14, 14:, :7), got {text!r}")
    try:
        a = float(head) if head.strip() else None
        b = float(tail) if tail.strip() else None
    except ValueError:
        raise InputError(f"expected a window START:END in seconds (e.g. 0:14), got {text!r}") from None
    if a is not None and b is not None and not b > a:
        raise InputError(f"window {text!r}: END must be after START")
    return a, b


def holdout_windows(t_start: float, t_end: float, fraction: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Split ``[t_start, t_end)`` into a training window and the last ``fraction`` as the held-out window."""
    if not 0 < fraction < 1:
        raise InputError(f"the held-out fraction must be in (0, 1), got {fraction!r}")
    cut = t_end - fraction * (t_end - t_start)
    return (t_start, cut), (cut, t_end)
