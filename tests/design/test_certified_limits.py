"""Designs stay within the limits at every instant, not only on the grid the optimizer sees.

A design whose limits are active touches them at fine-grid samples; between two
samples the signal can rise a little higher.  ``DesignProblem.certified_scale``
adds a curvature margin so that any later check -- ``dynid collect`` checks every
millisecond -- passes.
"""

import numpy as np

from dynid_env.design.optimizer import design_trajectory
from dynid_env.design.problem import DesignProblem
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.experiment.safety import check_trajectory
from dynid_env.trajectory.fourier import TrajectoryLimits

LIM = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)


def _dense_violation(traj, period):
    return traj.check_limits(LIM, np.linspace(0.0, period, 400_001)).relative_violation


def test_certified_scale_holds_between_samples_and_costs_little():
    # a coarse design grid (2 Hz, fine grid 20 Hz) makes the gap between samples visible
    problem = DesignProblem(Planar2PaperModel(), LIM, n_harmonics=5, period=20.0, rate=2.0)
    rng = np.random.default_rng(0)
    grid_only, certified, cost = [], [], []
    for _ in range(12):
        z = rng.standard_normal(problem.n_z)
        s_grid, s_cert = problem.max_feasible_scale(z), problem.certified_scale(z)
        assert 0 < s_cert <= s_grid
        grid_only.append(_dense_violation(problem.trajectory(z * s_grid), problem.period))
        certified.append(_dense_violation(problem.trajectory(z * s_cert), problem.period))
        cost.append(1.0 - s_cert / s_grid)
    assert max(grid_only) > 1e-4  # the fine grid alone lets the peaks through
    assert max(certified) == 0.0
    assert max(cost) < 0.05  # at 20 Hz; the margin shrinks with the square of the grid spacing


def test_a_coarse_design_passes_the_millisecond_safety_check():
    res = design_trajectory(Planar2PaperModel(), "dopt", limits=LIM, n_harmonics=5, period=20.0, rate=2.0,
                            starts=1, screen=2, shortlist=1, maxiter=60, sign_eps=(0.01,))
    traj = res.best.trajectory
    assert _dense_violation(traj, 20.0) == 0.0
    check = check_trajectory(traj, LIM, rate=1000.0, oversample=1, rtol=0.0)  # raises if a limit is crossed
    assert check.n_samples == 20_000
