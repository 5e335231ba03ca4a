"""The real-like log generator: its defects are there, and the import undoes the ones it can."""

import json

import numpy as np
import pytest

from dynid_env.backends.synthetic_log import LogDefects, write_real_like_log
from dynid_env.errors import InputError, UnknownOptionError
from dynid_env.experiment.log_import import load_foreign_csv
from dynid_env.processing.pipeline import ProcessingSettings, process_recording


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return write_real_like_log(tmp_path_factory.mktemp("log"), seed=3)


def test_the_log_has_the_defects_of_a_real_logger(log):
    steps = np.diff(log.times)
    assert 0.69e-3 <= steps.min() < 0.75e-3 and 7e-3 < steps.max() <= 8.8e-3
    assert 0.005 < np.mean(steps > 1.5e-3) < 0.05  # skipped ticks
    assert 18_000 < log.info["rows"] < 21_000 and log.info["stale_rows"] > 300
    truth = json.loads(log.truth_path.read_text())
    assert truth["param_names"] == list(log.model.param_names) and truth["coulomb_offset"] is True
    offsets = log.theta[[log.model.param_names.index(f"OFF{j + 1}") for j in range(7)]]
    assert np.all(np.abs(offsets) > 0) and np.all(np.abs(offsets) <= 0.4)


def test_import_with_its_mapping_gives_a_uniform_recording_matching_the_truth(log):
    rec = load_foreign_csv(log.log_path, log.mapping_path, robot=log.robot)
    rep = rec.metadata["import"]
    assert rep["stale_rows"] == log.info["stale_rows"] and rep["shifts"] == {"tau": -0.004}
    assert rec.sample_rate == pytest.approx(1000.0) and rec.n_samples > 20_000
    p = process_recording(rec, ProcessingSettings(average=False, derivative="measured"))
    r = p.tau - p.filtered_regressor(log.model) @ log.theta
    rel = np.linalg.norm(r) / np.linalg.norm(p.tau)
    assert rel < 0.01  # noise 0.1 N m and ripple 0.15 N m against torques of tens of N m
    # without the shift the 4 ms delay leaves a clearly larger model error
    mapping = log.mapping_path.read_text().replace("shift = -0.004", "shift = 0.0")
    unshifted = log.mapping_path.with_name("unshifted.toml")
    unshifted.write_text(mapping)
    p0 = process_recording(load_foreign_csv(log.log_path, unshifted), ProcessingSettings(average=False,
                                                                                          derivative="measured"))
    r0 = p0.tau - p0.filtered_regressor(log.model) @ log.theta
    assert np.linalg.norm(r0) / np.linalg.norm(p0.tau) > 1.05 * rel


def test_a_clean_log_is_uniform_and_exact(tmp_path):
    clean = write_real_like_log(tmp_path, duration=2.0, periods=1.0, seed=1, defects=LogDefects.none())
    np.testing.assert_allclose(np.diff(clean.times), 1e-3, atol=1e-12)
    rec = load_foreign_csv(clean.log_path, clean.mapping_path)
    assert rec.metadata["import"]["stale_rows"] == 0
    with pytest.raises(UnknownOptionError):
        write_real_like_log(tmp_path, sede=1)
    with pytest.raises(InputError, match="positive"):
        write_real_like_log(tmp_path, duration=0)
