"""The check every later figure depends on: measured torque = the identification model's torque.

Driving the PyBullet backend along a designed trajectory with the sensors
ideal, the measured torques must equal ``model.inverse_dynamics(q, dq, ddq,
model.theta)`` (friction with sgn) to an RMS <= 1e-3 of each joint's torque
range, using the simulated accelerations; the model comes from the lead's
URDF parser, PyBullet from its own -- two independent implementations.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from trajectory_helpers import excitation

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.runner import run_experiment


def _sensor_velocity(rec, dt=1e-3):
    """The velocity a reading belongs to: the mean over the step it was taken on (the sensor model of
    pybullet_backend.py), from the recorded start velocity and mean acceleration of that step."""
    return rec.dq + 0.5 * dt * rec.extras["truth_ddq"]


def _rms_over_range(rec, model, ddq, dq=None):
    tau_model = model.inverse_dynamics(rec.q, _sensor_velocity(rec) if dq is None else dq, ddq)
    span = rec.tau_measured.max(axis=0) - rec.tau_measured.min(axis=0)
    return np.sqrt(np.mean((rec.tau_measured - tau_model) ** 2, axis=0)) / span


@pytest.mark.slow
def test_planar2_paper_trajectory_consistency(planar2):
    traj = excitation(2, 20.0)  # the paper's 0.05 Hz, 5 harmonics
    with PyBulletBackend(model=planar2, encoder_counts=None) as backend:
        rec = run_experiment(backend, traj, periods=1, log_rate=100.0)
    rel = _rms_over_range(rec, planar2, rec.extras["truth_ddq"])
    assert np.all(rel <= 1e-3), rel
    # the sensor reads the model's torque for the simulated motion: agreement is to rounding,
    # which checks PyBullet's rigid-body dynamics against the model's regressor
    assert np.all(rel <= 1e-10), rel
    # with the reference's accelerations (what a user has without differentiating) the
    # residual is dominated by tracking, still a few 1e-3 at most
    assert np.all(_rms_over_range(rec, planar2, rec.ddq_ref) <= 3e-3)


def test_kuka_consistency(kuka):
    traj = excitation(7, 2.0, vmax=1.0, amax=3.0, qmax=1.0)
    with PyBulletBackend(model=kuka) as backend:
        rec = run_experiment(backend, traj, periods=1, log_rate=1000.0)
    rel = _rms_over_range(rec, kuka, rec.extras["truth_ddq"])
    assert np.all(rel <= 1e-10), rel


def test_link_torque_matches_pybullet_inverse_dynamics(planar2):
    """Applied minus friction is what accelerates the links (PyBullet's own ID agrees to 1e-9);
    the sensor adds the model's friction to that, with sgn."""
    with PyBulletBackend(model=planar2, encoder_counts=None) as backend:
        state = backend.reset([0.4, -0.7], [1.0, -2.0])
        cid = backend._client._client
        fv, fc, eps = planar2.friction_viscous, planar2.friction_coulomb, backend.coulomb_eps_per_joint
        for k in range(200):
            tau = np.array([3.0 * np.sin(0.03 * k), 1.0 * np.cos(0.05 * k)])
            new = backend.step(tau)
            link = new.truth["tau_applied"] - new.truth["tau_friction"]
            ref = p.calculateInverseDynamics(backend._body, list(state.truth["q"]), list(state.truth["dq"]),
                                             list(new.truth["ddq"]), physicsClientId=cid)
            np.testing.assert_allclose(link, ref, atol=1e-9)
            dq = state.truth["dq"]
            # friction applied: Fv dq + Fc tanh(dq/eps) at the start of the step
            np.testing.assert_allclose(new.truth["tau_friction"], fv * dq + fc * np.tanh(dq / eps), atol=1e-12)
            # the sensor: PyBullet's inverse dynamics at the step's start position, mean velocity and
            # mean acceleration, plus the model's friction at that velocity
            mid = 0.5 * (dq + new.truth["dq"])
            ref_mid = p.calculateInverseDynamics(backend._body, list(state.truth["q"]), list(mid),
                                                 list(new.truth["ddq"]), physicsClientId=cid)
            np.testing.assert_allclose(new.tau_measured, np.asarray(ref_mid) + fv * mid + fc * np.sign(mid),
                                       atol=1e-9)
            np.testing.assert_array_equal(new.truth["tau_applied"], tau)
            state = new


def test_substeps_average_friction_and_keep_time(planar2):
    with PyBulletBackend(model=planar2, control_dt=5e-3, encoder_counts=None) as backend:
        assert backend.control_dt == 5e-3
        prev = backend.reset([0.3, 0.2])
        for k in range(10):
            st = backend.step([1.0, 0.2])
            if k < 9:
                prev = st
        assert st.t == pytest.approx(0.05)
        np.testing.assert_allclose(st.truth["tau_applied"], [1.0, 0.2])
        # five 1 ms physics steps: the reading is the mean over them, close to the model's
        # torque at the step's start with the mean acceleration (the state moves within the step)
        tau = planar2.inverse_dynamics(prev.truth["q"], prev.truth["dq"], st.truth["ddq"])[0]
        np.testing.assert_allclose(st.tau_measured, tau, atol=0.05)


def test_links_without_inertial_are_massless_like_the_model(tmp_path):
    """PyBullet gives a link with no <inertial> 1 kg; the model (URDF convention) none. The backend follows the model."""
    import warnings

    from dynid_env.model.robots import builtin_urdf_path, load_robot

    text = Path(builtin_urdf_path("planar2")).read_text().replace("</robot>", """
  <joint name="tool_joint" type="fixed"><parent link="link2"/><child link="tool"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/></joint>
  <link name="tool"><visual><geometry><sphere radius="0.02"/></geometry></visual></link>
</robot>""")
    path = tmp_path / "planar2_tool.urdf"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the model warns that 'tool' is massless: that is the point
        model = load_robot(str(path))
    theta = model.theta.copy()
    theta[[model.param_names.index(p) for p in ("FV1", "FC1", "FV2", "FC2")]] = 0.0
    with PyBulletBackend(model=model) as backend:
        assert backend._client.getDynamicsInfo(backend._body, 2)[0] == 0.0  # 'tool' (PyBullet said 1 kg)
        prev = backend.reset([0.3, -0.5], [0.5, 1.0])
        for k in range(100):
            s = backend.step([2.0 * np.sin(0.1 * k), 0.5])
            link = s.truth["tau_applied"] - s.truth["tau_friction"]  # what moved the links
            tau = model.inverse_dynamics(prev.truth["q"], prev.truth["dq"], s.truth["ddq"], theta)[0]
            np.testing.assert_allclose(link, tau, atol=1e-9)
            prev = s
