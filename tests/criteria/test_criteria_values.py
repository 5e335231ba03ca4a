"""Criterion values against closed forms, gradients against finite differences, formulations."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dynid_env.criteria import (Armstrong, Condition, CondDOptimality, DOptimality, GautierKhalil, GoalAttainment,
                      Hadamard, PresseGautier)
from dynid_env.errors import InputError, ShapeError


def orthogonal_w(rows=60, scales=(1.0, 2.0, 4.0), seed=0):
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((rows, len(scales))))
    return Q * np.asarray(scales)


def test_cond_armstrong_dopt_closed_forms():
    W = orthogonal_w(scales=(1.0, 2.0, 4.0))
    assert Condition().evaluate(W) == pytest.approx(4.0)
    assert Armstrong().evaluate(W) == pytest.approx(1.0)
    # -log det(W^T W / s2) with orthogonal columns = -sum log(scale^2 / s2)
    s2 = 0.25
    expected = -np.sum(np.log(np.array([1.0, 4.0, 16.0]) / s2))
    assert DOptimality().evaluate(W, Sigma=np.full(60, s2)) == pytest.approx(expected)
    assert DOptimality().evaluate(W, Sigma=np.eye(60) * s2) == pytest.approx(expected)
    assert DOptimality().evaluate(W) == pytest.approx(-np.log(64.0))


def test_weighted_and_hadamard_closed_forms():
    W = orthogonal_w(scales=(1.0, 2.0, 4.0))
    # columns orthogonal: Hadamard gap is zero; column-norm ratio 4
    assert Hadamard().evaluate(W) == pytest.approx(0.0, abs=1e-12)
    assert GautierKhalil(omega1=2.0, omega2=3.0).evaluate(W) == pytest.approx(2 * 4 + 3 * 4)
    assert PresseGautier(omega1=1.0, omega2=5.0).evaluate(W) == pytest.approx(4 + 5 / 1.0)
    # mixing columns keeps norms but breaks orthogonality: Hadamard > 0
    V = W @ np.array([[1, 0.5, 0], [0, 1, 0], [0, 0, 1.0]])
    assert Hadamard().evaluate(V) > 0.01


def test_goal_attainment_value_and_weights():
    W = orthogonal_w(scales=(1.0, 2.0, 4.0))
    f1, f2 = 4.0, -np.log(64.0)
    crit = GoalAttainment(goal_cond=2.0, goal_dopt=-5.0)
    assert crit.evaluate(W) == pytest.approx(max((f1 - 2) / 2, (f2 + 5) / 5))
    crit = GoalAttainment(goal_cond=2.0, goal_dopt=-5.0, weight_cond=1.0, weight_dopt=10.0)
    assert crit.evaluate(W) == pytest.approx(max(f1 - 2, (f2 + 5) / 10))


def test_cond_dopt_is_inf_when_the_embedded_constraint_fails():
    W = orthogonal_w(scales=(1.0, 2.0, 4.0))
    f2 = -np.log(64.0)
    assert CondDOptimality(omega2=f2 + 0.1).evaluate(W) == pytest.approx(4.0)
    assert CondDOptimality(omega2=f2 - 0.1).evaluate(W) == np.inf
    form = CondDOptimality(omega2=f2 - 0.1).formulation()
    aux = form.initial_aux(W)
    assert form.report(W, aux)["F2 <= omega2"] == pytest.approx(-0.1)
    # the epigraph objective equals log cond at the initial bounds
    assert form.objective(W, aux) == pytest.approx(np.log(4.0), abs=1e-8)
    assert np.all(form.constraints(W, aux)[:-1] >= 0)


def test_rank_deficient_w_is_inf_not_nan():
    W = orthogonal_w()
    W[:, 2] = W[:, 0]
    for crit in (Condition(), Armstrong(), DOptimality(), Hadamard(), PresseGautier(), GautierKhalil()):
        assert crit.evaluate(W) == np.inf


@pytest.mark.parametrize("bad, err", [
    (np.zeros((3, 5)), ShapeError),            # fewer rows than columns
    (np.zeros(5), ShapeError),
    (np.array([[1.0, np.nan], [0, 1], [1, 1]]), InputError),
])
def test_bad_w_raises(bad, err):
    with pytest.raises(err):
        Condition().evaluate(bad)


def test_bad_sigma_and_options_raise():
    W = orthogonal_w()
    with pytest.raises(ShapeError, match="np.tile"):
        DOptimality().evaluate(W, Sigma=np.ones(7))
    with pytest.raises(InputError, match="> 0"):
        DOptimality().evaluate(W, Sigma=-np.ones(60))
    with pytest.raises(InputError, match="omega1 >= 0"):
        GautierKhalil(omega1=-1.0)
    with pytest.raises(InputError, match="goal_cond >= 1"):
        GoalAttainment(goal_cond=0.5)


@pytest.mark.parametrize("crit", [Armstrong(), Condition(), GautierKhalil(omega2=0.5), PresseGautier(),
                                  DOptimality(), Hadamard(), GoalAttainment(goal_cond=1.5, goal_dopt=-10.0)],
                         ids=lambda c: c.name)
def test_gradients_match_central_differences(crit):
    rng = np.random.default_rng(3)
    W = rng.standard_normal((40, 4)) @ np.diag([1.0, 2.0, 3.0, 5.0])
    S = rng.uniform(0.5, 2.0, 40)
    g = crit.gradient(W, Sigma=S)
    for _ in range(3):
        D = rng.standard_normal(W.shape)
        h = 1e-6
        fd = (crit.evaluate(W + h * D, Sigma=S) - crit.evaluate(W - h * D, Sigma=S)) / (2 * h)
        assert np.sum(g * D) == pytest.approx(fd, rel=1e-5, abs=1e-8)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_criteria_invariant_to_row_order(seed):
    rng = np.random.default_rng(seed)
    W = rng.standard_normal((30, 3))
    S = rng.uniform(0.5, 2.0, 30)
    p = rng.permutation(30)
    for crit in (Condition(), DOptimality(), Hadamard(), GautierKhalil()):
        assert crit.evaluate(W[p], Sigma=S[p]) == pytest.approx(crit.evaluate(W, Sigma=S), rel=1e-10)
