"""Quickstart for the environment (docs/environment.md): run it, then record an experiment.

Run with ``python docs/examples/env_quickstart.py``; tests/envs/test_env_docs_example.py runs it too.
"""

import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np

import dynid_env  # noqa: F401  -- registers "dynid_env/TorqueArm-v0"
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.runner import run_experiment
from dynid_env.experiment.recording import Recording
from dynid_env.model.robots import load_robot
from dynid_env.trajectory.fourier import FourierTrajectory

# 1. A Gymnasium environment like any other: actions are joint torques (N*m).
env = gym.make("dynid_env/TorqueArm-v0", backend_options={"torque_noise_std": [0.5, 0.05]})
obs, info = env.reset(seed=0)
for _ in range(500):  # half a second at 1 kHz
    obs, reward, terminated, truncated, info = env.step(np.array([2.0, 0.5]))
q, dq, tau = obs[0:2], obs[2:4], obs[4:6]
print("q after 0.5 s:", q.round(4), " true q:", info["truth"]["q"].round(4))
env.close()

# 2. An identification experiment: track an excitation trajectory, record it.
model = load_robot("planar2")
traj = FourierTrajectory(a=[[0.3, -0.2, 0.1, 0.05, -0.1], [0.2, 0.1, -0.15, 0.1, 0.05]],
                         b=[[0.1, 0.2, -0.1, 0.05, 0.0], [-0.2, 0.1, 0.05, -0.05, 0.1]],
                         q0=[0.0, 0.0], period=2.0)
with PyBulletBackend(model=model, torque_noise_std=[0.5, 0.05]) as arm:
    rec = run_experiment(arm, traj, periods=3, log_rate=100.0, seed=0)
print(rec)
print("max tracking error (mrad):", (1e3 * np.abs(rec.q - rec.q_ref).max(axis=0)).round(3))

# 3. The measured torques are what the identification model predicts, plus the sensor noise.
truth = rec.extras
tau_model = model.inverse_dynamics(truth["truth_q"], truth["truth_dq"], truth["truth_ddq"])
print("noise std per joint (N*m):", (rec.tau_measured - tau_model).std(axis=0).round(3))

# 4. Save and load (NPZ or CSV, schema in docs/data-format.md).
with tempfile.TemporaryDirectory() as tmp:
    path = rec.save(Path(tmp) / "experiment.npz")
    again = Recording.load(path)
    print("periods:", again.n_periods, "samples per period:", again.by_period("q").shape[1])
