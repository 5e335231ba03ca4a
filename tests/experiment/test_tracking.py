"""dynid collect reports the tracking error as the torque it stands for, and warns when it is large
against the noise left after averaging (issue 17 §6)."""

import numpy as np
import pytest
from trajectory_helpers import excitation

from dynid_env.cli import main
from dynid_env.errors import InputError
from dynid_env.experiment.recording import Recording
from dynid_env.experiment.tracking import tracking_report
from dynid_env.model.robots import load_robot


def _recording(offset, dq_offset=None):
    model = load_robot("planar2")
    traj = excitation(2, 2.0)
    t = np.arange(400) / 200.0
    q_ref, dq_ref, ddq_ref = traj.sample(t)
    q = q_ref + np.asarray(offset)
    dq = None if dq_offset is None else dq_ref + np.asarray(dq_offset)
    tau = model.inverse_dynamics(q, dq_ref if dq is None else dq, ddq_ref)
    rec = Recording(t=t, q=q, dq=dq, tau_measured=tau, q_ref=q_ref, dq_ref=dq_ref, ddq_ref=ddq_ref,
                    period_boundaries=np.array([0, 400]))
    return model, rec


def test_the_torque_a_tracking_error_stands_for_is_the_model_difference():
    model, rec = _recording([0.0, 0.0])
    report = tracking_report(rec, model, noise_std=[2.25, 0.22])
    np.testing.assert_array_equal(report.q_error_max, [0.0, 0.0])
    assert not report.large.any()
    model, rec = _recording([0.0, 0.02])  # a 20 mrad lag on joint 2
    report = tracking_report(rec, model, noise_std=[2.25, 0.22])
    expected = model.inverse_dynamics(rec.q, rec.dq_ref, rec.ddq_ref) - model.inverse_dynamics(
        rec.q_ref, rec.dq_ref, rec.ddq_ref)
    np.testing.assert_allclose(report.tau_error_rms, np.sqrt(np.mean(expected**2, axis=0)))
    np.testing.assert_allclose(report.threshold, 0.1 * np.array([2.25, 0.22]))  # one period
    assert report.large.tolist() == [False, True]  # joint 1 has 10x the sensor noise, so 10x the margin
    lines = report.lines(["shoulder", "elbow"])
    assert lines[0].startswith("tracking: max |q - q_ref| [0.   0.02] rad")
    assert any(line.startswith("warning: elbow tracks its reference") and "--derivative measured" in line
               for line in lines)


def test_a_velocity_error_counts_through_the_friction():
    """A light, friction-dominated link can hold its positions and miss its velocities: the
    velocity error stands for Fv (dq - dq_ref) (plus the Coulomb change), and is reported."""
    model, rec = _recording([0.0, 0.0], dq_offset=[0.0, 1.5])
    report = tracking_report(rec, model, noise_std=[2.25, 0.22])
    np.testing.assert_array_equal(report.q_error_max, [0.0, 0.0])
    np.testing.assert_allclose(report.dq_error_max, [0.0, 1.5], atol=1e-12)
    fv2 = float(model.friction_viscous[1])
    assert report.tau_error_rms[1] >= 1.5 * fv2 * 0.99 > 0  # at least the viscous part: Fv * 1.5 rad/s
    assert report.large.tolist() == [False, True]
    assert "max |dq - dq_ref| [0.  1.5] rad/s" in report.lines()[0]


def test_without_a_reference_the_report_is_refused():
    model, rec = _recording([0.0, 0.0])
    bare = Recording(t=rec.t, q=rec.q, tau_measured=rec.tau_measured)
    with pytest.raises(InputError, match="no reference"):
        tracking_report(bare, model)


def test_collect_prints_the_tracking_line(tmp_path, capsys):
    traj = tmp_path / "traj.json"
    excitation(2, 1.0).save_json(traj)
    assert main(["collect", str(traj), "-o", str(tmp_path / "rec.npz"), "--noise-var", "paper", "--quiet"]) == 0
    out = capsys.readouterr().out
    line = next(line for line in out.splitlines() if line.startswith("tracking:"))
    assert "threshold 10 % of the sensor noise left after averaging 1 period(s)" in line
    assert "warning:" not in out  # the computed-torque controller tracks planar2 well
