"""``dynid compare SUITE.toml``: criteria x estimators x noise x trials, side by side."""

from __future__ import annotations

__all__ = ["register", "run"]

import argparse
import sys
from pathlib import Path

from dynid_env.cli._common import add_output_option


def register(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="run a comparison suite (criteria x estimators x noise x trials) in parallel, resumably",
        description="Run every cell of a suite file (schema: docs/compare.md) in worker processes. Each finished "
                    "cell is appended to OUT/results.jsonl at once; --resume completes an interrupted run without "
                    "recomputing finished cells. Writes tables (Markdown, CSV), plots and summary.json to OUT. "
                    "Exit status 1 if any cell failed, 2 on bad input.",
    )
    p.add_argument("suite", type=Path, help="suite file (TOML)")
    add_output_option(p, None, "output folder [the suite's output.dir, else runs/<suite name>]", type=Path)
    p.add_argument("-j", "--jobs", type=int, default=None, help="worker processes [all cores]; 1 runs in this process")
    p.add_argument("--resume", action="store_true", help="complete an interrupted run in OUT (same suite only)")
    p.add_argument("--chunk", type=int, default=None, help="trials per task (advanced) [automatic, at most 10]")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from dynid_env.errors import InputError
    from dynid_env.suite import load_suite, run_suite, write_report
    from dynid_env.cli._progress import Progress

    notes: list[str] = []
    spec = load_suite(args.suite, notes=notes)
    for note in notes:  # deprecated keys of the suite file, one line each
        print(f"dynid compare: warning: {note}", file=sys.stderr)
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f"--jobs must be >= 1, got {args.jobs}")
    out = args.out or Path(spec.output or Path("runs") / spec.name)
    progress = None if args.quiet else Progress("cells")
    result = run_suite(spec, out, jobs=args.jobs, resume=args.resume, progress=progress, chunk=args.chunk)
    summary = write_report(result)
    print(f"suite {spec.name!r}: {summary['cells']} cells ({result.computed} computed, {result.reused} reused), "
          f"{summary['failed']} failed, {result.wall_time:.1f} s; report in {out}/report.md")
    if summary["failed"]:
        for rec in result.failed[:5]:
            print(f"  failed: {rec['key']}: {rec.get('error')}", file=sys.stderr)
        return 1
    return 0
