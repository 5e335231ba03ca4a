"""`dynid collect`: trajectory JSON -> recording, progress on stderr, clear errors."""

from __future__ import annotations

import numpy as np
import pytest
from trajectory_helpers import excitation

from dynid_env.cli import main
from dynid_env.cli.collect import parse_noise
from dynid_env.errors import InputError
from dynid_env.experiment.recording import Recording


def test_collect_writes_a_recording_with_progress(tmp_path, capsys):
    traj = tmp_path / "traj.json"
    excitation(2, 1.0).save_json(traj)
    out = tmp_path / "rec.npz"
    assert main(["collect", str(traj), "-o", str(out), "--periods", "2", "--noise-var", "paper", "--seed", "1"]) == 0
    captured = capsys.readouterr()
    assert "period 1/2 done" in captured.err and "period 2/2 done" in captured.err
    assert "wrote" in captured.out and "200 samples x 2 joints, 2 periods at 100 Hz" in captured.out
    rec = Recording.load(out)
    assert rec.metadata["noise"] == "paper" and rec.metadata["seed"] == 1
    np.testing.assert_allclose(rec.metadata["torque_noise_std"], np.sqrt([5.0832, 0.0499]))


def test_collect_csv_pid_and_rates(tmp_path, capsys):
    traj = tmp_path / "traj.json"
    excitation(2, 1.0).save_json(traj)
    out = tmp_path / "rec.csv"
    assert main(["collect", str(traj), "-o", str(out), "--controller", "pid", "--control-rate", "500",
                 "--log-rate", "50", "--encoder-counts", "off", "--quiet"]) == 0
    assert capsys.readouterr().err == ""
    rec = Recording.load(out)
    assert rec.n_samples == 50 and rec.metadata["control_rate"] == 500.0


def test_collect_errors_are_one_line(tmp_path, capsys):
    assert main(["collect", str(tmp_path / "missing.json"), "-o", str(tmp_path / "r.npz")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no trajectory file" in err[0]
    traj = tmp_path / "traj.json"
    excitation(3, 1.0).save_json(traj)
    assert main(["collect", str(traj), "-o", str(tmp_path / "r.npz")]) == 2
    assert "3 joints" in capsys.readouterr().err


def test_parse_noise():
    assert parse_noise("off", 2) == [0.0, 0.0]
    assert parse_noise("0.5", 3) == [0.5] * 3
    assert parse_noise("1,2", 2) == [1.0, 2.0]
    with pytest.raises(InputError):
        parse_noise("1,2,3", 2)
    with pytest.raises(InputError):
        parse_noise("paper", 7)


def test_collect_saves_the_partial_recording_when_stopped(tmp_path, capsys, monkeypatch):
    import dynid_env.experiment.runner as experiment
    from dynid_env.errors import BackendError

    real = experiment.run_experiment

    def stopping(backend, trajectory, **kwargs):
        rec = real(backend, trajectory, **kwargs)
        rec.metadata.update(complete=False, stop_reason="BackendError: link lost")
        exc = BackendError("link lost")
        exc.partial_recording = rec
        raise exc

    monkeypatch.setattr(experiment, "run_experiment", stopping)
    traj = tmp_path / "traj.json"
    excitation(2, 1.0).save_json(traj)
    out = tmp_path / "rec.npz"
    assert main(["collect", str(traj), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "saved the partial recording (100 samples, marked incomplete)" in err and "link lost" in err
    assert Recording.load(out).metadata["complete"] is False


def test_collect_refuses_an_unsafe_trajectory_before_any_motion(tmp_path, capsys):
    from dynid_env.cli import main
    from dynid_env.trajectory.fourier import FourierTrajectory

    fast = FourierTrajectory(a=[[6.0], [0.0]], b=[[0.0], [0.0]], q0=[0.0, 0.0], period=20.0)  # |dq| = 6 > 5.2
    path = fast.save_json(tmp_path / "fast.json")
    out = tmp_path / "rec.npz"
    assert main(["collect", str(path), "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "velocity" in err and "joint 1" in err
    assert not out.exists()  # nothing moved, nothing recorded


def test_collect_network_backend_needs_an_address(tmp_path, capsys):
    from dynid_env.cli import main
    from dynid_env.trajectory.fourier import FourierTrajectory

    path = FourierTrajectory(a=[[0.1], [0.1]], b=[[0.0], [0.0]], q0=[0.0, 0.0], period=20.0).save_json(tmp_path / "t.json")
    assert main(["collect", str(path), "-o", str(tmp_path / "r.npz"), "--backend", "network"]) == 2
    assert "--address" in capsys.readouterr().err
