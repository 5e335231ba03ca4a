"""Suite throughput (issue 6 §5, issue 15 §5).  Prints figures; not a test.

4 criteria x 3 estimators x 3 noise levels x 100 trials on planar2 (the paper's
setup, data from the model itself), with 1 and 2 worker processes, and (``--dask N``) on a
Dask ``LocalCluster`` of N single-threaded worker processes on loopback (the cluster's start
is timed apart from the suite).  Every run must give the same results (timings and the
environment id aside); the script says whether they do.
Targets on the 2-core machine: <= 60 s with 2 jobs; Dask with 2 workers within 1.5x of the
2-job process pool.

Run:  OMP_NUM_THREADS=1 .venv/bin/python benchmarks/suite_speed.py [--trials 100] [--jobs 1 2] [--dask 2]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
import tomllib
from pathlib import Path

from dynid_env.suite import SuiteSpec, run_suite

SUITE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "compare_suite.toml"


def _comparable(records) -> list:
    return [{k: v for k, v in r.items() if k not in ("seconds", "env")} for r in records]


def _report(label: str, run, wall: float) -> None:
    design_s = sum(r["seconds"] for r in run.records if r["kind"] == "design")
    est = [r["seconds"] for r in run.records if r["kind"] == "estimate"]
    print(f"  {label}: {wall:6.1f} s wall; designs {design_s:5.1f} s CPU in all; "
          f"estimation cells {1e3 * sum(est) / len(est):.2f} ms each on average; failed {len(run.failed)}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--jobs", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--dask", type=int, default=0, metavar="N", help="also run on a local Dask cluster of N workers")
    args = ap.parse_args()
    doc = tomllib.loads(SUITE.read_text())
    doc["data"]["trials"] = args.trials
    spec = SuiteSpec.from_dict(doc)
    print(f"suite: {len(spec.criteria)} criteria x {len(spec.estimators)} estimators x {len(spec.levels)} noise levels "
          f"x {spec.trials} trials = {spec.n_cells} cells (incl. {len(spec.criteria)} designs)")
    times, results = {}, {}
    for jobs in args.jobs:
        out = Path(tempfile.mkdtemp(prefix="dynid-suite-"))
        t0 = time.perf_counter()
        run = run_suite(spec, out, jobs=jobs)
        times[f"jobs={jobs}"] = time.perf_counter() - t0
        results[f"jobs={jobs}"] = _comparable(run.records)
        _report(f"jobs={jobs}", run, times[f"jobs={jobs}"])
        shutil.rmtree(out)
    if args.dask:
        from dynid_env.cli.compare import dask_client

        t0 = time.perf_counter()
        with dask_client(None, args.dask) as client:  # the cluster `dynid compare --executor dask` starts
            start = time.perf_counter() - t0
            out = Path(tempfile.mkdtemp(prefix="dynid-suite-"))
            t0 = time.perf_counter()
            run = run_suite(spec, out, executor=client, jobs=args.dask)
            label = f"dask {args.dask} workers"
            times[label] = time.perf_counter() - t0
            results[label] = _comparable(run.records)
            _report(label + f" (cluster start {start:.1f} s, not included)", run, times[label])
            shutil.rmtree(out)
    if "jobs=1" in times and "jobs=2" in times:
        print(f"  speed-up 1 -> 2 jobs: {times['jobs=1'] / times['jobs=2']:.2f}x")
    if args.dask and "jobs=2" in times:
        print(f"  dask {args.dask} workers / 2-job process pool: {times[f'dask {args.dask} workers'] / times['jobs=2']:.2f}x")
    first = next(iter(results.values()), None)
    print(f"  identical results across runs: {all(r == first for r in results.values())}")


if __name__ == "__main__":
    main()
