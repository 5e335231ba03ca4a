r"""The safety supervisor: a :class:`~dynid_env.plugins.backend.Backend` that guards any other backend.

(Longer than 500 lines because it is one class whose per-step checks, hot path and stop actions
share its state; the trajectory check and the stop reasons and events are in
:mod:`~dynid_env.experiment.trajectory_check` and :mod:`~dynid_env.experiment.safety_events`.)

:class:`SafetySupervisor` sits between the environment or the experiment
runner and the arm (simulated, replayed or real) and is itself a backend, so
whatever drives a backend can drive it::

    arm = SafetySupervisor(NetworkBackend(address="192.168.1.20:5555", model=model), model=model)
    arm.check_trajectory(trajectory)          # refuses before any motion
    rec = run_experiment(arm, trajectory, periods=5)

What it does
------------
Before motion
    :func:`check_trajectory` samples one period on a fine grid (``rate *
    oversample`` Hz, the design's limit grid by default) and refuses a
    trajectory whose position, velocity or acceleration leaves the limits, or
    whose inverse-dynamics torque :math:`\tau = Y(q, \dot q, \ddot q)\,\theta`
    exceeds the effort limits.  :meth:`SafetySupervisor.reset` refuses a start
    state outside the limits.
Every command
    A non-finite or wrongly shaped command stops the arm.  A command beyond
    the torque limits is clamped to them (``on_torque_limit="clamp"``, counted
    in :attr:`SafetySupervisor.clamped_steps`, flagged
    :attr:`~dynid_env.plugins.backend.Status.TORQUE_SATURATED`) or stops the arm
    (``"refuse"``).
Every state
    The supervisor stops when the measured position leaves
    ``[lower - position_margin, upper + position_margin]`` or the speed exceeds
    ``velocity + velocity_margin`` (the margins absorb tracking error and
    sensor noise; negative margins stop before the limit), on NaN/inf in the
    state, time not increasing (out-of-order data), a stale sample
    (:attr:`~dynid_env.plugins.backend.Status.STALE`), a drive fault, disabled drives or
    the end of a replayed log, on any :class:`~dynid_env.errors.BackendError`
    of the wrapped backend (lost packets beyond its timeout, a dead
    controller, malformed packets), when one step took longer than
    ``step_timeout`` seconds of wall-clock time, and on Ctrl-C.

How it stops
------------
``on_stop="zero"`` commands zero torque once; ``on_stop="hold"`` brakes the
arm to the last safe position for ``hold_time`` seconds with a bounded PD
law,

.. math:: \tau = \mathrm{clip}\big(\hat M(q_s)\,(k_p (q_s - q) - k_d \dot q) + \hat g(q_s),
          \; \pm\,\rho\,\tau_{max}\big),

where :math:`q_s` is the last safe position, :math:`\hat M` and the gravity
torque :math:`\hat g` come from the model, evaluated once at :math:`q_s`
(:math:`\hat M = I`, :math:`\hat g = 0` without a model), and :math:`\rho`
is ``hold_torque_fraction``.  Holding needs trustworthy measurements and a
working backend: after NaN, stale or out-of-order data or a drive fault the
supervisor commands zero torque instead, and after a backend error it sends
nothing more (the backend needs a reset).  Then, if the wrapped backend
has drives to switch off (it overrides :meth:`Backend.disable
<dynid_env.plugins.backend.Backend.disable>`, as the network bridge does) and
``disable_on_stop`` is true, it disables them.  Finally it records the stop in
:attr:`SafetySupervisor.events` and :attr:`SafetySupervisor.stop_reason` and
raises :class:`~dynid_env.errors.SafetyStop` whose ``reason`` is a
:class:`~dynid_env.errors.StopReason` (a key of :data:`STOP_REASONS`; for an
error of the wrapped backend, the ``reason`` the backend gave its
:class:`~dynid_env.errors.BackendError` -- the message text is never read), so :func:`~dynid_env.experiment.runner.run_experiment` attaches
the partial recording.  Every further :meth:`~SafetySupervisor.step` raises
until :meth:`~SafetySupervisor.reset`.

Waits
-----
The supervisor never waits by itself: it relies on the wrapped backend's own
timeouts (:class:`~dynid_env.backends.network.backend.NetworkBackend` has them) and
checks the wall-clock time of every step against ``step_timeout`` once the
step returns.  Python cannot interrupt a call that never returns, which is
why every backend must bound its waits.
"""

from __future__ import annotations

import math
import time
from operator import le as _le

import numpy as np

from dynid_env.errors import (BackendError, DynIdError, InputError, SafetyStop, ShapeError, StopReason,
                              UnsafeCommandError)
from dynid_env.experiment.safety_events import STOP_REASONS, TRUSTED, ZERO_ONLY, SafetyEvent
from dynid_env.experiment.trajectory_check import TrajectoryCheck, check_trajectory, limit_arrays
from dynid_env.experiment.trajectory_check import per_joint_limit as _per_joint
from dynid_env.input_checks import as_float_array, reject_unknown
from dynid_env.plugins.backend import Backend, BackendState, Status, forward_facts

__all__ = ["SafetySupervisor", "SafetyEvent", "TrajectoryCheck", "check_trajectory", "STOP_REASONS", "StopReason"]

R = StopReason
_STOP_BITS = int(Status.STALE | Status.FAULT | Status.DISABLED | Status.END_OF_DATA)



# -- the supervisor -----------------------------------------------------------------------------------
@forward_facts
class SafetySupervisor(Backend):
    """Wrap ``backend`` so that it cannot be driven outside its limits (see the module docstring).

    Parameters
    ----------
    backend : Backend
        The arm to guard (closed by :meth:`close`).
    limits : JointLimits or TrajectoryLimits or object with lower/upper/velocity[/acceleration/effort], optional
        Default: ``model.limits``; without a model, the wrapped backend's
        ``model.limits``.
    model : robot model, optional
        For the trajectory torque check and the ``"hold"`` stop (mass matrix
        and gravity); default ``backend.model``.
    theta : array, optional
        Parameters of ``model`` used for the torque check and holding
        (default the model's nominal ``theta``).
    effort : float or array (n_dof,), optional
        Torque limits (N*m).  Default: the smaller of ``limits.effort`` and the
        backend's ``effort_limits`` (unbounded if neither exists).
    on_stop : {"zero", "hold"}
        Zero torque, or hold the last safe position (see the module docstring).
    on_torque_limit : {"clamp", "refuse"}
        Clamp over-limit commands, or stop on them.
    position_margin : float or array (n_dof,)
        rad beyond ``[lower, upper]`` tolerated before stopping (default 0.05).
    velocity_margin : float or array (n_dof,)
        rad/s beyond the velocity limit tolerated before stopping (default 0.5).
    step_timeout : float or "auto"
        Wall-clock seconds one step may take.  ``"auto"`` (default): 1.0 for a backend that is not
        deterministic (a real arm, a network bridge), none for a simulator, whose time stands
        still while a step computes (a slow step on a loaded machine moves nothing).
    hold_time : float
        Seconds of backend time spent braking with ``on_stop="hold"`` (default 0.5).
    hold_kp, hold_kd : float or array (n_dof,)
        Gains of the hold law (1/s², 1/s; default 100 and 20, critically damped
        at 10 rad/s).  Without a model they act on a unit inertia (N*m/rad).
    hold_torque_fraction : float
        Bound of the hold torque as a fraction of the torque limits (default 0.5).
    disable_on_stop : bool
        Call the backend's ``disable()`` after the stop action, if it has
        drives (overrides ``Backend.disable``; default True).

    Attributes
    ----------
    stop_reason : str or None
        Key of :data:`STOP_REASONS` of the last stop since :meth:`reset`.
    events : list of SafetyEvent
        What happened since the last :meth:`reset` (stops, first clamp).
    clamped_steps : int
        Steps since reset whose command was clamped.
    trajectory_check : TrajectoryCheck or None
        Result of the last successful :meth:`check_trajectory`.
    """

    name = "safety"

    _OPTIONS = ("limits", "model", "theta", "effort", "on_stop", "on_torque_limit", "position_margin",
                "velocity_margin", "step_timeout", "hold_time", "hold_kp", "hold_kd", "hold_torque_fraction",
                "disable_on_stop")
    # The Backend contract's FACTS (noise, encoder, link statistics) read through to the
    # wrapped backend (@forward_facts); nothing else does.

    def __init__(self, backend: Backend, **options) -> None:
        reject_unknown(options, "SafetySupervisor", self._OPTIONS)
        if not isinstance(backend, Backend):
            raise InputError(f"SafetySupervisor wraps a Backend, got {type(backend).__name__}")
        if isinstance(backend, SafetySupervisor):
            raise InputError("this backend is already supervised; wrap the inner backend once")
        self.backend = backend
        n = backend.n_dof
        self.model = options.get("model")
        if self.model is None:
            self.model = backend.model
        if self.model is not None and self.model.n_dof != n:
            raise ShapeError(f"the model has {self.model.n_dof} joints, the backend {n}")
        self.theta = options.get("theta")
        limits = options.get("limits")
        if limits is None:
            limits = getattr(self.model, "limits", None)
        if limits is None:
            raise InputError("SafetySupervisor needs limits= (or a model with .limits) to know what is safe")
        self.limits = limits
        lim = limit_arrays(limits, n)
        effort = options.get("effort")
        if effort is None:
            effort = lim["effort"]
            backend_effort = backend.effort_limits
            if backend_effort is not None:
                effort = np.minimum(effort, _per_joint(backend_effort, n, "backend.effort_limits"))
        lim["effort"] = _per_joint(effort, n, "effort")
        if np.any(~(lim["effort"] > 0)):
            raise InputError(f"effort limits must be > 0, got {lim['effort'].tolist()}")
        self._lim = lim
        self._effort = lim["effort"]  # the env's action space reads it when there is no model
        self._effort_l = self._effort.tolist()
        self.on_stop = options.get("on_stop", "zero")
        if self.on_stop not in ("zero", "hold"):
            raise InputError(f"on_stop must be 'zero' or 'hold', got {self.on_stop!r}")
        self.on_torque_limit = options.get("on_torque_limit", "clamp")
        if self.on_torque_limit not in ("clamp", "refuse"):
            raise InputError(f"on_torque_limit must be 'clamp' or 'refuse', got {self.on_torque_limit!r}")
        self.position_margin = _per_joint(options.get("position_margin", 0.05), n, "position_margin")
        self.velocity_margin = _per_joint(options.get("velocity_margin", 0.5), n, "velocity_margin")
        self._q_lo = lim["lower"] - self.position_margin
        self._q_hi = lim["upper"] + self.position_margin
        self._v_max = lim["velocity"] + self.velocity_margin
        self._n = n
        # list copies for the per-step hot path (see step())
        self._q_lo_l, self._q_hi_l, self._v_max_l = self._q_lo.tolist(), self._q_hi.tolist(), self._v_max.tolist()
        if np.any(self._v_max <= 0) or np.any(self._q_lo >= self._q_hi):
            raise InputError("negative margins leave no allowed state: check position_margin and velocity_margin")
        timeout = options.get("step_timeout", "auto")
        if isinstance(timeout, str) and timeout == "auto":
            self.step_timeout = math.inf if backend.deterministic else 1.0
        else:
            self.step_timeout = self._seconds(timeout, "step_timeout")
        self.hold_time = self._seconds(options.get("hold_time", 0.5), "hold_time")
        self.hold_kp = _per_joint(options.get("hold_kp", 100.0), n, "hold_kp")
        self.hold_kd = _per_joint(options.get("hold_kd", 20.0), n, "hold_kd")
        if np.any(self.hold_kp < 0) or np.any(self.hold_kd < 0):
            raise InputError("hold_kp and hold_kd must be >= 0")
        self.hold_torque_fraction = float(options.get("hold_torque_fraction", 0.5))
        if not 0.0 < self.hold_torque_fraction <= 1.0:
            raise InputError(f"hold_torque_fraction must be in (0, 1], got {self.hold_torque_fraction}")
        self.disable_on_stop = bool(options.get("disable_on_stop", True))
        self.trajectory_check: TrajectoryCheck | None = None
        self.stop_reason: str | None = None
        self.events: list[SafetyEvent] = []
        self.clamped_steps = 0
        self.steps = 0
        self.max_step_seconds = 0.0
        self._stop_message: str | None = None
        self._state: BackendState | None = None
        self._safe: BackendState | None = None
        self._q_prev = None

    @staticmethod
    def _seconds(value, name: str) -> float:
        value = float(value)
        if not (value > 0 and math.isfinite(value)):
            raise InputError(f"{name} must be a finite number of seconds > 0, got {value}")
        return value

    # -- Backend interface --------------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return self.backend.n_dof

    @property
    def control_dt(self) -> float:
        return self.backend.control_dt

    @property
    def deterministic(self) -> bool:
        return self.backend.deterministic

    @property
    def effort_limits(self) -> np.ndarray:
        """The torque limits commands are clamped to (N*m), shape (n_dof,)."""
        return self._effort.copy()

    def disable(self):
        """Disable the wrapped backend's drives (``Backend.disable``; None if it has none)."""
        return self.backend.disable()

    @property
    def stopped(self) -> bool:
        """True from a stop until the next :meth:`reset`."""
        return self.stop_reason is not None

    def check_trajectory(self, trajectory, *, oversample: int = 10, rate: float = 100.0) -> TrajectoryCheck:
        """:func:`check_trajectory` with this supervisor's limits, effort, model and theta.

        Also records a refusal in :attr:`events` (the arm has not moved).
        """
        try:
            report = check_trajectory(trajectory, self.limits, model=self.model, theta=self.theta,
                                      effort=self._effort, oversample=oversample, rate=rate)
        except SafetyStop as exc:
            self.events.append(SafetyEvent(0.0, exc.reason, str(exc)))
            raise
        self.trajectory_check = report
        return report

    def reset(self, q0, dq0=None, *, seed=None) -> BackendState:
        """Check the start state against the limits, reset the backend, clear the stop.

        Raises
        ------
        SafetyStop
            ``reason=R.RESET_LIMITS`` if ``q0`` / ``dq0`` is outside the limits
            (nothing is sent to the backend), or a state cause (``"nan_state"``,
            ``"position_limit"``, ...) if the state after the reset is unsafe.
        """
        n = self.n_dof
        q0 = as_float_array(q0, "q0", shape=(n,))
        dq0 = np.zeros(n) if dq0 is None else as_float_array(dq0, "dq0", shape=(n,))
        lim = self._lim
        bad_q = np.flatnonzero(~((q0 >= lim["lower"]) & (q0 <= lim["upper"])))
        bad_v = np.flatnonzero(~(np.abs(dq0) <= lim["velocity"]))
        if bad_q.size or bad_v.size:
            if bad_q.size:
                j = int(bad_q[0])
                detail = (f"q0 of joint {j + 1} is {q0[j]!r} rad, outside [{lim['lower'][j]:.6g}, "
                          f"{lim['upper'][j]:.6g}] rad")
            else:
                j = int(bad_v[0])
                detail = f"dq0 of joint {j + 1} is {dq0[j]!r} rad/s, beyond the limit {lim['velocity'][j]:.6g} rad/s"
            self.events.append(SafetyEvent(0.0, R.RESET_LIMITS, detail))
            raise SafetyStop(f"reset refused before any motion: {detail}", reason=R.RESET_LIMITS)
        self.stop_reason = None
        self._stop_message = None
        self.events = []
        self.clamped_steps = 0
        self.steps = 0
        self.max_step_seconds = 0.0
        self._state = self._safe = None
        self._q_prev = None
        state = self.backend.reset(q0, dq0, seed=seed)
        self._state = state
        self._check_state(state, t_prev=-math.inf, q_prev=None)
        self._safe = state
        self._q_prev = np.asarray(state.q, dtype=float).tolist()
        return state

    def step(self, tau) -> BackendState:
        """Check and clamp ``tau``, step the backend, check the state (see the module docstring).

        Raises
        ------
        SafetyStop
            With ``reason`` from :data:`STOP_REASONS`, after the stop action.
        BackendError
            ``step()`` before the first :meth:`reset`.
        """
        # The hot path works on Python floats: for a handful of joints this is several
        # times cheaper than numpy on tiny arrays (the env's step budget is tens of µs).
        n = self._n
        try:
            cmd = tau.tolist() if isinstance(tau, np.ndarray) else [float(v) for v in tau]
            total = sum(cmd)  # also rejects nested sequences and 0-d arrays (TypeError)
            bad = None if len(cmd) == n else f"expected a command of shape ({n},), got {np.shape(tau)}"
        except (TypeError, ValueError):
            bad = f"expected a command of {n} numbers, got {tau!r}"
        bad_reason = R.BAD_COMMAND
        if bad is None and not math.isfinite(total):
            j = next(j for j, v in enumerate(cmd) if not math.isfinite(v))
            bad, bad_reason = f"commanded torque of joint {j + 1} is {cmd[j]!r}", R.NAN_COMMAND
        if self.stop_reason is not None:
            if bad is not None:  # the Backend contract: a bad command is an InputError, stopped or not
                raise UnsafeCommandError(f"{bad} (and the supervisor is stopped)", reason=R.STOPPED)
            raise SafetyStop(f"the safety supervisor stopped the arm ({self.stop_reason}: {self._stop_message}); "
                             "call reset() before stepping again", reason=R.STOPPED)
        if self._state is None:
            raise BackendError("step() called before reset(); call reset(q0) first")
        if bad is not None:
            self._stop(bad_reason, bad, error=UnsafeCommandError)
        effort = self._effort_l
        clamped = not all(map(_le, map(abs, cmd), effort))
        if clamped:
            j = next(j for j, (v, e) in enumerate(zip(cmd, effort)) if abs(v) > e)
            what = f"command {cmd[j]:.6g} N*m of joint {j + 1} beyond its torque limit {effort[j]:.6g} N*m"
            if self.on_torque_limit == "refuse":
                self._stop(R.TORQUE_LIMIT, what)
            if self.clamped_steps == 0:
                self.events.append(SafetyEvent(float(self._state.t), "torque_clamped", what + " (clamped; "
                                               "later clamps are only counted)"))
            self.clamped_steps += 1
            cmd = [e if v > e else (-e if v < -e else v) for v, e in zip(cmd, effort)]
        start = time.monotonic()
        try:
            state = self.backend.step(np.array(cmd))
        except KeyboardInterrupt as exc:
            self._stop(R.INTERRUPTED, "KeyboardInterrupt during the backend step", cause=exc)
        except DynIdError as exc:
            # the backend named the cause where it raised (BackendError.reason); never parse the text
            reason = exc.reason if isinstance(exc, BackendError) else R.BACKEND_ERROR
            self._stop(reason, f"{type(exc).__name__}: {exc}", cause=exc, backend_ok=False)
        elapsed = time.monotonic() - start
        if elapsed > self.max_step_seconds:
            self.max_step_seconds = elapsed
        self.steps += 1
        prev_t = self._state.t
        self._state = state
        if elapsed > self.step_timeout:
            self._stop(R.WATCHDOG, f"the backend step took {elapsed:.3g} s of wall-clock time, more than "
                                   f"step_timeout = {self.step_timeout:g} s")
        q_l = self._quick_check(state, prev_t)
        if q_l is None:
            # the full check raises, naming the cause; if it passes, the quick one was only too strict
            self._check_state(state, t_prev=float(prev_t), q_prev=self._q_prev)
            q_l = np.asarray(state.q, dtype=float).tolist()
        self._safe = state
        self._q_prev = q_l
        if clamped:
            state.status = Status(state.status) | Status.TORQUE_SATURATED
        return state

    def _quick_check(self, state: BackendState, t_prev: float):
        """``q`` as a list if every state check passes, else None (then :meth:`_check_state` explains)."""
        try:
            t = state.t
            q = state.q.tolist() if isinstance(state.q, np.ndarray) else list(state.q)
            dq = state.dq
            if dq is not None:
                dq = dq.tolist() if isinstance(dq, np.ndarray) else list(dq)
            tm = state.tau_measured
            tm = tm.tolist() if isinstance(tm, np.ndarray) else list(tm)
            if int(state.status) & _STOP_BITS or not t_prev < t < math.inf or len(q) != self._n or len(tm) != self._n:
                return None
            if dq is None:
                if self._q_prev is None:
                    dq = []
                else:
                    inv_dt = 1.0 / self.control_dt
                    dq = [(a - b) * inv_dt for a, b in zip(q, self._q_prev)]
            elif len(dq) != self._n:
                return None
            if not math.isfinite(sum(q) + sum(dq) + sum(tm)):
                return None
            if not (all(map(_le, self._q_lo_l, q)) and all(map(_le, q, self._q_hi_l))
                    and all(map(_le, map(abs, dq), self._v_max_l))):
                return None
        except (TypeError, ValueError):
            return None
        return q

    def close(self) -> None:
        """Close the wrapped backend.  Idempotent."""
        self.backend.close()

    def __repr__(self) -> str:
        return f"<SafetySupervisor on_stop={self.on_stop!r} around {self.backend!r}>"

    # -- checks -------------------------------------------------------------------------------
    def _check_state(self, state: BackendState, *, t_prev: float, q_prev) -> None:
        t = state.t
        try:
            t = float(t)
            q = np.asarray(state.q, dtype=float)
            dq = None if state.dq is None else np.asarray(state.dq, dtype=float)
            tau_m = np.asarray(state.tau_measured, dtype=float)
        except (TypeError, ValueError) as exc:
            self._stop(R.NAN_STATE, f"the backend returned a non-numeric state: {exc}")
        n = self.n_dof
        for name, arr in (("q", q), ("dq", dq), ("tau_measured", tau_m)):
            if arr is not None and arr.shape != (n,):
                self._stop(R.NAN_STATE, f"the backend returned {name} of shape {arr.shape}, expected ({n},)")
        if not math.isfinite(t):
            self._stop(R.NAN_STATE, f"the backend returned time t = {t!r}")
        for name, arr in (("q", q), ("dq", dq), ("tau_measured", tau_m)):
            if arr is not None and not np.all(np.isfinite(arr)):
                j = int(np.flatnonzero(~np.isfinite(arr))[0])
                self._stop(R.NAN_STATE, f"the backend returned {name} of joint {j + 1} = {arr[j]!r} at t = {t:.6g} s")
        if not t > t_prev:
            self._stop(R.OUT_OF_ORDER, f"time did not increase: a state at t = {t!r} s followed one at "
                                       f"t = {t_prev!r} s (reordered, repeated or stale data)")
        status = Status(state.status)
        for flag, reason in ((Status.STALE, R.STALE), (Status.FAULT, R.BACKEND_FAULT),
                             (Status.DISABLED, R.DRIVES_DISABLED), (Status.END_OF_DATA, R.END_OF_DATA)):
            if status & flag:
                self._stop(reason, f"the backend reported status {status!r} at t = {t:.6g} s")
        out = np.flatnonzero((q < self._q_lo) | (q > self._q_hi))
        if out.size:
            j = int(out[0])
            lim = self._lim
            self._stop(R.POSITION_LIMIT, f"joint {j + 1} at q = {q[j]:.6g} rad, outside [{lim['lower'][j]:.6g}, "
                                         f"{lim['upper'][j]:.6g}] rad widened by the margin "
                                         f"{self.position_margin[j]:g} rad, at t = {t:.6g} s")
        v = dq
        if v is None and q_prev is not None:
            v = (q - q_prev) / self.control_dt
        if v is not None:
            fast = np.flatnonzero(np.abs(v) > self._v_max)
            if fast.size:
                j = int(fast[0])
                self._stop(R.VELOCITY_LIMIT, f"joint {j + 1} at |dq| = {abs(v[j]):.6g} rad/s, beyond the limit "
                                             f"{self._lim['velocity'][j]:.6g} rad/s plus the margin "
                                             f"{self.velocity_margin[j]:g} rad/s, at t = {t:.6g} s")

    # -- stopping -------------------------------------------------------------------------------
    def _stop(self, reason: StopReason, detail: str, *, cause: BaseException | None = None, error=SafetyStop,
              backend_ok: bool = True):
        """Make the arm safe, record why, and raise SafetyStop (never returns)."""
        t = float(self._safe.t) if self._safe is not None else 0.0
        action = self._stop_action(reason, backend_ok)
        self.stop_reason = reason
        self._stop_message = detail
        self.events.append(SafetyEvent(t, reason, f"{detail}; {action}"))
        exc = error(f"safety stop ({reason}) after t = {t:.6g} s: {detail}. {action[0].upper()}{action[1:]}. "
                         "Call reset() to start again.", reason=reason)
        exc.t = t
        exc.detail = detail
        raise exc from cause

    def _stop_action(self, reason: str, backend_ok: bool) -> str:
        """Apply the stop action suited to ``reason``; returns what was done, for the record."""
        done = []
        usable = backend_ok and (reason in TRUSTED or reason in ZERO_ONLY)
        if usable:
            mode = self.on_stop if reason in TRUSTED and self._safe is not None else "zero"
            try:
                if mode == "hold":
                    done.append(self._hold())
                else:
                    self.backend.step(np.zeros(self.n_dof))
                    done.append("commanded zero torque")
            except (DynIdError, KeyboardInterrupt) as exc:
                done.append(f"the {mode} stop action failed ({type(exc).__name__}: {exc})")
        else:
            done.append("sent nothing more to the backend (it failed; it needs a reset)")
        # Backend.disable() is a no-op for backends without drives; say so only for those with some
        has_drives = type(self.backend).disable is not Backend.disable
        if self.disable_on_stop and has_drives:
            try:
                self.backend.disable()
                done.append("disabled the drives")
            except (DynIdError, KeyboardInterrupt) as exc:
                done.append(f"could not disable the drives ({type(exc).__name__}: {exc}); the controller's "
                            "watchdog must")
        return ", then ".join(done)

    def _hold(self) -> str:
        """Brake to the last safe position with a bounded PD (+ gravity) law for ``hold_time``."""
        q_hold = np.asarray(self._safe.q, dtype=float)
        bound = self.hold_torque_fraction * self._effort
        state = self._state if self._state is not None else self._safe
        n_steps = max(1, int(math.ceil(self.hold_time / self.control_dt)))
        deadline = time.monotonic() + self.hold_time + self.step_timeout
        theta = self.theta if self.theta is not None else getattr(self.model, "theta", None)
        M_hold, g_hold = np.eye(self.n_dof), np.zeros(self.n_dof)
        if self.model is not None and theta is not None and hasattr(self.model, "mass_matrix"):
            # Inertia and gravity are evaluated once, at the hold position: a model call
            # costs milliseconds, far more than a 1 kHz control period, and the PD term
            # absorbs the change of gravity over the short braking distance.
            z = np.zeros((1, self.n_dof))
            try:
                M_hold = np.asarray(self.model.mass_matrix(q_hold[None], theta), dtype=float)[0]
                g_hold = np.asarray(self.model.inverse_dynamics(q_hold[None], z, z, theta), dtype=float)[0]
            except DynIdError:
                M_hold, g_hold = np.eye(self.n_dof), np.zeros(self.n_dof)
        q_prev = None
        for k in range(n_steps):
            q = np.asarray(state.q, dtype=float)
            dq = np.asarray(state.dq, dtype=float) if state.dq is not None else (
                np.zeros(self.n_dof) if q_prev is None else (q - q_prev) / self.control_dt)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(dq))):
                self.backend.step(np.zeros(self.n_dof))
                return f"held for {k} step(s), then commanded zero torque (non-finite state while holding)"
            tau = M_hold @ (self.hold_kp * (q_hold - q) - self.hold_kd * dq) + g_hold
            tau = np.clip(np.nan_to_num(tau), -bound, bound)
            q_prev = q
            state = self.backend.step(tau)
            if time.monotonic() > deadline:
                return f"held the last safe position for {k + 1} step(s) until the wall-clock deadline"
        err = float(np.max(np.abs(np.asarray(state.q, dtype=float) - q_hold)))
        speed = float(np.max(np.abs(state.dq))) if state.dq is not None else float("nan")
        return (f"held the last safe position for {self.hold_time:g} s ({n_steps} steps; then |q - q_safe| = "
                f"{err:.3g} rad, |dq| = {speed:.3g} rad/s)")

    def emergency_stop(self, reason: StopReason | str = R.EXPERIMENT_ERROR, detail: str = "emergency stop requested") -> None:
        """Stop now (zero torque, disable) from outside a step, e.g. after an unexpected exception.

        Does nothing if already stopped; never raises.
        """
        if self.stop_reason is not None or self._state is None:
            return
        try:
            self._stop(StopReason(reason), detail)
        except SafetyStop:
            pass


