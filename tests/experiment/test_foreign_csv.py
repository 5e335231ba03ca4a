"""Foreign controller logs -> Recording through a column mapping (TOML, JSON or dict), no code."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dynid_env.errors import NonFiniteError, RecordingError
from dynid_env.experiment.recording import load_foreign_csv

MAPPING_TOML = """
delimiter = ";"
period = 0.1
[time]
column = "time_ms"
unit = "ms"
[q]
columns = ["enc1_deg", "enc2_deg"]
unit = "deg"
[dq]
columns = ["vel1", "vel2"]
unit = "rpm"
[tau]
columns = ["tq1_mNm", "tq2_mNm"]
unit = "mN*m"
scale = [1.0, -1.0]      # joint 2's sensor is mounted the other way round
[metadata]
robot = "planar2"
"""


def _write_log(path, m=30, *, t=None, q1=None, extra_line=None):
    t = np.arange(m) * 10.0 + 1000.0 if t is None else t  # ms, not starting at 0
    deg = np.column_stack([np.linspace(0, 90, m), np.linspace(0, -45, m)]) if q1 is None else q1
    rows = ["time_ms;enc1_deg;enc2_deg;vel1;vel2;tq1_mNm;tq2_mNm;unused"]
    for k in range(m):
        rows.append(f"{t[k]};{deg[k, 0]};{deg[k, 1]};60;-30;{1500 + k};{-200 - k};x")
    if extra_line is not None:
        rows.insert(*extra_line)
    path.write_text("\n".join(rows) + "\n")
    return path


def test_toml_mapping_converts_units_and_scales(tmp_path):
    log = _write_log(tmp_path / "log.csv")
    (tmp_path / "map.toml").write_text(MAPPING_TOML)
    rec = load_foreign_csv(log, tmp_path / "map.toml")
    np.testing.assert_allclose(rec.t, np.arange(30) * 0.01)
    assert rec.metadata["t0"] == pytest.approx(1.0) and rec.metadata["robot"] == "planar2"
    np.testing.assert_allclose(rec.q[-1], np.radians([90.0, -45.0]))
    np.testing.assert_allclose(rec.dq[0], [2 * np.pi, -np.pi])  # 60 rpm, -30 rpm
    np.testing.assert_allclose(rec.tau_measured[0], [1.5, 0.2])  # mN*m -> N*m, joint 2 flipped
    assert rec.period_boundaries.tolist() == [0, 10, 20, 30]


def test_json_mapping_and_dict(tmp_path):
    log = _write_log(tmp_path / "log.csv")
    mapping = {"time": {"column": "time_ms", "unit": "ms"}, "q": {"columns": ["enc1_deg", "enc2_deg"], "unit": "deg"},
               "tau": {"columns": ["tq1_mNm", "tq2_mNm"], "unit": "mN*m"}}
    (tmp_path / "map.json").write_text(json.dumps(mapping))
    a = load_foreign_csv(log, tmp_path / "map.json")
    b = load_foreign_csv(log, mapping)
    np.testing.assert_array_equal(a.q, b.q)
    assert a.dq is None


@pytest.fixture
def mapping():
    return {"time": {"column": "time_ms", "unit": "ms"}, "q": {"columns": ["enc1_deg", "enc2_deg"], "unit": "deg"},
            "tau": {"columns": ["tq1_mNm", "tq2_mNm"], "unit": "mN*m"}}


def test_wrong_column_count_names_row_and_line(tmp_path, mapping):
    log = _write_log(tmp_path / "log.csv", extra_line=(6, "1050;1;2;3;4;5"))
    with pytest.raises(RecordingError, match=r"data row 5 \(line 7\) has 6 columns, the header has 8"):
        load_foreign_csv(log, mapping)


def test_nan_rows_are_reported_by_index(tmp_path, mapping):
    deg = np.zeros((30, 2))
    deg[[4, 9], 1] = np.nan
    log = _write_log(tmp_path / "log.csv", q1=deg)
    with pytest.raises(NonFiniteError, match=r"column 'enc2_deg' is empty or NaN at data row 4; 2 row\(s\) hold NaN/inf: 4, 9"):
        load_foreign_csv(log, mapping)


def test_time_problems_name_the_row(tmp_path, mapping):
    t = np.arange(30) * 10.0
    t[8] = t[7] - 1
    with pytest.raises(RecordingError, match=r"time column 'time_ms'.*row 8"):
        load_foreign_csv(_write_log(tmp_path / "a.csv", t=t), mapping)
    t = np.arange(30) * 10.0
    t[20:] += 40.0
    with pytest.raises(RecordingError, match="gap between rows 19 and 20"):
        load_foreign_csv(_write_log(tmp_path / "b.csv", t=t), mapping)


def test_mapping_mistakes_are_named(tmp_path, mapping):
    log = _write_log(tmp_path / "log.csv")
    bad = dict(mapping, q={"columns": ["enc1_deg", "enc_2deg"], "unit": "deg"})
    with pytest.raises(RecordingError, match=r"\[q\] names column 'enc_2deg'.*did you mean 'enc2_deg'"):
        load_foreign_csv(log, bad)
    bad = dict(mapping, tau={"columns": ["tq1_mNm", "tq2_mNm"], "unit": "mNn"})
    with pytest.raises(RecordingError, match=r"unknown torque unit 'mNn'; did you mean 'mNm'"):
        load_foreign_csv(log, bad)
    bad = dict(mapping, tau={"columns": ["tq1_mNm"], "unit": "mN*m"})
    with pytest.raises(RecordingError, match=r"\[tau\] lists 1 columns, but \[q\] lists 2"):
        load_foreign_csv(log, bad)
    with pytest.raises(RecordingError, match="unknown key"):
        load_foreign_csv(log, dict(mapping, tiem={}))
    with pytest.raises(RecordingError, match=r"needs a \[tau\]"):
        load_foreign_csv(log, {k: v for k, v in mapping.items() if k != "tau"})
    with pytest.raises(RecordingError, match="counts_per_rev"):
        load_foreign_csv(log, dict(mapping, q={"columns": ["enc1_deg", "enc2_deg"], "unit": "counts"}))
    with pytest.raises(RecordingError, match="holds 'x'"):
        load_foreign_csv(log, dict(mapping, dq={"columns": ["unused", "vel2"]}))


# -- real loggers: stale rows, jitter, shifts, units (issue 12) -----------------------------------
def _jittery_log(path, *, rng, m=2000, delay=0.0, stale_every=37, deg=False):
    """A 1 kHz log with jittered stamps (0.7-5 ms), stale rows and a torque logged ``delay`` s late."""
    steps = np.where(rng.random(m - 1) < 0.03, rng.uniform(2e-3, 5e-3, m - 1), rng.uniform(0.7e-3, 1.3e-3, m - 1))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    q = np.column_stack([0.5 * np.sin(2 * np.pi * 0.5 * t), -1.5 + 0.3 * np.cos(2 * np.pi * 0.3 * t)])
    tau = np.column_stack([np.sin(2 * np.pi * 0.5 * (t - delay)), np.cos(2 * np.pi * 0.5 * (t - delay))])
    stale = np.zeros(m, bool)
    stale[stale_every::stale_every] = True
    stale[500:504] = True  # one run of 4
    for arr in (q, tau):
        for k in np.flatnonzero(stale):
            arr[k] = arr[k - 1]
    qq = np.degrees(q) if deg else q
    rows = ["stamp_us,q1,q2,tau1,tau2"] + [f"{round(t[k] * 1e6) + 7_000_000},{float(qq[k, 0])!r},{float(qq[k, 1])!r},"
                                           f"{float(tau[k, 0])!r},{float(tau[k, 1])!r}" for k in range(m)]
    path.write_text("\n".join(rows) + "\n")
    return t, stale


JITTER_MAPPING = {"sampling_tolerance": 10, "time": {"column": "stamp_us", "unit": "us"},
                  "q": {"columns": ["q1", "q2"]}, "tau": {"columns": ["tau1", "tau2"]},
                  "resample": {"rate": 1000.0, "method": "pchip"}}


def test_jittery_log_is_refused_without_resample_and_the_error_says_how(tmp_path):
    _jittery_log(tmp_path / "log.csv", rng=np.random.default_rng(0))
    plain = {k: v for k, v in JITTER_MAPPING.items() if k not in ("resample", "sampling_tolerance")}
    with pytest.raises(RecordingError, match=r"gap between rows .* stale \(repeated\) row\(s\).*\[resample\]"):
        load_foreign_csv(tmp_path / "log.csv", plain)


def test_resampling_drops_stale_rows_and_reports_them(tmp_path):
    t_true, stale = _jittery_log(tmp_path / "log.csv", rng=np.random.default_rng(1))
    rec = load_foreign_csv(tmp_path / "log.csv", JITTER_MAPPING)
    rep = rec.metadata["import"]
    assert rep["stale_rows"] == int(stale.sum()) and rep["longest_stale_run"] == 4
    assert rep["resampled"] and rep["rate"] == 1000.0 and rep["method"] == "pchip"
    np.testing.assert_allclose(np.diff(rec.t), 1e-3, rtol=0, atol=1e-12)  # uniform grid
    assert rec.metadata["t0"] == pytest.approx(7.0)
    # the interpolated position follows the true signal (stale values were not used)
    t_abs = rec.t + rec.metadata["t0"] - 7.0
    q_true = np.column_stack([0.5 * np.sin(np.pi * t_abs), -1.5 + 0.3 * np.cos(0.6 * np.pi * t_abs)])
    assert np.max(np.abs(rec.q - q_true)) < 2e-5


def test_shift_aligns_a_delayed_signal(tmp_path):
    _jittery_log(tmp_path / "log.csv", rng=np.random.default_rng(2), delay=0.004)
    t_rel = None
    errs = {}
    for shift in (0.0, -0.004):
        mapping = dict(JITTER_MAPPING, tau={"columns": ["tau1", "tau2"], "shift": shift})
        rec = load_foreign_csv(tmp_path / "log.csv", mapping)
        t_abs = rec.t + rec.metadata["t0"] - 7.0
        errs[shift] = np.max(np.abs(rec.tau_measured[:, 0] - np.sin(np.pi * t_abs)))
        t_rel = rec.metadata["import"]["shifts"]
    assert errs[0.0] > 0.01 and errs[-0.004] < 1e-5
    assert t_rel == {"tau": -0.004}
    with pytest.raises(RecordingError, match=r"shift = -0.004 s, which needs interpolation: add a \[resample\]"):
        load_foreign_csv(tmp_path / "log.csv", {k: v for k, v in mapping.items() if k != "resample"})


def test_pchip_and_linear_resampling_do_not_overshoot(tmp_path):
    m = 200
    t = np.cumsum(np.r_[0.0, np.random.default_rng(3).uniform(0.7e-3, 1.3e-3, m - 1)])
    step = (t > t[m // 2]).astype(float)
    rows = ["t,q,tau"] + [f"{float(t[k])!r},{float(step[k])!r},{0.1 * k!r}" for k in range(m)]
    (tmp_path / "s.csv").write_text("\n".join(rows) + "\n")
    for method in ("pchip", "linear"):
        rec = load_foreign_csv(tmp_path / "s.csv", {"time": {"column": "t"}, "q": {"columns": ["q"]},
                                                    "tau": {"columns": ["tau"]},
                                                    "resample": {"rate": 1000, "method": method}})
        assert rec.q.min() >= 0.0 and rec.q.max() <= 1.0


def test_gap_between_fresh_rows_names_the_rows(tmp_path):
    _jittery_log(tmp_path / "log.csv", rng=np.random.default_rng(4))
    with pytest.raises(RecordingError, match=r"gap between rows \d+ and \d+ \(stale rows dropped\).*raise "
                                             r"sampling_tolerance"):
        load_foreign_csv(tmp_path / "log.csv", dict(JITTER_MAPPING, sampling_tolerance=1.0))
    with pytest.raises(RecordingError, match=r"\[resample\] has unknown key\(s\) \['rat'\]; did you mean 'rate'"):
        load_foreign_csv(tmp_path / "log.csv", dict(JITTER_MAPPING, resample={"rat": 1000}))
    with pytest.raises(RecordingError, match=r"\[tau\] has unknown key\(s\) \['shfit'\]; did you mean 'shift'"):
        load_foreign_csv(tmp_path / "log.csv", dict(JITTER_MAPPING, tau={"columns": ["tau1", "tau2"], "shfit": 1}))


def test_degrees_declared_as_radians_are_caught_by_the_joint_limits(tmp_path):
    from dynid_env.experiment.log_import import check_units
    from dynid_env.model.robots import load_robot

    panda = load_robot("franka_panda")
    _jittery_log(tmp_path / "log.csv", rng=np.random.default_rng(5), deg=True)
    cols = {"q": {"columns": ["q1", "q2"], "unit": "rad"}}
    rec = load_foreign_csv(tmp_path / "log.csv", dict(JITTER_MAPPING, **cols))
    # a two-joint stand-in: a continuous joint, then the panda's joint 4 (its range excludes 0)
    limits = {k: getattr(panda.limits, k)[2:4].copy() for k in ("lower", "upper", "velocity", "effort")}
    limits["lower"][0], limits["upper"][0] = -np.inf, np.inf
    two = type("Two", (), {"limits": type("L", (), limits)(), "n_dof": 2, "joint_names": ["j1", "panda_joint4"]})()
    with pytest.raises(RecordingError, match=r"joint 2 \('panda_joint4'\): q reaches -103.1 rad, range \[-3.14, "
                                             r"0\]; is it in degrees\? set unit = 'deg' in \[q\]"):
        check_units(rec, two)
    ok = load_foreign_csv(tmp_path / "log.csv", dict(JITTER_MAPPING, q={"columns": ["q1", "q2"], "unit": "deg"}))
    check_units(ok, two)
