"""PPO from Stable-Baselines3 on the information task (docs/rl.md), against the zero and random policies.

Needs the optional extra ``pip install "dynid-env[rl]"``; ``make rl-examples`` runs it.  The test
suite (no torch) checks ``make_env()`` with Gymnasium's checker and runs the baselines
(tests/envs/test_rl_examples.py).  Run it with::

    OMP_NUM_THREADS=1 .venv-rl/bin/python docs/examples/sb3_ppo_information.py -o runs/rl/ppo-information

It runs SB3's ``check_env``, trains PPO (seeded, 300 000 steps by default), and evaluates on 10
seeded episodes of equal maximum length (K = 500 steps of 10 ms) PPO's deterministic and
stochastic policies, the zero policy (the arm swings under gravity), the uniform random policy
over the action box, and the same at 20 % of
the box (which survives the whole episode).  The figure of merit is the final
``log det F`` of the episode's information matrix (``F = 1e-6 I + sum Y^T Y`` over the
base-parameter rows of every 1 ms control step, planar2's 10 base parameters): the episode's
return is ``[log det F_K - log det F^0_K] / 10`` minus the limit penalties, ``F^0`` the arm held
still at its start posture.  Writes ``learning_curve.png`` and ``results.json``.

Env: normalised actions, float32, 100 Hz (``action_repeat=10``), 5 s episodes, the start posture
drawn per episode (``q0`` +- 0.3 rad), no truth and no routine keys in ``info``, the task's default
reward options (limit penalty 1, termination penalty 1).
"""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import dynid_env  # noqa: F401  (registers dynid_env/TorqueArm-v0)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import sb3_common as common  # noqa: E402

SECONDS = 5.0
ACTION_REPEAT = 10
#: the uniform random policy at this fraction of the action box survives the 5 s episode
SAFE_RANDOM_SCALE = 0.2
#: PPO settings: the tracking example's (SB3's defaults, 4 x 512 steps per update,
#: ``log_std_init=-2``) with generalised state-dependent exploration (gSDE, noise matrix redrawn
#: every 4 steps, as rl-baselines3-zoo uses for PyBullet arms).  Measured (docs/rl.md): with plain
#: Gaussian noise the deterministic policy excites less than its noise does (std 0.14, 200 k
#: steps: log det 87.6; std 0.37, 300 k steps: 70.5, below the zero policy)
PPO_KWARGS = dict(n_steps=512, batch_size=128, n_epochs=10, gamma=0.99, gae_lambda=0.95, learning_rate=3e-4,
                  use_sde=True, sde_sample_freq=4, policy_kwargs=dict(log_std_init=-2.0))


def make_env():
    return gym.make("dynid_env/TorqueArm-v0", reward="information", action_mode="normalized",
                    action_repeat=ACTION_REPEAT, max_episode_seconds=SECONDS, dtype="float32",
                    truth_in_info=False, lean_info=True, randomize={"q0": 0.3})


def logdet_at(env, policy, seed: int, steps: int) -> float:
    """``log det F`` after ``steps`` env steps of ``policy`` from ``reset(seed=seed)`` (or at its
    end, if sooner): PPO's information at a baseline's episode length."""
    obs, _ = env.reset(seed=seed)
    for _ in range(steps):
        obs, _, terminated, truncated, _ = env.step(policy(obs))
        if terminated or truncated:
            break
    return common.information_logdet(env.unwrapped.task)


def baselines(env) -> dict:
    """The zero policy, the uniform random policy and the same at ``SAFE_RANDOM_SCALE``."""
    safe = _scaled(common.random_policy(env, seed=0), SAFE_RANDOM_SCALE)
    return {"zero": common.zero_policy(env), "uniform_random": common.random_policy(env, seed=0),
            f"uniform_random_x{SAFE_RANDOM_SCALE:g}": safe}


def _scaled(policy, scale):
    return lambda obs: policy(obs) * np.float32(scale)


def main(argv=None) -> dict:
    args, out = common.parse_args(__doc__.splitlines()[0], argv, timesteps=300_000, output="runs/rl/ppo-information")
    clock = common.Clock()
    env = make_env()
    warnings = common.sb3_check_env(env)
    print(f"SB3 check_env passed ({len(warnings)} warnings)")
    model, venv, curve = common.train_ppo(make_env, env_kwargs={}, timesteps=args.timesteps, n_envs=args.n_envs,
                                          seed=args.seed, ppo_kwargs=PPO_KWARGS, threads=args.threads)
    trained = clock.elapsed()
    ppo = common.ppo_policy(model, venv)
    policies = {"ppo_deterministic": common.evaluate(env, ppo),
                "ppo_stochastic": common.evaluate(env, common.ppo_policy(model, venv, deterministic=False))}
    for name, policy in baselines(env).items():
        policies[name] = common.evaluate(env, policy)
    # information at equal length: PPO's log det after as many steps as the random policy's episode
    rnd = policies["uniform_random"]["episodes"]
    at_random = [logdet_at(env, ppo, e["seed"], e["length"]) for e in rnd]
    u = env.unwrapped
    results = {
        "task": "information", "robot": "planar2", "n_base_parameters": int(u.task.n_b),
        "env": {"action_repeat": ACTION_REPEAT, "dt_s": u.dt, "max_episode_steps": u.max_episode_steps},
        "timesteps": int(model.num_timesteps), "n_envs": args.n_envs, "seed": args.seed, "ppo": PPO_KWARGS,
        "sb3_check_env_warnings": warnings, "training": trained, "eval_seeds": list(common.EVAL_SEEDS),
        "training_episodes": len(curve.points),
        "final_training_mean_return_last20": common.last_mean(curve.points),
        "policies": policies,
        "ppo_logdet_at_uniform_random_length": {
            "mean": float(np.mean(at_random)), "per_seed": at_random,
            "uniform_random_mean": policies["uniform_random"]["mean_logdet_F"]},
    }
    results["total"] = clock.elapsed()
    results["versions"] = common.versions()
    env.close()
    K = results["env"]["max_episode_steps"]
    for name, s in policies.items():
        print(f"{name:24s}: final log det F {s['mean_logdet_F']:7.1f} (std {s['std_logdet_F']:5.1f}), "
              f"return {s['mean_return']:6.2f}, length {s['mean_length']:6.1f} of {K} steps, "
              f"{s['terminated']} of {len(s['episodes'])} terminated")
    print(f"PPO at the uniform random policy's episode lengths: log det F {np.mean(at_random):7.1f} "
          f"(random {policies['uniform_random']['mean_logdet_F']:.1f})")
    common.write_outputs(out, results, trained, curve.points,
                         title=f"PPO on TorqueArm-v0 information (planar2, {results['timesteps']} steps, "
                               f"seed {args.seed})",
                         baselines={"PPO deterministic (eval)": policies["ppo_deterministic"]["mean_return"],
                                    "zero policy": policies["zero"]["mean_return"],
                                    "uniform random": policies["uniform_random"]["mean_return"],
                                    f"uniform random x{SAFE_RANDOM_SCALE:g}":
                                        policies[f"uniform_random_x{SAFE_RANDOM_SCALE:g}"]["mean_return"]})
    return results


if __name__ == "__main__":
    main()
