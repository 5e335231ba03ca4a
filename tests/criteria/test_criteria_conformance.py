"""Conformance over every discovered criterion, and the checker catching broken ones."""

import numpy as np
import pytest

from dynid_env.plugins import PluginHost
from dynid_env.plugins.checks_criterion import CriterionCheckError, check_criterion, parametrize_with_checks
from dynid_env.plugins.criterion import Criterion
from dynid_env.errors import UnknownOptionError

HOST = PluginHost()
NAMES = HOST.criteria.names()


def test_every_table1_criterion_is_discovered():
    for name in ("armstrong", "cond", "gautier_khalil", "presse_gautier", "dopt", "hadamard",
                 "goal_attainment", "cond_dopt"):
        assert name in NAMES


@parametrize_with_checks([HOST.criteria.get(name) for name in NAMES])
def test_discovered_criterion_conforms(criterion, check):
    check()


def test_an_instance_is_checked_with_its_options():
    check_criterion(HOST.criteria.get("cond_dopt")(omega2=-60.0))


@pytest.mark.parametrize("name", NAMES)
def test_unknown_option_names_the_close_match(name):
    cls = HOST.criteria.get(name)
    if not cls.defaults:
        with pytest.raises(UnknownOptionError, match="unknown option 'omega'"):
            cls(omega=1)
        return
    key = next(iter(cls.defaults))
    with pytest.raises(UnknownOptionError, match=f"did you mean {key!r}"):
        cls(**{key + "x": 1})


class _WrongGradient(Criterion):
    name = "wrong_gradient"

    def evaluate(self, W, *, Sigma=None):
        return float(np.linalg.cond(W))

    def gradient(self, W, *, Sigma=None):
        return np.ones_like(W)


class _HigherIsBetter(Criterion):
    name = "higher_is_better"

    def evaluate(self, W, *, Sigma=None):
        return -float(np.linalg.cond(W))


class _ReturnsNaN(Criterion):
    name = "nan_on_singular"

    def evaluate(self, W, *, Sigma=None):
        s = np.linalg.svd(W, compute_uv=False)
        return float(s[0] / s[-1]) if s[-1] > 1e-12 * s[0] else float("nan")


class _SwallowsOptions(Criterion):
    name = "swallows"

    def __init__(self, **kw):
        self.options = {}

    def evaluate(self, W, *, Sigma=None):
        return float(np.linalg.cond(W))


def _logdet(W, Sigma, power):
    """-log det(W' Sigma^power W) for power in (-1, 0, +1); Sigma 1-D (per row) or 2-D."""
    S = None if (Sigma is None or power == 0) else np.asarray(Sigma, dtype=float)
    if S is None:
        A = W.T @ W
    elif S.ndim == 1:
        A = W.T @ (W * S[:, None] ** power)
    else:
        A = W.T @ (np.linalg.solve(S, W) if power < 0 else S @ W)
    sign, logdet = np.linalg.slogdet(A)
    return float("inf") if sign <= 0 else -float(logdet)


class _NaNGradient(Criterion):
    name = "nan_gradient"

    def evaluate(self, W, *, Sigma=None):
        return float(np.linalg.cond(W))

    def gradient(self, W, *, Sigma=None):
        return np.full_like(W, np.nan)


class _GradientOffBy(Criterion):
    """The right D-optimality gradient times (1 + error): 10 % and 1 % must both be caught."""

    name = "gradient_off"
    error = 0.1

    def evaluate(self, W, *, Sigma=None):
        return _logdet(W, None, 0)

    def gradient(self, W, *, Sigma=None):
        return -2.0 * W @ np.linalg.inv(W.T @ W) * (1.0 + self.error)


class _GradientOffByOnePercent(_GradientOffBy):
    name = "gradient_off_1pc"
    error = 0.01


class _IgnoresSigma(Criterion):
    name = "ignores_sigma"
    needs_sigma = True

    def evaluate(self, W, *, Sigma=None):
        return _logdet(W, None, 0)


class _SigmaNotInverse(Criterion):
    name = "sigma_not_inverse"
    needs_sigma = True

    def evaluate(self, W, *, Sigma=None):
        return _logdet(W, Sigma, +1)  # W' Sigma W instead of W' Sigma^-1 W


class _FiniteOnSingular(Criterion):
    name = "finite_on_singular"

    def evaluate(self, W, *, Sigma=None):
        s = np.linalg.svd(W, compute_uv=False)
        return float(s[0] / max(s[-1], 1e-3 * s[0]))  # clipped: a finite value for a singular W


def test_the_right_sigma_use_passes():
    class Right(_SigmaNotInverse):
        name = "sigma_right"

        def evaluate(self, W, *, Sigma=None):
            return _logdet(W, Sigma, -1)

    check_criterion(Right)


@pytest.mark.parametrize("cls, match", [
    (_WrongGradient, "gradient does not match"),
    (_NaNGradient, r"gradient has \d+ non-finite entries"),
    (_GradientOffBy, r"gradient does not match .*relative error 0\.09"),
    (_GradientOffByOnePercent, "gradient does not match"),
    (_HigherIsBetter, "lower-is-better"),
    (_ReturnsNaN, "NaN"),
    (_FiniteOnSingular, r"rank-deficient W gave .*expected \+inf"),
    (_IgnoresSigma, "neither its value .* nor its constraints change with Sigma"),
    (_SigmaNotInverse, "Sigma used in place of its inverse"),
    (_SwallowsOptions, "accepted silently"),
])
def test_checker_catches_broken_criteria(cls, match):
    with pytest.raises(CriterionCheckError, match=match):
        check_criterion(cls)
