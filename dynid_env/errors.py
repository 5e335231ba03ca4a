"""The one exception tree of dynid-env.

Every package of the project -- the stages, ``dynid_env.plugins``, the built-in criteria and
estimators, and third-party plugins -- imports its errors from here.  This module needs only the
standard library.

Every class also inherits the matching builtin, so ``except ValueError`` keeps
working for callers that do not know about dynid-env.
"""

from __future__ import annotations

import enum


class StopReason(enum.StrEnum):
    """Why the safety supervisor stopped the arm: the ``reason`` of every :class:`SafetyStop`.

    A backend names the cause of its failures with the ``reason=`` of the
    :class:`BackendError` it raises (set where the error is raised); the
    supervisor reads that field and never the message text, so rewording a
    message cannot change what an arm does when it stops.  Members are strings
    (``StopReason.TIMEOUT == "timeout"``), the values users see in recordings
    and logs (``docs/real-robot.md`` lists them).
    """

    TRAJECTORY_LIMITS = "trajectory_limits"
    RESET_LIMITS = "reset_limits"
    POSITION_LIMIT = "position_limit"
    VELOCITY_LIMIT = "velocity_limit"
    TORQUE_LIMIT = "torque_limit"
    NAN_COMMAND = "nan_command"
    BAD_COMMAND = "bad_command"
    NAN_STATE = "nan_state"
    OUT_OF_ORDER = "out_of_order"
    STALE = "stale"
    BACKEND_FAULT = "backend_fault"
    DRIVES_DISABLED = "drives_disabled"
    END_OF_DATA = "end_of_data"
    TIMEOUT = "timeout"
    CONNECTION_LOST = "connection_lost"
    PROTOCOL_ERROR = "protocol_error"
    BACKEND_ERROR = "backend_error"
    WATCHDOG = "watchdog"
    INTERRUPTED = "interrupted"
    EXPERIMENT_ERROR = "experiment_error"
    STOPPED = "stopped"
    UNKNOWN = "unknown"


class _Reasoned(Exception):
    """Mixin: an exception carrying a :class:`StopReason` that survives pickling."""

    default_reason: StopReason = StopReason.UNKNOWN

    def __init__(self, *args, reason: StopReason | str | None = None) -> None:
        super().__init__(*args)
        self.reason = StopReason(reason) if reason is not None else type(self).default_reason

    def __reduce__(self):
        return _rebuild, (type(self), self.args, self.reason, self.__dict__)


def _rebuild(cls, args, reason, state):
    exc = cls(*args, reason=reason)
    exc.__dict__.update(state)
    return exc


class DynIdError(Exception):
    """Base class of every error raised on purpose by dynid-env."""


# -- bad input ---------------------------------------------------------------
class InputError(DynIdError, ValueError):
    """An argument has the wrong value; the message says expected vs got."""


class ShapeError(InputError):
    """An array has the wrong shape, e.g. ``expected q of shape (M, 2), got (2000, 3)``."""


class NonFiniteError(InputError):
    """NaN or inf in data; the message names the column and the first bad row."""


class UnknownOptionError(DynIdError, TypeError):
    """An unknown keyword argument or option was given (never silently ignored)."""


# -- models --------------------------------------------------------------------
class ModelError(DynIdError, ValueError):
    """A robot description cannot be turned into a model."""


class UrdfError(ModelError):
    """A URDF file is missing, malformed or describes something unsupported."""


class UnsupportedJointError(UrdfError):
    """A joint type the serial-chain model cannot represent (floating, planar, ...)."""


# -- numerics ------------------------------------------------------------------
class RankDeficientError(DynIdError, ValueError):
    """A regressor/observation matrix lacks rank; the message names the directions."""


class InfeasibleError(DynIdError, ValueError):
    """A design or estimation problem has no feasible point; names the constraint."""


class ConvergenceError(DynIdError, RuntimeError):
    """A solver stopped without converging."""


# -- estimators ------------------------------------------------------------------
class NotFittedError(DynIdError, RuntimeError):
    """An estimator was used before ``fit``."""


# -- data ------------------------------------------------------------------------
class RecordingError(DynIdError, ValueError):
    """A recording or foreign log is malformed (gap, wrong columns, non-monotonic time)."""


# -- backends / hardware -----------------------------------------------------------
class BackendError(_Reasoned, DynIdError, RuntimeError):
    """A backend failed (connection lost, protocol violation, simulator error).

    ``reason`` (a :class:`StopReason`, default ``BACKEND_ERROR``) is the stop
    reason the safety supervisor reports for it; the raiser sets it, e.g.
    ``BackendError("...", reason=StopReason.CONNECTION_LOST)``.
    """

    default_reason = StopReason.BACKEND_ERROR


class SafetyStop(_Reasoned, DynIdError, RuntimeError):
    """The safety supervisor stopped the motion; ``reason`` (a :class:`StopReason`) says why."""


class MissingExtraError(DynIdError, ImportError):
    """An optional dependency of dynid-env is not installed (the message names the extra to install)."""


class SuiteLockedError(DynIdError, RuntimeError):
    """Another live run holds a suite output folder's lock (the message names its PID and host)."""


# -- plugins -----------------------------------------------------------------------
class PluginError(DynIdError, RuntimeError):
    """Base class for plugin-host problems."""


class UnknownPluginError(PluginError, LookupError):
    """No plugin of that name; the message lists close matches and all names."""


class DuplicatePluginError(PluginError):
    """Two plugins claim the same name; the message names both providers."""


class PluginLoadError(PluginError):
    """A plugin failed to import or to register (chained to the original error)."""


# -- network bridge (dynid_env.backends.network) ------------------------------------------------
class ProtocolError(BackendError):
    """A peer sent a malformed, unexpected or out-of-order wire-protocol message (default reason ``PROTOCOL_ERROR``)."""

    default_reason = StopReason.PROTOCOL_ERROR


class BackendTimeoutError(BackendError, TimeoutError):
    """A backend waited longer than its timeout (lost packets, dead controller); reason ``TIMEOUT``."""

    default_reason = StopReason.TIMEOUT


# -- safety supervisor (dynid_env.experiment.safety) ------------------------------------------------
class UnsafeCommandError(SafetyStop, InputError):
    """The supervisor stopped on a NaN or malformed command; also an InputError, as the Backend contract asks."""


__all__ = ["StopReason"] + [name for name, obj in dict(globals()).items()
                            if isinstance(obj, type) and issubclass(obj, Exception) and not name.startswith("_")]
