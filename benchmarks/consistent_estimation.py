"""Physically consistent estimation ('sdp') against WLS on simulated arms (issue 13); prints the figures.

    OMP_NUM_THREADS=2 python benchmarks/consistent_estimation.py

For planar2 and kuka_iiwa simulated in PyBullet with torque-sensor noise:

* held-out torque RMS of the consistent estimate relative to unconstrained WLS (target <= 1.02),
  and whether every link is consistent (for WLS: whether any consistent arm reproduces its
  base parameters, dynid_env.model.consistency.check_result);
* a poor data set (the first joint barely moving): WLS vs sdp consistency and the directions the
  prior decided;
* the exported URDF reloaded (project reader and PyBullet) against the model's torques;
* the solve time for 7 joints.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from dynid_env.backends.bullet.reference import pybullet_inverse_dynamics, rigid_body_theta
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.runner import run_experiment
from dynid_env.identification.identify import identify, resolve_model
from dynid_env.model.base_parameters import random_states
from dynid_env.model.consistency import check_result, consistency_report
from dynid_env.model.robots import load_robot
from dynid_env.model.urdf_export import write_urdf
from dynid_env.paper.identification_study import random_trajectory
from dynid_env.processing.pipeline import ProcessingSettings
from dynid_env.trajectory.fourier import FourierTrajectory
from dynid_env.validation.torque_validation import validate_model

CASES = {
    # robot: (noise std per joint N m, period s, periods, acceleration limit for the random trajectory)
    "planar2": (np.sqrt([5.0832, 0.0499]), 20.0, 3, None),
    "kuka_iiwa": (np.full(7, 0.5), 10.0, 2, 4.0),
}
SETTINGS = ProcessingSettings(average=False, cutoff_hz=None, derivative="reference")


def record(robot: str, trajectory, periods: int, noise, seed: int):
    backend = PyBulletBackend(model=load_robot(robot), torque_noise_std=noise)
    try:
        return run_experiment(backend, trajectory, periods=periods, seed=seed)
    finally:
        backend.close()


def trajectory_for(robot: str, seed: int, period: float, acc, slow_joint=None, slow=0.005):
    limits = load_robot(robot, limits={"acceleration": acc} if acc else None).limits
    tr = random_trajectory(limits, seed=seed, period=period)
    if slow_joint is not None:
        a, b = tr.a.copy(), tr.b.copy()
        a[slow_joint] *= slow
        b[slow_joint] *= slow
        tr = FourierTrajectory(a, b, tr.q0, tr.period)
    return tr


def rms(model, theta, rec):
    return validate_model(model, theta, rec, SETTINGS).rms


def main() -> None:
    for robot, (noise, period, periods, acc) in CASES.items():
        model = resolve_model(robot, "base")
        rec = record(robot, trajectory_for(robot, 1, period, acc), periods, noise, seed=0)
        held = record(robot, trajectory_for(robot, 7, period, acc), 1, noise, seed=1)
        s2 = noise ** 2
        wls = identify(rec, model, SETTINGS, "wls", sigma2=s2)
        t0 = time.perf_counter()
        sdp = identify(rec, model, SETTINGS, "sdp", sigma2=s2)
        t_sdp = time.perf_counter() - t0
        r_w, r_s = rms(model, wls.theta, held), rms(model, sdp.theta, held)
        c_w, c_s = check_result(wls, model), check_result(sdp, model)
        print(f"== {robot} ({model.n_params} base parameters, {load_robot(robot).n_params} standard), "
              f"PyBullet, noise std {np.round(noise, 3).tolist()} N m, {rec.t.size} samples")
        print(f"  held-out RMS per joint: wls {np.round(r_w, 4).tolist()}  sdp {np.round(r_s, 4).tolist()}")
        print(f"  RMS ratio sdp/wls (root-mean-square over joints): "
              f"{np.sqrt(np.mean(r_s ** 2)) / np.sqrt(np.mean(r_w ** 2)):.4f}  (target <= 1.02)")
        print(f"  every link consistent: sdp {c_s.report.consistent} (reproduced: {c_s.realisable}); "
              f"wls realisable by a consistent arm: {c_w.realisable} (closest differs by {c_w.max_mismatch_std:.3g} std)")
        print(f"  identify(..., 'sdp') wall time {t_sdp:.2f} s; solver status: {sdp.extras.get('status')}")

        # a poor data set: the first joint barely moves (0.5 % of its amplitude)
        slow = 0
        poor = record(robot, trajectory_for(robot, 3, period, acc, slow_joint=slow), periods, noise, seed=2)
        w_p = identify(poor, model, SETTINGS, "wls", sigma2=s2)
        from dynid_env.processing.pipeline import process_recording
        from dynid_env.identification.identify import build_data
        from dynid_env.estimators.physically_consistent import PhysicallyConsistentWLS

        data = build_data(model, process_recording(poor, SETTINGS), np.tile(s2, poor.t.size))
        est = PhysicallyConsistentWLS().fit(data)
        c_wp = check_result(w_p, model)
        rep = consistency_report(est.standard_theta_, model)
        print(f"  poor data (joint {slow + 1} at 0.5 % amplitude): wls realisable {c_wp.realisable} "
              f"(closest consistent arm {c_wp.max_mismatch_std:.3g} std away, at {c_wp.worst_parameter}); "
              f"sdp every link consistent {rep.consistent}")
        print(f"    sdp: parameters decided by the prior (data fraction < 0.5): {est.prior_determined_}")
        for d in est.prior_directions_[:4]:
            print(f"    prior direction: {d}")
        if len(est.prior_directions_) > 4:
            print(f"    ... {len(est.prior_directions_) - 4} more; plus {est.n_structural_null_} structural (base map)")

        # export and reload
        rob = load_robot(robot)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{robot}_identified.urdf"
            write_urdf(rob, c_s.standard_theta, path)
            back = load_robot(path)
            q, dq, ddq = random_states(rob, 200, np.random.default_rng(0))
            ref = rob.regressor(q, dq, ddq) @ c_s.standard_theta
            err = np.abs(back.inverse_dynamics(q, dq, ddq) - ref).max() / np.abs(ref).max()
            ref_rb = rob.regressor(q, dq, ddq) @ rigid_body_theta(back)
            pb = pybullet_inverse_dynamics(back, q, dq, ddq)
            err_pb = np.abs(pb - ref_rb).max() / np.abs(ref_rb).max()
        print(f"  exported URDF reloaded: project reader vs model torques {err:.1e} relative, PyBullet "
              f"{err_pb:.1e} relative (target 1e-6)")

    # 7-joint solve time on the standard parameters (84) with the constraints active
    model = resolve_model("kuka_iiwa", "standard")
    rec = record("kuka_iiwa", trajectory_for("kuka_iiwa", 1, 10.0, 4.0), 1, np.full(7, 0.5), seed=0)
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        r = identify(rec, model, SETTINGS, "sdp", sigma2=np.full(7, 0.25))
        times.append(time.perf_counter() - t0)
    print(f"== kuka_iiwa standard parameters ({model.n_params}): sdp identify {min(times):.2f} s "
          f"(best of 3; solver {r.extras.get('run_time', float('nan')):.2f} s, status {r.extras.get('status')}); target <= 5 s")


if __name__ == "__main__":
    main()
