r"""Refuse a trajectory before anything moves: :func:`check_trajectory` and the limit arrays it checks against.

Split from :mod:`dynid_env.experiment.safety` (which re-exports the public
names): the check needs only a trajectory, limits and optionally a model, no
backend.  :func:`limit_arrays` turns any limits object (``JointLimits``,
``TrajectoryLimits``, or anything with ``lower``/``upper``/...) into per-joint
float arrays; the supervisor uses it too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dynid_env.errors import InputError, SafetyStop, StopReason
from dynid_env.input_checks import check_limit_values, per_joint

__all__ = ["TrajectoryCheck", "check_trajectory", "limit_arrays", "per_joint_limit"]


@dataclass(frozen=True)
class TrajectoryCheck:
    """What :func:`check_trajectory` found on its grid (the trajectory passed).

    Attributes
    ----------
    n_samples : int
        Grid points of one period.
    dt : float
        Grid spacing (s).
    peak : dict of str -> array (n_dof,)
        Largest ``|dq|``, ``|ddq|`` and ``|tau|`` per joint (``"velocity"``,
        ``"acceleration"``, ``"torque"``; torque only if a model was given) and
        the range ``"position_min"``, ``"position_max"``.
    margin : dict of str -> array (n_dof,)
        ``limit - peak`` per quantity (positions: distance to the nearer bound);
        ``inf`` for an unbounded quantity.
    torque_checked : bool
        False when no model (or no finite effort limit) was available.
    """

    n_samples: int
    dt: float
    peak: dict
    margin: dict
    torque_checked: bool

    def to_dict(self) -> dict:
        def clean(v):
            return [float(x) if math.isfinite(x) else None for x in np.asarray(v, dtype=float)]

        return {"n_samples": self.n_samples, "dt": self.dt, "torque_checked": self.torque_checked,
                "peak": {k: clean(v) for k, v in self.peak.items()},
                "margin": {k: clean(v) for k, v in self.margin.items()}}


# -- limits ---------------------------------------------------------------------------------------
def per_joint_limit(value, n: int, name: str) -> np.ndarray:
    """``value`` broadcast to shape ``(n,)`` as floats; NaN refused (``inf`` means unbounded)."""
    arr = per_joint(value, n, name)
    if np.any(np.isnan(arr)):
        raise InputError(f"{name} must not be NaN, got {arr.tolist()}")
    return arr


def limit_arrays(limits, n: int | None, *, effort=None) -> dict:
    """lower, upper, velocity, acceleration, effort as float arrays (missing ones: unbounded)."""
    out = {}
    for key in ("lower", "upper", "velocity", "acceleration", "effort"):
        value = getattr(limits, key, None)
        if key == "effort" and effort is not None:
            value = effort
        if value is None:
            if key in ("lower", "upper"):
                raise InputError(f"limits need lower and upper joint positions; {type(limits).__name__} has no "
                                 f"{key!r} (pass the model's limits or a TrajectoryLimits)")
            value = np.inf
        if n is None:
            n = int(np.size(value))
        out[key] = per_joint_limit(value, n, f"limits.{key}")
    out["lower"] = np.where(np.isfinite(out["lower"]), out["lower"], -np.inf)
    check_limit_values(out, positive=("velocity", "acceleration", "effort"))
    return out


# -- the trajectory check ---------------------------------------------------------------------------
_UNITS = {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s^2", "torque": "N*m"}
_SYMBOL = {"position": "q", "velocity": "|dq|", "acceleration": "|ddq|", "torque": "|tau|"}


def check_trajectory(trajectory, limits=None, *, model=None, theta=None, effort=None, oversample: int = 10,
                     rate: float = 100.0, rtol: float = 1e-6) -> TrajectoryCheck:
    r"""Refuse a trajectory that would leave the limits, before anything moves.

    One period ``[0, T)`` is sampled on the grid ``t_k = k / (rate * oversample)``
    (by default the 1 kHz grid on which :mod:`dynid_env.design.optimizer` enforces the
    limits) and, per joint :math:`j` and sample :math:`k`, checked for

    .. math:: l_j \le q_j(t_k) \le u_j,\quad |\dot q_j(t_k)| \le \dot q_{j,max},\quad
              |\ddot q_j(t_k)| \le \ddot q_{j,max},\quad
              |\tau_j(t_k)| \le \tau_{j,max},\quad
              \tau = \mathrm{ID}(q, \dot q, \ddot q; \theta)

    each with a relative tolerance ``rtol`` (rounding of designs whose limits
    are active).  The torque is the model's inverse dynamics (friction
    included) with ``theta`` (default the model's nominal parameters); it is
    checked only if a model and finite effort limits are available.

    Parameters
    ----------
    trajectory : object with ``period`` and ``sample(t)`` or ``evaluate(t)``
        returning ``(q, dq, ddq)``, each of shape (K, n_dof)
        (e.g. :class:`~dynid_env.trajectory.fourier.FourierTrajectory`).
    limits : JointLimits, TrajectoryLimits or any object with ``lower``,
        ``upper`` and optionally ``velocity``, ``acceleration``, ``effort``
        (arrays of shape (n_dof,)); default ``model.limits``.
    model : robot model, optional
        With ``inverse_dynamics(q, dq, ddq, theta)`` for the torque check.
    theta : array (n_params,), optional
        Parameters for the inverse dynamics (default ``model.theta``).
    effort : array (n_dof,), optional
        Torque limits (N*m), overriding ``limits.effort``.
    oversample, rate : int, float
        Grid density: ``rate * oversample`` samples per second.
    rtol : float
        Relative tolerance of every comparison.

    Returns
    -------
    TrajectoryCheck
        Peaks and margins, when the trajectory passes.

    Raises
    ------
    SafetyStop
        ``reason=StopReason.TRAJECTORY_LIMITS``; the message names the joint, the
        quantity, the time and the value of the worst violation and lists any
        other violated quantities.  The exception carries ``violations``, a
        list of dicts (joint, quantity, t, value, limit).
    """
    from dynid_env.experiment.runner import reference_grid

    if limits is None:
        limits = getattr(model, "limits", None)
        if limits is None:
            raise InputError("check_trajectory needs limits= (or a model with .limits)")
    if isinstance(oversample, bool) or int(oversample) != oversample or oversample < 1:
        raise InputError(f"oversample must be a positive integer, got {oversample!r}")
    if not (float(rate) > 0 and math.isfinite(float(rate))):
        raise InputError(f"rate must be a positive number of Hz, got {rate!r}")
    period = float(trajectory.period)
    n_grid = int(math.ceil(period * float(rate) * int(oversample) - 1e-9))
    if n_grid < 2:
        raise InputError(f"a period of {period:g} s gives {n_grid} grid point(s) at {rate:g} Hz x {oversample}; "
                         "raise rate or oversample")
    t = np.arange(n_grid) * (period / n_grid)
    q, dq, ddq = reference_grid(trajectory, t)
    n = q.shape[1]
    lim = limit_arrays(limits, n, effort=effort)
    for name, arr in (("q", q), ("dq", dq), ("ddq", ddq)):
        if not np.all(np.isfinite(arr)):
            k, j = (int(i) for i in np.argwhere(~np.isfinite(arr))[0])
            raise SafetyStop(f"trajectory refused before any motion: {name} of joint {j + 1} is {arr[k, j]} at "
                             f"t = {t[k]:.4f} s", reason=StopReason.TRAJECTORY_LIMITS)
    signals = {"position": q, "velocity": np.abs(dq), "acceleration": np.abs(ddq)}
    torque_checked = model is not None and bool(np.any(np.isfinite(lim["effort"])))
    if torque_checked:
        th = getattr(model, "theta", None) if theta is None else theta
        if th is None:
            raise InputError("the torque check needs theta= (the model has no nominal theta)")
        signals["torque"] = np.abs(np.asarray(model.inverse_dynamics(q, dq, ddq, th), dtype=float))

    violations = []
    margin, peak = {}, {}

    def excess(values, bound, sign):
        # sign * value <= bound (+ tolerance); returns the amount beyond it per sample
        tol = rtol * np.where(np.isfinite(bound), np.maximum(np.abs(bound), 1e-12), 0.0)
        return sign * values - (bound + tol)

    for kind, values in signals.items():
        if kind == "position":
            peak["position_min"], peak["position_max"] = values.min(axis=0), values.max(axis=0)
            margin[kind] = np.minimum(lim["upper"] - peak["position_max"], peak["position_min"] - lim["lower"])
            checks = ((values, lim["upper"], 1.0, "upper"), (values, -lim["lower"], -1.0, "lower"))
        else:
            bound = lim[{"velocity": "velocity", "acceleration": "acceleration", "torque": "effort"}[kind]]
            peak[kind] = values.max(axis=0)
            margin[kind] = bound - peak[kind]
            checks = ((values, bound, 1.0, "limit"),)
        for vals, bound, sign, side in checks:
            over = excess(vals, bound[None, :], sign)
            for j in np.flatnonzero((over > 0).any(axis=0)):
                k = int(np.argmax(over[:, j]))
                limit_value = sign * bound[j]
                violations.append({"joint": int(j) + 1, "quantity": kind, "side": side, "t": float(t[k]),
                                   "value": float(vals[k, j]), "limit": float(limit_value),
                                   "relative": float(over[k, j] / max(abs(bound[j]), 1e-12))})
    if violations:
        violations.sort(key=lambda v: -v["relative"])
        worst = violations[0]
        unit = _UNITS[worst["quantity"]]
        if worst["quantity"] == "position":
            side = "above the upper" if worst["side"] == "upper" else "below the lower"
            what = f"q = {worst['value']:.6g} {unit}, {side} limit {worst['limit']:.6g} {unit}"
        else:
            what = (f"{_SYMBOL[worst['quantity']]} = {worst['value']:.6g} {unit}, beyond the limit "
                    f"{worst['limit']:.6g} {unit}")
        others = sorted({(v["joint"], v["quantity"]) for v in violations[1:]} - {(worst["joint"], worst["quantity"])})
        also = ("; also violated: " + ", ".join(f"joint {j} {kind}" for j, kind in others)) if others else ""
        exc = SafetyStop(
            f"trajectory refused before any motion: joint {worst['joint']} {worst['quantity']} limit violated at "
            f"t = {worst['t']:.4f} s: {what}{also} (checked on {n_grid} samples of the {period:g} s period, "
            f"every {1e3 * period / n_grid:.3g} ms); scale the trajectory down or redesign it within the limits",
            reason=StopReason.TRAJECTORY_LIMITS)
        exc.violations = violations
        raise exc
    return TrajectoryCheck(n_samples=n_grid, dt=period / n_grid, peak=peak, margin=margin,
                           torque_checked=torque_checked)

