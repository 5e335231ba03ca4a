"""Numerical base parameters: same torques as the full model, expected counts."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from dynid_env.model.base_parameters import compute_base_parameters, random_states
from dynid_env.model.robots import load_robot

COUNTS = {"planar2": 10, "kuka_iiwa": 57, "franka_panda": 57}


@pytest.mark.parametrize("name", list(COUNTS))
def test_base_model_predicts_the_full_models_torques(name):
    model = load_robot(name)
    base = compute_base_parameters(model)
    assert base.n_params == COUNTS[name]
    rng = np.random.default_rng(7)
    q, dq, ddq = random_states(model, 200, rng)
    for _ in range(3):
        theta = rng.standard_normal(model.n_params)
        full = model.regressor(q, dq, ddq) @ theta
        reduced = base.regressor(q, dq, ddq) @ base.from_standard(theta)
        assert np.abs(full - reduced).max() <= 1e-10 * np.abs(full).max()


@pytest.mark.parametrize("rtol", [1e-6, 1e-10, 1e-12])
def test_rank_is_stable_over_the_tolerance(rtol):
    assert compute_base_parameters(load_robot("kuka_iiwa"), rtol=rtol).n_params == 57


def test_planar2_regrouping_is_the_textbook_one():
    base = compute_base_parameters(load_robot("planar2"))
    assert base.param_names == ["ZZ1R", "MX1R", "MY1", "FV1", "FC1", "ZZ2", "MX2", "MY2", "FV2", "FC2"]
    assert base.expressions[0] == "ZZ1R = ZZ1 + 0.09*M2"      # L1^2 M2, L1 = 0.3
    assert base.expressions[1] == "MX1R = MX1 + 0.3*M2"
    assert "XX1" in base.unidentifiable and "M1" in base.unidentifiable


def test_full_rank_of_the_base_regressor():
    model = load_robot("kuka_iiwa")
    base = compute_base_parameters(model)
    W = base.observation_matrix(*random_states(model, 300, np.random.default_rng(2)))
    assert np.linalg.matrix_rank(W) == base.n_params


@settings(max_examples=30, deadline=None)
@given(a=st.floats(-10, 10), b=st.floats(-10, 10), seed=st.integers(0, 2**32 - 1))
def test_regressor_is_linear_in_theta(a, b, seed):
    model = load_robot("planar2")
    rng = np.random.default_rng(seed)
    q, dq, ddq = random_states(model, 5, rng)
    t1, t2 = rng.standard_normal((2, model.n_params))
    lhs = model.inverse_dynamics(q, dq, ddq, a * t1 + b * t2)
    rhs = a * model.inverse_dynamics(q, dq, ddq, t1) + b * model.inverse_dynamics(q, dq, ddq, t2)
    np.testing.assert_allclose(lhs, rhs, atol=1e-9 * (1 + np.abs(lhs).max()))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_base_parameters_are_invariant_to_the_null_space(seed):
    # adding a null-space direction of W to theta changes no torque and no beta
    model = load_robot("planar2")
    base = compute_base_parameters(model)
    rng = np.random.default_rng(seed)
    theta = rng.standard_normal(model.n_params)
    null = np.zeros(model.n_params)
    d = rng.integers(len(base.dependent))
    null[base.dependent[d]] = 1.0
    null[base.index] = -base.K[:, d]
    np.testing.assert_allclose(base.from_standard(theta + null), base.from_standard(theta), atol=1e-12)
    q, dq, ddq = random_states(model, 10, rng)
    np.testing.assert_allclose(model.inverse_dynamics(q, dq, ddq, theta + null), model.inverse_dynamics(q, dq, ddq, theta), atol=1e-10)
