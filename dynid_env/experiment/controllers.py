r"""Tracking controllers that make the arm follow an excitation trajectory.

A controller is told the reference once, on the control grid of one period
(:meth:`Controller.plan`), then asked for a torque at every control step::

    ctrl.plan(t, q_ref, dq_ref, ddq_ref, dt)   # arrays (K,), (K, n_dof) x 3
    tau = ctrl(k, q, dq)                       # k: step index; periodic, k % K is used

Planning ahead lets model-based controllers evaluate the model for the whole
period in one vectorised call instead of once per millisecond.

Two controllers:

* :class:`ComputedTorque` -- feedforward of the model's inverse dynamics along
  the reference plus a PD loop shaped by the inertia matrix,

  .. math:: \tau = \hat M(q_r)\,(K_p e + K_d \dot e) + \hat\tau(q_r, \dot q_r, \ddot q_r),
            \qquad e = q_r - q,

  which makes the error dynamics :math:`\ddot e + K_d \dot e + K_p e \approx 0`
  robot-independent (gains in 1/s² and 1/s) -- except for viscous friction, which the
  feedforward compensates at the reference velocity only: the error itself sees
  :math:`M\ddot e + (F_v + M K_d)\dot e + M K_p e = 0`.  On a light link with large friction
  (xArm7's wrist: :math:`M = 1.4\cdot10^{-4}` kg m², :math:`F_v = 2` N m s/rad) the slow pole
  :math:`M K_p / F_v` is 0.06 rad/s: a position error would take 16 s to decay.
  ``friction_stiffness`` (default on) adds :math:`F_v (K_p/K_d)\,e`, giving
  :math:`M(s^2 + K_d s + K_p) + F_v (s + K_p/K_d)`, whose poles stay in the left half-plane
  and between the designed ones and :math:`-K_p/K_d` (15 rad/s by default) whatever
  :math:`F_v / M` is; a link without friction is unchanged.  ``mode="state"`` evaluates
  :math:`\hat M(q)(\ddot q_r + K_p e + K_d \dot e) + \hat h(q, \dot q)` at the
  measured state instead (textbook computed torque; much slower per step).
* :class:`PID` -- independent joint PID in N*m/rad, optionally with the model
  feedforward, as on the paper's rig.

If the backend gives no velocity (``dq is None``) the controllers use the
backward difference of the measured positions.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError, ShapeError
from dynid_env.input_checks import per_joint

__all__ = ["Controller", "ComputedTorque", "PID", "smooth_coulomb"]


def _gains(value, n: int, name: str) -> np.ndarray:
    arr = per_joint(value, n, f"gain {name}")
    if not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InputError(f"gain {name} must be finite and >= 0, got {arr.tolist()}")
    return arr


def smooth_coulomb(model, theta, dq, tau, eps) -> np.ndarray:
    r"""``tau`` (the model's inverse dynamics at velocities ``dq``, exact :math:`F_c\operatorname{sgn}`)
    with the Coulomb term replaced by :math:`F_c\tanh(\dot q/\varepsilon)` per joint.

    A simulated arm's friction is smooth near zero velocity (the PyBullet
    backend's ``tanh`` with ``coulomb_eps_per_joint``).  A feedforward with the
    exact sign would push the full :math:`F_c` on a joint that is at rest or
    crossing zero velocity, where the simulated friction is near zero: on a
    light wrist link that is a kick of thousands of rad/s².  ``eps`` None, or
    a model without Coulomb columns, leaves ``tau`` as it is.
    """
    if eps is None or not hasattr(model, "_col") or "FC" not in getattr(model, "per_joint_names", ()):
        return tau
    theta = model.theta if theta is None else np.asarray(theta, dtype=float)
    fc = theta[model._col("FC")]
    eps = np.broadcast_to(np.asarray(eps, dtype=float), (model.n_dof,))
    return tau + fc * (np.tanh(dq / eps) - np.sign(dq))


def _viscous(model, theta) -> np.ndarray:
    """The viscous-friction coefficients ``FV`` the controller believes in (zeros for a model without them)."""
    n = model.n_dof
    if not hasattr(model, "_col") or "FV" not in getattr(model, "per_joint_names", ()):
        return np.zeros(n)
    theta = model.theta if theta is None else np.asarray(theta, dtype=float)
    return np.maximum(np.asarray(theta[model._col("FV")], dtype=float), 0.0)


class Controller:
    """Base class: stores the planned reference and estimates velocity when needed.

    ``coulomb_eps`` (rad/s, per joint) smooths the Coulomb term of a model
    feedforward as :func:`smooth_coulomb` does; ``"auto"`` (the default) means
    the backend's own smoothing when :func:`~dynid_env.experiment.runner.run_experiment`
    drives a simulated arm, the exact sign otherwise (a real arm's friction).
    """

    n_dof: int
    coulomb_eps = "auto"

    def _coulomb_eps(self):
        eps = self.coulomb_eps
        return None if isinstance(eps, str) else eps

    def plan(self, t, q_ref, dq_ref, ddq_ref, dt: float) -> None:
        """Take the reference of one period on the control grid; resets the controller's memory.

        Parameters
        ----------
        t : array of shape (K,)
            Control instants of one period (s).
        q_ref, dq_ref, ddq_ref : arrays of shape (K, n_dof)
        dt : float
            Control period (s).
        """
        q_ref = np.asarray(q_ref, dtype=float)
        if q_ref.ndim != 2 or q_ref.shape[1] != self.n_dof:
            raise ShapeError(f"expected q_ref of shape (K, {self.n_dof}), got {q_ref.shape}")
        self.t = np.asarray(t, dtype=float)
        self.q_ref, self.dq_ref, self.ddq_ref = q_ref, np.asarray(dq_ref, float), np.asarray(ddq_ref, float)
        self.dt = float(dt)
        self._q_prev = None
        self._integral = np.zeros(self.n_dof)

    def _velocity(self, q, dq) -> np.ndarray:
        if dq is not None:
            self._q_prev = q
            return np.asarray(dq, dtype=float)
        prev, self._q_prev = self._q_prev, q
        return np.zeros(self.n_dof) if prev is None else (q - prev) / self.dt

    def __call__(self, k: int, q, dq) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


class ComputedTorque(Controller):
    """Model-based tracking (see the module docstring).

    Parameters
    ----------
    model : linear-in-parameters model with ``inverse_dynamics`` and ``mass_matrix``
        (a :class:`~dynid_env.model.robot_model.RobotModel`).
    kp, kd : float or array (n_dof,)
        Error-dynamics gains (1/s², 1/s).  Defaults 900 and 60: a critically
        damped 30 rad/s loop, which tracks the paper's trajectories on
        planar2 to well under a milliradian.
    theta : array, optional
        Parameters the controller believes in (default: the model's nominal).
    mode : {"reference", "state"}
        Evaluate the model along the reference (planned once, fast) or at the
        measured state every step (slow: a model evaluation per step).
    friction_stiffness : bool
        In ``"reference"`` mode, add ``FV * kp / kd * e`` with the model's viscous friction
        (see the module docstring; ``"state"`` mode cancels the friction at the measured velocity
        instead).
    """

    def __init__(self, model, *, kp=900.0, kd=60.0, theta=None, mode: str = "reference",
                 friction_stiffness: bool = True) -> None:
        self.model = model
        self.n_dof = model.n_dof
        self.kp = _gains(kp, self.n_dof, "kp")
        self.kd = _gains(kd, self.n_dof, "kd")
        self.theta = theta
        if mode not in ("reference", "state"):
            raise InputError(f"mode must be 'reference' or 'state', got {mode!r}")
        self.mode = mode
        self.friction_stiffness = bool(friction_stiffness)
        self._kf = 0.0
        if self.friction_stiffness and mode == "reference":
            fv = _viscous(model, theta)
            with np.errstate(divide="ignore", invalid="ignore"):
                self._kf = np.where(self.kd > 0, fv * self.kp / self.kd, 0.0)

    #: reference samples per model evaluation in :meth:`plan` (bounds the regressor's memory:
    #: a 7-joint mass matrix over 20 000 samples at once would need over a gigabyte)
    chunk = 1000

    def plan(self, t, q_ref, dq_ref, ddq_ref, dt: float) -> None:
        super().plan(t, q_ref, dq_ref, ddq_ref, dt)
        if self.mode == "reference":
            k = self.q_ref.shape[0]
            parts = [slice(i, min(i + self.chunk, k)) for i in range(0, k, self.chunk)]
            self._tau_ff = np.concatenate([self.model.inverse_dynamics(self.q_ref[s], self.dq_ref[s], self.ddq_ref[s],
                                                                       self.theta) for s in parts])
            self._tau_ff = smooth_coulomb(self.model, self.theta, self.dq_ref, self._tau_ff, self._coulomb_eps())
            self._M = np.concatenate([self.model.mass_matrix(self.q_ref[s], self.theta) for s in parts])

    def __call__(self, k: int, q, dq) -> np.ndarray:
        k = k % self.q_ref.shape[0]
        q = np.asarray(q, dtype=float)
        dq = self._velocity(q, dq)
        e = self.q_ref[k] - q
        de = self.dq_ref[k] - dq
        if self.mode == "reference":
            return self._tau_ff[k] + self._M[k] @ (self.kp * e + self.kd * de) + self._kf * e
        v = self.ddq_ref[k] + self.kp * e + self.kd * de
        tau = self.model.inverse_dynamics(q, dq, v, self.theta)[0]
        return smooth_coulomb(self.model, self.theta, dq, tau, self._coulomb_eps())

    def __repr__(self) -> str:
        extra = "" if self.friction_stiffness else ", friction_stiffness=False"
        return f"ComputedTorque(kp={self.kp.tolist()}, kd={self.kd.tolist()}, mode={self.mode!r}{extra})"


class PID(Controller):
    r"""Independent joint PID, :math:`\tau = K_p e + K_i \int e\,dt + K_d \dot e\ [+ \hat\tau_{ff}]`.

    Parameters
    ----------
    kp, ki, kd : float or array (n_dof,)
        Gains in N*m/rad, N*m/(rad s), N*m s/rad.  Defaults (for planar2):
        ``kp=(2000, 800)``, ``ki=(4000, 1600)``, ``kd=(40, 12)``.
    n_dof : int
        Number of joints (default: from ``feedforward`` or 2).
    feedforward : model, optional
        If given, adds its inverse dynamics along the reference.
    integral_limit : float
        Anti-windup clamp of each integral term (N*m).
    """

    def __init__(self, *, kp=(2000.0, 800.0), ki=(4000.0, 1600.0), kd=(40.0, 12.0), n_dof=None,
                 feedforward=None, integral_limit: float = 5.0) -> None:
        self.n_dof = int(n_dof if n_dof is not None else (feedforward.n_dof if feedforward is not None else 2))
        self.kp = _gains(kp, self.n_dof, "kp")
        self.ki = _gains(ki, self.n_dof, "ki")
        self.kd = _gains(kd, self.n_dof, "kd")
        self.feedforward = feedforward
        self.integral_limit = float(integral_limit)

    def plan(self, t, q_ref, dq_ref, ddq_ref, dt: float) -> None:
        super().plan(t, q_ref, dq_ref, ddq_ref, dt)
        if self.feedforward is None:
            self._tau_ff = np.zeros_like(self.q_ref)
        else:
            k, c = self.q_ref.shape[0], ComputedTorque.chunk
            self._tau_ff = np.concatenate([self.feedforward.inverse_dynamics(self.q_ref[i:i + c], self.dq_ref[i:i + c],
                                                                             self.ddq_ref[i:i + c])
                                           for i in range(0, k, c)])
            self._tau_ff = smooth_coulomb(self.feedforward, None, self.dq_ref, self._tau_ff, self._coulomb_eps())

    def __call__(self, k: int, q, dq) -> np.ndarray:
        k = k % self.q_ref.shape[0]
        q = np.asarray(q, dtype=float)
        dq = self._velocity(q, dq)
        e = self.q_ref[k] - q
        de = self.dq_ref[k] - dq
        self._integral = self._integral + e * self.dt
        if self.integral_limit > 0:
            lim = self.integral_limit / np.maximum(self.ki, 1e-300)
            self._integral = np.clip(self._integral, -lim, lim)
        return self._tau_ff[k] + self.kp * e + self.ki * self._integral + self.kd * de

    def __repr__(self) -> str:
        return (f"PID(kp={self.kp.tolist()}, ki={self.ki.tolist()}, kd={self.kd.tolist()}, "
                f"feedforward={'model' if self.feedforward is not None else None})")
