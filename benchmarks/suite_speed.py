"""Suite throughput (issue 6, section 5).  Prints figures; not a test.

4 criteria x 3 estimators x 3 noise levels x 100 trials on planar2 (the paper's
setup, data from the model itself), with 1 and 2 worker processes.
Target on the 2-core machine: <= 60 s with 2 jobs.

Run:  OMP_NUM_THREADS=1 .venv/bin/python benchmarks/suite_speed.py [--trials 100]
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--jobs", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    doc = tomllib.loads(SUITE.read_text())
    doc["data"]["trials"] = args.trials
    spec = SuiteSpec.from_dict(doc)
    n_cells = len(spec.criteria) * (1 + len(spec.estimators) * len(spec.levels) * spec.trials)
    print(f"suite: {len(spec.criteria)} criteria x {len(spec.estimators)} estimators x {len(spec.levels)} noise levels "
          f"x {spec.trials} trials = {n_cells} cells (incl. {len(spec.criteria)} designs)")
    times = {}
    for jobs in args.jobs:
        out = Path(tempfile.mkdtemp(prefix="dynid-suite-"))
        t0 = time.perf_counter()
        run = run_suite(spec, out, jobs=jobs)
        wall = time.perf_counter() - t0
        times[jobs] = wall
        design_s = sum(r["seconds"] for r in run.records if r["kind"] == "design")
        est = [r["seconds"] for r in run.records if r["kind"] == "estimate"]
        print(f"  jobs={jobs}: {wall:6.1f} s wall; designs {design_s:5.1f} s CPU in all; "
              f"estimation cells {1e3 * sum(est) / len(est):.2f} ms each on average; failed {len(run.failed)}")
        shutil.rmtree(out)
    if 1 in times and 2 in times:
        print(f"  speed-up 1 -> 2 jobs: {times[1] / times[2]:.2f}x")


if __name__ == "__main__":
    main()
