"""What the safety supervisor reports: :data:`STOP_REASONS`, :class:`SafetyEvent`, and how much each cause is trusted.

Split from :mod:`dynid_env.experiment.safety` (which re-exports the public
names).  The reasons are the members of :class:`dynid_env.errors.StopReason`;
this module says what each one means to a user.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from dynid_env.errors import StopReason

__all__ = ["STOP_REASONS", "SafetyEvent", "TRUSTED", "ZERO_ONLY"]

R = StopReason

#: Every ``SafetyStop.reason`` the supervisor raises, with what it means.
STOP_REASONS: dict[StopReason, str] = {
    R.TRAJECTORY_LIMITS: "the trajectory leaves the position, velocity, acceleration or torque limits (before motion)",
    R.RESET_LIMITS: "the start state given to reset() is outside the limits (before motion)",
    R.POSITION_LIMIT: "a measured joint position left the limits widened by position_margin",
    R.VELOCITY_LIMIT: "a measured joint speed exceeded the velocity limit plus velocity_margin",
    R.TORQUE_LIMIT: "a command exceeded the torque limits and on_torque_limit='refuse'",
    R.NAN_COMMAND: "a commanded torque was NaN or infinite",
    R.BAD_COMMAND: "a command had the wrong shape or was not numeric",
    R.NAN_STATE: "the backend returned NaN or inf in t, q, dq or tau_measured",
    R.OUT_OF_ORDER: "time did not increase from one state to the next (reordered or repeated data)",
    R.STALE: "the backend flagged the state Status.STALE (no fresh sample in time)",
    R.BACKEND_FAULT: "the backend reported Status.FAULT",
    R.DRIVES_DISABLED: "the backend reported Status.DISABLED (drives off)",
    R.END_OF_DATA: "a replayed log ran out (Status.END_OF_DATA)",
    R.TIMEOUT: "the backend gave up waiting (BackendTimeoutError: lost packets, dead or stalled controller)",
    R.CONNECTION_LOST: "nothing answers at the controller's address any more (it died or was stopped)",
    R.PROTOCOL_ERROR: "the backend received malformed or unexpected data (ProtocolError)",
    R.BACKEND_ERROR: "any other error of the wrapped backend",
    R.WATCHDOG: "one step took longer than step_timeout seconds of wall-clock time",
    R.INTERRUPTED: "KeyboardInterrupt (Ctrl-C) during a step",
    R.EXPERIMENT_ERROR: "the code driving the supervisor failed between steps (emergency_stop)",
    R.STOPPED: "step() after a stop, before reset()",
}

# Causes after which the backend still works and its measurements can be trusted: the
# configured on_stop applies.  For the others see SafetySupervisor._stop_action().
TRUSTED = frozenset({R.POSITION_LIMIT, R.VELOCITY_LIMIT, R.TORQUE_LIMIT, R.NAN_COMMAND, R.BAD_COMMAND, R.WATCHDOG})
# The backend works but its measurements are not trusted: zero torque only (holding on
# NaN, stale or reordered data would chase a wrong position).
ZERO_ONLY = frozenset({R.NAN_STATE, R.OUT_OF_ORDER, R.STALE, R.BACKEND_FAULT, R.DRIVES_DISABLED, R.INTERRUPTED,
                       R.EXPERIMENT_ERROR})


@dataclass(frozen=True)
class SafetyEvent:
    """One thing the supervisor noticed.

    Attributes
    ----------
    t : float
        Backend time (s since reset) of the last good state when it happened.
    reason : str
        A key of :data:`STOP_REASONS` for stops, ``"torque_clamped"`` for the
        first clamped command of a run.
    detail : str
        What exactly happened (joint, value, limit; the backend's message), and
        for stops what the supervisor did about it.
    wall_time : float
        ``time.time()`` when it happened.
    """

    t: float
    reason: str
    detail: str
    wall_time: float = field(default_factory=time.time)

    def to_dict(self) -> dict:
        return {"t": self.t, "reason": self.reason, "detail": self.detail, "wall_time": self.wall_time}

