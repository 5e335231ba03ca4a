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
