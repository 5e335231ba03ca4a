r"""Numerical base parameters (Gautier's QR method).

The standard regressor ``W`` (stacked over random states) has linearly
dependent columns: some standard parameters do not affect the torques at all,
others only in fixed combinations.  With the columns split into independent
ones ``W1`` and dependent ones ``W2 = W1 K``,

.. math:: W \theta = W_1 \theta_1 + W_2 \theta_2 = W_1 (\theta_1 + K \theta_2) = W_1 \beta

so the base parameters are :math:`\beta = \theta_1 + K \theta_2`.

Procedure
---------
1. ``W`` is built from ``n_samples`` random states (q uniform within the
   position limits, or in [-pi, pi] where there are none; dq, ddq standard
   normal), seeded, so the result is reproducible.
2. The rank ``r`` comes from QR with column pivoting: ``|R_kk| > rtol * |R_00|``
   (default ``rtol = 1e-8``; columns are first scaled to unit norm so that the
   tolerance does not depend on units).
3. Which columns are kept: a greedy pass in the natural parameter order
   (link 1 to link n, ``XX ... M`` then friction) keeps a column if it is not
   in the span of those already kept.  This reproduces the usual
   regrouping -- distal parameters fold into proximal ones (e.g.
   ``ZZ1R = ZZ1 + ... M2``) -- and is checked to give the same rank ``r``.
4. ``K`` by least squares; entries with ``|K_ij| < 1e-10`` are set to zero,
   and the readable expressions print coefficients with 6 significant digits.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from dynid_env.errors import InputError, RankDeficientError
from dynid_env.input_checks import as_float_array, check_finite, check_states
from dynid_env.model.contract import ModelSpec
from dynid_env.model.regressor_derivatives import generic_state_derivatives

__all__ = ["BaseParameterModel", "compute_base_parameters", "random_states"]


def random_states(model, n_samples: int, rng: np.random.Generator):
    """Random (q, dq, ddq), each (n_samples, n_dof), q within the position limits."""
    lo = np.where(np.isfinite(model.limits.lower), model.limits.lower, -np.pi)
    hi = np.where(np.isfinite(model.limits.upper), model.limits.upper, np.pi)
    q = rng.uniform(lo, hi, size=(n_samples, model.n_dof))
    dq = rng.standard_normal((n_samples, model.n_dof))
    ddq = rng.standard_normal((n_samples, model.n_dof))
    return q, dq, ddq


@dataclass
class BaseParameterModel:
    """The base-parameter model of a :class:`~dynid_env.model.robot_model.RobotModel`.

    Attributes
    ----------
    model : the standard model it reduces.
    index : indices (into the standard vector) of the independent columns, shape (n_base,).
    dependent : indices of the dependent columns that are regrouped.
    K : (n_base, n_dependent) regrouping matrix, ``beta = theta[index] + K @ theta[dependent]``.
    param_names : readable names: the kept standard name, suffixed ``R`` when
        other parameters are regrouped into it (``ZZ1R``).
    expressions : one string per base parameter, e.g. ``"ZZ1R = ZZ1 + 0.09*M2"``.
    rank_tolerance : the ``rtol`` used.
    unidentifiable : names of the standard parameters that affect no torque at all.
    spec : :class:`~dynid_env.model.contract.ModelSpec` when made by
        :func:`~dynid_env.identification.identify.resolve_model` (kind ``"base"``), else None.

    It implements :class:`~dynid_env.model.contract.LinearModel`; :attr:`theta` is the base
    vector of the standard model's nominal parameters.
    """

    model: object
    index: np.ndarray
    dependent: np.ndarray
    K: np.ndarray
    param_names: list[str]
    expressions: list[str]
    rank_tolerance: float
    unidentifiable: list[str] = field(default_factory=list)
    spec: ModelSpec | None = None

    @property
    def name(self) -> str:
        """The standard model's robot name."""
        return self.model.name

    @property
    def n_dof(self) -> int:
        return self.model.n_dof

    @property
    def n_params(self) -> int:
        return int(self.index.shape[0])

    @property
    def limits(self):
        """The standard model's :class:`~dynid_env.model.robot_model.JointLimits`."""
        return self.model.limits

    def regressor(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Base regressor, shape (M, n_dof, n_base): the kept columns of the standard one."""
        return self.model.regressor(q, dq, ddq, sign_eps=sign_eps)[:, :, self.index]

    def observation_matrix(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Stacked base observation matrix ``W`` of shape (M * n_dof, n_base), sample-major."""
        return self.regressor(q, dq, ddq, sign_eps=sign_eps).reshape(-1, self.n_params)

    def inverse_dynamics(self, q, dq, ddq, theta=None) -> np.ndarray:
        """Torques (M, n_dof) for base parameters ``theta`` (n_base,), default :attr:`theta`."""
        if theta is None:
            beta = self.theta
        else:
            beta = check_finite(as_float_array(theta, "theta", shape=(self.n_params,)), "theta", self.param_names)
        return self.regressor(q, dq, ddq) @ beta

    def regressor_state_derivatives(self, q, dq, ddq, *, sign_eps: float) -> tuple[np.ndarray, np.ndarray]:
        """``Y`` (M, n_dof, n_base) and ``D`` (3 n_dof, M, n_dof, n_base) by complex step
        (:func:`~dynid_env.model.regressor_derivatives.generic_state_derivatives`)."""
        q, dq, ddq = check_states(q, dq, ddq, self.n_dof)
        return generic_state_derivatives(self, q, dq, ddq, sign_eps=sign_eps)

    def from_standard(self, theta) -> np.ndarray:
        """Base parameters ``beta`` (n_base,) of a standard vector ``theta``."""
        theta = self.model.check_theta(theta)
        return theta[self.index] + self.K @ theta[self.dependent]

    @property
    def theta(self) -> np.ndarray:
        """Base parameters (n_base,) of the standard model's nominal parameters."""
        return self.from_standard(self.model.theta)

    @property
    def true_params(self) -> np.ndarray:
        """The same as :attr:`theta` (the older name)."""
        return self.theta

    def table(self) -> str:
        """A Markdown table of the base parameters and their definitions."""
        rows = ["| # | base parameter | definition | nominal value |", "|---|---|---|---|"]
        for k, (name, expr, val) in enumerate(zip(self.param_names, self.expressions, self.true_params), 1):
            rows.append(f"| {k} | {name} | `{expr.split(' = ', 1)[1]}` | {val:.6g} |")
        return "\n".join(rows)


def _format_term(coef: float, name: str) -> str:
    if coef == 1.0:
        return name
    return f"{coef:.6g}*{name}"


def compute_base_parameters(model, *, n_samples: int | None = None, seed: int = 0, rtol: float = 1e-8) -> BaseParameterModel:
    """Numerical base parameters of ``model`` (see the module docstring for the method).

    Parameters
    ----------
    model : :class:`~dynid_env.model.robot_model.RobotModel`.
    n_samples : random states used; default ``max(100, 4 * n_params)``.
    seed : seed of the random states.
    rtol : rank tolerance relative to the largest pivot of the column-scaled QR.
    """
    if not 0 < rtol < 1:
        raise InputError(f"rtol must be in (0, 1), got {rtol}")
    n_samples = n_samples or max(100, 4 * model.n_params)
    rng = np.random.default_rng(seed)
    W = model.observation_matrix(*random_states(model, n_samples, rng))
    norms = np.linalg.norm(W, axis=0)
    nonzero = norms > rtol * max(norms.max(), 1.0)
    Ws = np.where(nonzero, W / np.where(nonzero, norms, 1.0), 0.0)
    _, R, _ = scipy.linalg.qr(Ws, mode="economic", pivoting=True)
    diag = np.abs(np.diag(R))
    rank = int(np.sum(diag > rtol * diag[0]))

    # Greedy selection in natural order: keep a column unless it lies in the span of the kept ones.
    kept: list[int] = []
    Q = np.zeros((W.shape[0], 0))
    for c in np.flatnonzero(nonzero):
        v = Ws[:, c]
        resid = v - Q @ (Q.T @ v)
        resid = resid - Q @ (Q.T @ resid)  # re-orthogonalise (classical Gram-Schmidt twice)
        if np.linalg.norm(resid) > np.sqrt(rtol):
            kept.append(int(c))
            Q = np.column_stack([Q, resid / np.linalg.norm(resid)])
    if len(kept) != rank:
        raise RankDeficientError(
            f"base-parameter selection is ambiguous for {model.name!r}: pivoted QR gives rank {rank}, "
            f"the ordered selection {len(kept)}; try another rtol (now {rtol:g}) or more samples"
        )
    index = np.array(kept, dtype=int)
    dependent = np.array([c for c in range(model.n_params) if c not in set(kept)], dtype=int)
    K, *_ = np.linalg.lstsq(W[:, index], W[:, dependent], rcond=None)
    K[np.abs(K) < 1e-10] = 0.0

    names_std = model.param_names
    param_names, expressions = [], []
    for row, c in enumerate(index):
        terms = [(1.0, names_std[c])] + [(float(K[row, d]), names_std[dep]) for d, dep in enumerate(dependent) if K[row, d] != 0.0]
        name = names_std[c] + ("R" if len(terms) > 1 else "")
        body = " + ".join(_format_term(cf, nm) for cf, nm in terms).replace("+ -", "- ")
        param_names.append(name)
        expressions.append(f"{name} = {body}")
    unidentifiable = [names_std[d] for d in dependent if not np.any(K[:, list(dependent).index(d)])]
    return BaseParameterModel(model, index, dependent, K, param_names, expressions, rtol, unidentifiable)
