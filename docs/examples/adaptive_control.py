"""Adaptive computed-torque control with online recursive least squares (docs/rl.md).

The simulated planar2 arm with the paper's torque-sensor noise tracks a random excitation.  The
controller is computed torque on the *estimated* base parameters,

    tau = Y(q, dq, ddq_ref + Kp e + Kd de) beta_hat,

and every env transition is an identification sample (``TransitionRows``) for the RLS estimator's
``partial_fit``; ``beta_hat`` starts 30 % off and follows the estimate after the first second.
tests/envs/test_adaptive_control.py runs ``main()`` and checks what it prints.
"""

from __future__ import annotations

import numpy as np

from dynid_env.design.optimizer import random_excitation
from dynid_env.envs.adaptive import TransitionRows
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.estimators.recursive_least_squares import RecursiveLeastSquares
from dynid_env.model.robots import load_robot
from dynid_env.paper_setup import SIGMA2

SECONDS = 20.0
KP, KD = 400.0, 40.0          # s^-2, s^-1: the error dynamics of computed torque
ADAPT_AFTER = 1.0             # s of data before the controller uses the estimate
EXCITED_REL_STD = 2.5         # %: "excited" = relative std below this (two of them: 5 %)
TRAJECTORY_SEED = 5


def main(seconds: float = SECONDS, seed: int = 0) -> dict:
    robot = load_robot("planar2")
    # a brisk random excitation: 5 s period, within 8 rad/s (termination at 10.4) and 30 rad/s^2
    trajectory, _ = random_excitation(robot, limits=robot.limits.replaced(velocity=8.0, acceleration=30.0),
                                      period=5.0, fill=0.9, seed=TRAJECTORY_SEED)
    env = TorqueArmEnv(robot="planar2", reference=trajectory, reward="tracking", max_episode_seconds=seconds,
                       truth_in_info=False, backend_options={"torque_noise_std": np.sqrt(SIGMA2).tolist()})
    rows = TransitionRows(env, sigma2=SIGMA2)
    base = rows.model
    beta_true = rows.true_params()
    beta_hat = 0.7 * beta_true                 # a 30 % wrong prior model
    rls = RecursiveLeastSquares(theta0=beta_hat, p0=1e4)
    n = env.n_dof
    eps = 0.01                                 # rad/s: smooth Coulomb sign in the feedforward only
    obs, _ = env.reset(seed=seed)
    errors, steps, ret = [], 0, 0.0
    terminated = truncated = False
    while not (terminated or truncated):
        q, dq = obs[:n], obs[n:2 * n]
        q_ref, dq_ref, ddq_ref = obs[3 * n:4 * n], obs[4 * n:5 * n], obs[5 * n:6 * n]
        ddq_cmd = ddq_ref + KP * (q_ref - q) + KD * (dq_ref - dq)
        tau = base.regressor(q[None], dq[None], ddq_cmd[None], sign_eps=eps)[0] @ beta_hat
        next_obs, reward, terminated, truncated, _ = env.step(np.clip(tau, -env.effort, env.effort))
        rls.partial_fit(rows(obs, next_obs))
        steps += 1
        ret += reward
        if steps * env.dt >= ADAPT_AFTER:
            beta_hat = rls.theta_
        errors.append(np.abs(next_obs[:n] - next_obs[3 * n:4 * n]).max())
        obs = next_obs
    env.close()
    with np.errstate(divide="ignore", invalid="ignore"):  # MY1 and MY2 are 0 on planar2
        rel_err = 100.0 * np.abs(rls.theta_ - beta_true) / np.abs(beta_true)
    excited = rls.rel_std_ < EXCITED_REL_STD
    out = {"seconds": steps * env.dt, "names": list(base.param_names), "rel_err": rel_err, "rel_std": rls.rel_std_,
           "excited": excited, "max_err_last_s": float(np.max(errors[-int(1.0 / env.dt):])),
           "max_err_first_s": float(np.max(errors[:int(1.0 / env.dt)])), "terminated": terminated, "return": ret}
    print(f"simulated {out['seconds']:.1f} s of adaptive computed torque on planar2 (paper noise)")
    print(f"max tracking error: first second {1e3 * out['max_err_first_s']:.2f} mrad, "
          f"last second {1e3 * out['max_err_last_s']:.2f} mrad")
    print("base parameter   true        estimate    error %   rel std %  excited")
    for name, t, e, r, s, x in zip(base.param_names, beta_true, rls.theta_, rel_err, rls.rel_std_, excited):
        print(f"  {name:<12} {t:11.5f} {e:11.5f} {r:8.3f} {s:10.3f}   {'yes' if x else 'no'}")
    print(f"largest error on the {int(excited.sum())} excited parameters: {rel_err[excited].max():.2f} %")
    return out


if __name__ == "__main__":
    main()
