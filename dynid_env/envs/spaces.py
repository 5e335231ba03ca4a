r"""Action and observation spaces of :class:`~dynid_env.envs.torque_arm.TorqueArmEnv`.

Bounds come from the robot's limits, and only from them:

* ``q``: the joint limits widened by :data:`POSITION_MARGIN` (0.5 rad), ``dq``: twice the
  velocity limits -- exactly the termination bounds, so a policy sees the whole region it may
  live in and nothing beyond.  A step that ends outside terminates the episode and its
  observation is clipped into the space (``info["observation_clipped"]``; the termination
  reason reports the unclipped value).
* ``tau_measured``: the effort plus the largest Coulomb-friction correction of the sensor model,
  the bias and six noise standard deviations; a reading beyond is clipped too (a 6-sigma
  event: about one reading in 500 million).
* reference entries: the extremes of the reference grids the env may play; the phase as
  ``(sin, cos)`` in ``[-1, 1]``; a reaching goal within the joint limits.

Joints without limits (an unlimited revolute, a replay backend without a model) get
:data:`UNLIMITED_POSITION` / :data:`UNLIMITED_VELOCITY` / :data:`UNLIMITED_EFFORT`.  Limits that
cannot form a box (NaN, ``lower > upper``, a non-positive velocity or effort limit) are a
:class:`~dynid_env.errors.ModelError` naming the joint and its link.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from gymnasium import spaces

from dynid_env.errors import InputError, ModelError

__all__ = ["POSITION_MARGIN", "UNLIMITED_POSITION", "UNLIMITED_VELOCITY", "UNLIMITED_EFFORT", "Bounds",
           "robot_limits", "build_spaces", "check_consistent_inertia"]

#: how far beyond a joint limit (rad or m) the episode goes on
POSITION_MARGIN = 0.5
#: bounds used for a joint without a position / velocity / effort limit
UNLIMITED_POSITION = 1e4
UNLIMITED_VELOCITY = 100.0
UNLIMITED_EFFORT = 100.0


def _joint_label(model, j: int) -> str:
    joints = getattr(model, "joints", None)
    if joints is None:
        return f"joint {j + 1}"
    joint = joints[j]
    return f"joint {j + 1} {joint.name!r} (link {joint.link_name!r})"


def robot_limits(model, n_dof: int, backend_effort=None):
    """``(lower, upper, velocity, effort)`` arrays of shape (n_dof,), checked.

    Raises
    ------
    ModelError
        naming the joint and link whose limits cannot bound a space.
    """
    lim = getattr(model, "limits", None)
    if lim is None:  # backends without a model (fake double integrator, replay)
        effort = backend_effort
        effort = (np.full(n_dof, UNLIMITED_EFFORT) if effort is None or not np.all(np.isfinite(effort))
                  else np.asarray(effort, float))
        return np.full(n_dof, -np.inf), np.full(n_dof, np.inf), np.full(n_dof, np.inf), effort
    lower, upper, vel, effort = (np.asarray(getattr(lim, k), float).reshape(-1) for k in
                                 ("lower", "upper", "velocity", "effort"))
    for j in range(n_dof):
        what = None
        if np.isnan(lower[j]) or np.isnan(upper[j]) or lower[j] > upper[j]:
            what = f"position limits [{lower[j]}, {upper[j]}] (expected lower <= upper, not NaN)"
        elif not vel[j] > 0:
            what = f"velocity limit {vel[j]} (expected > 0 rad/s, or inf for none)"
        elif not (effort[j] > 0 and np.isfinite(effort[j])):
            what = f"effort limit {effort[j]} (expected a finite torque > 0 N*m)"
        if what:
            raise ModelError(f"the limits of {_joint_label(model, j)} cannot bound the env's spaces: {what}; "
                             "fix the URDF's <limit> of that joint")
    return lower, upper, vel, effort


def check_consistent_inertia(model, theta=None, *, triangle: bool = True) -> None:
    """Raise :class:`ModelError` naming the first link whose inertial parameters are not physical.

    A link is physical when its mass is >= 0 and its inertia tensor about the centre of mass is
    positive semi-definite and (``triangle=True``) obeys the triangle inequalities (each principal
    moment at most the sum of the other two).  Models without per-link parameters pass unchecked.
    The env checks with ``triangle=False`` (some vendor URDFs, xarm6's, break the triangle
    inequality yet simulate); :func:`~dynid_env.envs.randomisation.perturb_inertials` keeps both.
    """
    from dynid_env.envs.randomisation import link_inertials

    if getattr(model, "joints", None) is None or not hasattr(model, "per_joint_names"):
        return
    theta = model.theta if theta is None else theta
    for j, (m, c, I_c) in enumerate(link_inertials(model, theta)):
        if m < 0 or not np.isfinite(m):
            bad = f"mass {m:g} kg"
        elif m == 0 and np.abs(I_c).max() > 0:
            bad = "zero mass with a nonzero inertia"
        else:
            eig = np.linalg.eigvalsh(I_c)
            tol = 1e-12 * max(1.0, float(np.abs(eig).max()))
            if eig.min() < -tol:
                bad = f"inertia about the centre of mass with eigenvalue {eig.min():.3g} kg*m^2 (< 0)"
            elif triangle and 2.0 * eig.max() > eig.sum() + tol:
                bad = f"principal moments {np.round(eig, 6).tolist()} violating the triangle inequality"
            else:
                continue
        raise ModelError(f"{_joint_label(model, j).replace('joint', 'the link of joint', 1)} is physically "
                         f"inconsistent: {bad}; its mass matrix can be singular or indefinite, so the env "
                         "cannot bound its motion (fix its <inertial> or the parameter vector)")


def _outward(x: np.ndarray, dtype, direction: float) -> np.ndarray:
    """``x`` in ``dtype``, rounded away from the box so that every float64 value inside the float64
    bound stays inside after the cast (float32 rounds 10.4 down to 10.39999962)."""
    y = x.astype(dtype)
    inside = y > x if direction < 0 else y < x
    return np.where(inside, np.nextafter(y, np.asarray(direction, dtype)), y).astype(dtype)


@dataclass
class Bounds:
    """What :func:`build_spaces` gives the env."""

    action_space: spaces.Box
    observation_space: spaces.Box
    names: list[str]
    effort: np.ndarray
    state_lo: list[float]   # termination bounds of [q, dq] as Python floats (the hot path)
    state_hi: list[float]
    obs_lo: np.ndarray      # float64 copies of the observation bounds (for clipping)
    obs_hi: np.ndarray
    tau_hi: list[float]


def build_spaces(*, model, n_dof: int, action_mode: str, dtype, torque_noise_std=0.0, torque_bias=0.0,
                 reference_extremes=None, observe_phase: bool = False, goal: bool = False,
                 effort_backend=None) -> Bounds:
    """The env's action and observation boxes (see the module docstring).

    ``torque_noise_std``, ``torque_bias``: the largest sensor noise std and bias per joint (N*m)
    the episodes may have; ``reference_extremes``: ``(lo, hi)`` arrays of shape (3, n_dof)
    bounding ``q_ref, dq_ref, ddq_ref`` over every reference the env may play, or ``None``.
    """
    n = n_dof
    lower, upper, vel, effort = robot_limits(model, n, effort_backend)
    if action_mode == "torque":
        action_space = spaces.Box(-effort.astype(dtype), effort.astype(dtype), dtype=dtype)
    else:
        action_space = spaces.Box(-np.ones(n, dtype), np.ones(n, dtype), dtype=dtype)
    q_lo = np.where(np.isfinite(lower), lower - POSITION_MARGIN, -UNLIMITED_POSITION)
    q_hi = np.where(np.isfinite(upper), upper + POSITION_MARGIN, UNLIMITED_POSITION)
    dq_hi = np.where(np.isfinite(vel), 2.0 * vel, UNLIMITED_VELOCITY)
    noise = np.asarray(torque_noise_std, float) * np.ones(n)
    bias = np.abs(np.asarray(torque_bias, float)) * np.ones(n)
    fc = np.abs(np.asarray(getattr(model, "friction_coulomb", np.zeros(n)), float)) * np.ones(n)
    # the sensor reads sat(tau) + Fc (sgn - tanh): at most effort + 2 Fc, plus bias and noise
    tau_hi = effort + 2.0 * fc + bias + 6.0 * noise
    lo, hi = [q_lo, -dq_hi, -tau_hi], [q_hi, dq_hi, tau_hi]
    names = [f"{s}{j + 1}" for s in ("q", "dq", "tau_measured") for j in range(n)]
    if reference_extremes is not None:
        r_lo, r_hi = (np.asarray(x, float) for x in reference_extremes)
        if r_lo.shape != (3, n) or np.any(r_lo > r_hi):
            raise InputError(f"reference extremes must be (3, {n}) arrays with lo <= hi")
        lo += list(r_lo)
        hi += list(r_hi)
        names += [f"{s}{j + 1}" for s in ("q_ref", "dq_ref", "ddq_ref") for j in range(n)]
        if observe_phase:
            lo.append(-np.ones(2))
            hi.append(np.ones(2))
            names += ["phase_sin", "phase_cos"]
    if goal:
        lo.append(np.where(np.isfinite(lower), lower, -UNLIMITED_POSITION))
        hi.append(np.where(np.isfinite(upper), upper, UNLIMITED_POSITION))
        names += [f"q_goal{j + 1}" for j in range(n)]
    obs_lo, obs_hi = np.concatenate(lo), np.concatenate(hi)
    observation_space = spaces.Box(_outward(obs_lo, dtype, -np.inf), _outward(obs_hi, dtype, np.inf), dtype=dtype)
    return Bounds(action_space, observation_space, names, effort.copy(),
                  np.concatenate([q_lo, -dq_hi]).tolist(), np.concatenate([q_hi, dq_hi]).tolist(),
                  obs_lo, obs_hi, tau_hi.tolist())
