r"""The ``"fake"`` backend: a deterministic test double without a physics engine.

Two dynamics are offered:

* ``dynamics="double_integrator"`` (default without a model): each joint is a
  unit inertia, :math:`\ddot q = \tau / I` with ``inertia`` :math:`I`
  (default 1 kg m^2); no gravity, no friction.
* ``dynamics="model"`` (default when a ``model`` is given): the model's own
  forward dynamics with its nominal parameters,
  :math:`\ddot q = M(q)^{-1}(\tau - h(q, \dot q))`, friction included
  (``sign`` Coulomb, as the identification model).

Both integrate with semi-implicit Euler at ``control_dt``:
:math:`\dot q_{k+1} = \dot q_k + \Delta t\,\ddot q_k`,
:math:`q_{k+1} = q_k + \Delta t\,\dot q_{k+1}`, so that
``model.inverse_dynamics(q_k, dq_k, (dq_{k+1} - dq_k)/dt)`` reproduces the
applied torque to rounding.  The measured torque is the saturated commanded
torque (no noise); ``state.truth`` has ``q``, ``dq``, ``ddq`` and ``tau_joint``
like the PyBullet backend.
"""

from __future__ import annotations

import numpy as np

from dynid_env.plugins.backend import Backend, BackendState, Status

from dynid_env.errors import BackendError, InputError, ShapeError
from dynid_env.input_checks import reject_unknown

__all__ = ["FakeBackend"]


class FakeBackend(Backend):
    """Deterministic stand-in for an arm (see the module docstring).

    Parameters (keyword-only)
    -------------------------
    model : RobotModel, optional
        Gives ``n_dof``, the effort limits and (``dynamics="model"``) the dynamics.
    n_dof : int
        Number of joints when there is no model (default 2).
    control_dt : float
        Step length in s (default 1e-3).
    dynamics : {"model", "double_integrator"}
    inertia : float
        Joint inertia of the double integrator (kg m^2).
    effort : float or array (n_dof,)
        Saturation limits without a model (default: none).
    """

    name = "fake"

    def __init__(self, *, model=None, n_dof=None, control_dt: float = 1e-3, dynamics=None,
                 inertia: float = 1.0, effort=None, **unknown) -> None:
        reject_unknown(unknown, "FakeBackend", ["model", "n_dof", "control_dt", "dynamics", "inertia", "effort"])
        self.model = model
        if model is not None and n_dof is not None and n_dof != model.n_dof:
            raise InputError(f"n_dof={n_dof} contradicts the model's {model.n_dof} joints")
        self._n = int(model.n_dof if model is not None else (2 if n_dof is None else n_dof))
        if self._n < 1:
            raise InputError(f"n_dof must be >= 1, got {self._n}")
        self.dynamics = dynamics or ("model" if model is not None else "double_integrator")
        if self.dynamics not in ("model", "double_integrator"):
            raise InputError(f"dynamics must be 'model' or 'double_integrator', got {self.dynamics!r}")
        if self.dynamics == "model" and model is None:
            raise InputError("dynamics='model' needs model=")
        self._dt = float(control_dt)
        if not self._dt > 0:
            raise InputError(f"control_dt must be > 0, got {control_dt}")
        self.inertia = float(inertia)
        if not self.inertia > 0:
            raise InputError(f"inertia must be > 0, got {inertia}")
        if effort is None and model is not None:
            effort = model.limits.effort
        self._effort = np.full(self._n, np.inf) if effort is None else np.broadcast_to(
            np.asarray(effort, dtype=float), (self._n,)).copy()
        self._q = self._dq = None
        self._k = None

    @property
    def n_dof(self) -> int:
        return self._n

    @property
    def control_dt(self) -> float:
        return self._dt

    @property
    def effort_limits(self) -> np.ndarray:
        """Torque saturation limits (N*m), shape (n_dof,); ``inf`` without a model or ``effort``."""
        return self._effort.copy()

    def _vector(self, x, name):
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self._n,):
            raise ShapeError(f"expected {name} of shape ({self._n},), got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise InputError(f"{name} must be finite, got {arr.tolist()}")
        return arr

    def reset(self, q0, dq0=None, *, seed=None) -> BackendState:
        self._q = self._vector(q0, "q0").copy()
        self._dq = np.zeros(self._n) if dq0 is None else self._vector(dq0, "dq0").copy()
        self._k = 0
        return BackendState(0.0, self._q.copy(), self._dq.copy(), np.zeros(self._n), Status.OK,
                            {"q": self._q.copy(), "dq": self._dq.copy()})

    def step(self, tau) -> BackendState:
        if self._k is None:
            raise BackendError("step() called before reset(); call reset(q0) first")
        tau = self._vector(tau, "tau")
        sat = np.clip(tau, -self._effort, self._effort)
        status = Status.TORQUE_SATURATED if not np.array_equal(sat, tau) else Status.OK
        if self.dynamics == "model":
            ddq = self.model.forward_dynamics(self._q, self._dq, sat)[0]
        else:
            ddq = sat / self.inertia
        self._dq = self._dq + self._dt * ddq
        self._q = self._q + self._dt * self._dq
        self._k += 1
        return BackendState(self._k * self._dt, self._q.copy(), self._dq.copy(), sat.copy(), status,
                            {"q": self._q.copy(), "dq": self._dq.copy(), "ddq": ddq, "tau_joint": sat.copy()})
