"""The limits a trajectory must respect, the home posture it is centred on, and user overrides.

A real arm's joint ranges are rarely symmetric about 0 (Franka Panda joint 4 is about
[-3.07, -0.07], Unitree Z1 joint 2 [0, 2.97]), so every excitation is centred on a *home*
posture ``q_home`` inside the ranges and starts and ends at rest there
(:func:`home_posture`).  The position limits are the URDF's lower/upper values, overridable
per joint (:func:`override_limits`; an override wider than the URDF's range warns with
:class:`LimitOverrideWarning`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from dynid_env.errors import InfeasibleError, InputError, ShapeError
from dynid_env.input_checks import as_float_array, check_limit_values, per_joint

__all__ = ["TrajectoryLimits", "LimitReport", "LimitOverrideWarning", "home_posture", "override_limits"]


class LimitOverrideWarning(UserWarning):
    """A user-given limit is wider than the robot's own (URDF) limit: the arm may refuse it or be damaged."""


@dataclass(frozen=True)
class TrajectoryLimits:
    """Joint limits a trajectory must respect, each of shape ``(n_dof,)``.

    ``lower <= q <= upper``, ``|dq| <= velocity``, ``|ddq| <= acceleration`` and, for the
    torques of a model along the trajectory, ``|tau| <= effort`` (``inf``, the default:
    no torque limit).
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray = None

    def __post_init__(self):
        arrays = {}
        n = None
        for name in ("lower", "upper", "velocity", "acceleration", "effort"):
            value = getattr(self, name)
            if name == "effort" and value is None:
                value = np.full(n, np.inf)
            arr = np.atleast_1d(as_float_array(value, f"limits.{name}"))
            if arr.ndim != 1 or (n is not None and arr.shape[0] != n):
                raise ShapeError(f"expected limits.{name} of shape ({n if n else 'n_dof'},), got {arr.shape}")
            n = arr.shape[0]
            arrays[name] = arr.copy()
        check_limit_values(arrays, positive=("velocity", "acceleration", "effort"))
        for name, arr in arrays.items():
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def n_dof(self) -> int:
        return int(self.lower.shape[0])

    @classmethod
    def symmetric(cls, n_dof: int, position: float, velocity: float, acceleration: float,
                  effort: float = math.inf) -> "TrajectoryLimits":
        """Same bounds ``|q| <= position`` etc. for ``n_dof`` joints."""
        ones = np.ones(int(n_dof))
        return cls(-position * ones, position * ones, velocity * ones, acceleration * ones, effort * ones)

    @classmethod
    def from_model(cls, limits) -> "TrajectoryLimits":
        """From a model's ``limits`` (lower/upper/velocity/acceleration and, if present, effort)."""
        if isinstance(limits, TrajectoryLimits):
            return limits
        try:
            return cls(limits.lower, limits.upper, limits.velocity, limits.acceleration,
                       getattr(limits, "effort", None))
        except AttributeError as exc:
            raise InputError(f"expected an object with lower, upper, velocity, acceleration; got "
                             f"{type(limits).__name__}") from exc

    def replaced(self, **fields) -> "TrajectoryLimits":
        """A copy with some fields (``lower=``, ``effort=`` ...) replaced; scalars broadcast."""
        unknown = set(fields) - {"lower", "upper", "velocity", "acceleration", "effort"}
        if unknown:
            raise InputError(f"unknown limit {sorted(unknown)[0]!r}; expected lower, upper, velocity, "
                             f"acceleration or effort")
        new = {k: getattr(self, k) for k in ("lower", "upper", "velocity", "acceleration", "effort")}
        new.update({k: per_joint(v, self.n_dof, f"limits.{k}") for k, v in fields.items()})
        return TrajectoryLimits(**new)

    @property
    def has_effort(self) -> bool:
        return bool(np.any(np.isfinite(self.effort)))

    def to_dict(self) -> dict:
        # JSON has no inf: an unbounded limit is written as None; effort only when one is finite
        keys = ("lower", "upper", "velocity", "acceleration") + (("effort",) if self.has_effort else ())
        return {k: [float(v) if math.isfinite(v) else None for v in getattr(self, k)] for k in keys}

    @classmethod
    def from_dict(cls, d: dict) -> "TrajectoryLimits":
        def arr(key, sign=1.0):
            return [sign * math.inf if v is None else float(v) for v in d[key]]

        try:
            effort = arr("effort") if d.get("effort") is not None else None
            return cls(arr("lower", -1.0), arr("upper"), arr("velocity"), arr("acceleration"), effort)
        except KeyError as exc:
            raise InputError(f"limits record lacks key {exc.args[0]!r}") from exc


@dataclass(frozen=True)
class LimitReport:
    """Distance of a sampled trajectory to its limits.

    ``margin[kind]`` has shape ``(n_dof,)``: the smallest ``limit - |value|`` over
    the samples (for positions ``min(upper - q, q - lower)``); negative means
    violated.  ``relative_violation`` is the largest violation divided by the
    limit (0 when everything is inside).
    """

    margin: dict = field(default_factory=dict)
    n_samples: int = 0

    @property
    def worst_margin(self) -> float:
        return float(min(np.min(v) for v in self.margin.values()))

    @property
    def max_violation(self) -> float:
        return float(max(0.0, -self.worst_margin))

    relative_violation: float = 0.0

    @property
    def ok(self) -> bool:
        return self.max_violation == 0.0

    def to_dict(self) -> dict:
        return {"n_samples": self.n_samples, "max_violation": self.max_violation,
                "relative_violation": self.relative_violation,
                "margin": {k: [float(x) for x in v] for k, v in self.margin.items()}}


def home_posture(limits, home="mid", *, joint_names=None) -> np.ndarray:
    """The posture ``q_home`` (n_dof,) an excitation is centred on, strictly inside the position limits.

    Parameters
    ----------
    limits : TrajectoryLimits or an object with ``lower`` and ``upper``
    home : ``"mid"`` (default), ``"zero"``, or an array_like of shape (n_dof,)
        ``"mid"``: the middle of each joint's range; a joint with one infinite side sits
        π inside its finite bound, a joint with none (continuous) at 0.
    joint_names : optional names used in messages (default ``joint 1`` ...)

    Raises
    ------
    InfeasibleError
        ``q_home`` of a joint on or outside its limits, naming the joint, its range and the value.
    """
    lower = np.asarray(limits.lower, dtype=float)
    upper = np.asarray(limits.upper, dtype=float)
    n = lower.shape[0]
    if isinstance(home, str):
        if home == "mid":
            lo_ok, hi_ok = np.isfinite(lower), np.isfinite(upper)
            lo, hi = np.where(lo_ok, lower, 0.0), np.where(hi_ok, upper, 0.0)
            q = np.where(lo_ok & hi_ok, 0.5 * (lo + hi),
                         np.where(lo_ok, lo + math.pi, np.where(hi_ok, hi - math.pi, 0.0)))
        elif home == "zero":
            q = np.zeros(n)
        else:
            raise InputError(f"expected home 'mid', 'zero' or {n} joint positions, got {home!r}")
    else:
        q = per_joint(home, n, "q_home")
        if not np.all(np.isfinite(q)):
            raise InputError(f"expected finite q_home, got {q.tolist()}")
    bad = np.flatnonzero(~((lower < q) & (q < upper)))
    if bad.size:
        j = int(bad[0])
        name = _joint_label(j, joint_names)
        raise InfeasibleError(
            f"home posture of {name} at {q[j]:g} rad is not strictly inside its position limits "
            f"[{lower[j]:g}, {upper[j]:g}]: expected lower < q_home < upper; give a q_home inside the range "
            f"(or home='mid') or widen the limit")
    return q


def override_limits(limits, *, lower=None, upper=None, velocity=None, acceleration=None, effort=None,
                    joint_names=None) -> TrajectoryLimits:
    """``limits`` (e.g. a robot's URDF limits) with some fields overridden per joint.

    Each override is a scalar (every joint) or an array (n_dof,) in which ``nan`` keeps the
    robot's value.  An override wider than the robot's limit (a lower bound below the URDF's,
    an upper bound, velocity, acceleration or effort above it) warns with
    :class:`LimitOverrideWarning` naming the joint; it is applied all the same.
    """
    base = TrajectoryLimits.from_model(limits)
    n = base.n_dof
    out = {}
    for key, value in (("lower", lower), ("upper", upper), ("velocity", velocity), ("acceleration", acceleration),
                       ("effort", effort)):
        old = getattr(base, key)
        if value is None:
            out[key] = old
            continue
        new = per_joint(value, n, f"limits.{key}")
        new = np.where(np.isnan(new), old, new)
        wider = (new < old) if key == "lower" else (new > old)
        for j in np.flatnonzero(wider):
            warnings.warn(f"{key} limit of {_joint_label(int(j), joint_names)} overridden to {new[j]:g}, wider than "
                          f"the robot's {old[j]:g}", LimitOverrideWarning, stacklevel=2)
        out[key] = new
    return TrajectoryLimits(**out)


def _joint_label(j: int, names) -> str:
    if names is not None and j < len(names):
        return f"joint {j + 1} ({names[j]!r})"
    return f"joint {j + 1}"
