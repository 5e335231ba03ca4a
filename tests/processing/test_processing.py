"""Processing against closed forms: Fourier signals have exact derivatives and averages."""

import numpy as np
import pytest

from dynid_env.errors import InputError, RecordingError, UnknownOptionError
from dynid_env.processing.pipeline import (
    ProcessingSettings, differentiate_fft, differentiate_numerical, lowpass, period_average, process,
)

T, FS = 2.0, 100.0


def signal(t):
    w = 2 * np.pi / T
    q = np.stack([0.5 * np.sin(w * t) + 0.2 * np.cos(3 * w * t), 0.3 * np.sin(2 * w * t)], axis=1)
    dq = np.stack([0.5 * w * np.cos(w * t) - 0.6 * w * np.sin(3 * w * t), 0.6 * w * np.cos(2 * w * t)], axis=1)
    ddq = np.stack([-0.5 * w**2 * np.sin(w * t) - 1.8 * w**2 * np.cos(3 * w * t),
                    -1.2 * w**2 * np.sin(2 * w * t)], axis=1)
    return q, dq, ddq


class Ref:
    def sample(self, t):
        return signal(t)


def test_period_average_mean_and_spread():
    t = np.arange(int(10 * T * FS)) / FS
    q, _, _ = signal(t)
    rng = np.random.default_rng(0)
    noisy = q + rng.normal(size=q.shape) * [0.1, 0.01]
    avg = period_average(t, noisy, T, skip=1)
    assert avg.n_periods == 9 and avg.mean.shape == (200, 2)
    np.testing.assert_allclose(avg.mean, q[:200], atol=5 * 0.1 / 3)
    # The per-period spread estimates the noise std (9 periods x 200 samples).
    np.testing.assert_allclose(avg.std.mean(axis=0), [0.1, 0.01], rtol=0.05)


def test_period_must_be_whole_number_of_samples():
    t = np.arange(500) / FS
    with pytest.raises(InputError, match="whole number of samples"):
        period_average(t, np.zeros((500, 1)), 1.234567)
    with pytest.raises(RecordingError, match="fewer than"):
        period_average(t, np.zeros((500, 1)), 6.0)


def test_fft_derivative_is_exact_for_band_limited_signals():
    t = np.arange(int(T * FS)) / FS
    q, dq, ddq = signal(t)
    d1, d2 = differentiate_fft(q, T)
    np.testing.assert_allclose(d1, dq, atol=1e-10)
    np.testing.assert_allclose(d2, ddq, atol=1e-9)


def test_numerical_derivatives_converge():
    t = np.arange(int(T * FS)) / FS
    q, dq, ddq = signal(t)
    d1, d2 = differentiate_numerical(q, 1 / FS, periodic=True)
    # Central differences: error ~ h^2/6 x''' ; here < 1e-3 relative.
    assert np.max(np.abs(d1 - dq)) < 1e-3 * np.abs(dq).max()
    assert np.max(np.abs(d2 - ddq)) < 1e-3 * np.abs(ddq).max()
    s1, s2 = differentiate_numerical(q, 1 / FS, window=11, order=4, periodic=True)
    assert np.max(np.abs(s1 - dq)) < 1e-4 * np.abs(dq).max()
    assert np.max(np.abs(s2 - ddq)) < 1e-3 * np.abs(ddq).max()
    n1, _ = differentiate_numerical(q, 1 / FS)  # non-periodic: one-sided ends
    assert np.max(np.abs(n1 - dq)) < 1e-2 * np.abs(dq).max()


def test_lowpass_zero_phase_and_attenuation():
    t = np.arange(4000) / 1000.0
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = np.sin(2 * np.pi * 100.0 * t)
    y = lowpass((slow + fast)[:, None], 1000.0, 5.0, 2)[:, 0]
    mid = slice(500, 3500)
    # |H(1 Hz)|^2 of a forward-backward 2nd-order Butterworth at 5 Hz: 1/(1+(1/5)^4); no lag.
    np.testing.assert_allclose(y[mid], slow[mid] / (1 + (1 / 5) ** 4), atol=2e-3)
    with pytest.raises(InputError, match="Nyquist"):
        lowpass(slow[:, None], 1000.0, 600.0)


def test_periodic_lowpass_has_no_edge_transient():
    t = np.arange(200) / FS
    q, _, _ = signal(t)
    y = lowpass(q, FS, 5.0, 2, periodic=True)
    # Harmonics at 0.5 and 1.5 Hz pass almost unchanged, also at the edges.
    assert np.max(np.abs(y - q)) < 5e-3


def test_process_paper_pipeline_reference_and_fft():
    t = np.arange(int(6 * T * FS)) / FS
    q, dq, ddq = signal(t)
    tau = np.stack([q[:, 0] * 3.0 + ddq[:, 0], ddq[:, 1]], axis=1)
    rng = np.random.default_rng(1)
    s = ProcessingSettings(period=T, skip_periods=1, cutoff_hz=10.0, derivative="reference")
    out = process(t, q + rng.normal(size=q.shape) * 1e-4, tau + rng.normal(size=q.shape) * 0.05, s, reference=Ref())
    assert out.n_periods == 5 and out.q.shape == (200, 2)
    np.testing.assert_allclose(out.dq, dq[:200], atol=1e-12)
    np.testing.assert_allclose(out.tau, tau[:200], atol=0.05)
    fft = process(t, q, tau, ProcessingSettings(period=T, cutoff_hz=None, derivative="fft"))
    np.testing.assert_allclose(fft.ddq, ddq[:200], atol=1e-8)
    num = process(t, q, tau, ProcessingSettings(period=T, derivative="numerical", cutoff_hz=None, decimate=1))
    assert np.max(np.abs(num.dq - dq[:200])) < 2e-3 * np.abs(dq).max()


def test_decimation_guard_and_settings_roundtrip():
    t = np.arange(400) / FS
    q, _, _ = signal(t)
    s = ProcessingSettings(period=T, derivative="fft", cutoff_hz=5.0, decimate=20)
    with pytest.raises(InputError, match="alias"):
        process(t, q, q, s)
    ok = process(t, q, q, ProcessingSettings(period=T, derivative="fft", cutoff_hz=5.0, decimate=4))
    assert ok.t.shape == (50,)
    assert ProcessingSettings.from_dict(s.to_dict()) == s
    with pytest.raises(UnknownOptionError, match="cutoff_hz"):
        ProcessingSettings.from_dict({"cutof_hz": 3})
    with pytest.raises(InputError, match="derivative"):
        ProcessingSettings(derivative="magic")


def test_reference_missing_is_clear():
    t = np.arange(400) / FS
    with pytest.raises(InputError, match="reference trajectory"):
        process(t, np.zeros((400, 2)), np.zeros((400, 2)), ProcessingSettings(period=T))
