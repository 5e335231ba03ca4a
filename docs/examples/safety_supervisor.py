"""The safety supervisor (docs/real-robot.md, "Safety supervisor"): refuse, clamp, stop, keep the data.

Runs in a few seconds without hardware: the PyBullet arm behind the loopback ``RobotServer``,
reached through a ``LossyLink`` whose cable is pulled after the first period.
Run with ``python docs/examples/safety_supervisor.py``; tests/safety/test_safety_docs_example.py
runs it too.
"""

import tempfile
from pathlib import Path

import numpy as np

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.errors import SafetyStop
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.backends.network.lossy_link import LossyLink
from dynid_env.backends.network.server import RobotServer
from dynid_env.experiment.recording import Recording
from dynid_env.model.robots import load_robot
from dynid_env.experiment.supervised_run import run_supervised
from dynid_env.experiment.safety import SafetySupervisor, check_trajectory
from dynid_env.trajectory.fourier import FourierTrajectory

model = load_robot("planar2")
traj = FourierTrajectory(a=[[0.3, -0.2, 0.1], [0.2, 0.1, -0.15]], b=[[0.1, 0.2, -0.1], [-0.2, 0.1, 0.05]],
                         q0=[0.0, 0.0], period=2.0)

# 1. Before any motion: the trajectory is checked on a 1 kHz grid, torques by inverse dynamics.
report = check_trajectory(traj, model.limits, model=model)
print("velocity margin (rad/s):", report.margin["velocity"].round(3),
      " torque margin (N*m):", report.margin["torque"].round(2))
fast = FourierTrajectory(traj.a * 8, traj.b * 8, traj.q0, traj.period)
try:
    check_trajectory(fast, model.limits, model=model)
except SafetyStop as exc:
    print("refused:", exc.reason, "-", exc.violations[0]["quantity"], "of joint", exc.violations[0]["joint"])

# 2. Commands beyond the torque limits are clamped (and counted), never passed on.
with SafetySupervisor(PyBulletBackend(model=model)) as arm:
    arm.reset([0.0, 0.0])
    state = arm.step([40.0, 0.0])
    print("clamped steps:", arm.clamped_steps, " status:", state.status.name)

# 3. A run over the network; the link dies after one period.  The supervisor stops the arm,
#    names the cause, and run_supervised saves the partial recording, marked incomplete.
out = Path(tempfile.mkdtemp()) / "run.npz"
with RobotServer(torque_noise_std=(0.5, 0.05)) as server, LossyLink(server.address) as link:
    # stale_after: a busy machine must not look stale before the cable is pulled
    arm = NetworkBackend(address=link.address, model=model, timeout=0.3, stale_after=0.5)

    def pull_the_cable(done, total):
        if done == 1:
            link.drop = 1.0

    try:
        run_supervised(arm, traj, periods=3, out_path=out, on_stop="hold", progress=pull_the_cable)
    except SafetyStop as exc:
        print("stopped:", exc.reason)
    finally:
        arm.close()

rec = Recording.load(out)
print("saved:", rec.n_samples, "samples, complete =", rec.metadata["complete"])
print("stop reason:", rec.metadata["stop_reason"].split(":")[0])
print("max |q - q_ref| (rad):", float(np.abs(rec.q - rec.q_ref).max().round(4)))
