"""``dynid paper``: the paper's whole study in simulation, written to a report folder."""

from __future__ import annotations

__all__ = ["register", "run", "summary_lines"]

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
    p.add_argument("--coverage-runs", type=int, default=None, metavar="N",
                   help="re-simulations of the F4 experiment for Table 4's coverage check of the two standard "
                        "deviations [10; quick: 4; 0 skips it]")
    p.add_argument("--realistic", action="store_true",
                   help="identify on a realistic arm: inertials and friction perturbed within stated tolerances, PID "
                        "tracking, encoder quantisation and noise, derivatives from measured positions (PyBullet)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from dynid_env.paper.report import run_paper

    from dynid_env.files import check_writable

    check_writable(args.out, what="-o/--out", folder=True)  # before the study (issue 14 §2)
    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    s = run_paper(args.out, quick=args.quick, seed=args.seed, starts=args.starts, source=args.source,
                  coverage_runs=args.coverage_runs, realistic=args.realistic, progress=say)
    print(f"dynid paper{' --quick' if args.quick else ''}{' --realistic' if args.realistic else ''}: report in {args.out}/README.md ({s['wall_time']:.0f} s)")
    for line in summary_lines(s):
        print("  " + line)
    return 0


def summary_lines(s: dict) -> list[str]:
    """The lines ``dynid paper`` prints from its summary (also used by ``benchmarks/paper_figures.py``)."""
    from dynid_env.paper.identification_study import PAPER_TABLE4, PAPER_TABLE6
    from dynid_env.paper.like_for_like import PAPER_ABSTRACT

    out = []
    med = s["design"].get("medians", {})
    if med:
        out.append("design medians over starts: " + ", ".join(f"{k} {v:.4g}" for k, v in med.items()))
    ident = s["identification"]
    t4 = ident.get("table4", {})
    if t4:
        paper = "  (paper: " + ", ".join(f"{k} {v[-1]:g}" for k, v in PAPER_TABLE4.items()) + ")"
        out.append("mean relative std (%), the estimator's: "
                   + ", ".join(f"{k} {v['mean_rel_std']:.3g}" for k, v in t4.items()))
        out.append("mean relative std (%), the paper's recipe: "
                   + ", ".join(f"{k} {v['mean_rel_std_recipe']:.3g}" for k, v in t4.items()) + paper)
        worst_z = max(abs(z) for v in t4.values() for z in v["z"])
        out.append(f"largest |estimate - truth| / std over all criteria and parameters: {worst_z:.2f}")
    c = ident.get("coverage")
    if c:
        out.append(f"coverage, {c['runs']} re-simulations of F4: {c['honest']:.0%} of estimates within 2 std "
                   f"(the estimator's), {c['recipe']:.0%} (the recipe's); calibrated: {c['expected']:.0%}")
    t6 = ident.get("table6", {})
    if t6:
        out.append("validation RMS per joint (N m), raw: " + ", ".join(f"{x:.4g}" for x in t6["validation_raw"])
                   + "  (noise only: " + ", ".join(f"{x:.4g}" for x in t6["noise_only_raw"]) + ")")
        out.append("validation RMS per joint (N m), processed: "
                   + ", ".join(f"{x:.4g}" for x in t6["validation_processed"])
                   + "  (noise only: " + ", ".join(f"{x:.4g}" for x in t6["noise_only_processed"])
                   + "; paper: " + ", ".join(f"{x:g}" for x in PAPER_TABLE6["validation"]) + ")")
    ab = ident.get("abstract")
    if ab:
        h, r = ab["figures"]["honest std, processed RMS"], ab["figures"]["recipe std, processed RMS"]
        out.append(f"abstract: mean rel. std F1 - F4 {h['mean_rel_std_F1_minus_F4']:.3g}, F3 - F4 "
                   f"{h['mean_rel_std_F3_minus_F4']:.3g} (recipe: {r['mean_rel_std_F1_minus_F4']:.3g}, "
                   f"{r['mean_rel_std_F3_minus_F4']:.3g}); mean RMS validation - F4 "
                   f"{h['mean_rms_validation_minus_F4']:.3g}  (paper: "
                   + ", ".join(f"{v:g}" for v in PAPER_ABSTRACT.values()) + ")")
    return out
