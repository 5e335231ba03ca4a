"""The one exception tree of dynid-env.

Every package of the project -- the stages, ``dynid_env.plugins``, the built-in criteria and
estimators, and third-party plugins -- imports its errors from here.  This module needs only the
standard library.

Every class also inherits the matching builtin, so ``except ValueError`` keeps
working for callers that do not know about dynid-env.
"""

from __future__ import annotations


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
class BackendError(DynIdError, RuntimeError):
    """A backend failed (connection lost, protocol violation, simulator error)."""


class SafetyStop(DynIdError, RuntimeError):
    """The safety supervisor stopped the motion; ``reason`` says why."""

    def __init__(self, message: str, *, reason: str = "unknown") -> None:
        super().__init__(message)
        self.reason = reason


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
    """A peer sent a malformed, unexpected or out-of-order wire-protocol message."""


class BackendTimeoutError(BackendError, TimeoutError):
    """A backend waited longer than its timeout (lost packets, dead controller)."""


# -- safety supervisor (dynid_env.experiment.safety) ------------------------------------------------
class UnsafeCommandError(SafetyStop, InputError):
    """The supervisor stopped on a NaN or malformed command; also an InputError, as the Backend contract asks."""


__all__ = [name for name, obj in dict(globals()).items() if isinstance(obj, type) and issubclass(obj, Exception)]
