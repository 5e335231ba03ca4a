"""Trajectories for the tests (importable from every test folder: tests/ is on sys.path through tests/conftest.py)."""

from __future__ import annotations

import numpy as np

from dynid_env.trajectory.fourier import FourierTrajectory


def excitation(n_dof: int, period: float, *, seed: int = 1, vmax: float = 2.0, amax: float = 4.0,
               qmax: float = 1.5) -> FourierTrajectory:
    """A 5-harmonic Fourier trajectory scaled inside velocity/acceleration/position bounds."""
    rng = np.random.default_rng(seed)
    a, b = rng.normal(size=(n_dof, 5)), rng.normal(size=(n_dof, 5))
    t = np.arange(int(period * 1000)) / 1000.0
    q, dq, ddq = FourierTrajectory(a, b, np.zeros(n_dof), period).sample(t)
    s = min(vmax / np.abs(dq).max(), amax / np.abs(ddq).max(), qmax / np.abs(q).max())
    return FourierTrajectory(a * s, b * s, np.zeros(n_dof), period)
