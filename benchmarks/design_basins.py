"""Which basin a kuka_iiwa D-optimal start ends in, per shortlisted candidate, for a ridge of the relaxation.

For starts ``(seed, i)`` of the benchmark's setting (``design_speed.py``: N = 5, T = 10 s, 20 Hz,
|ddq| <= 5 rad/s^2, torques <= 0.8 effort) each of the 4 shortlisted candidates of a relaxed start
(64 screened with ``RidgeDOptimality(ridge)``) is taken through 20 shortlist steps, the whole ridge
stage (search grid, eps 0.01) and F2's last stage (full grid, eps 0.003), as ``design_trajectory``
would take a finalist.  Printed: the share of candidates whose final F2 reaches ``--target`` (the
best basin), the Spearman rank correlation of the final F2 with the relaxed value after 20, 40, 60,
100 and 150 SLSQP steps and at the end of the ridge stage, and how often picking the best of the 4
by each of those values lands in the best basin.  docs/design.md ("Reliability") quotes it.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/design_basins.py --ridge 3 --seeds 0-5 [--jsonl out.jsonl]

About 20 s per start (4 candidates) on one core.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

CHECKPOINTS = (20, 40, 60, 100, 150)


def candidates_of(problem, ridge, seed, i, keep=4):
    from dynid_env.criteria.d_optimality import RidgeDOptimality
    from dynid_env.design.relaxation import RELAXED_SCREEN
    from dynid_env.design.starts import screened_starts

    relaxed = RidgeDOptimality(ridge=ridge)
    rng = np.random.default_rng([seed, i])
    return relaxed, screened_starts(problem, relaxed, rng, (0.7, 1.0), RELAXED_SCREEN, 0.01, 4, keep=keep)


def follow(problem, relaxed, z, dopt):
    """One candidate through the shortlist steps, the ridge stage and F2's last stage."""
    from dynid_env.design import optimizer as O
    from dynid_env.design.starts import grid_view

    grid = grid_view(problem, 4)
    rec = {}

    def tick(stage, eps, it, value_fn, phase="search"):
        if it in CHECKPOINTS:
            rec[it] = float(value_fn())

    t0 = time.process_time()
    r = O._optimize(problem, relaxed, z, sign_eps=(0.01, 0.01), maxiter=20, ftol=1e-8, search_stride=4,
                    max_rounds=1, final_full_grid=False, torque=False)
    z = r["v"][:problem.n_z]
    rec[20] = relaxed.evaluate(grid.observation_matrix(z, sign_eps=0.01))
    r = O._optimize(problem, relaxed, z, sign_eps=(0.01, 0.01), maxiter=300, ftol=1e-10, search_stride=4,
                    final_full_grid=False, tick=tick, nit0=20)
    z = r["v"][:problem.n_z]
    end = relaxed.evaluate(grid.observation_matrix(z, sign_eps=0.01))
    r = O._optimize(problem, dopt, z, sign_eps=(0.003,), maxiter=300, ftol=1e-10, search_stride=4)
    final = dopt.evaluate(problem.observation_matrix(r["v"][:problem.n_z]))
    return {"at": rec, "ridge_end": end, "f2": final, "cpu": time.process_time() - t0}


def summarise(rows, target):
    from scipy.stats import spearmanr

    f2 = np.array([r["f2"] for r in rows])
    print(f"{len(rows)} candidates: {np.mean(f2 <= target):.0%} end at F2 <= {target}; median F2 {np.median(f2):.2f}; "
          f"median CPU per candidate {np.median([r['cpu'] for r in rows]):.2f} s")
    keys = [str(k) for k in CHECKPOINTS] + ["end"]

    def value(r, key):
        return r["ridge_end"] if key == "end" else r["at"].get(int(key), r["ridge_end"])

    by = {}
    for r in rows:
        by.setdefault((r["seed"], r["start"]), []).append(r)
    for key in keys:
        rho = spearmanr([value(r, key) for r in rows], f2)[0]
        hits = sum(min(g, key=lambda r: value(r, key))["f2"] <= target for g in by.values())
        print(f"  relaxed value after {key:>3s} steps: Spearman {rho:.2f} with the final F2; best of 4 by it "
              f"in the best basin in {hits} of {len(by)} starts")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ridge", type=float, default=3.0, help="the relaxation's ridge [3]")
    ap.add_argument("--seeds", default="0-5", help="seeds a-b (starts 0 and 1 of each) [0-5]")
    ap.add_argument("--target", type=float, default=-538.1, help="F2 of the best basin [-538.1]")
    ap.add_argument("--jsonl", help="also write one JSON line per candidate")
    args = ap.parse_args(argv)
    from dynid_env.design.optimizer import build_problem
    from dynid_env.design.results import resolve_criterion
    from dynid_env.model.base_parameters import compute_base_parameters
    from dynid_env.model.robots import load_robot

    lo, _, hi = args.seeds.partition("-")
    seeds = range(int(lo), int(hi or lo) + 1)
    robot = load_robot("kuka_iiwa")
    base = compute_base_parameters(robot, seed=0)
    problem = build_problem(base, robot.limits.replaced(acceleration=5.0), n_harmonics=5, period=10.0, rate=20.0)
    dopt = resolve_criterion("dopt", None)
    rows = []
    out = open(args.jsonl, "w") if args.jsonl else None
    for seed in seeds:
        for i in (0, 1):
            relaxed, cands = candidates_of(problem, args.ridge, seed, i)
            for k, z in enumerate(cands):
                row = {"ridge": args.ridge, "seed": seed, "start": i, "candidate": k, **follow(problem, relaxed, z, dopt)}
                rows.append(row)
                print(f"seed {seed} start {i} candidate {k}: relaxed end {row['ridge_end']:.2f}, F2 {row['f2']:.2f}",
                      flush=True)
                if out:
                    out.write(json.dumps(row) + "\n")
                    out.flush()
    summarise(rows, args.target)
    return 0


if __name__ == "__main__":
    sys.exit(main())
