"""A log that is not periodic: processed once, its true ends trimmed by the filter's settling time,
windows sliced from the whole (never filtered or differentiated at a cut), measured velocities."""

import numpy as np
import pytest
import scipy.signal as ss

from dynid_env.errors import InputError
from dynid_env.model.robots import load_robot
from dynid_env.processing.pipeline import ProcessingSettings, process
from dynid_env.processing.windows import edge_time, holdout_windows, parse_window, settling_time

FS = 500.0


@pytest.fixture(scope="module")
def log():
    """planar2 on a non-periodic motion (incommensurate sines), exact torques, 12 s at 500 Hz."""
    model = load_robot("planar2")
    t = np.arange(int(12 * FS)) / FS
    w = np.array([[1.3, 2.9], [1.7, 3.7]])
    q = np.column_stack([0.8 * np.sin(w[j, 0] * t) + 0.3 * np.sin(w[j, 1] * t + j) for j in range(2)])
    dq = np.column_stack([0.8 * w[j, 0] * np.cos(w[j, 0] * t) + 0.3 * w[j, 1] * np.cos(w[j, 1] * t + j)
                          for j in range(2)])
    ddq = np.column_stack([-0.8 * w[j, 0] ** 2 * np.sin(w[j, 0] * t) - 0.3 * w[j, 1] ** 2 * np.sin(w[j, 1] * t + j)
                           for j in range(2)])
    return model, t, q, dq, ddq, model.inverse_dynamics(q, dq, ddq)


def _rel(p, model):
    r = p.tau - p.filtered_regressor(model) @ model.theta
    return np.linalg.norm(r) / np.linalg.norm(p.tau)


def test_settling_time_is_the_step_response_settling_of_the_butterworth():
    ts = settling_time(1000.0, 5.0, 2)
    assert ts == pytest.approx(0.326, abs=0.002)
    step = ss.sosfilt(ss.butter(2, 5.0, fs=1000.0, output="sos"), np.ones(3000))
    k = int(round(ts * 1000))
    assert np.all(np.abs(step[k:] - 1) <= 1e-3) and abs(step[k - 1] - 1) > 1e-3
    assert settling_time(1000.0, 5.0, 4) > ts > settling_time(1000.0, 10.0, 2)
    s = ProcessingSettings(average=False, derivative="numerical")
    assert edge_time(s, 1000.0) == pytest.approx(ts + 0.002)
    assert edge_time(ProcessingSettings(period=2.0), 1000.0) == 0.0  # averaged data are periodic: no ends


def test_whole_log_processed_once_and_sliced_has_no_cut_transients(log):
    model, t, q, dq, ddq, tau = log
    s = ProcessingSettings(average=False, derivative="numerical", cutoff_hz=5.0)
    whole = process(t, q, tau, s)
    assert whole.trimmed == pytest.approx(edge_time(s, FS))
    assert whole.span[0] == pytest.approx(whole.trimmed, abs=1 / FS) and whole.full.n_samples == t.size
    half = t.size // 2
    by_hand = [process(t[a:b], q[a:b], tau[a:b], ProcessingSettings(average=False, derivative="numerical", trim=0))
               for a, b in ((0, half), (half, t.size))]
    sliced = [whole.window(None, t[half]), whole.window(t[half], None)]
    assert sliced[0].span[1] == pytest.approx(t[half]) and sliced[1].t[0] == pytest.approx(t[half])
    for cut, good in zip(by_hand, sliced):
        assert _rel(cut, model) > 10 * _rel(good, model)  # the cut edges of hand-split halves
        assert _rel(good, model) < 2e-3
    # a window's regressor is the whole series' filtered regressor, sliced
    Y = whole.full.filter_like_torque(model.regressor(whole.full.q, whole.full.dq, whole.full.ddq))
    a, b = sliced[1].rows
    np.testing.assert_array_equal(sliced[1].filtered_regressor(model), Y[a:b])
    # separate recordings still work: their own ends are trimmed
    sep = process(t[:half], q[:half], tau[:half], s)
    assert _rel(sep, model) < 2e-3
    with pytest.raises(InputError, match=r"window \[20.0, 30.0\) s holds 0 sample\(s\); the processed data cover"):
        whole.window(20.0, 30.0)


def test_measured_velocity_is_filtered_and_differentiated(log):
    model, t, q, dq, ddq, tau = log
    s = ProcessingSettings(average=False, derivative="measured", cutoff_hz=10.0)
    p = process(t, q, tau, s, dq_measured=dq + np.random.default_rng(0).normal(scale=1e-3, size=dq.shape))
    rows = slice(*p.rows)
    np.testing.assert_allclose(p.dq, dq[rows], atol=3e-3)
    np.testing.assert_allclose(p.ddq, ddq[rows], atol=0.05)  # |ddq| up to 6.4 rad/s²
    with pytest.raises(InputError, match="derivative='measured' needs the measured velocities"):
        process(t, q, tau, s)


def test_windows_from_text_and_holdout():
    assert parse_window("0:14") == (0.0, 14.0) and parse_window("14:") == (14.0, None)
    assert parse_window(":7.5") == (None, 7.5) and parse_window(None) is None
    with pytest.raises(InputError, match="START:END"):
        parse_window("14")
    with pytest.raises(InputError, match="END must be after START"):
        parse_window("5:2")
    assert holdout_windows(0.5, 20.5, 0.25) == ((0.5, 15.5), (15.5, 20.5))
    with pytest.raises(InputError, match=r"fraction must be in \(0, 1\)"):
        holdout_windows(0, 1, 1.0)
    with pytest.raises(InputError, match="trim must be >= 0"):
        ProcessingSettings(trim=-1)
