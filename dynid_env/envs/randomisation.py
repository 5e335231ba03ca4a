r"""Per-episode randomisation of :class:`~dynid_env.envs.torque_arm.TorqueArmEnv` (``randomize=``).

Every draw comes from the env's ``np_random`` (seeded by ``reset(seed=...)``), in a fixed
order, so equal seeds give equal episodes.  Keys of the ``randomize`` dict, each off unless given:

``"q0"`` : float (rad)
    Start posture ``q0 + N(0, s^2)`` per joint, clipped to the joint limits shrunk by
    :data:`Q0_MARGIN`; with a reference, ``q0`` is the reference at the episode's phase and
    ``dq0`` its velocity there.
``"phase"`` : bool
    Start the reference at a uniformly drawn control step of its period (the observation's
    phase tells where).
``"references"`` : list of trajectories (or JSON paths)
    One is picked uniformly per episode (``reference=`` is the first if not given).
``"friction"`` : float ``r`` in [0, 1)
    Every joint's viscous and Coulomb coefficients scaled by independent ``U(1 - r, 1 + r)``.
``"inertia"`` : float ``r`` in [0, 1)
    Physically consistent perturbation of each link (:func:`perturb_inertials`): mass scaled by
    ``s_m ~ U(1 - r, 1 + r)``, centre of mass by ``s_c ~ U(1 - r, 1 + r)`` along its direction,
    the inertia about the centre of mass by ``s_m * s_I`` with ``s_I ~ U(1 - r, 1 + r)``.
    Positive scales keep the mass positive and the central inertia positive definite with its
    triangle inequalities, so every draw is a physical arm.
``"torque_noise_std"`` : (low, high), each a float or per-joint array (N*m)
    Sensor noise standard deviation per joint, uniform in ``[low, high]``.

Friction, inertia and noise change the simulated arm: the env then builds a new backend at
reset with ``model=model.with_theta(theta)`` (about 8 ms on planar2, 30 ms on kuka_iiwa), which
needs the backend given by name.  The episode's standard parameter vector is
``env.episode_theta`` and, with ``truth_in_info``, ``info["theta"]`` of ``reset``.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["RANDOMIZE_KEYS", "Q0_MARGIN", "link_inertials", "theta_from_inertials", "perturb_inertials",
           "Randomization"]

RANDOMIZE_KEYS = ("q0", "phase", "references", "friction", "inertia", "torque_noise_std")
#: how far inside the joint limits (rad) a randomised start posture stays
Q0_MARGIN = 0.1


def link_inertials(model, theta):
    """Per link ``(m, c, I_c)``: mass (kg), centre of mass (3,) in the link frame, inertia (3, 3)
    about the centre of mass, from a standard parameter vector (order of ``model.param_names``)."""
    theta = np.asarray(theta, float)
    npj = model.n_per_joint
    out = []
    for j in range(model.n_dof):
        xx, xy, xz, yy, yz, zz, mx, my, mz, m = theta[j * npj:j * npj + 10]
        I_o = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        mc = np.array([mx, my, mz])
        c = mc / m if m > 0 else np.zeros(3)
        # parallel axis: I_o = I_c + m (|c|^2 I - c c^T)
        I_c = I_o - m * (c @ c * np.eye(3) - np.outer(c, c))
        out.append((float(m), c, I_c))
    return out


def theta_from_inertials(model, theta, inertials) -> np.ndarray:
    """``theta`` with each link's 10 inertial entries replaced by those of ``(m, c, I_c)``."""
    theta = np.array(theta, float)
    npj = model.n_per_joint
    for j, (m, c, I_c) in enumerate(inertials):
        I_o = I_c + m * (c @ c * np.eye(3) - np.outer(c, c))
        theta[j * npj:j * npj + 10] = [I_o[0, 0], I_o[0, 1], I_o[0, 2], I_o[1, 1], I_o[1, 2], I_o[2, 2],
                                       *(m * c), m]
    return theta


def perturb_inertials(model, theta, rng: np.random.Generator, spread: float) -> np.ndarray:
    """A physically consistent random perturbation of every link's inertial parameters.

    Per link: ``m' = s_m m``, ``c' = s_c c``, ``I_c' = s_m s_I I_c``, with the three scales
    independent ``U(1 - spread, 1 + spread)``; friction entries are left alone.  Returns the new
    standard vector (same order as ``theta``).
    """
    spread = _fraction(spread, "randomize['inertia']")
    new = []
    for m, c, I_c in link_inertials(model, theta):
        s_m, s_c, s_i = rng.uniform(1.0 - spread, 1.0 + spread, size=3)
        new.append((m * s_m, c * s_c, I_c * (s_m * s_i)))
    return theta_from_inertials(model, theta, new)


def _fraction(value, name: str) -> float:
    try:
        r = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a relative spread in [0, 1), got {value!r}") from exc
    if not 0.0 <= r < 1.0:
        raise InputError(f"{name} must be a relative spread in [0, 1), got {value!r}")
    return r


class Randomization:
    """The parsed ``randomize=`` options of an env (see the module docstring)."""

    def __init__(self, options, n_dof: int) -> None:
        options = dict(options or {})
        reject_unknown(options, "TorqueArmEnv(randomize=...)", RANDOMIZE_KEYS)
        self.n_dof = n_dof
        q0 = options.get("q0")
        self.q0_std = None if q0 is None else float(q0)
        if self.q0_std is not None and not (self.q0_std >= 0 and np.isfinite(self.q0_std)):
            raise InputError(f"randomize['q0'] must be a standard deviation >= 0 rad, got {q0!r}")
        self.phase = bool(options.get("phase", False))
        self.references = options.get("references")
        if self.references is not None and (isinstance(self.references, (str, bytes)) or not len(self.references)):
            raise InputError("randomize['references'] must be a non-empty list of trajectories or JSON paths")
        self.friction = None if options.get("friction") is None else _fraction(options["friction"], "randomize['friction']")
        self.inertia = None if options.get("inertia") is None else _fraction(options["inertia"], "randomize['inertia']")
        noise = options.get("torque_noise_std")
        self.noise = None
        if noise is not None:
            try:
                low, high = noise
                low, high = (np.broadcast_to(np.asarray(v, float), (n_dof,)).copy() for v in (low, high))
            except (TypeError, ValueError) as exc:
                raise InputError("randomize['torque_noise_std'] must be (low, high), each a float or "
                                 f"{n_dof} per-joint values in N*m, got {noise!r}") from exc
            if np.any(low < 0) or np.any(high < low) or not np.all(np.isfinite(high)):
                raise InputError(f"randomize['torque_noise_std'] needs 0 <= low <= high, got {noise!r}")
            self.noise = (low, high)

    @property
    def physics(self) -> bool:
        """True if episodes change the simulated arm or its sensors (a new backend per reset)."""
        return self.friction is not None or self.inertia is not None or self.noise is not None

    def sample_theta(self, model, rng: np.random.Generator) -> np.ndarray:
        """The episode's standard parameters: the model's, with friction and inertia perturbed."""
        theta = np.array(model.theta, float)
        if self.inertia is not None:
            theta = perturb_inertials(model, theta, rng, self.inertia)
        if self.friction is not None:
            r = self.friction
            for name in ("FV", "FC"):
                cols = model.per_joint_names.index(name) + model.n_per_joint * np.arange(model.n_dof)
                theta[cols] *= rng.uniform(1.0 - r, 1.0 + r, size=model.n_dof)
        return theta

    def sample_noise(self, rng: np.random.Generator):
        if self.noise is None:
            return None
        low, high = self.noise
        return low + (high - low) * rng.random(self.n_dof)

    def sample_q0(self, q0, lower, upper, rng: np.random.Generator) -> np.ndarray:
        if not self.q0_std:
            return q0
        q = q0 + self.q0_std * rng.standard_normal(self.n_dof)
        lo = np.where(np.isfinite(lower), lower + Q0_MARGIN, -np.inf)
        hi = np.where(np.isfinite(upper), upper - Q0_MARGIN, np.inf)
        return np.clip(q, np.minimum(lo, hi), np.maximum(lo, hi))
