"""env.step() throughput of TorqueArm-v0 (planar2, PyBullet DIRECT) against a raw PyBullet loop.

Both loops run in the same process, interleaved over several rounds, and the
best round of each is reported.  Rates are steps per second of *CPU time* of
this process (``time.process_time``), so other jobs on the machine do not
distort them; wall-clock rates are printed too.  The raw
loop does the least a torque controller must do per step: set the joint
torques, step the simulation, read the joint states.  The env loop calls
``env.step(action)`` on ``gymnasium.make("dynid_env/TorqueArm-v0")`` (with
Gymnasium's TimeLimit/OrderEnforcing/PassiveEnvChecker wrappers), which on top
adds friction, sensor models, limit checks, the observation and ``info``.

Targets (issue 4): >= 20 000 steps/s and >= 20 % of the raw loop's rate.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/env_speed.py [--steps 20000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def raw_loop_rate(n_steps: int) -> float:
    import pybullet as p
    from dynid_env.backends.bullet.client import PrivateBulletClient

    from dynid_env.model.robots import builtin_urdf_path

    client = PrivateBulletClient(p.DIRECT)
    cid = client._client
    body = client.loadURDF(builtin_urdf_path("planar2"), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
    idx = [0, 1]
    client.setGravity(0, 0, -9.81)
    client.setTimeStep(1e-3)
    client.setJointMotorControlArray(body, idx, p.VELOCITY_CONTROL, forces=[0.0, 0.0])
    tau = [0.1, 0.05]
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        p.setJointMotorControlArray(body, idx, p.TORQUE_CONTROL, forces=tau, physicsClientId=cid)
        p.stepSimulation(physicsClientId=cid)
        p.getJointStates(body, idx, physicsClientId=cid)
    rates = n_steps / (time.process_time() - c0), n_steps / (time.perf_counter() - t0)
    client.disconnect()
    return rates


def env_rate(env, n_steps: int) -> tuple[float, float]:
    action = np.array([0.1, 0.05])
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return n_steps / (time.process_time() - c0), n_steps / (time.perf_counter() - t0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)

    import gymnasium as gym

    import dynid_env  # noqa: F401  (registers the env)

    env = gym.make("dynid_env/TorqueArm-v0")
    raw, made, bare = [], [], []
    for _ in range(args.rounds):
        raw.append(raw_loop_rate(args.steps))
        made.append(env_rate(env, args.steps))
        bare.append(env_rate(env.unwrapped, args.steps))
    env.close()
    (r, rw), (m, mw), (b, bw) = (max(x, key=lambda v: v[0]) for x in (raw, made, bare))
    print(f"planar2, PyBullet DIRECT, 1 kHz physics = control, {args.steps} steps x {args.rounds} rounds (best round)")
    print("                                 CPU-time rate             wall-clock rate")
    print(f"  raw PyBullet torque loop      {r:10.0f} steps/s            {rw:10.0f} steps/s")
    print(f"  env.step() (gymnasium.make)   {m:10.0f} steps/s {100 * m / r:5.1f} %  {mw:10.0f} steps/s")
    print(f"  env.unwrapped.step()          {b:10.0f} steps/s {100 * b / r:5.1f} %  {bw:10.0f} steps/s")
    ok = m >= 20_000 and m >= 0.2 * r
    print(f"  targets (>= 20000 steps/s and >= 20 % of raw): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
