"""Shared helpers: random rigid bodies (point clouds: consistent by construction) and seeded noisy data."""

from __future__ import annotations

import numpy as np

from dynid_env.identification.identify import build_data, resolve_model
from dynid_env.model.robots import load_robot
from dynid_env.paper.identification_study import random_trajectory, simulate_recording
from dynid_env.processing.pipeline import ProcessingSettings, process_recording
from dynid_env.trajectory.fourier import FourierTrajectory

RAW = ProcessingSettings(average=False, cutoff_hz=None)


def point_cloud_body(rng, n_points: int = 6, spread: float = 0.08, offset: float = 0.05):
    """``(params10, mass, com, inertia_com)`` of point masses, computed directly from the points."""
    pts = rng.normal(size=(n_points, 3)) * spread + rng.normal(size=3) * offset
    ms = rng.uniform(0.1, 0.6, n_points)
    m = ms.sum()
    c = (ms[:, None] * pts).sum(0) / m
    I_origin = sum(mi * (r @ r * np.eye(3) - np.outer(r, r)) for mi, r in zip(ms, pts))
    Ic = sum(mi * ((r - c) @ (r - c) * np.eye(3) - np.outer(r - c, r - c)) for mi, r in zip(ms, pts))
    p = np.array([I_origin[0, 0], I_origin[0, 1], I_origin[0, 2], I_origin[1, 1], I_origin[1, 2], I_origin[2, 2],
                  *(m * c), m])
    return p, m, c, Ic, (ms, pts)


def random_consistent_theta(robot, seed: int = 0):
    """``robot.theta`` with every link replaced by a random point-cloud body and random positive friction."""
    rng = np.random.default_rng(seed)
    theta = robot.theta.copy()
    k = robot.n_per_joint
    for j in range(robot.n_dof):
        theta[k * j:k * j + 10] = point_cloud_body(rng)[0]
        theta[k * j + 10:k * j + 12] = rng.uniform(0.01, 0.3, 2)
    return theta


def noisy_data(robot: str, kind: str = "base", *, slow_joint=None, amplitude: float = 0.005, seed: int = 0,
               traj_seed: int = 3, periods: int = 2, period: float = 10.0):
    """(model, recording, IdentificationData, sigma2): the model's own torques + seeded Gaussian noise."""
    model = resolve_model(robot, kind)
    limits = load_robot(robot, limits={"acceleration": 4.0}).limits
    tr = random_trajectory(limits, seed=traj_seed, period=period)
    if slow_joint is not None:
        a, b = tr.a.copy(), tr.b.copy()
        a[slow_joint] *= amplitude
        b[slow_joint] *= amplitude
        tr = FourierTrajectory(a, b, tr.q0, tr.period)
    s2 = np.array([5.0832, 0.0499]) if robot == "planar2" else np.full(model.n_dof, 0.25)
    rec = simulate_recording(tr, periods=periods, noise_std=np.sqrt(s2), seed=seed, source="model", paper_model=model)
    data = build_data(model, process_recording(rec, RAW), np.tile(s2, rec.t.size))
    return model, rec, data, s2, tr
