"""identify on a window with a Coulomb offset, the robust covariance, and validation of the held-out window
(Python API; the CLI route is in test_real_log_docs.py)."""

import json

import numpy as np
import pytest

from dynid_env.cli import main
from dynid_env.errors import InputError
from dynid_env.experiment.recording import Recording
from dynid_env.identification.identify import IdentificationResult, identify, parse_friction, resolve_model
from dynid_env.processing.pipeline import ProcessingSettings, process_recording
from dynid_env.validation.torque_validation import log_validation_settings, validate_model


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    """planar2 with a Coulomb offset, a non-periodic motion, white noise plus slow coloured noise, 40 s at 200 Hz."""
    model = resolve_model("planar2", "base", friction="viscous,coulomb,offset")
    rng = np.random.default_rng(0)
    t = np.arange(8000) / 200.0
    q = np.column_stack([0.9 * np.sin(1.1 * t) + 0.4 * np.sin(2.9 * t + 1), 0.8 * np.sin(1.7 * t) + 0.3 * np.cos(3.7 * t)])
    dq = np.gradient(q, t, axis=0)
    ddq = np.gradient(dq, t, axis=0)
    theta = model.theta.copy()
    off = [model.param_names.index("OFF1"), model.param_names.index("OFF2")]
    theta[off] = [0.3, -0.2]
    colour = np.cumsum(rng.normal(size=(t.size, 2)), axis=0) * 0.002  # a slow drift: residuals not white
    tau = model.regressor(q, dq, ddq) @ theta + rng.normal(scale=0.05, size=q.shape) + colour - colour.mean(0)
    rec = Recording(t=t, q=q, dq=dq, tau_measured=tau, metadata={"robot": "planar2"})
    path = tmp_path_factory.mktemp("log") / "rec.npz"
    rec.save(path)
    return model, theta, rec, path


def test_friction_terms_are_named_and_recorded():
    assert parse_friction("offset, coulomb,viscous") == ("viscous", "coulomb", "offset")
    with pytest.raises(InputError, match="unknown friction term 'ofset'; did you mean 'offset'"):
        parse_friction("viscous,coulomb,ofset")
    with pytest.raises(InputError, match="always has viscous and coulomb"):
        parse_friction("offset")
    with pytest.raises(InputError, match="no Coulomb offset"):
        resolve_model("planar2", "paper", friction="viscous,coulomb,offset")
    assert "OFF2" in resolve_model("planar2", "base", friction="viscous,coulomb,offset").param_names


def test_window_fit_and_held_out_validation(log):
    model, theta, rec, _ = log
    s = ProcessingSettings(average=False, derivative="measured", cutoff_hz=5.0)
    whole = process_recording(rec, s)
    res = identify(whole, model, s, "wls", window=(None, 28.0), covariance="robust")
    assert res.model["friction"] == ["viscous", "coulomb", "offset"]
    assert res.extras["windows"]["spans"][0][1] == pytest.approx(28.0)
    z = (res.theta - theta) / res.std
    assert np.abs(z).max() < 3.5
    white = np.array(res.extras["covariance"]["std_estimator"])
    assert np.median(res.std / white) > 1.5  # the drift makes the white-noise std too small
    res2 = IdentificationResult.from_dict(json.loads(json.dumps(res.to_dict())))
    assert res2.model["friction"] == res.model["friction"]
    v = validate_model(model, res.theta, process_recording(rec, log_validation_settings(s)), window=(28.0, None))
    assert v.span[0] == pytest.approx(28.0) and v.relative_error < 0.1
    assert v.to_dict()["window"][0] == pytest.approx(28.0)
    np.testing.assert_allclose(v.relative_error_per_joint,
                               np.linalg.norm(v.residuals, axis=0) / np.linalg.norm(v.tau, axis=0))
    with pytest.raises(InputError, match="covariance='robust' is for the least-squares estimators"):
        identify(whole, model, s, "rls", window=(None, 28.0), covariance="robust")
    with pytest.raises(InputError, match="without period averaging"):
        identify(rec, model, ProcessingSettings(period=10.0), "wls", window=(0, 5))


def test_cli_windows_and_validate_of_the_held_out_part(log, tmp_path, capsys):
    _, _, _, path = log
    out = tmp_path / "r.json"
    assert main(["identify", str(path), "--train", "0:30", "--test", "30:", "--friction", "viscous,coulomb,offset",
                 "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "trimmed at each end: Butterworth order 2 at 5 Hz settles in" in text and "held out [30, ) s" in text
    assert main(["validate", str(out), str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["window"][0] == pytest.approx(30.0) and set(doc["runs"]) == {"raw", "processed"}
    assert doc["runs"]["processed"]["relative_error"] < doc["runs"]["raw"]["relative_error"]
    assert main(["identify", str(path), "--train", "0:30", "--test", "20:", "-o", str(out)]) == 2
    assert "overlap" in capsys.readouterr().err
