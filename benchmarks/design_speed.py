"""Speed of the excitation design: the paper's planar2 F4 and a 7-joint D-optimal design, in one run.

* planar2 (paper p_b model, N=5, T=20 s, 100 Hz, M=2000): the 8 starts of one F4 run (cond s.t.
  F2 <= -75, ``seed=0``, as ``run_design_study`` and ``dynid design --starts 8`` run them): median
  wall and CPU time per start, median iterations, median cond and the worst F2;
* kuka_iiwa (57 numerical base parameters, N=5, T=10 s, 20 Hz, the URDF's position, velocity
  and effort limits, |ddq| <= 5 rad/s^2): the starts of one F2 (``dopt``) run with ``seed=0``
  (start i uses default_rng([0, i])), with torques within 0.8 of the effort limits and without
  torque limits: median wall and CPU time per start, median iterations, median and best F2.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/design_speed.py [--starts 8] [--all] [--hops 1] [--seeds 6]
        [--relax none]

``--hops n`` runs the kuka_iiwa starts with ``n`` basin hops each (``design_trajectory(hops=n)``;
default 0, as ``dynid design``).  ``--all`` adds planar2 F4 and F1 starts over seeds 0..starts-1
(start 0 each) and criterion evaluations per second on W (4000 x 9).  Wall times depend on the load of the machine (printed);
the CPU time of this process per start is printed beside them (the first start's includes the
run's setup: the problem's bases and the identifiability check).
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


def time_starts(model, criterion, options, starts, limits, **kwargs):
    """Seeds 0..starts-1, start 0 each (one ``design_trajectory`` call per seed)."""
    kwargs.setdefault("Sigma", SIGMA)
    walls, cpus, conds, f2s, its = [], [], [], [], []
    for i in range(starts):
        w0, c0 = time.perf_counter(), time.process_time()
        res = design_trajectory(model, criterion, options=options, limits=limits, starts=1, seed=i, **kwargs)
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        conds.append(res.best.criteria["cond"])
        f2s.append(res.best.criteria["dopt"])
        its.append(res.best.iterations)
    return {"wall": float(np.median(walls)), "cpu": float(np.median(cpus)), "cond": float(np.median(conds)),
            "dopt": float(np.median(f2s)), "max_dopt": float(np.max(f2s)), "min_dopt": float(np.min(f2s)),
            "iterations": float(np.median(its))}


def run_starts(model, criterion, starts, **kwargs):
    """The ``starts`` starts of one run with ``seed=0``: per start its wall time, its CPU time (this
    process, between the progress callbacks), iterations, F2 and cond; and the result."""
    cpu = [time.process_time()]

    def progress(i, n, report):
        if report.__class__.__name__ == "DesignStart":
            cpu.append(time.process_time())

    kwargs.setdefault("seed", 0)
    res = design_trajectory(model, criterion, starts=starts, progress=progress, **kwargs)
    return {"wall": np.array([s.wall_time for s in res.starts]), "cpu": np.diff(cpu),
            "iterations": np.array([s.iterations for s in res.starts]), "dopt": res.values("dopt"),
            "cond": np.array([s.criteria["cond"] for s in res.starts]),
            "feasible": all(s.feasible for s in res.starts)}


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
    ap.add_argument("--starts", type=int, default=8, help="seeded starts timed per setting [8]")
    ap.add_argument("--all", action="store_true", help="also F1 starts and criterion evaluation rates")
    ap.add_argument("--hops", type=int, default=0, help="basin hops per kuka_iiwa start [0]")
    ap.add_argument("--seeds", type=int, default=0, metavar="K",
                    help="also the kuka_iiwa starts of seeds 1..K-1 (torques <= 0.8 effort): per-seed medians, "
                         "the median of all and how many starts reach -538.1 (the best of 8 before issue 17 "
                         "section 5) [0: seed 0 only]")
    ap.add_argument("--relax", choices=("auto", "none"), default="auto",
                    help="design_trajectory(relax=...) for the kuka_iiwa starts [auto]")
    args = ap.parse_args(argv)
    model = Planar2PaperModel()
    limits = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)
    print(f"{args.starts} starts each, OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS')}, "
          f"load average {os.getloadavg()[0]:.1f} (1 min) on {os.cpu_count()} cores")
    r = run_starts(model, "cond_dopt", args.starts, options={"omega2": -75.0}, limits=limits, Sigma=SIGMA)
    print(f"{'planar2 F4 cond s.t. F2<=-75':34s} median wall {np.median(r['wall']):.2f} s  cpu "
          f"{np.median(r['cpu']):.2f} s  iterations {np.median(r['iterations']):.0f}  median cond "
          f"{np.median(r['cond']):.4f}  median F2 {np.median(r['dopt']):.4f}  worst F2 {r['dopt'].max():.4f}  "
          f"all feasible {r['feasible']}")
    if args.all:
        for label, crit, opts in (("planar2 F4, seeds 0..n-1 start 0", "cond_dopt", {"omega2": -75.0}),
                                  ("planar2 F1, seeds 0..n-1 start 0", "cond", None)):
            t = time_starts(model, crit, opts, args.starts, limits)
            print(f"{label:34s} median wall {t['wall']:.2f} s  cpu {t['cpu']:.2f} s  iterations "
                  f"{t['iterations']:.0f}  median cond {t['cond']:.4f}  median F2 {t['dopt']:.4f}  "
                  f"worst F2 {t['max_dopt']:.4f}")
    relax = None if args.relax == "none" else "auto"
    from dynid_env.model.base_parameters import compute_base_parameters
    from dynid_env.model.robots import load_robot

    robot = load_robot("kuka_iiwa")
    base = compute_base_parameters(robot, seed=0)
    lim = robot.limits.replaced(acceleration=5.0)
    for label, lims in (("kuka_iiwa F2, torque <= 0.8 effort", lim), ("kuka_iiwa F2, no torque limit",
                                                                       lim.replaced(effort=np.inf))):
        # the starts of one run (start i uses default_rng([0, i])), as `dynid design --starts 8` runs them
        r = run_starts(base, "dopt", args.starts, limits=lims, n_harmonics=5, period=10.0, rate=20.0,
                       hops=args.hops, relax=relax)
        label += f", {args.hops} hop{'s' if args.hops != 1 else ''}" if args.hops else ""
        print(f"{label:34s} median wall {np.median(r['wall']):.2f} s  cpu {np.median(r['cpu']):.2f} s "
              f"(mean {r['cpu'].mean():.2f}, max {r['cpu'].max():.2f})  iterations {np.median(r['iterations']):.0f}  median F2 "
              f"{np.median(r['dopt']):.2f}  best F2 {r['dopt'].min():.2f}  all feasible {r['feasible']}")
        print(f"{'':34s} F2 per start {np.round(r['dopt'], 2).tolist()}")
    if args.seeds > 1:
        pooled, medians = [], []
        for seed in range(args.seeds):
            r = run_starts(base, "dopt", args.starts, limits=lim, n_harmonics=5, period=10.0, rate=20.0,
                           hops=args.hops, relax=relax, seed=seed)
            pooled += list(r["dopt"])
            medians.append(float(np.median(r["dopt"])))
            print(f"{'kuka_iiwa F2, seed ' + str(seed):34s} median F2 {medians[-1]:.2f}  cpu {np.median(r['cpu']):.2f} s "
                  f"(max {r['cpu'].max():.2f})  F2 per start {np.round(r['dopt'], 2).tolist()}", flush=True)
        pooled = np.array(pooled)
        print(f"{'kuka_iiwa F2, all seeds':34s} median F2 {np.median(pooled):.2f} of {pooled.size} starts; "
              f"{int(np.sum(pooled <= -538.1))} at or below -538.1; seeds with a median at or below it: "
              f"{sum(m <= -538.1 for m in medians)} of {len(medians)}")
    if args.all:
        print("criterion evaluations per second on W (4000 x 9):")
        for name, rate in evaluations_per_second(model, limits).items():
            print(f"  {name:16s} {rate:10.0f} /s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
