"""State derivatives of regressors used by the design gradients: closed form vs complex step vs differences."""

import numpy as np
import pytest

from dynid_env.errors import InputError
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.model.regressor_derivatives import _generic, _planar2_paper, regressor_state_derivatives


def states(n, m=25, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, (m, n)), rng.uniform(-2, 2, (m, n)), rng.uniform(-4, 4, (m, n))


def test_paper_closed_form_matches_complex_step():
    pm = Planar2PaperModel()
    q, dq, ddq = states(2)
    Y1, D1 = _planar2_paper(q, dq, ddq, 0.05)
    Y2, D2 = _generic(pm, q, dq, ddq, 0.05)
    np.testing.assert_allclose(Y1, pm.regressor(q, dq, ddq, sign_eps=0.05), atol=1e-14)
    np.testing.assert_allclose(D1, D2, atol=1e-12)


def test_generic_derivatives_of_a_urdf_model_match_central_differences():
    from dynid_env.model.robots import load_robot

    model = load_robot("planar2")
    q, dq, ddq = states(2, m=5)
    _, D = regressor_state_derivatives(model, q, dq, ddq, sign_eps=0.1)
    h = 1e-6
    for k in range(3):
        for j in range(2):
            plus = [s.copy() for s in (q, dq, ddq)]
            minus = [s.copy() for s in (q, dq, ddq)]
            plus[k][:, j] += h
            minus[k][:, j] -= h
            fd = (model.regressor(*plus, sign_eps=0.1) - model.regressor(*minus, sign_eps=0.1)) / (2 * h)
            np.testing.assert_allclose(D[k * 2 + j], fd, atol=1e-6)


def test_exact_sign_has_no_derivative():
    with pytest.raises(InputError, match="sign_eps > 0"):
        regressor_state_derivatives(Planar2PaperModel(), *states(2), sign_eps=0.0)


@pytest.mark.parametrize("name", ["kuka_iiwa", "franka_panda"])
@pytest.mark.parametrize("extras", [False, True])
def test_compiled_reverse_mode_state_gradient_equals_the_complex_step(name, extras, monkeypatch):
    """The kernel's adjoint of the Newton-Euler regressor gives sum(G * dY/ds) for every state
    component, as the 3n complex-step copies do (with rotor inertia and Coulomb offset columns too)."""
    from dynid_env.design import state_gradient as sg
    from dynid_env.model import compiled_regressor
    from dynid_env.model.robots import load_robot

    if not compiled_regressor.enabled():
        pytest.skip(f"this run uses the numpy code: {compiled_regressor.status()}")
    model = load_robot(name, rotor_inertia=extras, coulomb_offset=extras)
    q, dq, ddq = states(model.n_dof, m=30, seed=3)
    G = np.random.default_rng(4).normal(size=(30, model.n_dof, model.n_params))
    h = compiled_regressor.compiled_state_gradient(model, q, dq, ddq, G, sign_eps=0.05)
    assert h.shape == (3 * model.n_dof, 30)
    monkeypatch.setenv(compiled_regressor.DISABLE_ENV, "1")  # the complex step (numpy regressor)
    ref = sg.state_gradient(model, q, dq, ddq, G, sign_eps=0.05)
    np.testing.assert_allclose(h, ref, rtol=0, atol=1e-10 * np.abs(ref).max())
