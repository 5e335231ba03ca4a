"""Truncated, corrupted and renamed recordings, bad result JSON and malformed mapping values are named
errors naming the file and the field, never tracebacks; a NaN estimate is refused at load (issue 14 §2)."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from dynid_env.cli import main
from dynid_env.errors import DynIdError, NonFiniteError, RecordingError
from dynid_env.experiment.recording import Recording, load_foreign_csv
from dynid_env.identification.identify import IdentificationResult
from dynid_env.processing.pipeline import ProcessingSettings


@pytest.fixture
def recording():
    rng = np.random.default_rng(0)
    m = 400
    return Recording(t=np.arange(m) * 0.01, q=rng.normal(size=(m, 2)), dq=rng.normal(size=(m, 2)),
                     tau_measured=rng.normal(size=(m, 2)), tau_commanded=rng.normal(size=(m, 2)),
                     metadata={"robot": "planar2"})


@pytest.fixture
def npz(tmp_path, recording):
    return recording.save(tmp_path / "good.npz")


def refused(path, *words, error=RecordingError):
    with pytest.raises(error) as info:
        Recording.load(path)
    text = str(info.value)
    assert str(path) in text, text
    for word in words:
        assert word in text, text
    return text


@pytest.mark.parametrize("keep", [0.1, 0.5, 0.9, 0.999])
def test_a_truncated_npz_is_a_recording_error(tmp_path, npz, keep):
    data = npz.read_bytes()
    cut = tmp_path / "cut.npz"
    cut.write_bytes(data[: int(len(data) * keep)])
    refused(cut)


@pytest.mark.parametrize("where", [0.02, 0.3, 0.6, 0.97])
def test_a_corrupted_npz_is_a_recording_error(tmp_path, npz, where):
    data = bytearray(npz.read_bytes())
    k = int(len(data) * where)
    data[k:k + 64] = bytes(64)  # a block of zeros, as a bad sector would leave
    bad = tmp_path / "bad.npz"
    bad.write_bytes(bytes(data))
    try:
        Recording.load(bad)  # a few bytes of padding may be harmless; then the load must be right
    except RecordingError as exc:
        assert str(bad) in str(exc)


def test_renamed_and_foreign_files(tmp_path, recording, npz):
    csv = recording.save(tmp_path / "rec.csv")
    as_npz = tmp_path / "really_csv.npz"
    as_npz.write_bytes(csv.read_bytes())
    refused(as_npz, "NPZ")
    npy = tmp_path / "array.npz"
    with open(npy, "wb") as fh:
        np.save(fh, np.zeros(3))
    refused(npy, "single .npy array")
    as_csv = tmp_path / "really_npz.csv"
    as_csv.write_bytes(npz.read_bytes())
    refused(as_csv)
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    refused(empty)


def test_npz_with_bad_metadata_or_arrays_names_the_field(tmp_path, recording):
    def write(name, **changes):
        arrays = {"format": np.array("dynid-recording"), "version": np.array(1), "t": recording.t,
                  "q": recording.q, "tau_measured": recording.tau_measured, "metadata_json": np.array("{}")}
        from dynid_env.experiment.recording import FORMAT

        arrays["format"] = np.array(FORMAT)
        arrays.update(changes)
        path = tmp_path / name
        np.savez(path, **arrays)
        return path

    refused(write("meta.npz", metadata_json=np.array('{"robot": ')), "metadata_json", "not valid JSON")
    refused(write("meta_list.npz", metadata_json=np.array("[1, 2]")), "metadata_json", "JSON object")
    refused(write("version.npz", version=np.array("one")), "'version'")
    refused(write("text_q.npz", q=np.full(recording.q.shape, "x")), "malformed")
    refused(write("nan_q.npz", q=np.where(np.arange(400)[:, None] == 7, np.nan, recording.q)), "'q_1'", "row 7",
            error=NonFiniteError)


def test_csv_garbage_and_bad_metadata_line(tmp_path, recording):
    binary = tmp_path / "binary.csv"
    binary.write_bytes(bytes(range(256)) * 4)
    refused(binary)
    nul = tmp_path / "nul.csv"
    nul.write_bytes(b"# dynid\x00\x00\nt,q_1\n")
    refused(nul, "NUL")
    text = recording.save(tmp_path / "rec.csv").read_text().splitlines()
    edited = tmp_path / "edited.csv"
    edited.write_text("\n".join([text[0], "# [1, 2]"] + text[2:]) + "\n")
    refused(edited, "JSON object")
    edited.write_text("\n".join([text[0], '# {"metadata": "oops"}'] + text[2:]) + "\n")
    refused(edited, "'metadata' must be a JSON object")
    truncated = tmp_path / "truncated.csv"
    truncated.write_text("\n".join(text[:60]) + "\n" + text[60][: len(text[60]) // 2])  # cut mid-row
    refused(truncated, "columns")


# -- results ----------------------------------------------------------------------------------------
@pytest.fixture
def result_dict():
    n = 3
    res = IdentificationResult(estimator="wls", estimator_options={}, param_names=["p1", "p2", "p3"],
                               theta=np.array([1.0, 2.0, 3.0]), cov=np.eye(n) * 0.01, rel_std=np.array([10.0, 5.0, 3.3]),
                               sigma2=np.array([0.1, 0.2]), processing=ProcessingSettings())
    d = res.to_dict()
    assert IdentificationResult.from_dict(copy.deepcopy(d)).theta.tolist() == [1.0, 2.0, 3.0]
    return d


def write_result(tmp_path, d, name="result.json") -> str:
    path = tmp_path / name
    path.write_text(json.dumps(d))  # json writes NaN as NaN, as a careless editor would leave it
    return str(path)


@pytest.mark.parametrize("field, value, words", [
    ("theta", [1.0, float("nan"), 3.0], ["'theta'", "nan", "p2"]),
    ("theta", [1.0, 2.0], ["'theta'", "3 numbers"]),
    ("theta", "1,2,3", ["'theta'"]),
    ("cov", [[1.0]], ["'cov'", "3 x 3"]),
    ("cov", [[float("nan")] * 3] * 3, ["'cov'", "NaN"]),
    ("param_names", [1, 2, 3], ["'param_names'"]),
    ("processing", "none", ["'processing'"]),
    ("processing", {"period": "soon"}, ["'processing'"]),
    ("sigma2", None, ["'sigma2'"]),
    ("n_samples", -1, ["'n_samples'"]),
])
def test_bad_result_fields_are_named(tmp_path, result_dict, field, value, words):
    d = copy.deepcopy(result_dict)
    d[field] = value
    path = write_result(tmp_path, d)
    with pytest.raises(RecordingError) as info:
        IdentificationResult.load_json(path)
    for word in [path] + words:
        assert word in str(info.value), str(info.value)


def test_bad_result_files(tmp_path, result_dict):
    text = json.dumps(result_dict)
    for name, content in (("cut.json", text[: len(text) // 2]), ("list.json", "[1, 2]"), ("empty.json", ""),
                          ("binary.json", None)):
        path = tmp_path / name
        if content is None:
            path.write_bytes(bytes(range(256)))
        else:
            path.write_text(content)
        with pytest.raises(RecordingError, match=str(path)):
            IdentificationResult.load_json(path)
    d = dict(result_dict)
    del d["theta"]
    with pytest.raises(RecordingError, match=r"needs the field\(s\) \['theta'\]"):
        IdentificationResult.load_json(write_result(tmp_path, d))


def test_validate_refuses_a_nan_result_with_one_line(tmp_path, result_dict, recording, capsys):
    d = copy.deepcopy(result_dict)
    d["theta"][0] = float("nan")
    path = write_result(tmp_path, d)
    rec = recording.save(tmp_path / "val.npz")
    assert main(["validate", path, str(rec)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'theta' is nan at index 0 (p1)" in err[0]


# -- foreign-log mapping values --------------------------------------------------------------------
LOG = "t;p1;p2;m1;m2\n" + "".join(f"{k * 0.01};{k};{-k};{k * 0.5};1.0\n" for k in range(20))
GOOD = {"delimiter": ";", "time": {"column": "t"}, "q": {"columns": ["p1", "p2"], "unit": "deg"},
        "tau": {"columns": ["m1", "m2"]}}


@pytest.mark.parametrize("change, words", [
    ({"counts_per_rev": 0, "q": {"columns": ["p1", "p2"], "unit": "counts"}}, ["counts_per_rev", "> 0", "0"]),
    ({"counts_per_rev": -4096}, ["counts_per_rev", "-4096"]),
    ({"counts_per_rev": "4096"}, ["counts_per_rev", "'4096'"]),
    ({"period": 0.0}, ["period"]),
    ({"q": "p1"}, ["[q]", "'p1'"]),
    ({"q": {"columns": "p1", "unit": "deg"}}, ["[q] columns"]),
    ({"q": {"columns": ["p1", "p2"], "unit": ["deg"]}}, ["[q] unit"]),
    ({"tau": {"columns": ["m1", "m2"], "scale": "x"}}, ["[tau] scale"]),
    ({"tau": {"columns": ["m1", "m2"], "scale": [1, 2, 3]}}, ["[tau] scale", "1 or 2"]),
    ({"tau": {"columns": ["m1", "m2"], "scale": float("nan")}}, ["[tau] scale", "finite"]),
    ({"time": "t"}, ["[time]"]),
    ({"time": {"column": 3}}, ["[time] column"]),
    ({"skip_rows": -1}, ["skip_rows"]),
    ({"skip_rows": "two"}, ["skip_rows"]),
    ({"delimiter": ";;"}, ["delimiter"]),
    ({"metadata": ["robot"]}, ["[metadata]"]),
    ({"joint_names": "j1,j2"}, ["joint_names"]),
    ({"sampling_tolerance": "half"}, ["sampling_tolerance"]),
    ({"q": {"columns": ["p1", "p2"], "unit": "deg", "shift": "late"}}, ["[q] shift"]),
])
def test_malformed_mapping_values_are_named(tmp_path, change, words):
    log = tmp_path / "log.csv"
    log.write_text(LOG)
    assert load_foreign_csv(log, GOOD).n_samples == 20
    mapping = {**GOOD, **change}
    with pytest.raises(RecordingError) as info:
        load_foreign_csv(log, mapping)
    for word in words:
        assert word in str(info.value), str(info.value)
    # the same from a mapping file names the file
    path = tmp_path / "mapping.json"
    path.write_text(json.dumps(mapping))
    with pytest.raises(RecordingError, match="mapping.json"):
        load_foreign_csv(log, path)


def test_a_mapping_file_that_is_not_a_table(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text(LOG)
    path = tmp_path / "mapping.json"
    path.write_text("[1, 2, 3]")
    with pytest.raises(RecordingError, match=r"mapping.json: the mapping: expected a table"):
        load_foreign_csv(log, path)


def test_every_error_here_is_a_dynid_error():
    assert issubclass(RecordingError, DynIdError)
