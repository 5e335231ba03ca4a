"""PyBulletBackend(model=robot.with_theta(theta')) simulates theta', not the URDF."""

import os
import tempfile

import numpy as np
import pybullet as p
import pytest

from dynid_env.backends.bullet.reference import inverse_dynamics_gravity, rigid_body_theta
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.errors import ModelError
from dynid_env.model.base_parameters import random_states
from dynid_env.model.robots import load_robot

from consistency_helpers import random_consistent_theta


def _temp_files():
    return {f for f in os.listdir(tempfile.gettempdir()) if f.startswith("dynid-model-")}


def test_changed_theta_gives_its_own_inverse_dynamics():
    robot = load_robot("kuka_iiwa")
    changed = robot.with_theta(random_consistent_theta(robot, seed=4))
    before = _temp_files()
    backend = PyBulletBackend(model=changed)
    try:
        assert _temp_files() == before  # the temporary URDF is gone once loaded
        cid, body = backend._cid, backend._body
        p.setGravity(*inverse_dynamics_gravity(p, body, changed.gravity, cid), physicsClientId=cid)
        q, dq, ddq = random_states(robot, 20, np.random.default_rng(1))
        pb = np.array([p.calculateInverseDynamics(body, q[i].tolist(), dq[i].tolist(), ddq[i].tolist(),
                                                  physicsClientId=cid) for i in range(20)])
    finally:
        backend.close()
    ours = robot.regressor(q, dq, ddq) @ rigid_body_theta(changed)
    assert np.abs(pb - ours).max() <= 1e-6 * np.abs(ours).max()
    urdf = robot.regressor(q, dq, ddq) @ rigid_body_theta(robot)
    assert np.abs(pb - urdf).max() > 1e-2 * np.abs(urdf).max()  # it is not the URDF's arm


def test_simulated_acceleration_is_the_models_forward_dynamics():
    robot = load_robot("planar2")
    theta = random_consistent_theta(robot, seed=5)
    theta[[10, 11, 22, 23]] = 0.0  # no friction: one physics step per control step, exact from rest
    changed = robot.with_theta(theta)
    backend = PyBulletBackend(model=changed)
    try:
        q0, tau = np.array([0.3, -0.7]), np.array([2.0, 0.5])
        backend.reset(q0)
        ddq = backend.step(tau).truth["ddq"]
    finally:
        backend.close()
    expected = changed.forward_dynamics(q0[None], np.zeros((1, 2)), tau[None])[0]
    np.testing.assert_allclose(ddq, expected, rtol=1e-6)
    assert not np.allclose(ddq, robot.forward_dynamics(q0[None], np.zeros((1, 2)), tau[None])[0], rtol=1e-3)


def test_inconsistent_theta_is_refused_naming_the_link():
    robot = load_robot("planar2")
    theta = robot.theta.copy()
    theta[21] = -0.5  # link 2 mass
    with pytest.raises(ModelError, match=f"link {robot.link_names[1]!r}"):
        PyBulletBackend(model=robot.with_theta(theta))


def test_unchanged_model_loads_its_own_urdf():
    robot = load_robot("planar2")
    backend = PyBulletBackend(model=robot.with_theta(robot.theta))
    try:
        assert backend._urdf_path == robot.urdf_path
    finally:
        backend.close()
