"""Estimation accuracy: the 500-trial Monte Carlo (WLS vs the Cramér-Rao bound, OLS vs WLS), PyBullet targets, EKF time.

Run:  OMP_NUM_THREADS=1 python benchmarks/estimation_accuracy.py [--trials 500] [--no-pybullet]

1. Monte Carlo on data from the model itself: the planar2 paper model (9 base
   parameters), an F4 trajectory (designed here, cond s.t. F2 <= -75), the
   paper's per-joint noise Σ = (5.0832, 0.0499) N²m², 2000 samples (one
   period, 100 Hz).  Each trial draws new noise and fits WLS and OLS through
   the estimator plugins.  Printed: per parameter, WLS empirical std / CRB
   sqrt(diag((WᵀΣ⁻¹W)⁻¹)) (target: within 10 %), OLS std / WLS std.
2. PyBullet planar2, the paper's noise as sensor noise, the F4 trajectory, 16
   periods (first dropped, 15 averaged): WLS z-scores (target |z| < 3), raw
   validation RMS on another trajectory vs the sensor noise (target: within
   10 %), EKF z-scores and run time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-pybullet", action="store_true")
    args = ap.parse_args(argv)

    from dynid_env import paper_setup
    from dynid_env.design.optimizer import design_trajectory
    from dynid_env.identification.identify import identify, resolve_model
    from dynid_env.plugins import PluginHost
    from dynid_env.plugins.estimator import IdentificationData
    from dynid_env.trajectory.fourier import time_grid

    sigma2 = np.array(paper_setup.SIGMA2)
    pm = resolve_model(paper_setup.ROBOT, "paper")  # with planar2's limits; theta is the truth
    truth = pm.theta
    t0 = time.perf_counter()
    f4 = design_trajectory(pm, "F4", options={"omega2": paper_setup.F4_DOPT_BOUND}, Sigma=sigma2, starts=1,
                           seed=args.seed).trajectory
    print(f"F4 design: {time.perf_counter() - t0:.1f} s")
    t = time_grid(paper_setup.PERIOD, paper_setup.RATE)
    q, dq, ddq = f4.sample(t)
    W = pm.observation_matrix(q, dq, ddq)
    tau0 = W @ truth
    Sigma = np.tile(sigma2, t.size)
    host = PluginHost()
    wls_cls, ols_cls = host.estimators.get("wls"), host.estimators.get("ols")
    rng = np.random.default_rng(args.seed)
    est_w, est_o = np.empty((args.trials, 9)), np.empty((args.trials, 9))
    t0 = time.perf_counter()
    for k in range(args.trials):
        tau = tau0 + rng.normal(size=tau0.shape) * np.sqrt(Sigma)
        d = IdentificationData(W=W, tau=tau, Sigma=Sigma, n_dof=2, param_names=tuple(pm.param_names))
        est_w[k] = wls_cls().fit(d).theta_
        est_o[k] = ols_cls().fit(d).theta_
    dt = time.perf_counter() - t0
    crb = np.sqrt(np.diag(np.linalg.inv(W.T @ (W / Sigma[:, None]))))
    sw, so = est_w.std(axis=0, ddof=1), est_o.std(axis=0, ddof=1)
    print(f"\nMonte Carlo: {args.trials} trials, {2 * dt / args.trials * 1e3:.2f} ms per fit")
    print(f"{'param':>6} {'truth':>9} {'CRB':>9} {'WLS std':>9} {'WLS/CRB':>8} {'WLS bias/CRB':>12} {'OLS/WLS':>8}")
    for i, nm in enumerate(pm.param_names):
        bias = (est_w[:, i].mean() - truth[i]) / crb[i]
        print(f"{nm:>6} {truth[i]:9.4g} {crb[i]:9.3g} {sw[i]:9.3g} {sw[i] / crb[i]:8.3f} {bias:12.3f} {so[i] / sw[i]:8.2f}")
    worst = np.max(np.abs(sw / crb - 1))
    print(f"worst |WLS std / CRB - 1| = {worst:.3f} (target < 0.10; sampling error of a {args.trials}-trial std: "
          f"{1 / np.sqrt(2 * (args.trials - 1)):.3f})")
    print(f"OLS / WLS std: min {np.min(so / sw):.2f}, max {np.max(so / sw):.2f}")

    if args.no_pybullet:
        return 0
    from dynid_env.validation.torque_validation import validate_model
    from dynid_env.paper.identification_study import random_trajectory, simulate_recording
    from dynid_env.processing.pipeline import ProcessingSettings

    settings = ProcessingSettings.paper(paper_setup.PERIOD, skip_periods=1)
    t0 = time.perf_counter()
    rec = simulate_recording(f4, periods=16, noise_std=np.sqrt(sigma2), seed=args.seed + 1, source="pybullet")
    print(f"\nPyBullet: 16 periods simulated in {time.perf_counter() - t0:.1f} s")
    res = identify(rec, pm, settings, "wls", sigma2=sigma2)
    print("WLS z-scores:", np.array2string(res.z_scores(), precision=2), f"max |z| = {np.max(np.abs(res.z_scores())):.2f}")
    print("WLS rel. std (%):", np.array2string(res.rel_std, precision=2))
    other = simulate_recording(random_trajectory(pm.limits, seed=11), periods=2, noise_std=np.sqrt(sigma2),
                               seed=args.seed + 2, source="pybullet")
    v = validate_model(pm, res.theta, other)
    print(f"validation RMS (raw) {np.array2string(v.rms, precision=4)} vs sensor noise "
          f"{np.array2string(np.sqrt(sigma2), precision=4)}: ratio {np.array2string(v.rms / np.sqrt(sigma2), precision=3)}")
    for opts in ({}, {"torque": "input"}):
        t0 = time.perf_counter()
        try:
            e = identify(rec, pm, settings, "ekf", sigma2=sigma2, estimator_options=opts)
            z = e.z_scores()
            print(f"EKF {opts or '(torque as measurement)'}: {res.n_samples} samples in "
                  f"{e.extras['run_time']:.2f} s ({e.extras['run_time'] / res.n_samples * 1e3:.2f} ms/sample); "
                  f"z = {np.array2string(z, precision=2)}; rel. std (%) {np.array2string(e.rel_std, precision=1)}")
        except Exception as exc:  # noqa: BLE001 - a benchmark reports, it does not stop
            print(f"EKF {opts}: failed after {time.perf_counter() - t0:.1f} s: {type(exc).__name__}: {exc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
