"""Recording: NPZ/CSV round trips and validation errors that name the column and the row."""

from __future__ import annotations

import numpy as np
import pytest

from dynid_env.errors import NonFiniteError, RecordingError, ShapeError
from dynid_env.experiment.recording import Recording


def _rec(m=40, n=2, **kw):
    rng = np.random.default_rng(0)
    t = np.arange(m) * 0.01
    q = rng.normal(size=(m, n))
    args = dict(t=t, q=q, dq=rng.normal(size=(m, n)), tau_measured=rng.normal(size=(m, n)),
                tau_commanded=rng.normal(size=(m, n)), q_ref=q + 1e-3, dq_ref=np.zeros((m, n)),
                ddq_ref=np.ones((m, n)), period_boundaries=[0, 20, 40], joint_names=["shoulder", "elbow"],
                metadata={"robot": "planar2", "seed": 3, "sigma": [0.1, np.float64(0.2)]},
                extras={"truth_ddq": rng.normal(size=(m, n))})
    args.update(kw)
    return Recording(**args)


@pytest.mark.parametrize("suffix", ["npz", "csv"])
def test_round_trip_is_exact(tmp_path, suffix):
    rec = _rec()
    path = rec.save(tmp_path / f"r.{suffix}")
    back = Recording.load(path)
    for name, arr in rec.columns().items():
        np.testing.assert_array_equal(back.columns()[name], arr, err_msg=name)
    np.testing.assert_array_equal(back.t, rec.t)
    assert back.period_boundaries.tolist() == [0, 20, 40]
    assert back.joint_names == ["shoulder", "elbow"]
    assert back.metadata == {"robot": "planar2", "seed": 3, "sigma": [0.1, 0.2]}


def test_optional_fields_may_be_missing(tmp_path):
    t = np.arange(5) * 0.1
    rec = Recording(t=t, q=np.zeros((5, 1)), tau_measured=np.ones((5, 1)))
    back = Recording.load(rec.save(tmp_path / "r.csv"))
    assert back.dq is None and back.q_ref is None and back.n_periods == 0
    assert back.sample_rate == pytest.approx(10.0)
    with pytest.raises(RecordingError, match="no period_boundaries"):
        back.by_period("q")


def test_validation_names_column_and_row():
    m = 40
    q = np.zeros((m, 2))
    q[17, 1] = np.nan
    q[30, 0] = np.inf
    with pytest.raises(NonFiniteError, match=r"column 'q_2' is nan at row 17; 2 row\(s\) hold NaN/inf in q: 17, 30"):
        _rec(q=q)
    t = np.arange(m) * 0.01
    t[12] = t[11]
    with pytest.raises(RecordingError, match="not strictly increasing: row 12"):
        _rec(t=t)
    t = np.arange(m) * 0.01
    t[25:] += 0.05
    with pytest.raises(RecordingError, match="gap between rows 24 and 25"):
        _rec(t=t)
    with pytest.raises(ShapeError, match=r"expected dq of shape \(40, 2\), got \(39, 2\)"):
        _rec(dq=np.zeros((39, 2)))
    with pytest.raises(RecordingError, match="period_boundaries"):
        _rec(period_boundaries=[0, 30, 20])


def test_small_jitter_is_accepted():
    t = np.arange(40) * 0.01 + np.random.default_rng(0).uniform(-1e-3, 1e-3, 40)
    assert _rec(t=t).n_samples == 40


def test_loading_rejects_other_files(tmp_path):
    (tmp_path / "x.csv").write_text("a,b\n1,2\n3,4\n")
    with pytest.raises(RecordingError, match="load_foreign_csv"):
        Recording.load(tmp_path / "x.csv")
    np.savez(tmp_path / "x.npz", a=np.zeros(3))
    with pytest.raises(RecordingError, match="not a dynid-env recording"):
        Recording.load(tmp_path / "x.npz")
    with pytest.raises(RecordingError, match=".npz or .csv"):
        Recording.load(tmp_path / "x.txt")


def test_native_csv_row_errors(tmp_path):
    path = _rec().save_csv(tmp_path / "r.csv")
    lines = path.read_text().splitlines()
    lines[10] = ",".join(lines[10].split(",")[:-1])  # data row 7 loses a column
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"data row 7 \(line 11\) has 16 columns, the header has 17"):
        Recording.load(path)


def test_select_periods():
    rec = _rec(m=60, period_boundaries=[0, 20, 40, 60])
    part = rec.select_periods(1)
    assert part.n_samples == 40 and part.period_boundaries.tolist() == [0, 20, 40]
    np.testing.assert_array_equal(part.q, rec.q[20:])
    np.testing.assert_array_equal(part.extras["truth_ddq"], rec.extras["truth_ddq"][20:])
    assert part.t[0] == rec.t[20] and part.metadata["selected_periods"] == [1, 3]
    assert rec.select_periods(0, 1).n_samples == 20
    with pytest.raises(RecordingError, match="0 <= start < stop <= 3"):
        rec.select_periods(2, 2)
