"""The paper's experimental setup, written once (section 4 of the paper).

Every stage that defaults to the paper's values for its built-in arm imports them from here;
nothing else in the project spells these numbers.  The arm itself is the built-in ``planar2``
(:data:`ROBOT`); :func:`is_paper_robot` is the one place that decides whether a robot name means
that arm, and :func:`default_sigma2` / :func:`default_limits` give what a command uses when the
user gives nothing.

This module imports nothing from the project: any stage may use it.
"""

from __future__ import annotations

__all__ = [
    "ROBOT", "N_HARMONICS", "PERIOD", "RATE", "POSITION_LIMIT", "VELOCITY_LIMIT",
    "ACCELERATION_LIMIT", "SIGMA2", "POST_PROCESSING_SIGMA2", "NOISE_LEVELS", "PERIODS_AVERAGED",
    "CUTOFF_HZ", "F4_DOPT_BOUND", "F3_GOALS", "is_paper_robot", "default_sigma2", "default_limits",
]

#: the built-in arm the paper identifies (2 revolute joints in a vertical plane)
ROBOT = "planar2"
#: finite Fourier series: harmonics, period (s), sampling rate of the design grid (Hz)
N_HARMONICS = 5
PERIOD = 20.0
RATE = 100.0
#: symmetric joint bounds of the design: |q| (rad), |dq| (rad/s), |ddq| (rad/s^2), both joints
POSITION_LIMIT = 3.14
VELOCITY_LIMIT = 5.2
ACCELERATION_LIMIT = 4.5
#: per-joint variances (N^2 m^2) of the torque residuals of one raw sample, measured on a random
#: trajectory (section 4.2); the paper's Sigma
SIGMA2 = (5.0832, 0.0499)
#: the residual variances the paper states after period averaging and filtering
POST_PROCESSING_SIGMA2 = (0.0516, 0.0161)
#: the three noise levels of the paper's Table 5
NOISE_LEVELS = (SIGMA2, POST_PROCESSING_SIGMA2, (8.0, 1.0))
#: periods run and averaged, and the cut-off (Hz) of the zero-phase Butterworth filter
PERIODS_AVERAGED = 15
CUTOFF_HZ = 5.0
#: F4: condition number subject to F2 <= this bound
F4_DOPT_BOUND = -75.0
#: F3 goal attainment: goals for (F1, F2)
F3_GOALS = (8.0, -75.0)


def is_paper_robot(robot) -> bool:
    """Whether ``robot`` (a name) is the paper's built-in arm."""
    return isinstance(robot, str) and robot == ROBOT


def default_sigma2(robot, n_dof: int) -> tuple[float, ...]:
    """Per-joint torque-noise variances a command assumes when the user gives none: the paper's
    :data:`SIGMA2` for its arm, 1 N^2 m^2 per joint otherwise."""
    return SIGMA2 if is_paper_robot(robot) else (1.0,) * n_dof


def default_limits() -> dict:
    """The paper's design bounds as keyword arguments of ``TrajectoryLimits.symmetric``-style
    callers: ``{"position": ..., "velocity": ..., "acceleration": ...}`` (rad, rad/s, rad/s^2)."""
    return {"position": POSITION_LIMIT, "velocity": VELOCITY_LIMIT, "acceleration": ACCELERATION_LIMIT}
