r"""Signal processing between a recording and the estimator (paper section 2.2 and 4.4).

The paper averages 15 periods of a periodic excitation ("mean filtering"),
low-pass filters with a 2nd-order zero-phase Butterworth at 5 Hz, and takes
velocity and acceleration from the analytic derivative of the Fourier
reference.  Each step is a function here; :func:`process` chains them as a
:class:`ProcessingSettings` says, and the settings travel with every result.

Velocity and acceleration, three ways (``ProcessingSettings.derivative``):

``"reference"``
    the analytic derivative of the commanded Fourier trajectory (needs an
    object with ``sample(t)`` or ``evaluate(t)`` returning ``(q, dq, ddq)``);
``"numerical"``
    differentiation of the filtered measured position: 2nd-order central
    differences, or a Savitzky-Golay fit when ``savgol_window`` is set;
``"fft"``
    exact differentiation of the period-averaged (hence periodic) signal in
    the frequency domain, :math:`\dot x = \mathcal F^{-1}(i\omega_k X_k)`;
``"measured"``
    the recording's measured velocity ``dq`` (low-passed like the position),
    and its numerical derivative as the acceleration.

A log that is not periodic is processed once as a whole; its true ends lose
the filter's settling time (``ProcessingSettings.trim``, computed by
:func:`dynid_env.processing.windows.edge_time` unless given), and training and
held-out windows are slices of the result (:meth:`ProcessedData.window`), so
no cut edge is ever filtered or differentiated.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np
import scipy.signal as ss

from dynid_env.errors import InputError, RecordingError, ShapeError
from dynid_env.input_checks import as_float_array, check_finite, reject_unknown
from dynid_env.processing.derivatives import _as_signal, differentiate_fft, reference_derivatives
from dynid_env.processing.windows import edge_time

__all__ = [
    "ProcessingSettings", "PeriodAverage", "ProcessedData", "period_average", "lowpass",
    "differentiate_numerical", "differentiate_fft", "reference_derivatives", "decimate", "process",
    "process_recording",
]

_DERIVATIVES = ("reference", "numerical", "fft", "measured")


@dataclass(frozen=True)
class ProcessingSettings:
    """How a recording becomes identification samples; stored in every result.

    Parameters
    ----------
    period : float or None
        Period ``T`` of the excitation (s); needed for averaging and ``"fft"``
        (None: taken from the recording's ``period_boundaries``).
    average : bool, default True
        Average the full periods of the recording (requires ``period``).
    skip_periods : int, default 0
        Full periods dropped at the start (transient of the tracking controller).
    filter_order : int, default 2
        Butterworth order (the paper: 2).
    cutoff_hz : float or None, default 5.0
        Low-pass cut-off (the paper: 5 Hz); None disables filtering.
    filter_torque, filter_position : bool, default True
        Which signals the low-pass is applied to.
    filter_regressor : bool, default True
        "Parallel filtering": when the torque is filtered, apply the same
        zero-phase low-pass to every regressor column (in
        :func:`dynid_env.identification.identify.build_data`), so that the filtered
        torque equals the filtered regressor times theta exactly.  Without it
        the smeared Coulomb jumps in the torque meet sharp ``sgn(dq)`` columns,
        a bias measured at 2-2.5 std on planar2's joint-2 Coulomb term.
    derivative : {"reference", "numerical", "fft", "measured"}, default "reference"
    savgol_window : int or None
        Savitzky-Golay window (odd, samples) for ``"numerical"``; None = central differences.
    savgol_order : int, default 4
    decimate : int, default 1
        Keep every ``decimate``-th sample after filtering.
    trim : float or None
        Seconds dropped at each true end of a non-averaged signal after
        filtering and differentiation (edge transients); None = the filter's
        settling time plus the derivative stencil
        (:func:`dynid_env.processing.windows.edge_time`), 0 keeps every sample.
    """

    period: float | None = None
    average: bool = True
    skip_periods: int = 0
    filter_order: int = 2
    cutoff_hz: float | None = 5.0
    filter_torque: bool = True
    filter_position: bool = True
    filter_regressor: bool = True
    derivative: str = "reference"
    savgol_window: int | None = None
    savgol_order: int = 4
    decimate: int = 1
    trim: float | None = None

    def __post_init__(self):
        if self.derivative not in _DERIVATIVES:
            raise InputError(f"derivative must be one of {_DERIVATIVES}, got {self.derivative!r}")
        if self.period is not None and not float(self.period) > 0:
            raise InputError(f"period must be positive (s), got {self.period!r}")
        # period=None with average=True is resolved from a recording's period_boundaries.
        if self.derivative == "fft" and not self.average:
            raise InputError("derivative='fft' needs a period-averaged signal: set average=True")
        if int(self.filter_order) < 1:
            raise InputError(f"filter_order must be >= 1, got {self.filter_order!r}")
        if self.cutoff_hz is not None and not float(self.cutoff_hz) > 0:
            raise InputError(f"cutoff_hz must be positive or None, got {self.cutoff_hz!r}")
        if int(self.decimate) < 1 or int(self.skip_periods) < 0:
            raise InputError(f"decimate must be >= 1 and skip_periods >= 0, got {self.decimate!r}, {self.skip_periods!r}")
        if self.trim is not None and not float(self.trim) >= 0:
            raise InputError(f"trim must be >= 0 s or None (automatic), got {self.trim!r}")
        if self.savgol_window is not None and (int(self.savgol_window) % 2 == 0 or self.savgol_window <= self.savgol_order):
            raise InputError(f"savgol_window must be odd and > savgol_order={self.savgol_order}, got {self.savgol_window!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "ProcessingSettings":
        reject_unknown(d, "ProcessingSettings", [f.name for f in fields(cls)])
        return cls(**d)

    @classmethod
    def paper(cls, period: float, *, skip_periods: int = 0) -> "ProcessingSettings":
        """The paper's processing: average, 2nd-order 5 Hz zero-phase Butterworth, reference derivatives."""
        return cls(period=period, average=True, skip_periods=skip_periods, filter_order=2, cutoff_hz=5.0,
                   derivative="reference")


@dataclass
class PeriodAverage:
    """One averaged period: ``t`` (M_p,), ``mean`` and ``std`` (M_p, n) (std over periods, ddof=1)."""

    t: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    n_periods: int


@dataclass
class ProcessedData:
    """Samples ready for the regressor: ``t`` (M,), ``q, dq, ddq, tau`` (M, n_dof).

    ``q_spread`` / ``tau_spread`` (M, n_dof) are the per-sample standard deviations
    over the averaged periods (None without averaging); ``n_periods`` how many were averaged.
    ``trimmed`` is the time (s) dropped at each true end.  A window
    (:meth:`window`, and the trimmed data itself) keeps the whole processed
    series in ``full`` and its rows in ``rows``, so that the regressor is
    filtered over the whole series too (:meth:`filtered_regressor`).
    """

    t: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    tau: np.ndarray
    settings: ProcessingSettings
    n_periods: int = 1
    q_spread: np.ndarray | None = None
    tau_spread: np.ndarray | None = None
    trimmed: float = 0.0
    full: "ProcessedData | None" = field(default=None, repr=False, compare=False)
    rows: tuple[int, int] | None = None

    @property
    def n_samples(self) -> int:
        return self.t.shape[0]

    @property
    def span(self) -> tuple[float, float]:
        """``(first sample time, last sample time + one step)`` in s: the window these samples cover."""
        dt = float(np.mean(np.diff(self.t))) if self.t.size > 1 else 0.0
        return float(self.t[0]), float(self.t[-1] + dt)

    def _slice(self, lo: int, hi: int) -> "ProcessedData":
        full = self.full if self.full is not None else self
        cut = lambda a: None if a is None else a[lo:hi]  # noqa: E731
        return ProcessedData(t=full.t[lo:hi], q=full.q[lo:hi], dq=full.dq[lo:hi], ddq=full.ddq[lo:hi],
                             tau=full.tau[lo:hi], settings=self.settings, n_periods=self.n_periods,
                             q_spread=cut(full.q_spread), tau_spread=cut(full.tau_spread), trimmed=self.trimmed,
                             full=full, rows=(int(lo), int(hi)))

    def window(self, start: float | None = None, end: float | None = None) -> "ProcessedData":
        """The samples with ``start <= t < end`` (s, the recording's time axis), within the trimmed span.

        Slices the series processed as a whole: no edge of the window is
        filtered or differentiated.  The window used is :attr:`span` of the result.
        """
        full = self.full if self.full is not None else self
        lo0, hi0 = self.rows if self.rows is not None else (0, full.t.size)
        lo = lo0 if start is None else max(lo0, int(np.searchsorted(full.t, start - 1e-9, side="left")))
        hi = hi0 if end is None else min(hi0, int(np.searchsorted(full.t, end - 1e-9, side="left")))
        if hi - lo < 2:
            a, b = self.span
            raise InputError(f"window [{start}, {end}) s holds {max(hi - lo, 0)} sample(s); the processed data cover "
                             f"[{a:.6g}, {b:.6g}) s (after trimming {self.trimmed:.3g} s at each end)")
        return self._slice(lo, hi)

    def filtered_regressor(self, model) -> np.ndarray:
        """``model``'s regressor (M, n_dof, N) at these samples, with the torque's low-pass (parallel filtering)
        applied over the whole processed series before slicing."""
        full = self.full if self.full is not None else self
        Y = full.filter_like_torque(model.regressor(full.q, full.dq, full.ddq))
        return Y if self.rows is None else Y[self.rows[0]:self.rows[1]]

    @property
    def n_dof(self) -> int:
        return self.q.shape[1]

    def filter_like_torque(self, x) -> np.ndarray:
        """Apply the torque's low-pass to ``x`` (M, ...) along time (identity if the torque was not filtered).

        Used for parallel filtering of the regressor.  After decimation the
        filter runs at the decimated rate (same cut-off).
        """
        s = self.settings
        x = np.asarray(x, dtype=float)
        if s.cutoff_hz is None or not s.filter_torque or not s.filter_regressor or self.t.size < 2:
            return x
        fs = 1.0 / float(np.mean(np.diff(self.t)))
        if s.cutoff_hz >= 0.5 * fs:
            return x
        shape = x.shape
        y = lowpass(x.reshape(shape[0], -1), fs, s.cutoff_hz, s.filter_order, periodic=bool(s.average))
        return y.reshape(shape)


def _sample_rate(t: np.ndarray) -> float:
    dt = np.diff(t)
    if dt.size == 0:
        raise RecordingError("need at least 2 samples")
    if np.any(dt <= 0):
        i = int(np.argmax(dt <= 0))
        raise RecordingError(f"time is not strictly increasing at sample {i + 1} (t={t[i + 1]!r} after {t[i]!r})")
    if np.max(np.abs(dt - dt.mean())) > 1e-6 * dt.mean() + 1e-9:
        i = int(np.argmax(np.abs(dt - dt.mean())))
        raise RecordingError(
            f"samples are not uniformly spaced (gap of {dt[i]:.6g} s at sample {i + 1}, nominal {dt.mean():.6g} s); "
            "resample the log onto a uniform grid first: a [resample] section in its column mapping "
            "(`dynid import`, docs/data-format.md)"
        )
    return 1.0 / float(dt.mean())


def period_average(t, x, period: float, *, skip: int = 0) -> PeriodAverage:
    """Average the full periods of a uniformly sampled signal.

    Parameters
    ----------
    t : (M,) sample times; x : (M, n) signal; period : T (s), a whole number of samples.
    skip : full periods dropped at the start.

    Returns
    -------
    PeriodAverage
        ``mean[k] = (1/K) sum_p x[p*M_p + k]`` over the ``K`` full periods after ``skip``,
        its per-sample spread ``std`` and the times of the first averaged period.
    """
    t = as_float_array(t, "t", ndim=1)
    x = _as_signal(x, "x", t.size)
    fs = _sample_rate(t)
    mp_f = float(period) * fs
    mp = int(round(mp_f))
    if abs(mp_f - mp) > 1e-6 * mp_f:
        raise InputError(f"the period {period} s is not a whole number of samples at {fs:.6g} Hz ({mp_f:.6g}); "
                         "choose a period that is a multiple of the sampling interval")
    start = int(skip) * mp
    k = (t.size - start) // mp
    if k < 1:
        raise RecordingError(f"the recording holds {t.size} samples, fewer than skip={skip} + 1 full period of {mp} samples")
    block = x[start:start + k * mp].reshape(k, mp, x.shape[1])
    std = block.std(axis=0, ddof=1) if k > 1 else np.zeros((mp, x.shape[1]))
    return PeriodAverage(t=t[start:start + mp].copy(), mean=block.mean(axis=0), std=std, n_periods=int(k))


def lowpass(x, fs: float, cutoff_hz: float, order: int = 2, *, periodic: bool = False) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``scipy.signal.butter`` + ``sosfiltfilt``) along axis 0.

    The forward-backward pass doubles the effective order and has no phase lag
    (no time shift between torque and position).  ``periodic=True`` filters a
    three-fold periodic extension and keeps the middle, so one averaged period
    has no edge transients.
    """
    x = np.asarray(x, dtype=float)
    nyq = 0.5 * fs
    if not 0 < cutoff_hz < nyq:
        raise InputError(f"cutoff_hz must be in (0, {nyq:g}) Hz (Nyquist at {fs:g} Hz sampling), got {cutoff_hz!r}")
    sos = ss.butter(int(order), cutoff_hz, btype="low", fs=fs, output="sos")
    if periodic:
        m = x.shape[0]
        ext = np.concatenate([x, x, x], axis=0)
        return ss.sosfiltfilt(sos, ext, axis=0)[m:2 * m]
    return ss.sosfiltfilt(sos, x, axis=0)


def differentiate_numerical(x, dt: float, *, window: int | None = None, order: int = 4,
                            periodic: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """First and second time derivatives of ``x`` (M, n) sampled every ``dt``.

    ``window=None``: 2nd-order central differences (``np.gradient``, one-sided at
    the ends, or wrapped when ``periodic``).  Otherwise a Savitzky-Golay
    polynomial fit of ``order`` over ``window`` samples (``mode='wrap'`` when periodic).
    """
    x = np.asarray(x, dtype=float)
    if window is None:
        if periodic:
            xp = np.concatenate([x[-2:], x, x[:2]], axis=0)
            d1 = (xp[2:] - xp[:-2]) / (2 * dt)
            d2 = (xp[2:] - 2 * xp[1:-1] + xp[:-2]) / dt**2
            return d1[1:-1], d2[1:-1]
        d1 = np.gradient(x, dt, axis=0, edge_order=2)
        return d1, np.gradient(d1, dt, axis=0, edge_order=2)
    mode = "wrap" if periodic else "interp"
    d1 = ss.savgol_filter(x, window, order, deriv=1, delta=dt, axis=0, mode=mode)
    d2 = ss.savgol_filter(x, window, order, deriv=2, delta=dt, axis=0, mode=mode)
    return d1, d2


def decimate(factor: int, *arrays):
    """Keep every ``factor``-th row of each array (None passes through)."""
    return tuple(None if a is None else a[::factor] for a in arrays)


def process(t, q, tau, settings: ProcessingSettings | None = None, *, reference=None,
            period: float | None = None, dq_measured=None) -> ProcessedData:
    """Turn a raw recording ``(t (M,), q (M, n), tau (M, n))`` into identification samples.

    Steps, in order: period averaging (``settings.average``), zero-phase
    low-pass of position and/or torque, velocity/acceleration by the chosen
    method, decimation.  With ``derivative='reference'`` the reference is
    evaluated at the (first averaged period's) sample times, so the recording's
    time axis must be the reference's (``t = 0`` at the start of a period).
    ``reference`` may also be a ``(q_ref, dq_ref, ddq_ref)`` tuple of (M, n)
    arrays sampled with the recording (averaged like the signals).  ``period``
    overrides ``settings.period``.  ``dq_measured`` (M, n) is the measured
    velocity, needed by ``derivative='measured'``.  Without averaging, the
    result leaves out ``settings.trim`` seconds at each end (see
    :class:`ProcessingSettings`); the whole series stays in ``result.full``.
    """
    s = settings or ProcessingSettings(average=False)
    if not isinstance(s, ProcessingSettings):
        raise InputError(f"settings must be ProcessingSettings, got {type(s).__name__}")
    t = as_float_array(t, "t", ndim=1)
    check_finite(t, "t")
    q = _as_signal(q, "q", t.size)
    tau = _as_signal(tau, "tau", t.size)
    if tau.shape != q.shape:
        raise ShapeError(f"expected tau of shape {q.shape} like q, got {tau.shape}")
    fs = _sample_rate(t)
    if s.derivative == "measured":
        if dq_measured is None:
            raise InputError("derivative='measured' needs the measured velocities (the recording's dq); "
                             "this recording has none: use derivative='numerical'")
        dq_measured = _as_signal(dq_measured, "dq", t.size)
    q_spread = tau_spread = None
    n_periods = 1
    T = s.period if period is None else float(period)
    ref_arrays = isinstance(reference, (tuple, list))
    if s.average:
        if T is None:
            raise InputError("averaging needs the excitation period: set ProcessingSettings(period=T)")
        aq = period_average(t, q, T, skip=s.skip_periods)
        at = period_average(t, tau, T, skip=s.skip_periods)
        if ref_arrays:
            reference = tuple(period_average(t, r, T, skip=s.skip_periods).mean for r in reference)
        if dq_measured is not None:
            dq_measured = period_average(t, dq_measured, T, skip=s.skip_periods).mean
        t, q, tau = aq.t, aq.mean, at.mean
        q_spread, tau_spread, n_periods = aq.std, at.std, aq.n_periods
    periodic = bool(s.average)
    if s.cutoff_hz is not None:
        if s.filter_position:
            q = lowpass(q, fs, s.cutoff_hz, s.filter_order, periodic=periodic)
            if dq_measured is not None:
                dq_measured = lowpass(dq_measured, fs, s.cutoff_hz, s.filter_order, periodic=periodic)
        if s.filter_torque:
            tau = lowpass(tau, fs, s.cutoff_hz, s.filter_order, periodic=periodic)
    if s.derivative == "reference":
        _, dq, ddq = reference_derivatives(reference, t)
        if dq.shape != q.shape:
            raise ShapeError(f"the reference has {dq.shape[1]} joints, the recording {q.shape[1]}")
    elif s.derivative == "fft":
        dq, ddq = differentiate_fft(q, T)
    elif s.derivative == "measured":
        dq = dq_measured
        ddq, _ = differentiate_numerical(dq, 1.0 / fs, window=s.savgol_window, order=s.savgol_order,
                                         periodic=periodic)
    else:
        dq, ddq = differentiate_numerical(q, 1.0 / fs, window=s.savgol_window, order=s.savgol_order, periodic=periodic)
    f = int(s.decimate)
    if f > 1:
        new_nyq = 0.5 * fs / f
        if s.cutoff_hz is None or s.cutoff_hz > new_nyq:
            raise InputError(
                f"decimating by {f} leaves a Nyquist frequency of {new_nyq:g} Hz, below the low-pass cut-off "
                f"{s.cutoff_hz} Hz: the signal would alias; lower cutoff_hz or the decimation factor"
            )
        t, q, dq, ddq, tau, q_spread, tau_spread = decimate(f, t, q, dq, ddq, tau, q_spread, tau_spread)
    trim = 0.0 if periodic else (edge_time(s, fs) if s.trim is None else float(s.trim))
    out = ProcessedData(t=t, q=q, dq=dq, ddq=ddq, tau=tau, settings=s, n_periods=n_periods,
                        q_spread=q_spread, tau_spread=tau_spread, trimmed=trim)
    if trim > 0:
        k = int(np.ceil(trim * fs / f - 1e-9))
        if t.size - 2 * k < 2:
            raise RecordingError(f"the recording lasts {t.size * f / fs:.6g} s; trimming {trim:.3g} s at each end "
                                 "(filter settling and derivative edges) leaves nothing; set trim=0 to keep them")
        out = out._slice(k, t.size - k)
    return out


def process_recording(recording, settings: ProcessingSettings | None = None, *, reference=None) -> ProcessedData:
    """:func:`process` for a :class:`dynid_env.experiment.recording.Recording`.

    Uses ``tau_measured``; aligns the averaging on ``period_boundaries`` when the
    recording has them (the period is then their common length); for
    ``derivative='reference'`` takes the recorded ``q_ref, dq_ref, ddq_ref``
    unless a ``reference`` trajectory object is given.
    """
    s = settings or ProcessingSettings(average=False)
    t, q, tau = recording.t, recording.q, recording.tau_measured
    if reference is None and getattr(recording, "ddq_ref", None) is not None:
        reference = (recording.q_ref if recording.q_ref is not None else recording.q, recording.dq_ref,
                     recording.ddq_ref)
    period = s.period
    b = getattr(recording, "period_boundaries", None)
    if s.average and b is not None:
        lengths = np.diff(b)
        if np.any(lengths != lengths[0]):
            raise RecordingError(f"periods have different lengths {sorted(set(lengths.tolist()))}; cannot average them")
        fs = 1.0 / float(np.mean(np.diff(t)))
        if period is None:
            period = lengths[0] / fs
        elif abs(period * fs - lengths[0]) > 1e-6 * lengths[0]:
            raise InputError(f"settings.period={period} s disagrees with the recording's periods of {lengths[0]} samples")
        lo, hi = int(b[0]), int(b[-1])
        t, q, tau = t[lo:hi], q[lo:hi], tau[lo:hi]
        if isinstance(reference, tuple):
            reference = tuple(r[lo:hi] for r in reference)
    if s.derivative == "reference" and reference is None:
        raise InputError("derivative='reference' but the recording has no dq_ref/ddq_ref; "
                         "pass reference=trajectory or use derivative='numerical' or 'fft'")
    dq_measured = getattr(recording, "dq", None) if s.derivative == "measured" else None
    if s.derivative == "measured" and dq_measured is None:
        raise InputError("derivative='measured' needs the recording's measured velocities dq; this recording has "
                         "none (map a [dq] section when importing the log), use derivative='numerical'")
    if dq_measured is not None and s.average and b is not None:
        dq_measured = dq_measured[int(b[0]):int(b[-1])]
    out = process(t, q, tau, s, reference=reference, period=period, dq_measured=dq_measured)
    if s.average and s.period is None:
        out.settings = ProcessingSettings.from_dict({**s.to_dict(), "period": float(period)})
        if out.full is not None:
            out.full.settings = out.settings
    return out
