"""``dynid paper``: the paper's whole study in simulation, written to a report folder."""

from __future__ import annotations

__all__ = ["register", "run"]

import argparse
import sys
from pathlib import Path

from dynid_env.cli._common import add_output_option, add_seed_option


def register(sub) -> None:
    p = sub.add_parser(
        "paper",
        help="reproduce the paper's tables and figures in simulation (design, noise, identification, validation)",
        description="Run the paper's study on the built-in planar2 arm: the design study (Tables 2-3, Figures 5-6), "
                    "noise characterisation (Figure 4), identification with each criterion's trajectory (Table 4), "
                    "noise sensitivity (Table 5) and validation (Table 6, Figures 7-8). Writes Markdown, CSV and PNG "
                    "to OUT, each table beside the paper's own numbers; OUT/README.md is the index.",
    )
    add_output_option(p, Path("runs/paper"), "report folder [runs/paper]", type=Path)
    p.add_argument("--quick", action="store_true", help="smoke version: 2 design starts, coarse design grid, 4 periods")
    add_seed_option(p, "seed of every start, trajectory and noise draw")
    p.add_argument("--starts", type=int, default=None, help="design starts per criterion [8; quick: 2]")
    p.add_argument("--source", choices=("pybullet", "model"), default="pybullet",
                   help="identification data from the simulated arm or from the model itself [pybullet]")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from dynid_env.paper.identification_study import PAPER_TABLE4, PAPER_TABLE6
    from dynid_env.paper.report import run_paper

    from dynid_env.files import check_writable

    check_writable(args.out, what="-o/--out", folder=True)  # before the study (issue 14 §2)
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    s = run_paper(args.out, quick=args.quick, seed=args.seed, starts=args.starts, source=args.source, progress=say)
    med = s["design"].get("medians", {})
    print(f"dynid paper{' --quick' if args.quick else ''}: report in {args.out}/README.md ({s['wall_time']:.0f} s)")
    if med:
        print("  design medians over starts: " + ", ".join(f"{k} {v:.4g}" for k, v in med.items()))
    t4 = s["identification"].get("table4", {})
    if t4:
        print("  mean relative std of the WLS estimates (%): "
              + ", ".join(f"{k} {v['mean_rel_std']:.3g}" for k, v in t4.items())
              + "  (paper: " + ", ".join(f"{k} {v[-1]:g}" for k, v in PAPER_TABLE4.items()) + ")")
        worst_z = max(abs(z) for v in t4.values() for z in v["z"])
        print(f"  largest |estimate - truth| / std over all criteria and parameters: {worst_z:.2f}")
    t6 = s["identification"].get("table6", {})
    if t6:
        print("  validation RMS per joint (N m): " + ", ".join(f"{x:.4g}" for x in t6["validation_raw"])
              + "  (paper: " + ", ".join(f"{x:g}" for x in PAPER_TABLE6["validation"]) + ")")
    return 0
