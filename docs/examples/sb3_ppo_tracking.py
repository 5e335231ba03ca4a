"""PPO from Stable-Baselines3 on the tracking task (docs/rl.md).

Needs the optional extra ``pip install "dynid-env[rl]"`` (stable-baselines3, which brings torch);
the test suite has no torch, so it only builds ``make_env()`` and runs Gymnasium's checker on it
(tests/envs/test_rl_examples.py).  Run it with::

    python docs/examples/sb3_ppo_tracking.py --timesteps 300000

The env is set up the way RL wants it: normalised actions in [-1, 1], float32 spaces, 100 Hz
control (``action_repeat=10``), 5 s episodes, no ground truth and no routine keys in ``info``
(vector-env throughput), and per-episode variety (start posture, reference phase, friction).
The tracking reward pays ``1 + exp(-|e|^2 / 0.1^2)`` per surviving step and costs
``tracking_weight x K = 500`` on termination, so surviving beats crashing (docs/rl.md).
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import dynid_env  # noqa: F401  (registers dynid_env/TorqueArm-v0)

SECONDS = 5.0


def reference():
    """A gentle random excitation of planar2 (5 s period, half its limits)."""
    from dynid_env.design.optimizer import random_excitation
    from dynid_env.model.robots import load_robot

    return random_excitation(load_robot("planar2"), period=5.0, fill=0.5, seed=0)[0]


def make_env(traj=None):
    return gym.make("dynid_env/TorqueArm-v0", reference=traj if traj is not None else reference(),
                    reward="tracking", action_mode="normalized", action_repeat=10, max_episode_seconds=SECONDS,
                    dtype="float32", truth_in_info=False, lean_info=True,
                    randomize={"q0": 0.05, "phase": True, "friction": 0.2})


def evaluate(policy, env, episodes: int = 5) -> tuple[float, float]:
    """Mean return and mean episode length of ``policy(obs) -> action``."""
    returns, lengths = [], []
    for seed in range(episodes):
        obs, _ = env.reset(seed=1000 + seed)
        done, ret, steps = False, 0.0, 0
        while not done:
            obs, r, terminated, truncated, _ = env.step(policy(obs))
            ret, steps, done = ret + r, steps + 1, terminated or truncated
        returns.append(ret)
        lengths.append(steps)
    return float(np.mean(returns)), float(np.mean(lengths))


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=300_000)
    parser.add_argument("--n-envs", type=int, default=4)
    args = parser.parse_args(argv)
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    traj = reference()
    venv = VecNormalize(make_vec_env(make_env, n_envs=args.n_envs, seed=0, env_kwargs={"traj": traj}))
    model = PPO("MlpPolicy", venv, n_steps=1024, batch_size=256, gamma=0.99, seed=0, verbose=1)
    model.learn(total_timesteps=args.timesteps)
    venv.training = False
    env = make_env(traj)

    def ppo(obs):
        return model.predict(venv.normalize_obs(obs[None]), deterministic=True)[0][0]

    crash = evaluate(lambda obs: np.ones(2, np.float32), env)
    learnt = evaluate(ppo, env)
    print(f"full torque (crashes): mean return {crash[0]:9.1f}, mean length {crash[1]:6.1f} steps")
    print(f"PPO policy           : mean return {learnt[0]:9.1f}, mean length {learnt[1]:6.1f} steps "
          f"(of {env.unwrapped.max_episode_steps})")
    env.close()


if __name__ == "__main__":
    main()
