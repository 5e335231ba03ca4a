"""The paper's 9-parameter model of planar2 against the rigid-body model."""

import numpy as np
import pytest

from dynid_env.errors import InputError, ShapeError
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.model.robots import load_robot


def test_paper_model_equals_rigid_body_model_on_planar2():
    model = load_robot("planar2")
    pm = Planar2PaperModel.for_robot(model)
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.uniform(-3, 3, (3, 500, 2))
    np.testing.assert_allclose(pm.inverse_dynamics(q, dq, ddq, pm.true_params),
                               model.inverse_dynamics(q, dq, ddq), rtol=0, atol=1e-12)


def test_mass_matrix_entries_are_the_papers():
    # M11 = p1 + 2 p2 c2, M12 = p3 + p2 c2, M22 = p3 -- via the rigid-body model's M(q)
    model = load_robot("planar2")
    p = Planar2PaperModel.for_robot(model).true_params
    q = np.array([[0.3, -1.1], [2.0, 0.4]])
    M = model.mass_matrix(q)
    c2 = np.cos(q[:, 1])
    np.testing.assert_allclose(M[:, 0, 0], p[0] + 2 * p[1] * c2, atol=1e-14)
    np.testing.assert_allclose(M[:, 0, 1], p[2] + p[1] * c2, atol=1e-14)
    np.testing.assert_allclose(M[:, 1, 0], M[:, 0, 1], atol=1e-14)
    np.testing.assert_allclose(M[:, 1, 1], p[2], atol=1e-14)


def test_gravity_columns_are_sin_q1_and_sin_q12():
    model = load_robot("planar2")
    p = Planar2PaperModel.for_robot(model).true_params
    q = np.array([[0.7, 0.2]])
    tau = model.inverse_dynamics(q, np.zeros((1, 2)), np.zeros((1, 2)))
    np.testing.assert_allclose(tau[0], [p[3] * np.sin(0.7) + p[4] * np.sin(0.9), p[4] * np.sin(0.9)], atol=1e-14)


def test_planar2_parameters_are_of_the_papers_scale():
    p = Planar2PaperModel().true_params
    assert p[3] == pytest.approx(4.05, rel=0.02)   # (m1+m2) g d1
    assert p[4] == pytest.approx(1.26, rel=0.04)   # m2 g d2
    assert p[2] == pytest.approx(0.033, rel=0.08)  # m2 d2^2
    np.testing.assert_allclose(p[5:], [0.07, 0.25, 0.03, 0.09])


def test_from_standard_refuses_off_axis_centres_of_mass():
    model = load_robot("planar2")
    theta = model.theta.copy()
    theta[model.param_names.index("MY2")] = 0.01
    with pytest.raises(InputError, match="MY2"):
        Planar2PaperModel.for_robot(model).from_standard(theta, param_names=model.param_names)


def test_paper_regressor_smoothing_and_shapes():
    pm = Planar2PaperModel()
    Y = pm.regressor(np.zeros((4, 2)), np.full((4, 2), 0.01), np.zeros((4, 2)), sign_eps=0.01)
    np.testing.assert_allclose(Y[:, 0, 6], np.tanh(1.0))
    with pytest.raises(ShapeError, match=r"expected q of shape \(n, 2\), got \(4, 3\)"):
        pm.regressor(np.zeros((4, 3)), np.zeros((4, 3)), np.zeros((4, 3)))
