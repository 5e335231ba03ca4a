"""PPO from Stable-Baselines3 on the tracking task (docs/rl.md), against zero torque and computed torque.

Needs the optional extra ``pip install "dynid-env[rl]"`` (stable-baselines3, which brings torch);
``make rl-examples`` installs it into ``.venv-rl`` and runs this script and
``sb3_ppo_information.py``.  The test suite has no torch: it builds ``make_env()``, runs
Gymnasium's checker on it and the baselines (tests/envs/test_rl_examples.py).  Run it with::

    OMP_NUM_THREADS=1 .venv-rl/bin/python docs/examples/sb3_ppo_tracking.py -o runs/rl/ppo-tracking

It runs SB3's ``check_env`` on the env, trains PPO (seeded, 50 000 steps by default), evaluates
the deterministic policy, zero torque and computed torque with the nominal model on 10 seeded
episodes, and writes ``learning_curve.png`` and ``results.json`` into the output folder.

The env is set up the way RL wants it: normalised actions in [-1, 1], float32 spaces, 100 Hz
control (``action_repeat=10``), 5 s episodes (K = 500 steps), no ground truth and no routine keys
in ``info`` (vector-env throughput), and per-episode variety (start posture, reference phase,
friction +-20 %).  The tracking reward pays ``1 + exp(-|e|^2 / 0.1^2)`` per surviving step and
costs ``tracking_weight x K = 500`` on termination, so surviving beats crashing (docs/rl.md).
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
#: PPO settings: SB3's defaults but a smaller initial action noise (``log_std_init=-2``: std 0.14
#: of the action box instead of 1, which is full-effort random torque that crashes planar2 in
#: about 10 steps) and shorter rollouts (4 x 512 steps per update: 25 updates in 50 k steps).
#: Measured (docs/rl.md): std 0.37 (``log_std_init=-1``) or gSDE with 256-256 networks survive but
#: do not beat zero torque in 50 k steps.
PPO_KWARGS = dict(n_steps=512, batch_size=128, n_epochs=10, gamma=0.99, gae_lambda=0.95, learning_rate=3e-4,
                  policy_kwargs=dict(log_std_init=-2.0))


def reference():
    """A gentle random excitation of planar2 (5 s period, half its limits)."""
    from dynid_env.design.optimizer import random_excitation
    from dynid_env.model.robots import load_robot

    return random_excitation(load_robot("planar2"), period=5.0, fill=0.5, seed=0)[0]


def make_env(traj=None):
    return gym.make("dynid_env/TorqueArm-v0", reference=traj if traj is not None else reference(),
                    reward="tracking", action_mode="normalized", action_repeat=ACTION_REPEAT,
                    max_episode_seconds=SECONDS, dtype="float32", truth_in_info=False, lean_info=True,
                    randomize={"q0": 0.05, "phase": True, "friction": 0.2})


def computed_torque_policy(env, *, kp=900.0, kd=60.0):
    """The project's :class:`~dynid_env.experiment.controllers.ComputedTorque` with the env's
    *nominal* model (the episode's friction differs by up to 20 %), fed the reference from the
    observation (``q_ref``, ``dq_ref``, ``ddq_ref``) and held for one env step like any action."""
    from dynid_env.experiment.controllers import ComputedTorque

    u = env.unwrapped
    names = u.observation_names
    iq = [names.index(f"q{j + 1}") for j in range(u.n_dof)]
    idq = [names.index(f"dq{j + 1}") for j in range(u.n_dof)]
    iref = [[names.index(f"{p}{j + 1}") for j in range(u.n_dof)] for p in ("q_ref", "dq_ref", "ddq_ref")]
    ctrl = ComputedTorque(u.nominal_model, kp=kp, kd=kd)
    ctrl.coulomb_eps = getattr(u.backend, "coulomb_eps_per_joint", None)  # the simulated arm's smoothing
    effort, dtype = u.effort, env.action_space.dtype

    def policy(obs):
        obs = np.asarray(obs, float)
        ctrl.plan(np.zeros(1), *(obs[i][None] for i in iref), u.dt)
        tau = ctrl(0, obs[iq], obs[idq])
        return np.clip(tau / effort, -1.0, 1.0).astype(dtype)

    return policy


def evaluate(policy, env, episodes: int = 5) -> tuple[float, float]:
    """Mean return and mean episode length of ``policy(obs) -> action`` over seeded episodes."""
    s = common.evaluate(env, policy, common.EVAL_SEEDS[:episodes])
    return s["mean_return"], s["mean_length"]


def main(argv=None) -> dict:
    args, out = common.parse_args(__doc__.splitlines()[0], argv, timesteps=50_000, output="runs/rl/ppo-tracking")
    clock = common.Clock()
    traj = reference()
    env = make_env(traj)
    warnings = common.sb3_check_env(env)
    print(f"SB3 check_env passed ({len(warnings)} warnings)")

    model, venv, curve = common.train_ppo(make_env, env_kwargs={"traj": traj}, timesteps=args.timesteps,
                                          n_envs=args.n_envs, seed=args.seed, ppo_kwargs=PPO_KWARGS,
                                          threads=args.threads)
    trained = clock.elapsed()
    results = {
        "task": "tracking", "robot": "planar2", "env": {"action_repeat": ACTION_REPEAT, "dt_s": env.unwrapped.dt,
                                                        "max_episode_steps": env.unwrapped.max_episode_steps},
        "timesteps": int(model.num_timesteps), "n_envs": args.n_envs, "seed": args.seed,
        "ppo": PPO_KWARGS,
        "sb3_check_env_warnings": warnings, "training": trained, "eval_seeds": list(common.EVAL_SEEDS),
        "training_episodes": len(curve.points),
        "final_training_mean_return_last20": common.last_mean(curve.points),
        "policies": {
            "ppo_deterministic": common.evaluate(env, common.ppo_policy(model, venv)),
            "zero_torque": common.evaluate(env, common.zero_policy(env)),
            "computed_torque_nominal": common.evaluate(env, computed_torque_policy(env)),
        },
    }
    results["total"] = clock.elapsed()
    results["versions"] = common.versions()
    env.close()
    K = results["env"]["max_episode_steps"]
    for name, s in results["policies"].items():
        print(f"{name:24s}: mean return {s['mean_return']:8.1f} (std {s['std_return']:6.1f}), "
              f"mean length {s['mean_length']:6.1f} of {K} steps, "
              f"{s['terminated']} of {len(s['episodes'])} terminated")
    p = results["policies"]
    common.write_outputs(out, results, trained, curve.points,
                         title=f"PPO on TorqueArm-v0 tracking (planar2, {results['timesteps']} steps, "
                               f"seed {args.seed})",
                         baselines={"PPO deterministic (eval)": p["ppo_deterministic"]["mean_return"],
                                    "zero torque": p["zero_torque"]["mean_return"],
                                    "computed torque, nominal model":
                                        p["computed_torque_nominal"]["mean_return"]})
    return results


if __name__ == "__main__":
    main()
