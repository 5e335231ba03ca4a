"""Signals during ``dynid collect``: SIGINT (any number of them), SIGTERM and SIGHUP become a safe stop.

The handler only notes the signal -- it never raises, so it cannot cut a datagram exchange, the
supervisor's stop action or the writing of the recording in half, however many signals come and
however close together.  The controller wrapper :class:`StopOnSignal` looks at the note before
every control step; once a signal came it calls the supervisor's public stop path
(:meth:`~dynid_env.experiment.safety.SafetySupervisor.emergency_stop`: zero torque, then DISABLE
on the network bridge) and raises :class:`~dynid_env.errors.SafetyStop` with reason
``interrupted``, so the runner hands the samples so far to the command, which saves them
(atomically, marked incomplete) and exits with ``128 + signal number``.

A step in progress is finished first: the stop comes at most one control period (plus the
bridge's reply timeout) after the signal.
"""

from __future__ import annotations

import signal
import threading

from dynid_env.errors import SafetyStop, StopReason

__all__ = ["SignalStop", "StopOnSignal", "STOP_SIGNALS"]

#: The signals that stop a run safely (those the platform has).
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class SignalStop:
    """Context manager: while active, :data:`STOP_SIGNALS` are noted instead of ending the process.

    ``signum`` is the first signal received (None if none), ``count`` how many came.  Outside the
    main thread (where Python cannot install handlers) it notes nothing and changes nothing.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.count = 0
        self._previous: dict[int, object] = {}

    @property
    def name(self) -> str | None:
        return None if self.signum is None else signal.Signals(self.signum).name

    def _note(self, signum, frame) -> None:  # the handler: no I/O, no exception
        if self.signum is None:
            self.signum = signum
        self.count += 1

    def __enter__(self) -> "SignalStop":
        if threading.current_thread() is threading.main_thread():
            for sig in STOP_SIGNALS:
                self._previous[sig] = signal.signal(sig, self._note)
        return self

    def __exit__(self, *exc) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()


class StopOnSignal:
    """A controller that runs ``controller`` until ``signals`` notes a signal, then stops ``supervisor``.

    Everything else (``plan``, attributes the runner reads or sets, ``repr``) is the wrapped
    controller's.
    """

    def __init__(self, controller, supervisor, signals: SignalStop) -> None:
        object.__setattr__(self, "_controller", controller)
        object.__setattr__(self, "_supervisor", supervisor)
        object.__setattr__(self, "_signals", signals)

    def __call__(self, k, q, dq):
        if self._signals.signum is not None:
            self._halt()
        return self._controller(k, q, dq)

    def _halt(self):
        sup, name = self._supervisor, self._signals.name
        sup.emergency_stop(StopReason.INTERRUPTED, f"signal {name} received")  # zero torque, then DISABLE
        stops = [e for e in sup.events if e.reason == StopReason.INTERRUPTED]
        t = float(stops[-1].t) if stops else 0.0
        detail = stops[-1].detail if stops else f"signal {name} received"
        exc = SafetyStop(f"signal {name}: stopped at t = {t:.6g} s: {detail}", reason=StopReason.INTERRUPTED)
        exc.t, exc.detail = t, detail
        raise exc

    def __getattr__(self, name):
        return getattr(self._controller, name)

    def __setattr__(self, name, value) -> None:
        setattr(self._controller, name, value)

    def __repr__(self) -> str:
        return repr(self._controller)
