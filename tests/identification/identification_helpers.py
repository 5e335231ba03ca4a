"""Shared helpers: synthetic recordings of the planar2 paper model (model + seeded Gaussian noise)."""

from __future__ import annotations

import numpy as np

from dynid_env.identification.identify import resolve_model
from dynid_env.paper.identification_study import random_trajectory, simulate_recording

SIGMA2 = np.array([5.0832, 0.0499])


def paper_model():
    return resolve_model("planar2", "paper")  # carries planar2's limits


def synthetic(seed=0, periods=4, traj_seed=1, noise_std=None, model=None):
    model = model or paper_model()
    traj = random_trajectory(model.limits, seed=traj_seed)
    std = np.sqrt(SIGMA2) if noise_std is None else np.asarray(noise_std)
    return simulate_recording(traj, periods=periods, noise_std=std, seed=seed, source="model", paper_model=model), traj
