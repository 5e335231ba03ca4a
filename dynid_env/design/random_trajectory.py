"""Random, not optimised, trajectories of the design family: for measuring the noise (paper 4.2)."""

from __future__ import annotations

import numpy as np

from dynid_env.design.results import evaluate_all_criteria
from dynid_env.design.starts import feasible_scale, random_direction
from dynid_env.design.torque import DEFAULT_TORQUE_FRACTION
from dynid_env.errors import InputError

__all__ = ["random_excitation"]


def random_excitation(model, *, limits=None, n_harmonics: int = 5, period: float = 20.0, rate: float = 100.0,
                      fill: float = 0.8, seed: int = 0, q_home="mid", torque_fraction=DEFAULT_TORQUE_FRACTION,
                      theta=None, floor=None, workspace=None, host=None):
    """A random, not optimised, trajectory of the same family: for measuring the noise (paper 4.2).

    A seeded random direction of the Fourier coefficients (at rest at ``q_home`` at t0 and T,
    like every design; ``q_home`` and the limits as in
    :func:`~dynid_env.design.optimizer.design_trajectory`) scaled so that its largest signal
    reaches ``fill`` of its room to the limit -- at every instant, as
    :meth:`DesignProblem.certified_scale` bounds it -- and, with effort limits, its torques stay
    within ``torque_fraction`` of them (and its workspace constraints -- ``floor``, ``workspace`` as in
    :func:`~dynid_env.design.optimizer.design_trajectory` -- kept, if given).  Returns ``(trajectory, criteria)``: a
    :class:`~dynid_env.trajectory.fourier.FourierTrajectory` and every Table 1
    criterion at it (on the ``rate`` grid, unit noise).
    """
    from dynid_env.design.optimizer import build_problem

    if not 0.0 < float(fill) <= 1.0:
        raise InputError(f"fill must be in (0, 1] (a share of the limits), got {fill}")
    problem = build_problem(model, limits if limits is not None else model.limits, n_harmonics=n_harmonics,
                            period=period, rate=rate, q_home=q_home, torque_fraction=torque_fraction, theta=theta,
                            floor=floor, workspace=workspace, host=host)
    d, s = random_direction(problem, np.random.default_rng(int(seed)), problem.certified_scale)
    z = d * s * float(fill)
    if problem.torque is not None or problem.workspace:
        z = z * feasible_scale(problem, z, certified=True, upto=1.0) * (1.0 - 1e-12)
    return problem.trajectory(z), evaluate_all_criteria(problem.observation_matrix(z, sign_eps=0.0))
