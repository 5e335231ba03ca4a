"""Speed of the excitation design on the paper's setup (planar2 p_b model, N=5, T=20 s, 100 Hz, M=2000).

Prints the median wall time (and CPU time) of one F4 start (cond s.t. F2 <= -75) and one F1
start (cond), the optimum reached, and criterion evaluations per second on W of shape (4000, 9).

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/design_speed.py [--starts 8] [--kuka]

``--kuka`` also times one F2 design for the 7-joint KUKA iiwa (numerical base parameters).
Wall times depend on the load of the machine; the CPU time of this process is printed beside them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from dynid_env.design.optimizer import design_trajectory  # noqa: E402
from dynid_env.model.planar2_paper import Planar2PaperModel  # noqa: E402
from dynid_env.trajectory.fourier import TrajectoryLimits  # noqa: E402

SIGMA = [5.0832, 0.0499]


def time_starts(model, criterion, options, starts, limits):
    walls, cpus, conds, f2s, its = [], [], [], [], []
    for i in range(starts):
        w0, c0 = time.perf_counter(), time.process_time()
        res = design_trajectory(model, criterion, options=options, limits=limits, Sigma=SIGMA, starts=1, seed=i)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        conds.append(res.best.criteria["cond"])
        f2s.append(res.best.criteria["dopt"])
        its.append(res.best.iterations)
    return {"wall": float(np.median(walls)), "cpu": float(np.median(cpus)), "cond": float(np.median(conds)),
            "dopt": float(np.median(f2s)), "max_dopt": float(np.max(f2s)), "iterations": float(np.median(its))}


def evaluations_per_second(model, limits, seconds=1.0):
    from dynid_env.criteria import BUILTIN_CRITERIA
    from dynid_env.design.problem import DesignProblem

    prob = DesignProblem(model, limits, Sigma=SIGMA)
    z = np.random.default_rng(0).normal(size=prob.n_z) * 0.3
    W = prob.observation_matrix(z)
    out = {}
    for cls in BUILTIN_CRITERIA:
        crit = cls()
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            crit.evaluate(W, Sigma=prob.Sigma)
            n += 1
        out[cls.name] = n / (time.perf_counter() - t0)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        prob.linearize(z, sign_eps=1e-3)
        n += 1
    out["W(z) + dW/dz"] = n / (time.perf_counter() - t0)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--starts", type=int, default=8, help="starts timed per criterion [8]")
    ap.add_argument("--kuka", action="store_true", help="also time one F2 design for kuka_iiwa")
    args = ap.parse_args(argv)
    model = Planar2PaperModel()
    limits = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)
    print(f"paper setup, {args.starts} seeded starts each, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}, "
          f"load average {os.getloadavg()[0]:.1f}")
    for label, crit, opts in (("F4 cond s.t. F2<=-75", "cond_dopt", {"omega2": -75.0}), ("F1 cond", "cond", None)):
        r = time_starts(model, crit, opts, args.starts, limits)
        print(f"{label:22s} median wall {r['wall']:.2f} s  cpu {r['cpu']:.2f} s  iterations {r['iterations']:.0f}  "
              f"median cond {r['cond']:.4f}  median F2 {r['dopt']:.4f}  worst F2 {r['max_dopt']:.4f}")
    print("criterion evaluations per second on W (4000 x 9):")
    for name, rate in evaluations_per_second(model, limits).items():
        print(f"  {name:16s} {rate:10.0f} /s")
    if args.kuka:
        from dynid_env.model.base_parameters import compute_base_parameters
        from dynid_env.model.robots import load_robot

        robot = load_robot("kuka_iiwa")
        base = compute_base_parameters(robot, seed=0)
        lim = TrajectoryLimits(robot.limits.lower, robot.limits.upper, robot.limits.velocity, np.full(7, 5.0))
        w0 = time.perf_counter()
        res = design_trajectory(base, "dopt", limits=lim, n_harmonics=5, period=10.0, rate=20.0, starts=1, seed=0)
        s = res.best
        print(f"kuka_iiwa F2 design ({base.n_params} base parameters, N=5, T=10 s, 20 Hz, |ddq|<=5): "
              f"{time.perf_counter() - w0:.1f} s, F2 {s.criteria['dopt']:.2f}, cond {s.criteria['cond']:.1f}, "
              f"grid violation {s.grid['max_violation']:.1e}, feasible {s.feasible}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
