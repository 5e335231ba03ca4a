"""Run an experiment behind the safety supervisor and keep every recorded sample, whatever stops it.

:func:`run_supervised` is :func:`~dynid_env.experiment.runner.run_experiment` with a
:class:`~dynid_env.experiment.safety.SafetySupervisor` around the backend::

    rec = run_supervised(NetworkBackend(address="192.168.1.20:5555", model=model), trajectory,
                         model=model, periods=5, out_path="run.npz", on_stop="hold")

1. The trajectory is checked on a fine grid before anything moves
   (:func:`~dynid_env.experiment.safety.check_trajectory`); a refusal raises
   :class:`~dynid_env.errors.SafetyStop` (``reason="trajectory_limits"``) and
   the backend is never stepped.
2. The experiment runs through the supervisor.
3. On any stop the partial recording (``exc.partial_recording``) is written to
   ``out_path`` with metadata ``complete = False``, ``stop_reason`` and a
   ``safety`` block (reason, events, clamped steps), *then* the exception is
   re-raised with ``exc.saved_path`` set.  A complete run is written there
   too, with ``complete = True``.

Files are written to a temporary name and renamed, so a crash while saving
never leaves a torn file under ``out_path``.
"""

from __future__ import annotations

import os
from pathlib import Path

from dynid_env.errors import DynIdError, InputError, SafetyStop, StopReason
from dynid_env.input_checks import reject_unknown
from dynid_env.experiment.recording import Recording
from dynid_env.experiment.safety import SafetySupervisor

__all__ = ["run_supervised", "stop_summary"]

_SUPERVISOR_OPTIONS = frozenset(SafetySupervisor._OPTIONS) - {"limits", "model"}
_RUN_OPTIONS = ("controller", "log_rate", "seed", "progress", "metadata")


def run_supervised(backend, trajectory, *, limits=None, model=None, periods: int = 1, out_path=None,
                   oversample: int = 10, check_rate: float = 100.0, **options) -> Recording:
    """Check ``trajectory``, run it on ``backend`` behind a supervisor, save what was recorded.

    Parameters
    ----------
    backend : Backend, SafetySupervisor or TorqueArmEnv
        The arm; a bare backend (or an environment's backend) is wrapped in a
        new supervisor (closing stays the caller's business).
    trajectory : FourierTrajectory or object with ``period`` and ``sample(t)``
    limits : JointLimits or TrajectoryLimits, optional
        Default ``model.limits``.
    model : robot model, optional
        Default ``backend.model``; used for the torque check, the default
        controller and ``on_stop="hold"``.
    periods : int
        Periods to run.
    out_path : str or Path, optional
        ``.npz`` or ``.csv`` file that receives the recording, complete or not.
    oversample, check_rate : int, float
        Grid of the trajectory check (``check_rate * oversample`` Hz).
    **options
        Supervisor options (``on_stop``, ``on_torque_limit``,
        ``position_margin``, ``velocity_margin``, ``step_timeout``, ``hold_*``,
        ``effort``, ``theta``, ``disable_on_stop``) and run options
        (``controller``, ``log_rate``, ``seed``, ``progress``, ``metadata``).

    Returns
    -------
    Recording
        The complete recording (metadata ``complete = True`` and a ``safety`` block).

    Raises
    ------
    SafetyStop
        The supervisor stopped (``exc.reason``); ``exc.partial_recording`` and
        ``exc.saved_path`` (or ``None`` if fewer than two samples were logged or
        no ``out_path`` was given) say what was kept.
    DynIdError
        Any other error of the run, with the same attributes.
    """
    reject_unknown(options, "run_supervised", sorted(_SUPERVISOR_OPTIONS | set(_RUN_OPTIONS)))
    sup_options = {k: v for k, v in options.items() if k in _SUPERVISOR_OPTIONS}
    run_options = {k: v for k, v in options.items() if k in _RUN_OPTIONS}
    if out_path is not None:
        out_path = Path(out_path)
        if out_path.suffix.lower() not in (".npz", ".csv"):
            raise InputError(f"out_path must end in .npz or .csv, got {out_path}")
    from dynid_env.experiment.runner import _backend_of, run_experiment

    backend = _backend_of(backend)  # a TorqueArmEnv: supervise the backend it drives
    if isinstance(backend, SafetySupervisor):
        if sup_options or limits is not None:
            raise InputError("backend is already a SafetySupervisor: configure it there, not here "
                             f"(got {sorted(sup_options) + (['limits'] if limits is not None else [])})")
        supervisor = backend
    else:
        supervisor = SafetySupervisor(backend, limits=limits, model=model, **sup_options)
    model = model if model is not None else supervisor.model
    report = supervisor.check_trajectory(trajectory, oversample=oversample, rate=check_rate)

    metadata = dict(run_options.pop("metadata", None) or {})
    metadata["backend"] = type(supervisor.backend).name
    try:
        rec = run_experiment(supervisor, trajectory, periods=periods, model=model, metadata=metadata,
                             **run_options)
    except DynIdError as exc:
        if not supervisor.stopped:  # the runner or the controller failed, not the supervisor
            supervisor.emergency_stop(StopReason.EXPERIMENT_ERROR, f"{type(exc).__name__}: {exc}")
        partial = getattr(exc, "partial_recording", None)
        exc.saved_path = None
        if partial is not None:
            _mark(partial, supervisor, report, exc)
            if out_path is not None:
                try:
                    exc.saved_path = _save(partial, out_path)
                except (OSError, DynIdError) as save_exc:
                    exc.add_note(f"the partial recording could not be saved to {out_path}: {save_exc}; "
                                 "it is still in exc.partial_recording")
        raise
    except BaseException:
        # Not a DynIdError (a bug in a controller, Ctrl-C outside a step): the runner built no
        # partial recording, but the arm must still be made safe before the exception goes up.
        supervisor.emergency_stop(StopReason.EXPERIMENT_ERROR, "the experiment ended with an unexpected exception")
        raise
    _mark(rec, supervisor, report, None)
    if out_path is not None:
        _save(rec, out_path)
    return rec


def _mark(rec: Recording, supervisor: SafetySupervisor, report, exc) -> None:
    meta = rec.metadata
    meta["complete"] = exc is None
    reason = exc.reason if isinstance(exc, SafetyStop) else supervisor.stop_reason
    reason = None if reason is None else str(reason)  # the StopReason's value, as users see it
    if exc is not None:
        meta["stop_reason"] = f"{reason}: {exc}" if isinstance(exc, SafetyStop) else f"{type(exc).__name__}: {exc}"
    meta["safety"] = {
        "supervisor": "dynid_env.experiment.safety.SafetySupervisor",
        "on_stop": supervisor.on_stop,
        "on_torque_limit": supervisor.on_torque_limit,
        "reason": reason,
        "events": [e.to_dict() for e in supervisor.events],
        "clamped_steps": supervisor.clamped_steps,
        "steps": supervisor.steps,
        "max_step_seconds": supervisor.max_step_seconds,
        "trajectory_check": report.to_dict(),
    }


def _save(rec: Recording, path: Path) -> Path:
    tmp = path.with_name(f".{path.stem}.partial-{os.getpid()}{path.suffix}")
    try:
        rec.save(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def stop_summary(exc: BaseException) -> str:
    """One line for a command-line tool: why the run stopped and where its data went.

    E.g. ``"safety stop (timeout) after t = 2 s: ...; partial recording (200 samples) saved to run.npz"``.
    """
    if isinstance(exc, SafetyStop) and hasattr(exc, "detail"):  # a stop while moving: cause without the action
        text = f"safety stop ({exc.reason}) after t = {exc.t:g} s: {exc.detail}"
    elif isinstance(exc, SafetyStop):
        text = str(exc)
    else:
        text = f"{type(exc).__name__}: {exc}"
    partial = getattr(exc, "partial_recording", None)
    saved = getattr(exc, "saved_path", None)
    if partial is None:
        kept = "nothing was recorded"
    elif saved is None:
        kept = f"partial recording ({partial.n_samples} samples) NOT saved"
    else:
        kept = f"partial recording ({partial.n_samples} samples) saved to {saved}"
    return f"{text}; {kept}"
