"""``dynid identify``'s truth column for a PyBullet recording is the arm PyBullet simulated: pybullet_data's
xarm6 has two links whose inertia tensor breaks the triangle inequality, which PyBullet zeroes on load,
so the URDF's values are not the truth there (they put ZZ2R 10 standard deviations off; issue 17)."""

import warnings
from types import SimpleNamespace

import numpy as np

from dynid_env.backends.bullet.reference import pybullet_inverse_dynamics
from dynid_env.cli.identify import simulated_truth
from dynid_env.identification.identify import resolve_model
from dynid_env.model.base_parameters import random_states
from dynid_env.model.urdf import InertiaWarning


def _xarm6():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InertiaWarning)
        return resolve_model("xarm6", "base")


def test_the_truth_of_a_pybullet_recording_is_the_arm_pybullet_simulated():
    model = _xarm6()
    result = SimpleNamespace(truth=model.theta.copy(), extras={})
    note = simulated_truth(result, model, [SimpleNamespace(metadata={"backend": "pybullet"})])
    assert "link2, link3" in note and result.extras["truth"] == {"simulated_zero_inertia": ["link2", "link3"]}
    q, dq, ddq = random_states(model.model, 50, np.random.default_rng(0))
    friction = model.model.friction_viscous * dq + model.model.friction_coulomb * np.sign(dq)
    simulated = pybullet_inverse_dynamics(model.model, q, dq, ddq) + friction
    np.testing.assert_allclose(model.regressor(q, dq, ddq) @ result.truth, simulated, atol=1e-9)
    assert not np.allclose(model.regressor(q, dq, ddq) @ model.theta, simulated, atol=1e-3)  # the URDF's is not


def test_other_sources_keep_the_urdf_values():
    model = _xarm6()
    for metadata in ({"backend": "network"}, {"source": "model"}, {}):
        result = SimpleNamespace(truth=model.theta.copy(), extras={})
        assert simulated_truth(result, model, [SimpleNamespace(metadata=metadata)]) is None
        np.testing.assert_array_equal(result.truth, model.theta)
    consistent = resolve_model("kuka_iiwa", "base")
    result = SimpleNamespace(truth=consistent.theta.copy(), extras={})
    assert simulated_truth(result, consistent, [SimpleNamespace(metadata={"backend": "pybullet"})]) is None
