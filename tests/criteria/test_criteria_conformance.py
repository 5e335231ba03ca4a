"""Conformance over every discovered criterion, and the checker catching broken ones."""

import numpy as np
import pytest

from dynid_env.plugins import PluginHost
from dynid_env.plugins.checks_criterion import CriterionCheckError, check_criterion
from dynid_env.plugins.criterion import Criterion
from dynid_env.errors import UnknownOptionError

HOST = PluginHost()
NAMES = HOST.criteria.names()


def test_every_table1_criterion_is_discovered():
    for name in ("armstrong", "cond", "gautier_khalil", "presse_gautier", "dopt", "hadamard",
                 "goal_attainment", "cond_dopt"):
        assert name in NAMES


@pytest.mark.parametrize("name", NAMES)
def test_discovered_criterion_conforms(name):
    check_criterion(HOST.criteria.get(name))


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


@pytest.mark.parametrize("cls, match", [
    (_WrongGradient, "gradient does not match"),
    (_HigherIsBetter, "lower-is-better"),
    (_ReturnsNaN, "NaN"),
    (_SwallowsOptions, "accepted silently"),
])
def test_checker_catches_broken_criteria(cls, match):
    with pytest.raises(CriterionCheckError, match=match):
        check_criterion(cls)
