"""Adaptive computed-torque control with online recursive least squares (docs/rl.md).

The simulated planar2 arm with the paper's torque-sensor noise tracks a random excitation.  The
controller is computed torque on the *estimated* base parameters,

    tau = Y(q, dq, ddq_ref + Kp e + Kd de) beta_hat,

and every env transition is an identification sample (``TransitionRows``) for the RLS estimator's
``partial_fit``; ``beta_hat`` starts 30 % off and follows the estimate after the first second.
``--estimator ekf`` (``main(estimator="ekf")``) runs the same controller on the extended Kalman
filter instead: the transitions are buffered into chunks of ``CHUNK_SECONDS`` and each chunk is one
``ExtendedKalmanFilter.partial_fit`` (state ``(q, dq, ddq, theta)``, torque as a measurement);
``beta_hat`` follows its ``theta_`` after the first second.  "Excited" is still judged by the RLS
covariance, which then runs alongside on the same rows as a gauge of what the data excite (the
EKF's own covariance is conservative, see its docstring).
tests/envs/test_adaptive_control.py runs ``main()`` and checks what it prints.
"""

from __future__ import annotations

import argparse

import numpy as np

from dynid_env.design.optimizer import random_excitation
from dynid_env.envs.adaptive import TransitionRows
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.estimators.extended_kalman_filter import ExtendedKalmanFilter
from dynid_env.estimators.recursive_least_squares import RecursiveLeastSquares
from dynid_env.plugins.estimator import IdentificationData
from dynid_env.model.robots import load_robot
from dynid_env.paper_setup import SIGMA2

SECONDS = 20.0
KP, KD = 400.0, 40.0          # s^-2, s^-1: the error dynamics of computed torque
ADAPT_AFTER = 1.0             # s of data before the controller uses the estimate
EXCITED_REL_STD = 2.5         # %: "excited" = relative std below this (two of them: 5 %)
TRAJECTORY_SEED = 5
CHUNK_SECONDS = 0.25          # s of transitions per EKF partial_fit


def _chunk(rows, buf) -> IdentificationData:
    """The buffered transitions ``[(t, q, dq, ddq, tau, W)]`` as one time-series IdentificationData."""
    t, q, dq, ddq, tau, W = (np.array(x) for x in zip(*buf))
    n = rows.n_dof
    return IdentificationData(W=W.reshape(-1, W.shape[-1]), tau=tau.ravel(), Sigma=np.tile(rows.Sigma, len(t)),
                              param_names=rows.param_names, n_dof=n, model=rows.model, t=t, q=q, dq=dq, ddq=ddq,
                              tau_samples=tau)


def main(seconds: float = SECONDS, seed: int = 0, estimator: str = "rls",
         chunk_seconds: float = CHUNK_SECONDS) -> dict:
    if estimator not in ("rls", "ekf"):
        raise ValueError(f"estimator must be 'rls' or 'ekf', got {estimator!r}")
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
    ekf = ExtendedKalmanFilter(theta0=beta_hat, keep_history=False) if estimator == "ekf" else None
    chunk_steps = max(3, int(round(chunk_seconds / env.dt)))
    buf = []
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
        sample = rows(obs, next_obs)
        rls.partial_fit(sample)
        steps += 1
        ret += reward
        if ekf is not None:
            buf.append(((steps - 1) * env.dt, *rows.states(obs, next_obs), sample.W))
            if len(buf) == chunk_steps or ((terminated or truncated) and len(buf) >= 3):
                ekf.partial_fit(_chunk(rows, buf))
                buf = []
        est = rls if ekf is None else ekf
        if steps * env.dt >= ADAPT_AFTER and hasattr(est, "theta_"):
            beta_hat = est.theta_
        errors.append(np.abs(next_obs[:n] - next_obs[3 * n:4 * n]).max())
        obs = next_obs
    env.close()
    est = rls if ekf is None else ekf
    with np.errstate(divide="ignore", invalid="ignore"):  # MY1 and MY2 are 0 on planar2
        rel_err = 100.0 * np.abs(est.theta_ - beta_true) / np.abs(beta_true)
    excited = rls.rel_std_ < EXCITED_REL_STD
    out = {"seconds": steps * env.dt, "names": list(base.param_names), "rel_err": rel_err, "rel_std": est.rel_std_,
           "excited": excited, "max_err_last_s": float(np.max(errors[-int(1.0 / env.dt):])),
           "max_err_first_s": float(np.max(errors[:int(1.0 / env.dt)])), "terminated": terminated, "return": ret,
           "estimator": estimator, "theta": est.theta_}
    how = "online RLS" if ekf is None else f"an EKF ({chunk_steps * env.dt:.2f} s chunks; excited by the RLS std)"
    print(f"simulated {out['seconds']:.1f} s of adaptive computed torque on planar2 (paper noise), {how}")
    print(f"max tracking error: first second {1e3 * out['max_err_first_s']:.2f} mrad, "
          f"last second {1e3 * out['max_err_last_s']:.2f} mrad")
    print("base parameter   true        estimate    error %   rel std %  excited")
    for name, t, e, r, s, x in zip(base.param_names, beta_true, est.theta_, rel_err, est.rel_std_, excited):
        print(f"  {name:<12} {t:11.5f} {e:11.5f} {r:8.3f} {s:10.3f}   {'yes' if x else 'no'}")
    print(f"largest error on the {int(excited.sum())} excited parameters: {rel_err[excited].max():.2f} %")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estimator", choices=("rls", "ekf"), default="rls")
    parser.add_argument("--seconds", type=float, default=SECONDS)
    parser.add_argument("--chunk-seconds", type=float, default=CHUNK_SECONDS)
    args = parser.parse_args()
    main(args.seconds, estimator=args.estimator, chunk_seconds=args.chunk_seconds)
