"""Conformance checks every estimator plugin must pass (public, like scikit-learn's ``check_estimator``).

>>> from dynid_env.plugins.checks_estimator import check_estimator
>>> check_estimator(WeightedLeastSquares)        # doctest: +SKIP  (a class or an instance)

The checks build small identification problems that carry *both* the matrices and the time series
(torque-driven pendulums with viscous and Coulomb friction, coupled through their inertia in the
two-joint problem; the models live here, so the checker needs nothing from the rest of
dynid_env).  Each check is named (:func:`estimator_checks`) so that a test suite can run one test
per check (:func:`parametrize_with_checks`); :func:`check_estimator` runs them all and reports
every failure, not only the first:

``contract``       a subclass of ``Estimator`` with a non-empty ``name``; keyword-only
                   hyperparameters; unknown ones raise ``UnknownOptionError``
``not fitted``     ``predict`` before ``fit`` raises ``NotFittedError``
``input type``     ``fit`` refuses something that is not ``IdentificationData``
``fit``            ``fit`` returns the estimator; learned attributes have the documented shapes;
                   ``cov_`` is finite and positive semi-definite
``recovery``       noise-free data are fitted to ``recovery_rtol`` (relative, per parameter),
                   without and with ``Sigma``
``immutability``   the data are unchanged after ``fit`` and ``predict`` (the arrays of
                   ``IdentificationData`` are read-only views: writing into them raises)
``sigma``          for ``sigma_weighted`` estimators: weighting by ``Sigma`` equals scaling the
                   rows of ``W`` and ``tau`` by ``Sigma^{-1/2}`` with unit variances (catches an
                   estimator that ignores ``Sigma`` or uses it in place of its inverse)
``monte carlo``    a seeded noisy Monte Carlo (:data:`MC_TRIALS` fits of the two-joint problem with
                   per-joint variances 100 times apart, ``Sigma`` given): every fit finite; for
                   each parameter the bias is below ``4`` standard errors (plus ``recovery_rtol``
                   of the value); the empirical std over the reported std lies within
                   :data:`STD_RATIO_BAND` (only its upper end for ``std_calibration =
                   "conservative"``); the reported 95 % intervals cover the truth in at least
                   :data:`MIN_COVERAGE` of the cases (a std 10 times too small covers about 16 %)
``pickle``         a fitted estimator survives ``pickle`` with the same predictions
``partial fit``    for estimators with ``partial_fit``: two batches return the estimator and
                   recover the parameters like one ``fit``

Tolerances come from class attributes of the estimator (tags), each documented on
:class:`~dynid_env.plugins.estimator.Estimator`: ``recovery_rtol`` (exact methods: tiny; filters
and regularised or constrained methods: what they need, with the reason beside it),
``sigma_weighted`` and ``std_calibration``.
"""

from __future__ import annotations

from dynid_env.errors import DynIdError, InputError, NotFittedError, UnknownOptionError
from dynid_env.plugins.estimator import Estimator, IdentificationData

__all__ = ["check_estimator", "estimator_checks", "parametrize_with_checks", "CheckFailure",
           "PendulumModel", "pendulum_problem", "coupled_problem", "MC_TRIALS", "STD_RATIO_BAND",
           "MIN_COVERAGE"]

#: Monte Carlo fits of the calibration check, and its pass bands (stated in the module docstring).
#: With 60 trials the empirical std of one parameter has a relative standard error of about 9 %.
MC_TRIALS = 60
STD_RATIO_BAND = (0.6, 1.6)
MIN_COVERAGE = 0.85


class CheckFailure(DynIdError, AssertionError):
    """An estimator violates the estimator contract; the message names the check(s)."""


class PendulumModel:
    r"""Linear model of ``n_dof`` torque-driven pendulums, used by the checker.

    .. math:: \tau_j = J_j\ddot q_j + c\,\ddot q_{k} + m_jg l_j\sin q_j + F_{v,j}\dot q_j
              + F_{c,j}\,\mathrm{sgn}(\dot q_j)

    with the inertial coupling :math:`c` (``J12``, both ways, :math:`k \ne j`) present for two
    joints.  Parameters, joint by joint: ``J, MGL, FV, FC``, then ``J12``.
    """

    def __init__(self, n_dof: int = 1):
        if n_dof not in (1, 2):
            raise InputError(f"PendulumModel: expected n_dof 1 or 2, got {n_dof}")
        self.n_dof = n_dof
        names = [f"{p}{j + 1}" for j in range(n_dof) for p in ("J", "MGL", "FV", "FC")]
        self.param_names = tuple(names + (["J12"] if n_dof == 2 else []))
        self.n_params = len(self.param_names)

    def regressor(self, q, dq, ddq, *, sign_eps: float = 0.0):
        import numpy as np

        n = self.n_dof
        q, dq, ddq = (np.asarray(x, dtype=float).reshape(-1, n) for x in (q, dq, ddq))
        sg = np.tanh(dq / sign_eps) if sign_eps > 0 else np.sign(dq)
        Y = np.zeros((q.shape[0], n, self.n_params))
        for j in range(n):
            Y[:, j, 4 * j:4 * j + 4] = np.stack([ddq[:, j], np.sin(q[:, j]), dq[:, j], sg[:, j]], axis=-1)
        if n == 2:
            Y[:, 0, 8], Y[:, 1, 8] = ddq[:, 1], ddq[:, 0]
        return Y

    def inverse_dynamics(self, q, dq, ddq, theta):
        import numpy as np

        return self.regressor(q, dq, ddq) @ np.asarray(theta)


def _motion(n_samples, dt, n_dof):
    import numpy as np

    t = np.arange(n_samples) * dt
    freqs = ((0.5, 1.3), (0.7, 1.9))[:n_dof]
    amps = ((0.8, 0.3), (0.6, 0.4))[:n_dof]
    q, dq, ddq = (np.zeros((n_samples, n_dof)) for _ in range(3))
    for j, ((f1, f2), (a1, a2)) in enumerate(zip(freqs, amps)):
        for f, a in ((f1, a1), (f2, a2)):
            w = 2 * np.pi * f
            q[:, j] += a * np.sin(w * t)
            dq[:, j] += a * w * np.cos(w * t)
            ddq[:, j] += -a * w**2 * np.sin(w * t)
    return t, q, dq, ddq


def _problem(model, theta, n_samples, dt, Sigma=None, noise=None):
    t, q, dq, ddq = _motion(n_samples, dt, model.n_dof)
    Y = model.regressor(q, dq, ddq)
    tau = Y @ theta
    if noise is not None:
        tau = tau + noise
    return IdentificationData(W=Y.reshape(-1, model.n_params), tau=tau.reshape(-1), Sigma=Sigma,
                              param_names=model.param_names, n_dof=model.n_dof, model=model, t=t, q=q,
                              dq=dq, ddq=ddq, tau_samples=tau)


def pendulum_problem(n_samples: int = 400, dt: float = 0.01, Sigma=None):
    """Noise-free :class:`IdentificationData` for a 1-DOF :class:`PendulumModel` with
    theta = (0.3, 2.0, 0.1, 0.2); returns ``(data, theta)``."""
    import numpy as np

    theta = np.array([0.3, 2.0, 0.1, 0.2])
    return _problem(PendulumModel(1), theta, n_samples, dt, Sigma), theta


#: the coupled problem's parameters and its per-joint torque-noise variances (N^2 m^2)
_COUPLED_THETA = (0.3, 2.0, 0.1, 0.2, 0.2, 1.5, 0.08, 0.15, 0.05)
_COUPLED_SIGMA2 = (0.04, 0.0004)


def coupled_problem(n_samples: int = 300, dt: float = 0.01, *, rng=None, sigma2=_COUPLED_SIGMA2):
    """The two coupled pendulums (9 parameters) with per-joint variances ``sigma2`` given as
    ``Sigma``; noise-free when ``rng`` is None, else Gaussian torque noise of those variances
    drawn from ``rng``.  Returns ``(data, theta)``."""
    import numpy as np

    theta = np.array(_COUPLED_THETA)
    model = PendulumModel(2)
    s2 = np.asarray(sigma2, dtype=float)
    noise = None if rng is None else rng.standard_normal((n_samples, 2)) * np.sqrt(s2)
    return _problem(model, theta, n_samples, dt, Sigma=np.tile(s2, n_samples), noise=noise), theta


class _Subject:
    """The estimator under test: makes fresh instances with the same hyperparameters."""

    def __init__(self, estimator):
        if isinstance(estimator, type):
            self.cls, self.params = estimator, None
        else:
            self.cls, self.params = type(estimator), estimator.get_params() if isinstance(estimator, Estimator) else {}
        self.label = f"{self.cls.__name__} ({getattr(self.cls, 'name', '?')!r})"

    def new(self):
        return self.cls() if self.params is None else self.cls(**self.params)

    def fail(self, check, detail):
        raise CheckFailure(f"{self.label} fails check {check!r}: {detail}")


def _relative_errors(theta_hat, theta):
    import numpy as np

    return np.abs(np.asarray(theta_hat) - theta) / np.abs(theta)


def _check_contract(s):
    import inspect

    cls = s.cls
    if not (isinstance(cls, type) and issubclass(cls, Estimator)):
        s.fail("contract", "must subclass dynid_env.plugins.estimator.Estimator")
    if not isinstance(cls.name, str) or not cls.name:
        s.fail("contract", f"class attribute name must be a non-empty str, got {cls.name!r}")
    sig = inspect.signature(cls.__init__)
    positional = [n for n, p in sig.parameters.items()
                  if n != "self" and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if positional:
        s.fail("contract", f"constructor takes positional parameters {positional}")
    try:
        cls(definitely_not_an_option=1)
    except UnknownOptionError:
        pass
    else:
        s.fail("contract", "constructor accepted definitely_not_an_option=1")


def _check_not_fitted(s):
    data, _ = pendulum_problem()
    try:
        s.new().predict(data)
    except NotFittedError:
        pass
    except Exception as exc:  # noqa: BLE001 - the check reports whatever came instead
        s.fail("not fitted", f"predict before fit raised {type(exc).__name__}, expected NotFittedError")
    else:
        s.fail("not fitted", "predict before fit did not raise NotFittedError")


def _check_input_type(s):
    data, _ = pendulum_problem()
    try:
        s.new().fit((data.W, data.tau))
    except InputError:
        pass
    else:
        s.fail("input type", "fit accepted a tuple instead of IdentificationData")


def _check_fit(s):
    import numpy as np

    data, _ = pendulum_problem()
    est = s.new()
    got = est.fit(data)
    if got is not est:
        s.fail("fit", f"fit returned {type(got).__name__}, expected the estimator itself")
    N, rows = data.n_params, data.n_rows
    for attr, shape in (("theta_", (N,)), ("cov_", (N, N)), ("rel_std_", (N,)), ("residuals_", (rows,)),
                        ("sigma2_", (data.n_dof,))):
        val = getattr(est, attr, None)
        if val is None or np.shape(val) != shape:
            s.fail("fit", f"{attr} has shape {np.shape(val) if val is not None else None}, expected {shape}")
    if tuple(getattr(est, "param_names_", ())) != data.param_names:
        s.fail("fit", f"param_names_ = {getattr(est, 'param_names_', None)!r}")
    pred = est.predict(data)
    if np.shape(pred) != (rows,):
        s.fail("fit", f"predict returned shape {np.shape(pred)}, expected ({rows},)")
    cov = np.asarray(est.cov_, dtype=float)
    if not np.all(np.isfinite(cov)) or np.any(np.linalg.eigvalsh(0.5 * (cov + cov.T)) < -1e-9 * max(np.abs(cov).max(), 1e-300)):
        s.fail("fit", "cov_ is not a finite positive semi-definite matrix")


def _check_recovery(s):
    import numpy as np

    rtol = s.cls.recovery_rtol
    for label, (data, theta) in (("without Sigma", pendulum_problem()),
                                 ("with Sigma", coupled_problem())):
        est = s.new().fit(data)
        if not np.all(np.isfinite(est.theta_)):
            s.fail("recovery", f"non-finite theta_ on noise-free data {label}")
        err = _relative_errors(est.theta_, theta)
        if not np.all(err <= rtol):
            worst = int(np.argmax(err))
            s.fail("recovery", f"noise-free data {label}: relative error {err[worst]:.3g} on "
                               f"{data.param_names[worst]} exceeds recovery_rtol = {rtol}")


def _check_immutability(s):
    import numpy as np

    data, _ = coupled_problem(rng=np.random.default_rng(1))
    before = {k: np.array(getattr(data, k), copy=True) for k in ("W", "tau", "Sigma", "q", "dq", "ddq", "tau_samples")}
    try:
        est = s.new().fit(data)
        est.predict(data)
    except ValueError as exc:
        if "read-only" in str(exc):
            s.fail("immutability", f"the estimator writes into its input data ({exc})")
        raise
    for k, v in before.items():
        if not np.array_equal(getattr(data, k), v):
            s.fail("immutability", f"data.{k} changed during fit/predict")


def _check_sigma(s):
    import numpy as np

    if not getattr(s.cls, "sigma_weighted", False):
        return
    data, _ = coupled_problem(rng=np.random.default_rng(2))
    w = 1.0 / np.sqrt(data.Sigma)
    scaled = IdentificationData(W=data.W * w[:, None], tau=data.tau * w, Sigma=np.ones(data.n_rows),
                                param_names=data.param_names, n_dof=data.n_dof)
    a = s.new().fit(data).theta_
    b = s.new().fit(scaled).theta_
    # equal up to recovery_rtol (an estimator with a prior, e.g. RLS's p0, weighs it against
    # differently scaled rows; measured 4e-7 on RLS's default p0 = 1e8)
    if not np.allclose(a, b, rtol=1e-6, atol=max(1e-9, 10 * s.cls.recovery_rtol) * np.abs(a).max()):
        unweighted = s.new().fit(IdentificationData(W=data.W, tau=data.tau, Sigma=np.ones(data.n_rows),
                                                    param_names=data.param_names, n_dof=data.n_dof)).theta_
        hint = " (the estimate is the unweighted one: Sigma is ignored)" if np.allclose(a, unweighted, rtol=1e-9) else ""
        s.fail("sigma", f"fit with Sigma differs from the fit of rows scaled by Sigma^(-1/2) with unit variances "
                        f"(largest difference {np.abs(a - b).max():.3g}){hint}")


def _check_monte_carlo(s):
    import numpy as np

    rng = np.random.default_rng(12345)
    est_list, std_list = [], []
    theta = None
    for trial in range(MC_TRIALS):
        data, theta = coupled_problem(rng=rng)
        est = s.new().fit(data)
        th, cov = np.asarray(est.theta_, dtype=float), np.asarray(est.cov_, dtype=float)
        if not (np.all(np.isfinite(th)) and np.all(np.isfinite(cov))):
            s.fail("monte carlo", f"trial {trial}: non-finite theta_ or cov_ on noisy data with Sigma")
        est_list.append(th)
        std_list.append(np.sqrt(np.clip(np.diag(cov), 0.0, None)))
    est_arr, std_arr = np.array(est_list), np.array(std_list)
    names = PendulumModel(2).param_names
    emp = est_arr.std(axis=0, ddof=1)
    rep = std_arr.mean(axis=0)
    problems = []
    bias = est_arr.mean(axis=0) - theta
    allowed = 4.0 * emp / np.sqrt(MC_TRIALS) + s.cls.recovery_rtol * np.abs(theta)
    for i in np.flatnonzero(np.abs(bias) > allowed):
        problems.append(f"{names[i]} biased by {bias[i]:.3g} (allowed {allowed[i]:.3g})")
    ratio = emp / np.where(rep > 0, rep, np.nan)
    lo, hi = STD_RATIO_BAND
    if getattr(s.cls, "std_calibration", "calibrated") == "conservative":
        lo = 0.0  # an upper bound on the std may be as wide as it likes
    for i in np.flatnonzero(~((ratio >= lo) & (ratio <= hi))):
        problems.append(f"{names[i]}: empirical std / reported std = {ratio[i]:.3g} (band {lo}-{hi})")
    covered = float(np.mean(np.abs(est_arr - theta) <= 1.96 * std_arr))
    if covered < MIN_COVERAGE:
        problems.append(f"the reported 95 % intervals cover the truth in {100 * covered:.1f} % of "
                        f"{est_arr.size} cases (at least {100 * MIN_COVERAGE:.0f} % expected)")
    if problems:
        s.fail("monte carlo", f"{MC_TRIALS} noisy fits with Sigma: " + "; ".join(problems))


def _check_pickle(s):
    import pickle

    import numpy as np

    data, _ = pendulum_problem()
    est = s.new().fit(data)
    try:
        again = pickle.loads(pickle.dumps(est))
    except Exception as exc:  # noqa: BLE001 - any failure to pickle is the finding
        s.fail("pickle", f"a fitted estimator cannot be pickled ({type(exc).__name__}: {exc})")
    if not np.allclose(again.predict(data), est.predict(data), rtol=1e-12, atol=0.0):
        s.fail("pickle", "predictions changed after a pickle round trip")


def _check_partial_fit(s):
    import numpy as np

    if not hasattr(s.cls, "partial_fit"):
        return
    data, theta = pendulum_problem()
    est = s.new()
    half = data.n_samples // 2
    est.partial_fit(data.subset(slice(0, half)))
    if est.partial_fit(data.subset(slice(half, None))) is not est:
        s.fail("partial fit", "partial_fit did not return the estimator")
    err = _relative_errors(est.theta_, theta)
    if not np.all(err <= s.cls.recovery_rtol):
        s.fail("partial fit", f"relative errors {np.array2string(err, precision=2)} after two batches")


_CHECKS = {
    "contract": _check_contract,
    "not fitted": _check_not_fitted,
    "input type": _check_input_type,
    "fit": _check_fit,
    "recovery": _check_recovery,
    "immutability": _check_immutability,
    "sigma": _check_sigma,
    "monte carlo": _check_monte_carlo,
    "pickle": _check_pickle,
    "partial fit": _check_partial_fit,
}


def estimator_checks(estimator):
    """The checks as ``[(check name, callable), ...]`` for an estimator class or instance (an
    instance is checked through fresh instances with its hyperparameters)."""

    def bind(fn):
        return lambda: fn(_Subject(estimator))

    return [(name, bind(fn)) for name, fn in _CHECKS.items()]


def check_estimator(estimator) -> None:
    """Run every conformance check on an estimator class or instance; raise :class:`CheckFailure`
    listing every failed check."""
    subject = _Subject(estimator)
    failures = []
    for name, run in estimator_checks(estimator):
        try:
            run()
        except CheckFailure as exc:
            failures.append(str(exc))
        except Exception as exc:  # noqa: BLE001 - a crash inside a check is a failure of that check
            failures.append(f"{subject.label} fails check {name!r}: raised {type(exc).__name__}: {exc}")
        if name == "contract" and failures:
            break  # the other checks cannot run on something that is not an estimator
    if failures:
        raise CheckFailure(f"{len(failures)} check(s) failed:\n" + "\n".join(failures))


def parametrize_with_checks(estimators):
    """A ``pytest.mark.parametrize`` over ``(estimator, check)`` for every check of every estimator:

    >>> @parametrize_with_checks([WeightedLeastSquares, OrdinaryLeastSquares()])   # doctest: +SKIP
    ... def test_conforms(estimator, check):
    ...     check()
    """
    import pytest

    params, ids = [], []
    for est in estimators:
        label = getattr(est, "name", None) or type(est).__name__
        for name, run in estimator_checks(est):
            params.append((est, run))
            ids.append(f"{label}-{name.replace(' ', '_')}")
    return pytest.mark.parametrize("estimator, check", params, ids=ids)
