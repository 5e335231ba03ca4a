"""Conformance checks every excitation-design criterion must pass.

>>> from dynid_env.plugins.checks_criterion import check_criterion
>>> from dynid_env.criteria import Condition
>>> check_criterion(Condition)          # runs every check; raises CriterionCheckError listing the failures

The checks use small seeded random matrices (no robot).  Each is a named function of
:func:`criterion_checks`, so a test suite can run one test per check
(:func:`parametrize_with_checks`), and :func:`check_criterion` runs them all and reports every
failure, not only the first:

``name``            ``name`` is a non-empty string
``unknown option``  constructing with an unknown keyword raises :class:`~dynid_env.errors.UnknownOptionError`
``finite value``    a well-posed ``W`` (full column rank) gives a finite Python float, never NaN
``row order``       the value is invariant to the order of the rows (``Sigma`` permuted alike)
``lower is better`` making two columns nearly collinear does not lower the value
``rank deficient``  a rank-deficient ``W`` gives ``+inf`` or raises a :class:`~dynid_env.errors.DynIdError`
                    (a finite value or NaN fails)
``sigma``           for ``needs_sigma`` criteria: the value or the formulation's constraints change
                    with ``Sigma``, and more noise on some rows never lowers the value nor makes a
                    constraint easier to meet (this catches a criterion that ignores ``Sigma`` or
                    uses ``Sigma`` in place of its inverse); a 2-D diagonal ``Sigma`` gives the
                    value of its 1-D diagonal (or a named error)
``gradient``        a declared gradient has ``W``'s shape, is finite, and matches central finite
                    differences along random directions to a *relative* tolerance ``rtol``
                    (default 1e-4: a 1 % error fails)
``formulation``     ``formulation()``'s objective and constraints are finite at the well-posed ``W``
                    and their declared Jacobians (``W`` and auxiliary variables) match finite
                    differences to the same relative tolerance

Imports only the standard library at import time (numpy inside the functions).
"""

from __future__ import annotations

from dynid_env.errors import DynIdError, UnknownOptionError

__all__ = ["check_criterion", "criterion_checks", "parametrize_with_checks", "CriterionCheckError"]


class CriterionCheckError(DynIdError, AssertionError):
    """A criterion failed a conformance check; the message names the check(s)."""


class _Setup:
    """The criterion under test and the seeded test matrices."""

    def __init__(self, criterion, seed, rows, n_params, rtol):
        import numpy as np

        self.cls = criterion if isinstance(criterion, type) else type(criterion)
        self.inst = self.cls() if isinstance(criterion, type) else criterion
        self.name = getattr(self.cls, "name", "")
        self.where = f"criterion {self.name or self.cls.__name__!r}"
        self.rtol = rtol
        self.rng = np.random.default_rng(seed)
        # well-posed W: random orthogonal columns times large scales (so that statistical criteria
        # with the paper's targets, e.g. F4's F2 <= -75, are feasible at it), plus a little mixing
        Q, _ = np.linalg.qr(self.rng.standard_normal((rows, n_params)))
        self.W = Q @ np.diag(np.linspace(8e3, 12e3, n_params)) @ (
            np.eye(n_params) + 0.1 * self.rng.standard_normal((n_params, n_params)))
        self.Sigma = self.rng.uniform(0.5, 2.0, rows) if self.inst.needs_sigma else None

    def fail(self, msg):
        raise CriterionCheckError(f"{self.where}: {msg}")

    def value(self, M, S="default"):
        S = self.Sigma if isinstance(S, str) else S
        v = self.inst.evaluate(M, Sigma=S)
        if not isinstance(v, float):
            self.fail(f"evaluate must return a Python float, got {type(v).__name__}")
        if v != v:
            self.fail("evaluate returned NaN")
        return v


def _check_name(s):
    if not isinstance(s.name, str) or not s.name:
        s.fail("class attribute `name` must be a non-empty string")


def _check_unknown_option(s):
    try:
        s.cls(surely_not_an_option_xyz=1)
    except UnknownOptionError:
        pass
    except Exception as exc:  # noqa: BLE001 - any other type is a failure to report
        s.fail(f"an unknown keyword must raise UnknownOptionError, got {type(exc).__name__}: {exc}")
    else:
        s.fail("an unknown keyword argument was accepted silently")


def _check_finite_value(s):
    import math

    f0 = s.value(s.W)
    if not math.isfinite(f0):
        s.fail(f"value at a well-posed W is {f0!r}; expected a finite number")


def _check_row_order(s):
    import numpy as np

    f0 = s.value(s.W)
    perm = s.rng.permutation(s.W.shape[0])
    fp = s.value(s.W[perm], None if s.Sigma is None else s.Sigma[perm])
    if not np.isclose(fp, f0, rtol=1e-9, atol=1e-12):
        s.fail(f"value changed when the rows were reordered: {f0!r} vs {fp!r}")


def _check_lower_is_better(s):
    import numpy as np

    W = s.W
    bad = W.copy()
    bad[:, -1] = W[:, 0] * (np.linalg.norm(W[:, -1]) / np.linalg.norm(W[:, 0])) + 1e-3 * W[:, -1]
    f0, fb = s.value(W), s.value(bad)
    if not fb >= f0:
        s.fail(f"lower-is-better violated: nearly collinear columns scored {fb!r} < well-posed {f0!r}")


def _check_rank_deficient(s):
    import math

    singular = s.W.copy()
    singular[:, -1] = singular[:, 0]
    try:
        fs = s.inst.evaluate(singular, Sigma=s.Sigma)
    except DynIdError:
        return
    if fs != fs:
        s.fail("a rank-deficient W gave NaN; return +inf or raise a DynIdError")
    if not (isinstance(fs, float) and math.isinf(fs) and fs > 0):
        s.fail(f"a rank-deficient W gave {fs!r}; expected +inf or a DynIdError "
               f"(rank checks must come before any inverse)")


def _check_sigma(s):
    import numpy as np

    if not s.inst.needs_sigma:
        return
    W, S = s.W, s.Sigma
    # more noise on half of the rows never gives more information: the value may not drop and
    # no constraint (g >= 0 is met) may become easier to meet
    S_more = S * np.where(np.arange(S.size) % 2 == 0, 4.0, 1.0)
    f, f_more = s.value(W, S), s.value(W, S_more)
    form, form_more = s.inst.formulation(Sigma=S), s.inst.formulation(Sigma=S_more)
    aux = np.asarray(form.initial_aux(W), dtype=float).reshape(form.n_aux)
    c = np.asarray(form.constraints(W, aux), dtype=float)
    c_more = np.asarray(form_more.constraints(W, aux), dtype=float)
    tol = 1e-9 * max(1.0, abs(f))
    if f_more < f - tol:
        s.fail(f"more noise on some rows lowered (improved) the value from {f!r} to {f_more!r}: "
               f"is Sigma used in place of its inverse?")
    if c.size and np.any(c_more > c + 1e-9 * np.maximum(1.0, np.abs(c))):
        s.fail("more noise on some rows made a constraint easier to meet: is Sigma used in place of its inverse?")
    if abs(f_more - f) <= tol and np.allclose(c_more, c, rtol=1e-12, atol=1e-12):
        s.fail(f"declares needs_sigma but neither its value ({f!r}) nor its constraints change with Sigma")
    try:
        full = s.inst.evaluate(W, Sigma=np.diag(S))
    except DynIdError:
        return
    if not (isinstance(full, float) and np.isclose(full, f, rtol=1e-7, atol=1e-9)):
        s.fail(f"a 2-D diagonal Sigma gave {full!r}, its 1-D diagonal {f!r}")


def _check_gradient(s):
    import numpy as np

    g = s.inst.gradient(s.W, Sigma=s.Sigma)
    if g is None or g is NotImplemented:
        return
    g = np.asarray(g, dtype=float)
    if g.shape != s.W.shape:
        s.fail(f"gradient has shape {g.shape}, expected W's shape {s.W.shape}")
    if not np.isfinite(g).all():
        s.fail(f"gradient has {int((~np.isfinite(g)).sum())} non-finite entries at a well-posed W")
    _check_directional(s, "gradient", lambda M: s.value(M), g)


def _check_formulation(s):
    import numpy as np

    W, rng = s.W, s.rng
    form = s.inst.formulation(Sigma=s.Sigma)
    aux = np.asarray(form.initial_aux(W), dtype=float).reshape(form.n_aux)
    fo = form.objective(W, aux)
    if not np.isfinite(fo):
        s.fail(f"formulation objective at a well-posed W is {fo!r}")
    c = np.asarray(form.constraints(W, aux), dtype=float)
    if not np.isfinite(c).all():
        s.fail("formulation constraints are not finite at a well-posed W")
    og = form.objective_gradient(W, aux)
    if og is not None:
        gW, ga = og
        _check_directional(s, "formulation objective gradient", lambda M: form.objective(M, aux), np.asarray(gW))
        _check_aux(s, "formulation objective", lambda a: np.array([form.objective(W, a)]),
                   np.asarray(ga, dtype=float)[None], aux)
    if c.size:
        from dynid_env.plugins.criterion import RankOneRows

        JW, Ja = form.constraints_jacobian(W, aux)
        blocks = JW if isinstance(JW, (list, tuple)) else [JW]
        dense = np.concatenate([b.dense() if isinstance(b, RankOneRows) else np.asarray(b) for b in blocks])
        if dense.shape != (c.size,) + W.shape:
            s.fail(f"constraints_jacobian dW has shape {dense.shape}, expected {(c.size,) + W.shape}")
        D = rng.standard_normal(W.shape)
        h = 1e-6 * np.linalg.norm(W) / np.linalg.norm(D)
        fd = (np.asarray(form.constraints(W + h * D, aux)) - np.asarray(form.constraints(W - h * D, aux))) / (2 * h)
        an = np.tensordot(dense, D, axes=([1, 2], [0, 1]))
        _compare(s, "constraint Jacobian (W)", fd, an)
        _check_aux(s, "constraint Jacobian (aux)", lambda a: np.asarray(form.constraints(W, a)),
                   np.asarray(Ja, dtype=float).reshape(c.size, form.n_aux), aux)


_CHECKS = {
    "name": _check_name,
    "unknown option": _check_unknown_option,
    "finite value": _check_finite_value,
    "row order": _check_row_order,
    "lower is better": _check_lower_is_better,
    "rank deficient": _check_rank_deficient,
    "sigma": _check_sigma,
    "gradient": _check_gradient,
    "formulation": _check_formulation,
}


def criterion_checks(criterion, *, seed: int = 0, rows: int = 120, n_params: int = 5, rtol: float = 1e-4):
    """The checks as ``[(check name, callable), ...]``; each callable raises
    :class:`CriterionCheckError` on failure.  Arguments as for :func:`check_criterion`."""

    def bind(fn):
        # a fresh setup per check: checks do not share random state or a failed state
        return lambda: fn(_Setup(criterion, seed, rows, n_params, rtol))

    return [(name, bind(fn)) for name, fn in _CHECKS.items()]


def check_criterion(criterion, *, seed: int = 0, rows: int = 120, n_params: int = 5, rtol: float = 1e-4) -> None:
    """Run every check on a criterion class or instance; raise :class:`CriterionCheckError` listing
    every failed check.

    Parameters
    ----------
    criterion : Criterion subclass or instance
        A class is instantiated with its defaults; an instance is checked with its options.
    seed : int
        Seed of the random test matrices.
    rows, n_params : int
        Shape of the test ``W``.
    rtol : float
        Relative tolerance of the gradient and Jacobian checks (analytic against central
        differences, relative to the larger of the two).
    """
    failures = []
    for name, run in criterion_checks(criterion, seed=seed, rows=rows, n_params=n_params, rtol=rtol):
        try:
            run()
        except CriterionCheckError as exc:
            failures.append(f"[{name}] {exc}")
        except Exception as exc:  # noqa: BLE001 - a crash inside a check is a failure of that check
            failures.append(f"[{name}] raised {type(exc).__name__}: {exc}")
    if failures:
        raise CriterionCheckError(f"{len(failures)} check(s) failed:\n" + "\n".join(failures))


def parametrize_with_checks(criteria):
    """A ``pytest.mark.parametrize`` over ``(criterion, check)`` for every check of every criterion:

    >>> @parametrize_with_checks([Condition, DOptimality])     # doctest: +SKIP
    ... def test_conforms(criterion, check):
    ...     check()
    """
    import pytest

    params, ids = [], []
    for crit in criteria:
        label = getattr(crit, "name", None) or getattr(type(crit), "name", repr(crit))
        for name, run in criterion_checks(crit):
            params.append((crit, run))
            ids.append(f"{label}-{name.replace(' ', '_')}")
    return pytest.mark.parametrize("criterion, check", params, ids=ids)


def _check_directional(s, what, f, g):
    import numpy as np

    for _ in range(3):
        D = s.rng.standard_normal(s.W.shape)
        h = 1e-6 * np.linalg.norm(s.W) / np.linalg.norm(D)
        fd = (f(s.W + h * D) - f(s.W - h * D)) / (2 * h)
        _compare(s, what, np.array([fd]), np.array([np.sum(g * D)]))


def _check_aux(s, what, f, J, aux):
    import numpy as np

    if aux.size == 0:
        return
    d = s.rng.standard_normal(aux.size)
    h = 1e-6 * max(1.0, float(np.linalg.norm(aux)))
    fd = (f(aux + h * d) - f(aux - h * d)) / (2 * h)
    _compare(s, what, np.atleast_1d(fd), J @ d)


def _compare(s, what, fd, an):
    """Relative comparison, entry by entry; NaN anywhere fails (``err > tol`` is False for NaN)."""
    import numpy as np

    fd, an = np.asarray(fd, dtype=float), np.asarray(an, dtype=float)
    if not (np.isfinite(fd).all() and np.isfinite(an).all()):
        s.fail(f"{what}: non-finite values (analytic {an!r}, numeric {fd!r})")
    # relative to the larger of the two per entry, with a floor at 1e-8 of the largest entry so
    # that an entry that is zero in both is not compared to rounding noise
    scale = np.maximum(np.maximum(np.abs(fd), np.abs(an)), 1e-8 * max(np.abs(fd).max(), np.abs(an).max(), 1e-300))
    err = np.abs(fd - an) / scale
    if not (err <= s.rtol).all():
        s.fail(f"{what} does not match finite differences: analytic {an!r}, numeric {fd!r} "
               f"(relative error {float(err.max()):.3g} > rtol {s.rtol})")
