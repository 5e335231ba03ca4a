"""Conformance checks every excitation-design criterion must pass.

>>> from dynid_env.plugins.checks_criterion import check_criterion
>>> from dynid_env.criteria import Condition
>>> check_criterion(Condition)          # raises CriterionCheckError on the first failure

The checks use small seeded random matrices (no robot):

* ``name`` is a non-empty string; constructing with an unknown keyword raises
  :class:`~dynid_env.errors.UnknownOptionError` (a ``TypeError``);
* a well-posed ``W`` (full column rank) gives a finite Python float;
* the value is invariant to the order of the rows (``Sigma`` permuted alike);
* lower is better: making two columns nearly collinear does not lower the value;
* a rank-deficient ``W`` gives ``+inf`` or raises a :class:`~dynid_env.errors.DynIdError`, never NaN;
* a declared gradient (``gradient`` not returning ``None``) has ``W``'s shape and
  matches central finite differences along random directions;
* ``formulation()`` returns an object whose objective and constraints are
  finite at the well-posed ``W`` and whose declared Jacobians match finite
  differences too.

Imports only the standard library at import time (numpy inside the function).
"""

from __future__ import annotations

from dynid_env.errors import DynIdError, UnknownOptionError

__all__ = ["check_criterion", "CriterionCheckError"]


class CriterionCheckError(DynIdError, AssertionError):
    """A criterion failed a conformance check; the message names the check."""


def check_criterion(criterion, *, seed: int = 0, rows: int = 120, n_params: int = 5, rtol: float = 1e-4) -> None:
    """Run every check on a criterion class or instance; raise :class:`CriterionCheckError` on failure.

    Parameters
    ----------
    criterion : Criterion subclass or instance
        A class is instantiated with its defaults.
    seed : int
        Seed of the random test matrices.
    rows, n_params : int
        Shape of the test ``W``.
    rtol : float
        Relative tolerance of the gradient check.
    """
    import numpy as np

    cls = criterion if isinstance(criterion, type) else type(criterion)
    inst = cls() if isinstance(criterion, type) else criterion
    name = getattr(cls, "name", "")
    where = f"criterion {name or cls.__name__!r}"

    def fail(msg):
        raise CriterionCheckError(f"{where}: {msg}")

    if not isinstance(name, str) or not name:
        fail("class attribute `name` must be a non-empty string")
    try:
        cls(surely_not_an_option_xyz=1)
    except UnknownOptionError:
        pass
    except Exception as exc:  # noqa: BLE001 - any other type is a failure to report
        fail(f"an unknown keyword must raise UnknownOptionError, got {type(exc).__name__}: {exc}")
    else:
        fail("an unknown keyword argument was accepted silently")

    rng = np.random.default_rng(seed)
    # well-posed W: random orthogonal columns times large scales (so that statistical criteria
    # with the paper's targets, e.g. F4's F2 <= -75, are feasible at it), plus a little mixing
    Q, _ = np.linalg.qr(rng.standard_normal((rows, n_params)))
    W = Q @ np.diag(np.linspace(8e3, 12e3, n_params)) @ (np.eye(n_params) + 0.1 * rng.standard_normal((n_params, n_params)))
    Sigma = rng.uniform(0.5, 2.0, rows) if inst.needs_sigma else None

    def value(M, S=Sigma):
        v = inst.evaluate(M, Sigma=S)
        if not isinstance(v, float):
            fail(f"evaluate must return a Python float, got {type(v).__name__}")
        if v != v:
            fail("evaluate returned NaN")
        return v

    f0 = value(W)
    if not np.isfinite(f0):
        fail(f"value at a well-posed W is {f0!r}; expected a finite number")

    perm = rng.permutation(rows)
    fp = value(W[perm], None if Sigma is None else Sigma[perm])
    if not np.isclose(fp, f0, rtol=1e-9, atol=1e-12):
        fail(f"value changed when the rows were reordered: {f0!r} vs {fp!r}")

    bad = W.copy()
    bad[:, -1] = W[:, 0] * (np.linalg.norm(W[:, -1]) / np.linalg.norm(W[:, 0])) + 1e-3 * W[:, -1]
    fb = value(bad)
    if not fb >= f0:
        fail(f"lower-is-better violated: nearly collinear columns scored {fb!r} < well-posed {f0!r}")

    singular = W.copy()
    singular[:, -1] = singular[:, 0]
    try:
        fs = inst.evaluate(singular, Sigma=Sigma)
    except DynIdError:
        pass
    else:
        if fs != fs:
            fail("rank-deficient W gave NaN; return +inf or raise a DynIdError")

    g = inst.gradient(W, Sigma=Sigma)
    if g is not None and g is not NotImplemented:
        g = np.asarray(g, dtype=float)
        if g.shape != W.shape:
            fail(f"gradient has shape {g.shape}, expected W's shape {W.shape}")
        _check_directional(fail, "gradient", lambda M: value(M), g, W, rng, rtol)

    form = inst.formulation(Sigma=Sigma)
    aux = np.asarray(form.initial_aux(W), dtype=float).reshape(form.n_aux)
    fo = form.objective(W, aux)
    if not np.isfinite(fo):
        fail(f"formulation objective at a well-posed W is {fo!r}")
    c = np.asarray(form.constraints(W, aux), dtype=float)
    if not np.isfinite(c).all():
        fail("formulation constraints are not finite at a well-posed W")
    og = form.objective_gradient(W, aux)
    if og is not None:
        gW, ga = og
        _check_directional(fail, "formulation objective gradient", lambda M: form.objective(M, aux),
                           np.asarray(gW), W, rng, rtol)
        _check_aux(fail, "formulation objective", lambda a: np.array([form.objective(W, a)]),
                   np.asarray(ga, dtype=float)[None], aux, rng, rtol)
    if c.size:
        from dynid_env.plugins.criterion import RankOneRows

        JW, Ja = form.constraints_jacobian(W, aux)
        blocks = JW if isinstance(JW, (list, tuple)) else [JW]
        dense = np.concatenate([b.dense() if isinstance(b, RankOneRows) else np.asarray(b) for b in blocks])
        if dense.shape != (c.size,) + W.shape:
            fail(f"constraints_jacobian dW has shape {dense.shape}, expected {(c.size,) + W.shape}")
        D = rng.standard_normal(W.shape)
        h = 1e-6 * np.linalg.norm(W) / np.linalg.norm(D)
        fd = (np.asarray(form.constraints(W + h * D, aux)) - np.asarray(form.constraints(W - h * D, aux))) / (2 * h)
        an = np.tensordot(dense, D, axes=([1, 2], [0, 1]))
        _compare(fail, "constraint Jacobian (W)", fd, an, rtol)
        _check_aux(fail, "constraint Jacobian (aux)", lambda a: np.asarray(form.constraints(W, a)),
                   np.asarray(Ja, dtype=float).reshape(c.size, form.n_aux), aux, rng, rtol)


def _check_directional(fail, what, f, g, W, rng, rtol):
    import numpy as np

    for _ in range(3):
        D = rng.standard_normal(W.shape)
        h = 1e-6 * np.linalg.norm(W) / np.linalg.norm(D)
        fd = (f(W + h * D) - f(W - h * D)) / (2 * h)
        _compare(fail, what, np.array([fd]), np.array([np.sum(g * D)]), rtol)


def _check_aux(fail, what, f, J, aux, rng, rtol):
    import numpy as np

    if aux.size == 0:
        return
    d = rng.standard_normal(aux.size)
    h = 1e-6
    fd = (f(aux + h * d) - f(aux - h * d)) / (2 * h)
    _compare(fail, what, np.atleast_1d(fd), J @ d, rtol)


def _compare(fail, what, fd, an, rtol):
    import numpy as np

    scale = max(1.0, float(np.max(np.abs(fd))), float(np.max(np.abs(an))))
    err = float(np.max(np.abs(fd - an)))
    if err > rtol * scale:
        fail(f"{what} does not match finite differences: analytic {an!r}, numeric {fd!r} (error {err:.3g})")
