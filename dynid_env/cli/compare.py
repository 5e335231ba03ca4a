"""``dynid compare SUITE.toml``: criteria x estimators x noise x trials, side by side."""

from __future__ import annotations

__all__ = ["register", "run", "dask_client"]

import argparse
import contextlib
import sys
from pathlib import Path

from dynid_env.cli._common import add_output_option


def register(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="run a comparison suite (criteria x estimators x noise x trials) in parallel, resumably",
        description="Run every cell of a suite file (schema: docs/compare.md) in worker processes or on a Dask "
                    "cluster. Each finished cell is appended to OUT/results.jsonl at once; --resume completes an "
                    "interrupted run without recomputing finished cells. Writes tables (Markdown, CSV), plots and "
                    "summary.json to OUT. Exit status 1 if any cell failed, 2 on bad input (or OUT in use).",
    )
    p.add_argument("suite", type=Path, help="suite file (TOML)")
    add_output_option(p, None, "output folder [the suite's output.dir, else runs/<suite name>]", type=Path)
    p.add_argument("-j", "--jobs", type=int, default=None,
                   help="worker processes [all cores]; 1 runs in this process; with --executor dask and no "
                        "--scheduler: the local cluster's workers")
    p.add_argument("--resume", action="store_true", help="complete an interrupted run in OUT (same suite only)")
    p.add_argument("--force", action="store_true",
                   help="with --resume: reuse cells computed by other package versions or plugin code (the results "
                        "are then mixed; summary.json says which cells came from which versions)")
    p.add_argument("--max-cells", type=int, default=None, metavar="N",
                   help="compute at most N cells now and report those (--resume goes on later)")
    p.add_argument("--dry-run", action="store_true",
                   help="count the cells, and those OUT already holds, then stop (nothing is computed or written)")
    p.add_argument("--executor", choices=("process", "dask"), default="process",
                   help="process: a local process pool [default]; dask: a Dask cluster (pip install "
                        "'dynid-env[dask]'), --scheduler ADDRESS or a local cluster on loopback")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="with --executor dask: the scheduler of an existing cluster, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--chunk", type=int, default=None, help="trials per task (advanced) [automatic, at most 10]")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


@contextlib.contextmanager
def dask_client(scheduler: str | None, workers: int | None):
    """A ``distributed.Client`` on ``scheduler``, or on a new ``LocalCluster`` of ``workers``
    single-threaded worker processes listening on loopback only; closed on exit."""
    from dynid_env.errors import InputError, MissingExtraError

    try:
        from distributed import Client, LocalCluster
    except ImportError as exc:
        raise MissingExtraError("--executor dask needs Dask's distributed scheduler, which is optional: "
                                "pip install 'dynid-env[dask]'") from exc
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError) as exc:
            raise InputError(f"--scheduler {scheduler}: cannot reach the Dask scheduler ({exc})") from exc
        with client:
            yield client
        return
    import os

    import dask

    n = workers or os.cpu_count() or 1
    # Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which made the designs
    # (many mid-sized numpy temporaries) 1.3-1.6x slower here; None keeps glibc's default.
    # Loopback only; the dashboard on a free port (8787 may be taken by another cluster).
    with dask.config.set({"distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None}), \
            LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                         dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        yield client


def run(args: argparse.Namespace) -> int:
    from dynid_env.errors import InputError
    from dynid_env.suite import load_suite, plan_suite, run_suite, write_report
    from dynid_env.suite.runner import check_suite
    from dynid_env.cli._progress import Progress

    notes: list[str] = []
    spec = load_suite(args.suite, notes=notes)
    for note in notes:  # deprecated keys of the suite file, one line each
        print(f"dynid compare: warning: {note}", file=sys.stderr)
    for option, value in (("--jobs", args.jobs), ("--max-cells", args.max_cells), ("--chunk", args.chunk)):
        if value is not None and value < (0 if option == "--max-cells" else 1):
            raise InputError(f"{option} must be >= {0 if option == '--max-cells' else 1}, got {value}")
    if args.force and not args.resume:
        raise InputError("--force only applies with --resume")
    if args.scheduler and args.executor != "dask":
        raise InputError("--scheduler needs --executor dask")
    out = args.out or Path(spec.output or Path("runs") / spec.name)
    if args.dry_run:
        check_suite(spec)  # what no cell could run is refused here too
        plan = plan_suite(spec, out)
        print(f"suite {spec.name!r}: {plan['cells']} cells ({plan['designs']} designs, {plan['estimates']} "
              f"estimates); {plan['done']} already in {out}, {plan['to_compute']} to compute"
              + (f", {min(args.max_cells, plan['to_compute'])} with --max-cells {args.max_cells}"
                 if args.max_cells is not None else ""))
        return 0
    progress = None if args.quiet else Progress("cells")

    def tell(text: str) -> None:
        print(f"dynid compare: note: {text}", file=sys.stderr)

    kw = dict(resume=args.resume, force=args.force, progress=progress, chunk=args.chunk, max_cells=args.max_cells,
              note=tell)
    if args.executor == "dask":
        with dask_client(args.scheduler, args.jobs) as client:
            threads = sum(client.nthreads().values()) or 1
            result = run_suite(spec, out, executor=client, jobs=threads, **kw)
    else:
        result = run_suite(spec, out, jobs=args.jobs, **kw)
    summary = write_report(result)
    partial = "" if result.complete else (f"; PARTIAL: {summary['cells']} of {spec.n_cells} cells, "
                                          "run again with --resume to go on")
    print(f"suite {spec.name!r}: {summary['cells']} cells ({result.computed} computed, {result.reused} reused), "
          f"{summary['failed']} failed, {result.wall_time:.1f} s; report in {out}/report.md{partial}")
    if summary["failed"]:
        for rec in result.failed[:5]:
            print(f"  failed: {rec['key']}: {rec.get('error')}", file=sys.stderr)
        return 1
    return 0
