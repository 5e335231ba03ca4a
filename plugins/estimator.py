"""The estimator contract: :class:`IdentificationData` in, fitted parameters out.

One interface serves both kinds of estimator the identification literature uses:

* *matrix* estimators (OLS, WLS/MLE, constrained WLS, RLS) see only the stacked
  observation matrix ``W`` (rows ``k * n_dof + j`` = sample ``k``, joint ``j``),
  the stacked torque vector ``tau`` and the noise covariance ``Sigma``;
* *state-space* estimators (the EKF) also need the linear model (for its forward
  dynamics) and the per-sample time series ``t, q, dq, ddq, tau_samples``.

Both receive the same :class:`IdentificationData`; it always carries the
matrices and, when built from a recording, also the model and the time series.
An estimator that needs the time series says so with the class attribute
``needs_time_series = True`` and raises a clear error if they are missing, so
callers never special-case it.

This module is stdlib-only at import time (numpy is imported lazily) because
:mod:`plugins` is the bottom layer that third-party plugins import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from dynid_env.errors import InputError, NonFiniteError, NotFittedError, ShapeError
from dynid_env.input_checks import reject_unknown

__all__ = ["Estimator", "IdentificationData"]


def _np():
    import numpy as np

    return np


def _check_finite(arr, name):
    np = _np()
    bad = ~np.isfinite(arr)
    if bad.any():
        first = np.argwhere(bad)[0]
        where = f"row {first[0]}" + (f", column {first[1]}" if arr.ndim > 1 else "")
        raise NonFiniteError(
            f"{name} has a non-finite value {float(arr[tuple(first)])!r} at {where} "
            f"({int(bad.sum())} in all); remove or interpolate those samples first"
        )


@dataclass(frozen=True)
class IdentificationData:
    r"""Everything an estimator may use, validated once.

    Parameters
    ----------
    W : array_like, shape (n_rows, n_params)
        Stacked observation matrix, sample-major: ``W = Y.reshape(M * n_dof, n_params)``.
    tau : array_like, shape (n_rows,)
        Stacked measured torques, same row order as ``W``.
    Sigma : None or array_like, shape (n_rows,) or (n_rows, n_rows)
        Noise covariance of ``tau`` (variances, N²m²): per-row variances or a full
        matrix. ``None`` means "unknown"; estimators that need it estimate it.
    param_names : sequence of str, optional
        Names of the columns of ``W`` (defaults to ``p1 .. pN``).
    n_dof : int, optional
        Number of joints; needed to group rows by joint (per-joint residual
        variances). Defaults to ``1``.
    model : object, optional
        A linear-in-parameters model with ``regressor(q, dq, ddq, *, sign_eps)``
        whose columns are those of ``W`` (needed by state-space estimators).
    t : array_like, shape (M,), optional
        Sample times (s), strictly increasing.
    q, dq, ddq, tau_samples : array_like, shape (M, n_dof), optional
        Per-sample joint positions, velocities, accelerations and measured torques.
    meta : dict, optional
        Free-form facts for the record (not used by the built-in estimators).
    standard_map : array_like, shape (n_params, n_standard), optional
        The linear map ``P`` from the *standard* parameters (10 inertial per link,
        then friction; see ``docs/concepts.md``) to the columns of ``W``:
        ``theta = P @ theta_standard`` (base parameters: ``P = [I K]`` up to
        column order).  ``None``: the columns of ``W`` are the standard parameters.
    standard_names : sequence of str, optional
        Names of the standard parameters (default: ``param_names`` when
        ``standard_map`` is None, else ``s1 .. sK``).
    link_columns : array_like of int, shape (n_links, 10), optional
        For each link, the indices into the standard vector of its
        ``XX XY XZ YY YZ ZZ MX MY MZ M`` (inertia about the link frame origin,
        first moments ``m c``, mass): what physical-consistency constraints need.
    link_names : sequence of str, optional
        One name per row of ``link_columns`` (for messages).
    nonnegative_columns : array_like of int, optional
        Indices into the standard vector of parameters that are ``>= 0``
        (friction ``FV``, ``FC``; rotor inertia ``IA``).
    prior_theta : array_like, shape (n_standard,), optional
        A prior standard vector (the URDF's), to stay close to where the data
        cannot tell.

    Notes
    -----
    Row ``k * n_dof + j`` of ``W`` is sample ``k``, joint ``j``; so the paper's
    per-joint variances ``(s1, s2)`` become ``Sigma = np.tile([s1, s2], M)``.
    """

    W: Any
    tau: Any
    Sigma: Any = None
    param_names: tuple = ()
    n_dof: int = 1
    model: Any = None
    t: Any = None
    q: Any = None
    dq: Any = None
    ddq: Any = None
    tau_samples: Any = None
    meta: dict = field(default_factory=dict)
    # Standard-parameter structure (optional, additive): see the class docstring.
    standard_map: Any = None
    standard_names: tuple = ()
    link_columns: Any = None
    link_names: tuple = ()
    nonnegative_columns: Any = None
    prior_theta: Any = None

    def __post_init__(self):
        np = _np()
        W = np.asarray(self.W, dtype=float)
        tau = np.asarray(self.tau, dtype=float)
        if W.ndim != 2:
            raise ShapeError(f"expected W of shape (n_rows, n_params), got {W.shape}")
        if tau.ndim == 2 and tau.shape[1] == 1:
            tau = tau[:, 0]
        if tau.shape != (W.shape[0],):
            raise ShapeError(f"expected tau of shape ({W.shape[0]},) to match W {W.shape}, got {tau.shape}")
        _check_finite(W, "W")
        _check_finite(tau, "tau")
        n_dof = int(self.n_dof)
        if n_dof < 1 or W.shape[0] % n_dof:
            raise ShapeError(f"W has {W.shape[0]} rows, which is not a multiple of n_dof={n_dof}")
        names = tuple(self.param_names) or tuple(f"p{i + 1}" for i in range(W.shape[1]))
        if len(names) != W.shape[1]:
            raise ShapeError(f"expected {W.shape[1]} param_names (one per column of W), got {len(names)}")
        object.__setattr__(self, "W", W)
        object.__setattr__(self, "tau", tau)
        object.__setattr__(self, "n_dof", n_dof)
        object.__setattr__(self, "param_names", names)
        object.__setattr__(self, "Sigma", self._check_sigma(self.Sigma, W.shape[0]))
        m = None
        if self.t is not None:
            t = np.asarray(self.t, dtype=float)
            if t.ndim != 1:
                raise ShapeError(f"expected t of shape (M,), got {t.shape}")
            _check_finite(t, "t")
            if t.size > 1 and not np.all(np.diff(t) > 0):
                raise InputError("t must be strictly increasing; sort the samples or drop duplicates")
            object.__setattr__(self, "t", t)
            m = t.size
        for name in ("q", "dq", "ddq", "tau_samples"):
            x = getattr(self, name)
            if x is None:
                continue
            x = np.asarray(x, dtype=float)
            if x.ndim == 1 and n_dof == 1:
                x = x[:, None]
            if x.ndim != 2 or x.shape[1] != n_dof or (m is not None and x.shape[0] != m):
                want = f"({m if m is not None else 'M'}, {n_dof})"
                raise ShapeError(f"expected {name} of shape {want}, got {x.shape}")
            _check_finite(x, name)
            m = x.shape[0]
            object.__setattr__(self, name, x)
        self._check_standard_structure()
        self._make_read_only()

    def _make_read_only(self) -> None:
        """Store read-only views of every array: one data set is shared by several estimators
        (a suite runs them one after the other on it), so an estimator that writes into its input
        raises at once instead of silently changing what the next one sees.  The caller's own
        arrays stay writable."""
        np = _np()
        for name in ("W", "tau", "Sigma", "t", "q", "dq", "ddq", "tau_samples", "standard_map", "link_columns",
                     "nonnegative_columns", "prior_theta"):
            x = getattr(self, name)
            if isinstance(x, np.ndarray) and x.flags.writeable:
                view = x.view()
                view.flags.writeable = False
                object.__setattr__(self, name, view)

    def _check_standard_structure(self):
        np = _np()
        n_params = self.W.shape[1]
        P = self.standard_map
        if P is not None:
            P = np.asarray(P, dtype=float)
            if P.ndim != 2 or P.shape[0] != n_params:
                raise ShapeError(f"expected standard_map of shape ({n_params}, n_standard), got {P.shape}")
            _check_finite(P, "standard_map")
            object.__setattr__(self, "standard_map", P)
        n_std = n_params if P is None else P.shape[1]
        names = tuple(self.standard_names)
        if not names:
            names = self.param_names if P is None else tuple(f"s{i + 1}" for i in range(n_std))
        if len(names) != n_std:
            raise ShapeError(f"expected {n_std} standard_names (one per standard parameter), got {len(names)}")
        object.__setattr__(self, "standard_names", names)
        if self.link_columns is not None:
            L = np.asarray(self.link_columns)
            if L.ndim != 2 or L.shape[1] != 10 or not np.issubdtype(L.dtype, np.integer):
                raise ShapeError(f"expected link_columns as integers of shape (n_links, 10), got {L.dtype} {L.shape}")
            if L.size and (L.min() < 0 or L.max() >= n_std):
                raise InputError(f"link_columns must index the {n_std} standard parameters, got values in "
                                 f"[{int(L.min())}, {int(L.max())}]")
            object.__setattr__(self, "link_columns", L.astype(int))
            lnames = tuple(self.link_names) or tuple(f"link{i + 1}" for i in range(L.shape[0]))
            if len(lnames) != L.shape[0]:
                raise ShapeError(f"expected {L.shape[0]} link_names (one per row of link_columns), got {len(lnames)}")
            object.__setattr__(self, "link_names", lnames)
        if self.nonnegative_columns is not None:
            idx = np.asarray(self.nonnegative_columns, dtype=int).reshape(-1)
            if idx.size and (idx.min() < 0 or idx.max() >= n_std):
                raise InputError(f"nonnegative_columns must index the {n_std} standard parameters")
            object.__setattr__(self, "nonnegative_columns", idx)
        if self.prior_theta is not None:
            prior = np.asarray(self.prior_theta, dtype=float)
            if prior.shape != (n_std,):
                raise ShapeError(f"expected prior_theta of shape ({n_std},) (the standard parameters), got {prior.shape}")
            _check_finite(prior, "prior_theta")
            object.__setattr__(self, "prior_theta", prior)

    @staticmethod
    def _check_sigma(Sigma, n_rows):
        np = _np()
        if Sigma is None:
            return None
        S = np.asarray(Sigma, dtype=float)
        if S.ndim == 0:
            S = np.full(n_rows, float(S))
        if S.ndim == 1:
            if S.shape != (n_rows,):
                raise ShapeError(
                    f"expected Sigma of shape ({n_rows},) (per-row variances; use np.tile(per_joint, M)), got {S.shape}"
                )
            _check_finite(S, "Sigma")
            if np.any(S <= 0):
                i = int(np.argmax(S <= 0))
                raise InputError(f"Sigma must hold positive variances; Sigma[{i}] = {float(S[i])!r}")
            return S
        if S.shape != (n_rows, n_rows):
            raise ShapeError(f"expected Sigma of shape ({n_rows},) or ({n_rows}, {n_rows}), got {S.shape}")
        _check_finite(S, "Sigma")
        if not np.allclose(S, S.T, rtol=1e-10, atol=1e-12 * np.abs(S).max()):
            raise InputError("Sigma must be symmetric; got a matrix with Sigma != Sigma.T")
        try:
            np.linalg.cholesky(S)
        except np.linalg.LinAlgError:
            w = np.linalg.eigvalsh(S)
            raise InputError(
                f"Sigma must be positive definite; its smallest eigenvalue is {w[0]:.3g}. "
                "Pass variances (N²m²), not standard deviations with signs, and check for duplicated rows"
            ) from None
        return S

    # -- convenience -----------------------------------------------------------
    @property
    def n_rows(self) -> int:
        return self.W.shape[0]

    @property
    def n_params(self) -> int:
        return self.W.shape[1]

    @property
    def n_samples(self) -> int:
        return self.W.shape[0] // self.n_dof

    @property
    def has_time_series(self) -> bool:
        return self.model is not None and self.t is not None and self.q is not None and self.tau_samples is not None

    def subset(self, rows):
        """Return the data restricted to whole samples ``rows`` (a slice or index array of samples)."""
        np = _np()
        idx = np.arange(self.n_samples)[rows]
        r = (idx[:, None] * self.n_dof + np.arange(self.n_dof)).ravel()
        S = self.Sigma
        if S is not None:
            S = S[r] if S.ndim == 1 else S[np.ix_(r, r)]

        def take(x):
            return None if x is None else x[idx]

        return IdentificationData(
            W=self.W[r], tau=self.tau[r], Sigma=S, param_names=self.param_names, n_dof=self.n_dof, model=self.model,
            t=take(self.t), q=take(self.q), dq=take(self.dq), ddq=take(self.ddq), tau_samples=take(self.tau_samples),
            meta=dict(self.meta), standard_map=self.standard_map, standard_names=self.standard_names,
            link_columns=self.link_columns, link_names=self.link_names,
            nonnegative_columns=self.nonnegative_columns, prior_theta=self.prior_theta,
        )


class Estimator:
    """Base class of parameter estimators (scikit-learn shape).

    Subclasses set a unique ``name``, take their hyperparameters as keyword-only
    constructor arguments (stored unchanged, validated in ``fit``) and implement
    ``_fit(data)``, which sets the learned attributes:

    ``theta_`` (n_params,)
        Estimated parameters.
    ``cov_`` (n_params, n_params)
        Their covariance.
    ``std_`` (n_params,)
        Standard deviations ``sqrt(diag(cov_))``.
    ``rel_std_`` (n_params,)
        Relative standard deviation in percent, ``100 * std_ / |theta_|`` (inf where theta_ is 0).
    ``residuals_`` (n_rows,)
        ``tau - W @ theta_`` on the fitted data.
    ``sigma2_`` (n_dof,)
        Per-joint residual variance ``sum(r_j**2) / (M - n_params / n_dof)``.
    ``param_names_`` tuple of str

    Class attributes (tags):

    ``needs_time_series``
        The estimator uses ``data.model`` and the per-sample series (EKF).
    ``recovery_rtol``
        Relative tolerance the conformance check allows for recovery on
        noise-free data (exact methods: tiny; asymptotic filters: larger), and the
        bias it allows on noisy data beyond the statistical margin.
    ``sigma_weighted``
        The estimate is a ``Sigma^{-1}``-weighted fit of the rows, so weighting by
        ``Sigma`` must equal scaling the rows by ``Sigma^{-1/2}`` (checked).
    ``std_calibration``
        ``"calibrated"``: ``std_`` is the standard deviation of the estimate (the
        conformance check's Monte Carlo holds the empirical/reported ratio to a
        band); ``"conservative"``: ``std_`` is an upper bound (only a std that is too
        small fails), declared with the measured ratio beside it.
    """

    name: str = ""
    needs_time_series: bool = False
    recovery_rtol: float = 1e-8
    sigma_weighted: bool = False
    std_calibration: str = "calibrated"

    def __init__(self, **kwargs):
        params = self._param_defaults()
        reject_unknown(kwargs, type(self).__name__, params)
        params.update(kwargs)
        for key, value in params.items():
            setattr(self, key, value)

    # Hyperparameters are declared as a class attribute ``_defaults`` (dict); a
    # subclass may also declare them as keyword-only ``__init__`` arguments.
    _defaults: dict = {}

    @classmethod
    def _param_defaults(cls) -> dict:
        out = {}
        for klass in reversed(cls.__mro__):
            out.update(vars(klass).get("_defaults", {}))
        return dict(out)

    def get_params(self) -> dict:
        """Return the hyperparameters as a dict (what the constructor received)."""
        return {k: getattr(self, k) for k in self._param_defaults()}

    def __repr__(self) -> str:
        changed = {k: v for k, v in self.get_params().items() if v is not self._param_defaults()[k]}
        args = ", ".join(f"{k}={v!r}" for k, v in changed.items())
        return f"{type(self).__name__}({args})"

    # -- public API -----------------------------------------------------------------
    def fit(self, data: IdentificationData) -> "Estimator":
        """Estimate the parameters from ``data`` and return ``self``."""
        data = self._check_data(data)
        self._fit(data)
        self.param_names_ = data.param_names
        self.n_dof_ = data.n_dof
        return self

    def predict(self, data) -> Any:
        """Predicted stacked torques ``W @ theta_`` (n_rows,) for ``data`` (IdentificationData or a matrix W)."""
        self._check_fitted()
        np = _np()
        W = data.W if isinstance(data, IdentificationData) else np.asarray(data, dtype=float)
        if W.ndim != 2 or W.shape[1] != self.theta_.shape[0]:
            raise ShapeError(f"expected W of shape (n_rows, {self.theta_.shape[0]}), got {W.shape}")
        return W @ self.theta_

    def _fit(self, data: IdentificationData) -> None:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement _fit(data)")

    # -- helpers for subclasses -----------------------------------------------------
    def _check_data(self, data) -> IdentificationData:
        if not isinstance(data, IdentificationData):
            raise InputError(
                f"{type(self).__name__}.fit expects an IdentificationData, got {type(data).__name__}; "
                "build one with IdentificationData(W=..., tau=..., Sigma=...)"
            )
        if self.needs_time_series and not data.has_time_series:
            raise InputError(
                f"{type(self).__name__} ({self.name!r}) needs the model and the time series "
                "(model, t, q, tau_samples) in IdentificationData; build it from a recording"
            )
        return data

    def _check_fitted(self) -> None:
        if not hasattr(self, "theta_"):
            raise NotFittedError(
                f"this {type(self).__name__} is not fitted yet; call fit(data) before using it"
            )

    def _finish(self, data: IdentificationData, theta, cov) -> None:
        """Set ``theta_``, ``cov_``, ``rel_std_``, ``residuals_``, ``sigma2_`` from an estimate."""
        np = _np()
        theta = np.asarray(theta, dtype=float)
        cov = np.asarray(cov, dtype=float)
        cov = 0.5 * (cov + cov.T)
        self.theta_ = theta
        self.cov_ = cov
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        with np.errstate(divide="ignore", invalid="ignore"):
            self.rel_std_ = np.where(theta != 0, 100.0 * std / np.abs(theta), np.inf)
        self.std_ = std
        self.residuals_ = data.tau - data.W @ theta
        self.sigma2_ = per_joint_variance(self.residuals_, data.n_dof, data.n_params)


def per_joint_variance(residuals, n_dof: int, n_params: int):
    r"""Unbiased per-joint residual variance.

    .. math:: \hat\sigma_j^2 = \frac{\sum_k r_{k,j}^2}{M - N / n},

    with ``M`` samples, ``N`` parameters and ``n`` joints (the degrees of freedom
    spread evenly over the joints; exact for ``n = 1``).
    """
    np = _np()
    r = np.asarray(residuals, dtype=float).reshape(-1, n_dof)
    dof = max(r.shape[0] - n_params / n_dof, 1.0)
    return (r**2).sum(axis=0) / dof
