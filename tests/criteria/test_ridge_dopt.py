"""The ridge-relaxed D-optimality that D-optimal designs search with first (criteria/d_optimality.py)."""

import numpy as np
import pytest

from dynid_env.criteria import BUILTIN_CRITERIA
from dynid_env.criteria.d_optimality import RELAXATION_RIDGE, DOptimality, RidgeDOptimality
from dynid_env.errors import InputError
from dynid_env.plugins.checks_criterion import criterion_checks


def _w(seed=0, rows=60, scales=(1e-3, 1.0, 30.0, 1e3, 0.2)):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(rows, len(scales))) * np.asarray(scales)


def _closed_form(W, ridge, Sigma=None):
    A = W.T @ (W if Sigma is None else W / np.asarray(Sigma)[:, None])
    sign, logdet = np.linalg.slogdet(A + ridge * np.diag(np.diag(A)))
    assert sign > 0
    return -logdet


@pytest.mark.parametrize("ridge", [0.0, 0.05, RELAXATION_RIDGE, 4.0])
def test_value_is_minus_log_det_of_the_ridged_information(ridge):
    W = _w()
    sigma = np.random.default_rng(1).uniform(0.5, 2.0, W.shape[0])
    assert RidgeDOptimality(ridge=ridge).evaluate(W) == pytest.approx(_closed_form(W, ridge), rel=1e-12, abs=1e-9)
    assert RidgeDOptimality(ridge=ridge).evaluate(W, Sigma=sigma) == pytest.approx(_closed_form(W, ridge, sigma),
                                                                                   rel=1e-12, abs=1e-9)


def test_ridge_zero_is_f2_and_a_large_ridge_tends_to_the_column_norms():
    W = _w(rows=40, scales=(1.0, 2.0, 0.5, 3.0))
    assert RidgeDOptimality(ridge=0.0).evaluate(W) == pytest.approx(DOptimality().evaluate(W), abs=1e-10)
    # log det(A + r Diag A) - N log r -> sum log A_gg as r grows: the gap shrinks like 1/r
    colnorms = -np.sum(np.log(np.sum(W * W, axis=0)))
    gaps = [abs(RidgeDOptimality(ridge=r).evaluate(W) + W.shape[1] * np.log(r) - colnorms) for r in (10.0, 100.0, 1e3)]
    assert gaps[0] > gaps[1] > gaps[2] and gaps[2] < 1e-2


def test_scale_free_in_the_columns_units():
    W = _w()
    c = np.array([1e4, 1e-3, 2.0, 1e-2, 7.0])
    r = RidgeDOptimality()
    assert r.evaluate(W * c) == pytest.approx(r.evaluate(W) - 2.0 * np.sum(np.log(c)), abs=1e-9)


def test_gradient_matches_central_differences():
    W = _w(seed=3)
    r = RidgeDOptimality(ridge=0.3)
    g = r.gradient(W)
    rng = np.random.default_rng(4)
    for _ in range(3):
        E = rng.normal(size=W.shape) * np.abs(W).max(axis=0) * 1e-6
        fd = (r.evaluate(W + E) - r.evaluate(W - E)) / 2.0
        assert np.sum(g * E) == pytest.approx(fd, rel=1e-6)


def test_zero_column_is_rank_deficient_not_nan():
    W = _w()
    W[:, 2] = 0.0
    r = RidgeDOptimality()
    assert r.evaluate(W) == np.inf
    assert not np.any(r.gradient(W))


def test_passes_the_plugin_checks_and_stays_finite_where_f2_is_infinite():
    checks = dict(criterion_checks(RidgeDOptimality))
    for name, run in checks.items():
        if name != "rank deficient":
            run()
    # the one check it fails by design: a relaxation scores a duplicated column as strongly
    # correlated, not as infinitely bad, so the search can cross such points
    W = _w()
    W[:, -1] = W[:, 0]
    assert np.isfinite(RidgeDOptimality().evaluate(W)) and DOptimality().evaluate(W) == np.inf


def test_rejects_a_negative_or_non_numeric_ridge():
    with pytest.raises(InputError, match="ridge"):
        RidgeDOptimality(ridge=-0.1)
    with pytest.raises(InputError, match="ridge"):
        RidgeDOptimality(ridge="big")


def test_only_d_optimality_has_a_relaxation():
    relaxed = DOptimality().relaxation()
    assert isinstance(relaxed, RidgeDOptimality) and relaxed.ridge == RELAXATION_RIDGE
    others = [cls for cls in BUILTIN_CRITERIA if cls is not DOptimality]
    assert others and all(cls().relaxation() is None for cls in others)
