"""Design -> collect -> identify -> validate, once through the network backend and once directly.

The loopback RobotServer runs the same PyBullet arm with the same seeded sensor
noise, so the network run must reproduce the direct run exactly (which is
stronger than "within noise"), and both must identify the arm.
"""

from __future__ import annotations

import numpy as np
import pytest

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.controllers import ComputedTorque
from dynid_env.design.optimizer import design_trajectory
from dynid_env.experiment.runner import run_experiment
from dynid_env.identification.identify import identify, resolve_model
from dynid_env.validation.torque_validation import validate_model
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.backends.network.server import RobotServer
from dynid_env.processing.pipeline import ProcessingSettings
from dynid_env.model.robots import load_robot
from dynid_env.trajectory.fourier import TrajectoryLimits

PERIOD = 4.0
NOISE = (0.5, 0.05)  # torque-sensor noise std (N*m)
BACKEND = dict(control_dt=0.004, torque_noise_std=NOISE)


def collect(backend, trajectory, robot, seed, coulomb_eps):
    # The same controller on both paths: left to "auto", the direct run would smooth its Coulomb
    # feedforward like the simulated arm and the network run (a real arm, as far as it knows) not.
    controller = ComputedTorque(robot)
    controller.coulomb_eps = coulomb_eps
    return run_experiment(backend, trajectory, periods=3, seed=seed, log_rate=50.0, model=robot,
                          controller=controller)


@pytest.mark.slow
def test_pipeline_through_the_network_matches_the_direct_backend():
    robot = load_robot("planar2")
    pm = resolve_model("planar2", "paper")
    design = design_trajectory(pm, "cond", limits=TrajectoryLimits.from_model(robot.limits), n_harmonics=3,
                               period=PERIOD, rate=50.0, starts=1, seed=0, maxiter=100)
    settings = ProcessingSettings(period=PERIOD, skip_periods=1, cutoff_hz=5.0, derivative="reference")
    sigma2 = np.square(NOISE)

    with PyBulletBackend(model=robot, **BACKEND) as direct:
        eps = direct.coulomb_eps_per_joint
        rec_direct = collect(direct, design.trajectory, robot, seed=5, coulomb_eps=eps)
        val_direct = collect(direct, design.trajectory, robot, seed=6, coulomb_eps=eps)
    with RobotServer(model=robot, **BACKEND) as server, NetworkBackend(address=server.address, model=robot) as net:
        rec_net = collect(net, design.trajectory, robot, seed=5, coulomb_eps=eps)
        val_net = collect(net, design.trajectory, robot, seed=6, coulomb_eps=eps)
    assert rec_net.metadata["backend"] == "network" and rec_net.metadata["deterministic"] is False

    np.testing.assert_array_equal(rec_net.q, rec_direct.q)
    np.testing.assert_array_equal(rec_net.tau_measured, rec_direct.tau_measured)
    assert "truth_q" in rec_direct.extras and "truth_q" not in rec_net.extras  # a real robot knows no truth
    res_direct = identify(rec_direct, pm, settings, "wls", sigma2=sigma2)
    res_net = identify(rec_net, pm, settings, "wls", sigma2=sigma2)
    np.testing.assert_allclose(res_net.theta, res_direct.theta, rtol=1e-12, atol=1e-14)

    # Both identify the arm: the well-excited gravity parameters p4, p5 within 3 % of the truth.
    truth = pm.theta
    np.testing.assert_allclose(res_net.theta[3:5], truth[3:5], rtol=0.03)
    v_net = validate_model(pm, res_net.theta, val_net)
    v_direct = validate_model(pm, res_direct.theta, val_direct)
    np.testing.assert_allclose(v_net.rms, v_direct.rms, rtol=1e-10)
    assert np.all(v_net.rms < 3 * np.asarray(NOISE))
