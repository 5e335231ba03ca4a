"""The simulator's time step does not bias the identified parameters (the sensor's mean-velocity reading).

PyBullet's semi-implicit Euler step takes the friction and the velocity products at the step's start
velocity, half a step behind the motion's mean velocity at which the step's position, velocity and
acceleration are consistent to second order.  A reading at the start velocity (the backend's
before) biases a noise-free identification by a first-order term that halving the step only halves;
the reading at the step's mean velocity must beat that halved step (measured on planar2 and its
paper model: distances 4.0e-5 at 1 ms and 1.3e-5 at 0.5 ms read at the start velocity, 5.8e-7 at 1 ms
at the mean velocity; benchmarks/simulation_bias.py has the 7-joint arms).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.runner import run_experiment
from dynid_env.identification.identify import identify, resolve_model
from dynid_env.model.robots import load_robot
from dynid_env.paper.identification_study import random_trajectory
from dynid_env.processing.pipeline import ProcessingSettings

pytestmark = pytest.mark.slow
SIGMA2 = np.array([5.0832, 0.0499])  # the paper's noise variances: the covariance the distance is taken in


def _recordings(model, traj, control_dt):
    """Noise-free recording at ``control_dt``, and the same motion read at each step's start velocity."""
    with PyBulletBackend(model=load_robot("planar2"), control_dt=control_dt) as backend:
        assert backend.physics_dt == control_dt
        rec = run_experiment(backend, traj, periods=4, log_rate=100.0, seed=0)
    x = rec.extras
    start = x["truth_dq"]
    mid = start + 0.5 * control_dt * x["truth_ddq"]
    assert np.all(rec.q == x["truth_q"])
    shift = model.inverse_dynamics(x["truth_q"], mid, x["truth_ddq"]) - model.inverse_dynamics(x["truth_q"], start,
                                                                                                 x["truth_ddq"])
    return rec, dataclasses.replace(rec, tau_measured=rec.tau_measured - shift)


def _d2(model, rec, period):
    """Mahalanobis distance of the noise-free estimate from the truth.  The velocities and accelerations
    are the filtered position's derivatives, the motion's own: the reference's would add the tracking
    error, which on planar2 outweighs the time step's bias."""
    settings = ProcessingSettings(period=period, skip_periods=1, cutoff_hz=5.0, filter_order=2, derivative="numerical")
    res = identify(rec, model, settings, "wls", sigma2=SIGMA2)
    err = res.theta - res.truth
    return float(err @ np.linalg.solve(res.cov, err))


def test_the_mean_velocity_reading_beats_halving_the_time_step():
    model = resolve_model("planar2", "paper")  # planar2's 9 parameters, the URDF's friction included
    traj = random_trajectory(model.limits, seed=1)
    new_1ms, start_1ms = _recordings(model, traj, 1e-3)
    _, start_half = _recordings(model, traj, 5e-4)
    d2_new, d2_start, d2_start_half = (_d2(model, r, traj.period) for r in (new_1ms, start_1ms, start_half))
    # the start-velocity reading's bias is first order in the step: halving it quarters the distance
    assert 2.0 < d2_start / d2_start_half < 8.0, (d2_start, d2_start_half)
    # the mean-velocity reading at 1 ms is closer to the truth than the start-velocity one at 0.5 ms
    assert d2_new < d2_start_half, (d2_new, d2_start_half)
