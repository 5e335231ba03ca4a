"""Run an excitation trajectory on an arm and record what happens.

:func:`run_experiment` starts the arm at rest on the reference, tracks the
trajectory for ``periods`` periods with a controller at the backend's control
rate, samples the signals at ``log_rate`` and returns a
:class:`~dynid_env.experiment.recording.Recording`::

    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.experiment.runner import run_experiment
    rec = run_experiment(PyBulletBackend(torque_noise_std=(2.25, 0.22)), traj, periods=15, seed=0)

Row ``k`` of the recording pairs the state at ``t_k`` with the torque
measured while moving on from it (see :mod:`dynid_env.plugins.backend`).  Logging takes
every ``control_rate / log_rate``-th control step as it is (like a real
logger sampling the bus: no averaging, no anti-alias filter).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from dynid_env.plugins.backend import Backend, Status

from dynid_env.errors import BackendError, DynIdError, InputError
from dynid_env.experiment.recording import Recording

__all__ = ["run_experiment", "reference_grid"]


def _rate_ratio(a: float, b: float, what: str) -> int:
    ratio = a / b
    n = int(round(ratio))
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise InputError(f"{what} must be a whole number, got {ratio:.9g}")
    return n


def reference_grid(trajectory, t: np.ndarray):
    """``(q, dq, ddq)`` of ``trajectory`` at times ``t`` (shape (K,)), each of shape (K, n_dof).

    Accepts objects with ``evaluate(t)`` or ``sample(t)`` (as
    :class:`~dynid_env.trajectory.fourier.FourierTrajectory`) returning three arrays.
    """
    fn = getattr(trajectory, "evaluate", None) or getattr(trajectory, "sample", None)
    if fn is None:
        raise InputError(f"a trajectory needs evaluate(t) -> (q, dq, ddq); {type(trajectory).__name__} has none")
    q, dq, ddq = (np.asarray(x, dtype=float) for x in fn(t))
    k = t.shape[0]
    if q.ndim == 1:
        q, dq, ddq = q[:, None], dq[:, None], ddq[:, None]
    if q.shape[0] != k or dq.shape != q.shape or ddq.shape != q.shape:
        raise InputError(f"trajectory.evaluate(t) with t of shape ({k},) must return three (K, n_dof) arrays, "
                         f"got {q.shape}, {dq.shape}, {ddq.shape}")
    return q, dq, ddq


def _backend_of(target) -> Backend:
    if isinstance(target, Backend):
        return target
    backend = getattr(getattr(target, "unwrapped", target), "backend", None)
    if isinstance(backend, Backend):
        return backend
    raise InputError(f"run_experiment needs a Backend or a TorqueArmEnv (with .backend), got {type(target).__name__}")


def _backend_metadata(backend) -> dict:
    meta = {"backend": type(backend).name, "deterministic": backend.deterministic,
            "control_rate": 1.0 / backend.control_dt}
    for attr in backend.RECORDED_FACTS:  # named by the Backend contract
        value = getattr(backend, attr)
        if value is not None:
            meta[attr] = value.tolist() if isinstance(value, np.ndarray) else value
    model = backend.model
    if model is not None:
        from dynid_env.model.robots import robot_reference

        meta["robot"] = robot_reference(model)
        meta["tip_link"] = getattr(model, "tip_link", None)
        # what the chain's end is made of, so that identification rebuilds the same arm
        model_meta = getattr(model, "metadata", None) or {}
        if "beyond_tip" in model_meta:
            meta["beyond_tip"] = model_meta["beyond_tip"]["mode"]
        if "payload" in model_meta:
            meta["payload"] = {k: v for k, v in model_meta["payload"].items() if k != "link"}
        meta["urdf"] = getattr(model, "urdf_path", None)
        meta["joint_names"] = list(getattr(model, "joint_names", []))
    return meta


def run_experiment(target, trajectory, *, periods: int = 1, controller=None, log_rate: float = 100.0,
                   seed: int | None = None, progress: Callable[[int, int], None] | None = None,
                   model=None, metadata: dict | None = None) -> Recording:
    """Track ``trajectory`` for ``periods`` periods on ``target`` and record it.

    Parameters
    ----------
    target : Backend or TorqueArmEnv
        The arm; for an environment its ``backend`` is driven directly (so a
        supervisor wrapping the backend sees every command); call
        ``env.reset()`` before stepping the environment itself again.
    trajectory : object with ``period`` (s) and ``evaluate(t)`` or ``sample(t)``
        returning ``(q, dq, ddq)`` of shape (K, n_dof) for ``t`` of shape (K,).
    periods : int
        Number of periods ``P`` to run (>= 1).
    controller : :class:`~dynid_env.experiment.controllers.Controller`, optional
        Default: :class:`~dynid_env.experiment.controllers.ComputedTorque` on ``model``.
    log_rate : float
        Sampling rate of the recording (Hz); the control rate must be a whole
        multiple of it and ``period * log_rate`` a whole number.
    seed : int, optional
        Passed to ``backend.reset`` (sensor noise).
    progress : callable(done, total), optional
        Called after each period with the number of periods completed.
    model : robot model, optional
        For the default controller; default ``backend.model``.
    metadata : dict, optional
        Merged into the recording's metadata.

    Returns
    -------
    Recording
        ``P * period * log_rate`` samples with ``period_boundaries``; simulator
        ground truth in ``extras`` (``truth_q``, ``truth_dq``, ``truth_ddq``,
        ``truth_tau``) when the backend provides it.

    Raises
    ------
    DynIdError
        From the backend or the controller.  If at least two samples were
        logged, the exception carries ``exc.partial_recording`` (metadata
        ``complete = False``, ``stop_reason``) so nothing recorded is lost.
    """
    from dynid_env import __version__
    from dynid_env.experiment.controllers import ComputedTorque

    backend = _backend_of(target)
    if int(periods) != periods or periods < 1:
        raise InputError(f"periods must be a positive integer, got {periods!r}")
    periods = int(periods)
    period = float(trajectory.period)
    dt = backend.control_dt
    decim = _rate_ratio(1.0 / dt, float(log_rate), f"control rate {1.0 / dt:g} Hz / log_rate {log_rate:g} Hz")
    k_per = _rate_ratio(period, dt, f"period {period:g} s / control_dt {dt:g} s")
    if k_per % decim:
        raise InputError(f"period {period:g} s holds {k_per / decim:g} log samples at {log_rate:g} Hz; "
                         "choose rates giving a whole number")
    t_grid = np.arange(k_per) * dt
    q_ref, dq_ref, ddq_ref = reference_grid(trajectory, t_grid)
    n = backend.n_dof
    if q_ref.shape[1] != n:
        raise InputError(f"the trajectory has {q_ref.shape[1]} joints, the backend {n}")
    if controller is None:
        model = model if model is not None else backend.model
        if model is None:
            raise InputError("no controller given and the backend has no model for the default ComputedTorque")
        controller = ComputedTorque(model)
    if isinstance(getattr(controller, "coulomb_eps", None), str):  # "auto": the simulated arm's smoothing
        controller.coulomb_eps = backend.coulomb_eps_per_joint
    controller.plan(t_grid, q_ref, dq_ref, ddq_ref, dt)

    n_log = periods * k_per // decim
    log = {name: np.full((n_log, n), np.nan) for name in ("q", "dq", "tau_measured", "tau_commanded")}
    truth = {}
    state = backend.reset(q_ref[0], dq_ref[0], seed=seed)
    has_dq = state.dq is not None
    if state.truth is not None:
        truth = {name: np.full((n_log, n), np.nan) for name in ("truth_q", "truth_dq", "truth_ddq", "truth_tau")}
    row = 0
    i = 0
    stop_reason = None
    try:
        for p in range(periods):
            for k in range(k_per):
                tau = controller(k, state.q, state.dq)
                new = backend.step(tau)
                if new.status & (Status.FAULT | Status.END_OF_DATA | Status.DISABLED):
                    raise BackendError(f"the backend reported {Status(new.status)!r} at t = {new.t:.6g} s; "
                                       "stopping the experiment")
                if i % decim == 0:
                    log["q"][row] = state.q
                    if has_dq:
                        log["dq"][row] = state.dq
                    log["tau_measured"][row] = new.tau_measured
                    log["tau_commanded"][row] = tau
                    if truth and new.truth is not None:
                        truth["truth_q"][row] = state.truth["q"]
                        truth["truth_dq"][row] = state.truth["dq"]
                        truth["truth_ddq"][row] = new.truth["ddq"]
                        truth["truth_tau"][row] = new.truth["tau_joint"]
                    row += 1
                state = new
                i += 1
            if progress is not None:
                progress(p + 1, periods)
    except DynIdError as exc:
        stop_reason = f"{type(exc).__name__}: {exc}"
        if row >= 2:
            exc.partial_recording = _build(log, truth, row, decim, dt, q_ref, dq_ref, ddq_ref, k_per,
                                           backend, trajectory, periods, seed, controller, metadata, has_dq,
                                           __version__, stop_reason)
        raise
    return _build(log, truth, row, decim, dt, q_ref, dq_ref, ddq_ref, k_per, backend, trajectory, periods,
                  seed, controller, metadata, has_dq, __version__, stop_reason)


def _build(log, truth, rows, decim, dt, q_ref, dq_ref, ddq_ref, k_per, backend, trajectory, periods, seed,
           controller, metadata, has_dq, version, stop_reason) -> Recording:
    idx = (np.arange(rows) * decim) % k_per
    per_log = k_per // decim
    complete = stop_reason is None
    n_full = rows // per_log
    meta = _backend_metadata(backend)
    meta.update({
        "package": "dynid-env", "version": version, "periods": periods, "period": float(trajectory.period),
        "log_rate": 1.0 / (decim * dt), "samples_per_period": per_log, "seed": seed,
        "controller": repr(controller), "complete": complete,
    })
    if not complete:
        meta["stop_reason"] = stop_reason
    to_dict = getattr(trajectory, "to_dict", None)
    if callable(to_dict):
        try:
            meta["trajectory"] = to_dict()
        except Exception:  # a foreign trajectory's to_dict needing arguments: metadata is best effort
            meta["trajectory"] = repr(trajectory)
    if metadata:
        meta.update(metadata)
    joint_names = meta.get("joint_names") or None
    return Recording(
        t=np.arange(rows) * decim * dt,
        q=log["q"][:rows], dq=log["dq"][:rows] if has_dq else None,
        tau_measured=log["tau_measured"][:rows], tau_commanded=log["tau_commanded"][:rows],
        q_ref=q_ref[idx], dq_ref=dq_ref[idx], ddq_ref=ddq_ref[idx],
        period_boundaries=np.arange(n_full + 1) * per_log if n_full >= 1 else None,
        joint_names=joint_names, metadata=meta,
        extras={name: arr[:rows] for name, arr in truth.items()},
    )
