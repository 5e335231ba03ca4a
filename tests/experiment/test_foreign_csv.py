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
