"""The regressor checked against an independent engine: PyBullet's inverse dynamics."""

import warnings

import numpy as np
import pytest

from dynid_env.model.base_parameters import random_states
from dynid_env.backends.bullet.reference import compare_with_pybullet, pybullet_inverse_dynamics, rigid_body_theta
from dynid_env.model.robots import load_robot
from dynid_env.model.urdf import InertiaWarning


@pytest.mark.parametrize("name", ["planar2", "kuka_iiwa", "franka_panda"])
def test_regressor_times_theta_equals_pybullet(bullet, name, regressor_code):
    model = load_robot(name)
    rng = np.random.default_rng(0)
    q, dq, ddq = random_states(model, 40, rng)
    dq *= 2.0
    ours = model.regressor(q, dq, ddq) @ rigid_body_theta(model)
    ref = pybullet_inverse_dynamics(model, q, dq, ddq, client=bullet)
    rel = np.abs(ours - ref).max() / np.abs(ref).max()
    assert rel <= 1e-8, rel


def test_xarm_matches_pybullet_once_its_bad_inertias_are_zeroed_like_pybullet(bullet, regressor_code):
    # Two of xarm6's inertia tensors break the triangle inequality; PyBullet sets
    # them to zero on load, we keep them and warn.  Zeroing them in our model too
    # must give PyBullet's torques exactly.
    with pytest.warns(InertiaWarning) as record:
        model = load_robot("xarm6")
    assert ["link2" in str(w.message) for w in record] == [True, False]
    bad = [j for j in model.joints if not j.body.is_physically_consistent()]
    assert [j.link_name for j in bad] == ["link2", "link3"]
    for j in bad:
        j.body.inertia_com[:] = 0.0
    model = model.with_theta(model._nominal_theta())
    rng = np.random.default_rng(1)
    q, dq, ddq = random_states(model, 30, rng)
    ours = model.regressor(q, dq, ddq) @ rigid_body_theta(model)
    ref = pybullet_inverse_dynamics(model, q, dq, ddq, client=bullet)
    assert np.abs(ours - ref).max() / np.abs(ref).max() <= 1e-8


def test_compare_with_pybullet_reports_agreement():
    report = compare_with_pybullet(load_robot("planar2"), n_samples=20)
    assert report["relative_error"] < 1e-12 and report["max_abs_torque"] > 1.0


def test_friction_columns():
    model = load_robot("planar2")
    q = np.zeros((3, 2))
    dq = np.array([[1.5, -2.0], [0.0, 0.0], [-0.5, 3.0]])
    tau_friction = model.inverse_dynamics(q, dq, np.zeros((3, 2))) - model.inverse_dynamics(q, np.zeros((3, 2)), np.zeros((3, 2)))
    # gravity at q = 0 is zero; only friction and velocity-product terms remain: check joint 1 analytically
    fv, fc = model.friction_viscous, model.friction_coulomb
    expected_friction = fv * dq + fc * np.sign(dq)
    Y = model.regressor(q, dq, np.zeros((3, 2)))
    cols = np.r_[model._col("FV"), model._col("FC")]
    np.testing.assert_allclose(Y[:, :, cols] @ model.theta[cols], expected_friction)
    assert tau_friction.shape == (3, 2)


def test_prismatic_joint_against_pybullet(bullet, rp_urdf, regressor_code):
    urdf = rp_urdf
    model = load_robot(urdf)
    assert [j.kind for j in model.joints] == ["revolute", "prismatic", "revolute"]
    rng = np.random.default_rng(3)
    q, dq, ddq = random_states(model, 25, rng)
    ours = model.regressor(q, dq, ddq) @ rigid_body_theta(model)
    ref = pybullet_inverse_dynamics(model, q, dq, ddq, client=bullet)
    assert np.abs(ours - ref).max() / np.abs(ref).max() <= 1e-8


@pytest.mark.parametrize("name", ["planar2", "kuka_iiwa", "prismatic"])
def test_small_batch_path_equals_the_vectorised_one(name, tmp_path):
    # model.regressor takes a float path for a few samples (controllers, per-step rewards)
    from dynid_env.model.regressor import small_batch_regressor, standard_regressor

    if name == "prismatic":
        urdf = tmp_path / "p.urdf"
        urdf.write_text("""<robot name="p">
          <link name="b"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial></link>
          <joint name="j1" type="prismatic"><parent link="b"/><child link="l1"/><origin rpy="0.2 0.1 0"/><axis xyz="0 0 1"/>
            <limit lower="-1" upper="1" velocity="1" effort="10"/></joint>
          <link name="l1"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
          <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0.2 0 0"/><axis xyz="0 1 0"/>
            <limit lower="-3" upper="3" velocity="5" effort="10"/></joint>
          <link name="l2"><inertial><origin xyz="0.1 0.02 0"/><mass value="0.5"/><inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0.001" ixz="0" iyz="0"/></inertial></link>
        </robot>""")
        model = load_robot(urdf, rotor_inertia=True, coulomb_offset=True)
    else:
        model = load_robot(name)
    q, dq, ddq = random_states(model, 3, np.random.default_rng(5))
    np.testing.assert_allclose(small_batch_regressor(model, q, dq, ddq), standard_regressor(model, q, dq, ddq), atol=1e-12)
    np.testing.assert_allclose(model.regressor(q[:1], dq[:1], ddq[:1], sign_eps=0.1),
                               standard_regressor(model, q[:1], dq[:1], ddq[:1], sign_eps=0.1), atol=1e-12)
