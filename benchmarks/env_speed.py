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

Then (issue 18) the env's options for RL: ``truth_in_info=False``, ``lean_info=True``, the
information reward, ``action_repeat=10``, and Gymnasium's sync vector env of 4 (env-steps per
second, against the single env with the same options; target >= 60 %).  Targets (issue 18 §6):
the information reward >= 40 000 CPU-time steps/s (lean info, no truth: the same env as the raw
loop otherwise) and the vector env >= 60 % of the single env without truth in info.  The load
average is printed before and after: the rates are CPU time, but a loaded machine still slows
them (shared caches, frequency).

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/env_speed.py [--steps 20000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import os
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


def env_rate(env, n_steps: int, action=None) -> tuple[float, float]:
    action = np.array([0.1, 0.05]) if action is None else action
    env.reset(seed=0)
    vector = hasattr(env, "num_envs")  # a vector env resets its sub-envs itself
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_steps):
        _, _, terminated, truncated, _ = env.step(action)
        if not vector and (terminated or truncated):
            env.reset()
    return n_steps / (time.process_time() - c0), n_steps / (time.perf_counter() - t0)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args(argv)

    import gymnasium as gym

    import dynid_env  # noqa: F401  (registers the env)

    from dynid_env.model import compiled_regressor

    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs; regressor: {compiled_regressor.status()}")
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
    rl_options(args.steps, args.rounds, r)
    print(f"load average {os.getloadavg()[0]:.1f} at the end")
    return 0


def rl_options(n_steps: int, rounds: int, raw: float) -> None:
    """Rates with the RL options and in a sync vector env of 4 (issue 18)."""
    import gymnasium as gym

    env_id = "dynid_env/TorqueArm-v0"
    cases = [("truth in info (default)", {}), ("truth_in_info=False", {"truth_in_info": False}),
             ("truth_in_info=False, lean_info=True", {"truth_in_info": False, "lean_info": True}),
             ("reward='information' (no truth, lean)", {"reward": "information", "truth_in_info": False,
                                                         "lean_info": True})]
    print("RL options (gymnasium.make, CPU-time env-steps/s, best round):")
    rates = {}
    for label, kwargs in cases:
        single, vec = [], []
        env = gym.make(env_id, **kwargs)
        venv = gym.make_vec(env_id, num_envs=4, vectorization_mode="sync", **kwargs)
        for _ in range(rounds):
            single.append(env_rate(env, n_steps)[0])
            vec.append(4 * env_rate(venv, n_steps // 4, np.tile([0.1, 0.05], (4, 1)))[0])
        env.close()
        venv.close()
        s, v = max(single), max(vec)
        rates[label] = s, v
        print(f"  {label:<40} single {s:8.0f}   sync vector x4 {v:8.0f} ({100 * v / s:5.1f} % of single)")
    env = gym.make(env_id, action_repeat=10, truth_in_info=False)
    r = max(env_rate(env, n_steps // 10)[0] for _ in range(rounds))
    env.close()
    print(f"  action_repeat=10 (10 ms per env step)     {r:8.0f} env-steps/s = {10 * r:8.0f} backend steps/s")
    info, _ = rates["reward='information' (no truth, lean)"]
    lean_s, lean_v = rates["truth_in_info=False, lean_info=True"]
    print(f"  targets: information reward {info:.0f} steps/s ({100 * info / raw:.1f} % of raw) >= 40000: "
          f"{'met' if info >= 40_000 else 'NOT met'}; vector x4 without truth, lean "
          f"{100 * lean_v / lean_s:.1f} % >= 60 %: {'met' if lean_v >= 0.6 * lean_s else 'NOT met'}")


if __name__ == "__main__":
    raise SystemExit(main())
