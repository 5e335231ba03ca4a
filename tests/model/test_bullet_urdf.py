"""URDFs whose meshes cannot be found (ROS package:// paths) still load into PyBullet, without geometry."""

import glob
import os
import tempfile

import numpy as np
import pybullet as p
import pytest

from dynid_env.model.base_parameters import random_states
from dynid_env.backends.bullet.urdf_loading import MissingGeometryWarning, load_urdf
from dynid_env.errors import BackendError
from dynid_env.backends.bullet.reference import pybullet_inverse_dynamics, rigid_body_theta
from dynid_env.model.robots import load_robot

from model_urdfs import REVOLUTE_PRISMATIC_CONTINUOUS

MESH = '<geometry><mesh filename="package://my_robot_description/meshes/{0}.stl"/></geometry>'


@pytest.fixture
def ros_urdf(tmp_path):
    """The revolute-prismatic-continuous test chain with ROS-style meshes that do not exist here."""
    text = REVOLUTE_PRISMATIC_CONTINUOUS
    for link in ("l1", "l2", "l3"):
        text = text.replace(f'<link name="{link}">', f'<link name="{link}"><visual>{MESH.format(link)}</visual>'
                                                     f'<collision>{MESH.format(link)}</collision>')
    path = tmp_path / "ros.urdf"
    path.write_text(text)
    return path


def _leftovers():
    return set(glob.glob(os.path.join(tempfile.gettempdir(), "dynid-no-geometry-*")))


def test_a_urdf_with_missing_meshes_is_simulated_without_geometry(ros_urdf, bullet):
    with pytest.raises(p.error):  # PyBullet alone refuses the file
        p.loadURDF(str(ros_urdf), useFixedBase=True, physicsClientId=bullet)
    model = load_robot(ros_urdf)
    q, dq, ddq = random_states(model, 20, np.random.default_rng(2))
    before = _leftovers()
    with pytest.warns(MissingGeometryWarning, match="without its visual and collision shapes"):
        ref = pybullet_inverse_dynamics(model, q, dq, ddq, client=bullet)
    assert _leftovers() == before  # the stripped copy is removed
    ours = model.regressor(q, dq, ddq) @ rigid_body_theta(model)
    assert np.abs(ours - ref).max() <= 1e-8 * np.abs(ref).max()


def test_the_pybullet_backend_runs_such_an_arm(ros_urdf):
    from dynid_env.backends.pybullet_backend import PyBulletBackend

    with pytest.warns(MissingGeometryWarning):
        backend = PyBulletBackend(model=load_robot(ros_urdf))
    try:
        backend.reset(np.zeros(3), seed=0)
        for _ in range(50):
            state = backend.step(np.zeros(3))
        assert np.all(np.isfinite(state.q)) and np.abs(state.q[0]) > 1e-6  # it falls under gravity
    finally:
        backend.close()


def test_a_file_pybullet_refuses_even_without_meshes_is_one_clear_error(ros_urdf):
    def refuse(path, **kwargs):
        raise p.error("Cannot load URDF file.")

    with pytest.raises(BackendError, match="not even without its meshes"):
        load_urdf(refuse, ros_urdf)
    plain = ros_urdf.with_name("plain.urdf")
    plain.write_text(REVOLUTE_PRISMATIC_CONTINUOUS)  # no geometry to strip: the first error is the answer
    with pytest.raises(BackendError, match="PyBullet could not load .*plain.urdf.*Cannot load URDF file"):
        load_urdf(refuse, plain)
