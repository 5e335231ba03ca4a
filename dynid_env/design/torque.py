"""Torque limits in the design: the nominal model's torques along the trajectory stay within a
fraction of each joint's effort limit.

.. math:: |\\tau_j(t)| \\le f\\,\\tau_{j,max},\\qquad
          \\tau = Y(q, \\dot q, \\ddot q)\\,\\theta_{nominal}

(friction included; ``f`` = ``torque_fraction``, default 0.8; a joint without an effort limit is
unconstrained).  The torques are nonlinear in the trajectory's coefficients; the optimizer hands
SLSQP the rows of the fine-grid samples near their bound (see
:class:`~dynid_env.design.limit_rows.TorqueRows`), with Jacobians from a complex step in the
states, and certifies the end point on the fine grid (:meth:`TorqueLimit.worst`).
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InfeasibleError, InputError

__all__ = ["TorqueLimit", "torque_limit", "DEFAULT_TORQUE_FRACTION"]

#: share of each joint's effort limit the designed torques may use
DEFAULT_TORQUE_FRACTION = 0.8


def _nominal(model, theta):
    """``(regressor, theta)`` with ``tau = regressor(q, dq, ddq, sign_eps=) @ theta``, or None."""
    if theta is not None:
        return model.regressor, np.asarray(theta, dtype=float)
    inner, index = getattr(model, "model", None), getattr(model, "index", None)
    if inner is not None and index is not None and getattr(inner, "theta", None) is not None:
        # a base-parameter model: the standard regressor and theta give the same torques without the
        # column copy of the base regressor
        return inner.regressor, np.asarray(inner.theta, dtype=float)
    for attr in ("theta", "true_params"):
        th = getattr(model, attr, None)
        if th is not None:
            return model.regressor, np.asarray(th, dtype=float)
    return None


class TorqueLimit:
    """``|tau_j(t)| <= bound_j`` for the nominal model (``bound = fraction * effort``; inf = free).

    Parameters
    ----------
    regressor : callable ``(q, dq, ddq, *, sign_eps) -> Y`` of shape (M, n, p), complex-step safe
    theta : array (p,)
    bound : array (n,)
    fraction : float (kept for reports)
    """

    def __init__(self, regressor, theta, bound, fraction: float):
        self.regressor, self.theta = regressor, theta
        self.bound = np.asarray(bound, dtype=float)
        self.fraction = float(fraction)
        self.joints = np.flatnonzero(np.isfinite(self.bound))

    def torque(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Torques (M, n)."""
        return np.asarray(self.regressor(q, dq, ddq, sign_eps=sign_eps) @ self.theta).real

    def linearize(self, q, dq, ddq, *, sign_eps: float):
        """Torques (M, n) and ``J`` (3n, M, n): ``J[k*n + j, m, i] = d tau_i(t_m) / d s_kj(t_m)``
        for the states ``s = (q, dq, ddq)`` (complex step, all 3n perturbations in one call)."""
        m, n = q.shape
        h = 1e-30
        batch = [np.tile(np.asarray(s, dtype=complex), (3 * n, 1)) for s in (q, dq, ddq)]
        for k in range(3):
            for j in range(n):
                c = k * n + j
                batch[k][c * m:(c + 1) * m, j] += 1j * h
        tau = np.asarray(self.regressor(*batch, sign_eps=sign_eps) @ self.theta).reshape(3 * n, m, n)
        return tau[0].real.copy(), tau.imag / h

    def relative(self, tau) -> np.ndarray:
        """``|tau| / bound`` (M, n); 0 on unconstrained joints."""
        with np.errstate(divide="ignore"):
            return np.where(np.isfinite(self.bound), np.abs(tau) / self.bound, 0.0)

    def worst(self, q, dq, ddq, *, between: bool = False) -> float:
        """Largest ``|tau| / bound`` over the samples (a periodic grid) and constrained joints, exact
        model (sgn); ``between`` adds the between-samples allowance of :func:`_between_samples`."""
        if self.joints.size == 0:
            return 0.0
        tau = self.torque(q, dq, ddq, sign_eps=0.0)
        if between:
            allow = _between_samples(tau, dq)
            tau = np.abs(tau) + allow
        rel = self.relative(tau)
        return float(rel[:, self.joints].max())

    def check_home(self, q_home, joint_names=None) -> None:
        """Refuse a home posture whose static (gravity) torque already exceeds the bound."""
        q = np.asarray(q_home, dtype=float)[None, :]
        tau = self.torque(q, np.zeros_like(q), np.zeros_like(q))[0]
        rel = self.relative(tau[None, :])[0]
        bad = np.flatnonzero(rel >= 1.0)
        if bad.size:
            j = int(bad[0])
            name = f"joint {j + 1}" + (f" ({joint_names[j]!r})" if joint_names is not None else "")
            raise InfeasibleError(
                f"the torque of {name} resting at the home posture is {abs(tau[j]):.4g} N*m, above the "
                f"design bound {self.bound[j]:.4g} N*m ({self.fraction:g} x the effort limit); choose another "
                f"home posture or a larger torque_fraction")


def _between_samples(tau, dq) -> np.ndarray:
    """Per-sample allowance (M, n) for the rise of ``|tau|`` between two grid samples: ``h**2/8 *
    max|tau''|`` over the sample and its neighbours, ``h**2 tau''`` from second differences on the
    periodic grid, doubled for safety.  Where a Coulomb term jumps (the velocity changes sign
    between neighbours) the difference measures the jump, not a curvature: those samples take the
    largest curvature of the joint's smooth samples instead.  An estimate (the torque is not a
    finite Fourier series), not a proof like the kinematic bound."""
    d2 = np.abs(np.roll(tau, -1, axis=0) - 2 * tau + np.roll(tau, 1, axis=0))
    s = np.sign(dq)
    jump = (s != np.roll(s, 1, axis=0)) | (s != np.roll(s, -1, axis=0))
    smooth = np.where(jump, 0.0, d2)
    d2 = np.where(jump, smooth.max(axis=0, keepdims=True), d2)
    local = np.maximum(d2, np.maximum(np.roll(d2, 1, axis=0), np.roll(d2, -1, axis=0)))
    return local / 4.0  # twice h^2/8 |tau''|


def torque_limit(model, limits, *, fraction=DEFAULT_TORQUE_FRACTION, theta=None):
    """The :class:`TorqueLimit` of ``model`` under ``limits.effort`` (None if no effort limit is finite).

    ``fraction``: share of the effort limit (0, 1]; None disables the torque constraint.
    ``theta``: parameters of ``model.regressor`` (default: the model's nominal ones).
    """
    if fraction is None:
        return None
    fraction = float(fraction)
    if not 0.0 < fraction <= 1.0:
        raise InputError(f"expected torque_fraction in (0, 1], got {fraction!r}")
    effort = np.asarray(getattr(limits, "effort", None) if getattr(limits, "effort", None) is not None
                        else np.full(model.n_dof, np.inf), dtype=float)
    if not np.any(np.isfinite(effort)):
        return None
    nominal = _nominal(model, theta)
    if nominal is None:
        raise InputError(f"torque limits need the model's nominal parameters: {type(model).__name__} has no theta "
                         f"or true_params; pass theta= or torque_fraction=None")
    return TorqueLimit(nominal[0], nominal[1], fraction * effort, fraction)
