"""Conformance checks every estimator plugin must pass (public, like scikit-learn's ``check_estimator``).

:func:`check_estimator` builds a small noise-free identification problem that
carries *both* the matrices and the time series (a torque-driven 1-DOF
pendulum with viscous and Coulomb friction, whose model lives here so the
checker needs nothing from :mod:`dynid_env`) and verifies that

* the constructor takes keyword-only hyperparameters and rejects unknown ones;
* using the estimator before ``fit`` raises :class:`~dynid_env.errors.NotFittedError`;
* ``fit`` returns the estimator itself;
* the learned attributes have the documented shapes;
* the parameters are recovered on noise-free data to ``cls.recovery_rtol``;
* ``fit`` rejects something that is not :class:`~dynid_env.plugins.estimator.IdentificationData`.

On the first violation it raises :class:`CheckFailure` (both a
:class:`~dynid_env.errors.DynIdError` and an :class:`AssertionError`) naming the
failed check, so test suites can run it over every discovered plugin.
"""

from __future__ import annotations

from dynid_env.errors import DynIdError, InputError, NotFittedError, UnknownOptionError
from dynid_env.plugins.estimator import Estimator, IdentificationData

__all__ = ["check_estimator", "CheckFailure", "PendulumModel", "pendulum_problem"]


class CheckFailure(DynIdError, AssertionError):
    """An estimator violates the estimator contract; the message names the check."""


class PendulumModel:
    r"""Linear model of a torque-driven pendulum (1 DOF), used by the checker.

    .. math:: \tau = J\ddot q + mgl\sin q + F_v\dot q + F_c\,\mathrm{sgn}(\dot q),
              \qquad \theta = (J, mgl, F_v, F_c).
    """

    n_dof = 1
    param_names = ("J", "MGL", "FV1", "FC1")
    n_params = 4

    def regressor(self, q, dq, ddq, *, sign_eps: float = 0.0):
        import numpy as np

        q, dq, ddq = (np.atleast_2d(np.asarray(x)) for x in (q, dq, ddq))
        sg = np.tanh(dq / sign_eps) if sign_eps > 0 else np.sign(dq)
        Y = np.stack([ddq, np.sin(q), dq, sg], axis=-1)  # (M, 1, 4)
        return Y

    def inverse_dynamics(self, q, dq, ddq, theta):
        import numpy as np

        return self.regressor(q, dq, ddq) @ np.asarray(theta)


def pendulum_problem(n_samples: int = 400, dt: float = 0.01, Sigma=None):
    """Noise-free :class:`IdentificationData` for :class:`PendulumModel` with theta = (0.3, 2.0, 0.1, 0.2).

    The motion is a known two-sine position trajectory; torques are its exact
    inverse dynamics, so matrices and time series agree.
    """
    import numpy as np

    theta = np.array([0.3, 2.0, 0.1, 0.2])
    t = np.arange(n_samples) * dt
    w1, w2 = 2 * np.pi * 0.5, 2 * np.pi * 1.3
    q = (0.8 * np.sin(w1 * t) + 0.3 * np.sin(w2 * t))[:, None]
    dq = (0.8 * w1 * np.cos(w1 * t) + 0.3 * w2 * np.cos(w2 * t))[:, None]
    ddq = (-0.8 * w1**2 * np.sin(w1 * t) - 0.3 * w2**2 * np.sin(w2 * t))[:, None]
    model = PendulumModel()
    Y = model.regressor(q, dq, ddq)
    tau = Y @ theta
    data = IdentificationData(W=Y.reshape(-1, 4), tau=tau.reshape(-1), Sigma=Sigma, param_names=model.param_names,
                              n_dof=1, model=model, t=t, q=q, dq=dq, ddq=ddq, tau_samples=tau)
    return data, theta


def _fail(cls, check, detail):
    raise CheckFailure(f"{cls.__name__} ({getattr(cls, 'name', '?')!r}) fails check {check!r}: {detail}")


def check_estimator(cls) -> None:
    """Run every conformance check on estimator class ``cls``; raise :class:`CheckFailure` on the first failure."""
    import inspect

    import numpy as np

    if not (isinstance(cls, type) and issubclass(cls, Estimator)):
        _fail(cls, "subclass", "must subclass dynid_env.plugins.estimator.Estimator")
    if not isinstance(cls.name, str) or not cls.name:
        _fail(cls, "name", f"class attribute name must be a non-empty str, got {cls.name!r}")
    sig = inspect.signature(cls.__init__)
    positional = [n for n, p in sig.parameters.items()
                  if n != "self" and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    if positional:
        _fail(cls, "keyword-only", f"constructor takes positional parameters {positional}")
    try:
        cls(definitely_not_an_option=1)
    except UnknownOptionError:
        pass
    else:
        _fail(cls, "unknown kwarg", "constructor accepted definitely_not_an_option=1")

    data, theta = pendulum_problem()
    est = cls()
    try:
        est.predict(data)
    except NotFittedError:
        pass
    except Exception as exc:  # noqa: BLE001 - the check reports whatever came instead
        _fail(cls, "not fitted", f"predict before fit raised {type(exc).__name__}, expected NotFittedError")
    else:
        _fail(cls, "not fitted", "predict before fit did not raise NotFittedError")

    try:
        est.fit((data.W, data.tau))
    except InputError:
        pass
    else:
        _fail(cls, "input type", "fit accepted a tuple instead of IdentificationData")

    got = est.fit(data)
    if got is not est:
        _fail(cls, "fit returns self", f"fit returned {type(got).__name__}")
    N, rows = data.n_params, data.n_rows
    for attr, shape in (("theta_", (N,)), ("cov_", (N, N)), ("rel_std_", (N,)), ("residuals_", (rows,)),
                        ("sigma2_", (data.n_dof,))):
        val = getattr(est, attr, None)
        if val is None or np.shape(val) != shape:
            _fail(cls, "output shapes", f"{attr} has shape {np.shape(val) if val is not None else None}, expected {shape}")
    if tuple(getattr(est, "param_names_", ())) != data.param_names:
        _fail(cls, "param names", f"param_names_ = {getattr(est, 'param_names_', None)!r}")
    err = np.abs(est.theta_ - theta) / np.abs(theta)
    if not np.all(err <= cls.recovery_rtol):
        _fail(cls, "exact recovery", f"relative errors {np.array2string(err, precision=2)} exceed {cls.recovery_rtol}")
    pred = est.predict(data)
    if np.shape(pred) != (rows,):
        _fail(cls, "predict shape", f"predict returned shape {np.shape(pred)}, expected ({rows},)")
    if not np.all(np.isfinite(est.cov_)) or np.any(np.linalg.eigvalsh(0.5 * (est.cov_ + est.cov_.T)) < -1e-9 * max(np.abs(est.cov_).max(), 1e-300)):
        _fail(cls, "covariance", "cov_ is not a finite positive semi-definite matrix")
    if hasattr(cls, "partial_fit"):
        est2 = cls()
        half = data.n_samples // 2
        est2.partial_fit(data.subset(slice(0, half)))
        if est2.partial_fit(data.subset(slice(half, None))) is not est2:
            _fail(cls, "partial_fit returns self", "partial_fit did not return the estimator")
        err = np.abs(est2.theta_ - theta) / np.abs(theta)
        if not np.all(err <= cls.recovery_rtol):
            _fail(cls, "partial_fit recovery", f"relative errors {np.array2string(err, precision=2)} after two batches")
