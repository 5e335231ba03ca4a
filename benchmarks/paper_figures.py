"""The figures `dynid paper` prints, over several seeds: the ranges the README and docs/paper.md quote.

Run:  OMP_NUM_THREADS=1 python benchmarks/paper_figures.py [--seeds 0,1,2] [--full] [--realistic]
                 [--source pybullet] [-o runs/paper-figures] [--docs docs/paper.md --docs README.md]

Each seed runs the whole study (quick by default, as `make demo`) into OUT/seed-N; OUT/figures.json
holds every seed's figures and their ranges, OUT/figures.md the table the docs quote (also printed;
``--docs docs/paper.md`` writes it into the docs between their markers), OUT/seed-N/printed.txt what `dynid paper`
prints for that seed.
The seed fixes every design start and noise draw, so one machine repeats its numbers; another
machine's floating point (BLAS, CPU) moves the SLSQP paths of the designs and, through the
trajectories, every figure downstream.  The noise-determined figures (raw RMS, noise-only RMS, the
filter's gain) hardly move; the design optima and the relative standard deviations move most.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

__all__ = ["figures_of", "ranges", "markdown", "summary_paragraph", "update_docs", "main"]

# (figure, paper's value or None, moves with the machine's floating point: "little" or "yes")
_ROWS = [
    ("F1 cond (median)", 4.98, "yes"), ("F2 dopt (median)", -74.77, "yes"), ("F3 cond (median)", 7.915, "yes"),
    ("F3 dopt (median)", -75.88, "yes"), ("F4 cond (median)", 7.81, "yes"),
    ("F4 dopt (worst start)", -75.0, "little"),
] + [(f"mean rel std {k} honest (%)", None, "yes") for k in ("F1", "F2", "F3", "F4", "F3 own optima")] + [
    (f"mean rel std {k} recipe (%)", p, "yes")
    for k, p in (("F1", 1.41), ("F2", 0.81), ("F3", 1.67), ("F4", 1.37), ("F3 own optima", None))] + [
    ("F4 mean rel std, recipe with the paper's sigma2 post / 15 (%)", 1.37, "yes"),
    ("coverage within 2 honest std", 0.9545, "little"), ("coverage within 2 recipe std", 0.9545, "little"),
    ("largest abs(z)", None, "yes"),
    ("validation RMS raw joint1", None, "little"), ("validation RMS raw joint2", None, "little"),
    ("validation RMS processed joint1", 0.235, "little"), ("validation RMS processed joint2", 0.195, "little"),
    ("noise-only RMS processed joint1", None, "no"), ("noise-only RMS processed joint2", None, "no"),
    ("validation processed / noise-only joint1", None, "little"),
    ("validation processed / noise-only joint2", None, "little"),
    ("abstract: mean rel std F1 - F4 (honest)", 0.04, "yes"), ("abstract: mean rel std F3 - F4 (honest)", 0.3, "yes"),
    ("abstract: mean rel std F1 - F4 (recipe)", 0.04, "yes"), ("abstract: mean rel std F3 - F4 (recipe)", 0.3, "yes"),
    ("abstract: mean RMS validation - F4 (processed)", 0.038, "little"),
]
PAPER = {name: paper for name, paper, _ in _ROWS}
MOVES = {name: moves for name, _, moves in _ROWS}


def figures_of(summary: dict) -> dict:
    """The named scalar figures of one `run_paper` summary."""
    d, i = summary["design"], summary["identification"]
    t4, t6, ab = i["table4"], i["table6"], i["abstract"]["figures"]
    f = {"F1 cond (median)": d["medians"]["F1 cond"], "F2 dopt (median)": d["medians"]["F2 dopt"],
         "F3 cond (median)": d["medians_f3"]["F3 cond"], "F3 dopt (median)": d["medians_f3"]["F3 dopt"],
         "F4 cond (median)": d["medians"]["F4 cond"], "F4 dopt (worst start)": d["medians"]["F4 dopt (every start)"]}
    for k, v in t4.items():
        f[f"mean rel std {k} honest (%)"] = v["mean_rel_std"]
        f[f"mean rel std {k} recipe (%)"] = v["mean_rel_std_recipe"]
    f["F4 mean rel std, recipe with the paper's sigma2 post / 15 (%)"] = t4["F4"]["mean_rel_std_recipe_paper_sigma"]
    if "coverage" in i:
        f["coverage within 2 honest std"] = i["coverage"]["honest"]
        f["coverage within 2 recipe std"] = i["coverage"]["recipe"]
    f["largest abs(z)"] = max(abs(z) for v in t4.values() for z in v["z"])
    for j in range(2):
        f[f"validation RMS raw joint{j + 1}"] = t6["validation_raw"][j]
        f[f"validation RMS processed joint{j + 1}"] = t6["validation_processed"][j]
        f[f"noise-only RMS processed joint{j + 1}"] = t6["noise_only_processed"][j]
        f[f"validation processed / noise-only joint{j + 1}"] = t6["validation_processed_over_noise_only"][j]
    h, r = ab["honest std, processed RMS"], ab["recipe std, processed RMS"]
    f["abstract: mean rel std F1 - F4 (honest)"] = h["mean_rel_std_F1_minus_F4"]
    f["abstract: mean rel std F3 - F4 (honest)"] = h["mean_rel_std_F3_minus_F4"]
    f["abstract: mean rel std F1 - F4 (recipe)"] = r["mean_rel_std_F1_minus_F4"]
    f["abstract: mean rel std F3 - F4 (recipe)"] = r["mean_rel_std_F3_minus_F4"]
    f["abstract: mean RMS validation - F4 (processed)"] = h["mean_rms_validation_minus_F4"]
    return {k: float(v) for k, v in f.items()}


def ranges(per_seed: dict) -> dict:
    """``{seed: figures}`` -> ``{figure: {"min", "max", "values"}}`` over the seeds that have it."""
    names = [n for n, *_ in _ROWS] + sorted({k for f in per_seed.values() for k in f} - set(PAPER))
    out = {}
    for name in names:
        vals = [f[name] for f in per_seed.values() if name in f]
        if vals:
            out[name] = {"min": min(vals), "max": max(vals), "values": vals}
    return out


def markdown(rng: dict, seeds, *, quick: bool, source: str, realistic: bool = False) -> str:
    lines = [f"Figures of `dynid paper{' --quick' if quick else ''}{' --realistic' if realistic else ''}` "
             f"(source {source}) over seeds "
             f"{', '.join(str(s) for s in seeds)}, from `benchmarks/paper_figures.py`:", "",
             "| figure | range over the seeds | per seed | paper | moves with the machine |", "|---|---|---|---|---|"]
    for name, r in rng.items():
        span = f"{r['min']:.4g}" if r["min"] == r["max"] else f"{r['min']:.4g} … {r['max']:.4g}"
        paper = PAPER.get(name)
        lines.append(f"| {name} | {span} | {', '.join(f'{v:.4g}' for v in r['values'])} | "
                     f"{'' if paper is None else f'{paper:g}'} | {MOVES.get(name, '')} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated seeds [0,1,2]")
    ap.add_argument("--full", action="store_true", help="the full study instead of --quick")
    ap.add_argument("--realistic", action="store_true", help="the realistic arm (dynid paper --realistic)")
    ap.add_argument("--source", choices=("pybullet", "model"), default="pybullet")
    ap.add_argument("--starts", type=int, default=None, help="design starts per criterion [8; quick: 2]")
    ap.add_argument("-o", "--out", type=Path, default=Path("runs/paper-figures"))
    ap.add_argument("--docs", type=Path, action="append", default=[], metavar="MD",
                    help="also write the generated blocks into MD, between the markers '<!-- BEGIN paper_figures "
                         "KIND -->' and '<!-- END paper_figures KIND -->' (KIND: quick, full, quick-realistic or "
                         "full-realistic, the table; KIND-summary, a few ranges in one paragraph); repeatable, e.g. "
                         "--docs docs/paper.md --docs README.md")
    ap.add_argument("--from-json", type=Path, default=None, metavar="FIGURES_JSON",
                    help="run nothing: render (and with --docs write) the table of an earlier figures.json")
    args = ap.parse_args(argv)
    from dynid_env.cli.paper import summary_lines
    from dynid_env.files import write_text

    if args.from_json is not None:
        doc = json.loads(args.from_json.read_text())
        rng = ranges({int(k): v for k, v in doc["per_seed"].items()})
        md = markdown(rng, doc["seeds"], quick=doc["quick"], source=doc["source"], realistic=doc.get("realistic", False))
        for path in args.docs:
            update_docs(path, rng, doc["seeds"], quick=doc["quick"], source=doc["source"],
                        realistic=doc.get("realistic", False))
        print(md)
        return 0
    from dynid_env.paper.report import run_paper

    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    per_seed, t0 = {}, time.perf_counter()
    for seed in seeds:
        s = run_paper(args.out / f"seed-{seed}", quick=not args.full, seed=seed, starts=args.starts, source=args.source,
                      realistic=args.realistic)
        per_seed[seed] = figures_of(s)
        # what `dynid paper` prints for this seed (the README's demo block is seed 0's)
        write_text(args.out / f"seed-{seed}" / "printed.txt",
                   f"dynid paper{'' if args.full else ' --quick'}{' --realistic' if args.realistic else ''}: report in {args.out / f'seed-{seed}'}/README.md "
                   f"({s['wall_time']:.0f} s)\n" + "".join(f"  {line}\n" for line in summary_lines(s)))
        print(f"[{time.perf_counter() - t0:6.0f} s] seed {seed} done", file=sys.stderr, flush=True)
    rng = ranges(per_seed)
    doc = {"seeds": seeds, "quick": not args.full, "source": args.source, "realistic": args.realistic,
           "per_seed": per_seed, "ranges": rng}
    write_text(args.out / "figures.json", json.dumps(doc, indent=2))
    md = markdown(rng, seeds, quick=not args.full, source=args.source, realistic=args.realistic)
    write_text(args.out / "figures.md", md)
    for path in args.docs:
        update_docs(path, rng, seeds, quick=not args.full, source=args.source, realistic=args.realistic)
    print(md)
    return 0


def summary_paragraph(rng: dict, seeds) -> str:
    """A few of the ranges in one paragraph (the README quotes it)."""
    def r(name, fmt="{:.3g}", scale=1.0):
        lo, hi = rng[name]["min"] * scale, rng[name]["max"] * scale
        return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)} … {fmt.format(hi)}"

    return (f"Over seeds {', '.join(str(s) for s in seeds)} (`benchmarks/paper_figures.py`): F4 cond(W) "
            f"{r('F4 cond (median)')} (paper 7.81); mean relative std of F4 {r('mean rel std F4 honest (%)')} % "
            f"(the estimator's) and {r('mean rel std F4 recipe (%)')} % (the paper's recipe; paper 1.37 %); "
            f"estimates within 2 std of the truth over the F4 re-simulations "
            f"{r('coverage within 2 honest std', '{:.0f}', 100)} % (the estimator's std) and "
            f"{r('coverage within 2 recipe std', '{:.0f}', 100)} % (the recipe's), calibrated 95 %; processed "
            f"validation RMS / noise-only expectation {r('validation processed / noise-only joint1')} (joint 1) and "
            f"{r('validation processed / noise-only joint2')} (joint 2).\n")


def update_docs(path: Path, rng: dict, seeds, *, quick: bool, source: str, realistic: bool = False) -> None:
    """Replace the generated blocks (table, summary paragraph) of this kind of run in the Markdown file ``path``."""
    from dynid_env.errors import InputError
    from dynid_env.files import write_text

    kind = ("quick" if quick else "full") + ("-realistic" if realistic else "")
    blocks = {kind: markdown(rng, seeds, quick=quick, source=source, realistic=realistic),
              f"{kind}-summary": summary_paragraph(rng, seeds)}
    text, found = Path(path).read_text(), 0
    for name, body in blocks.items():
        begin, end = f"<!-- BEGIN paper_figures {name} -->", f"<!-- END paper_figures {name} -->"
        if begin in text and end in text:
            head, rest = text.split(begin, 1)
            text, found = head + begin + "\n" + body + end + rest.split(end, 1)[1], found + 1
    if not found:
        raise InputError(f"{path}: no '<!-- BEGIN paper_figures {kind} -->' or '... {kind}-summary -->' markers")
    write_text(path, text)


if __name__ == "__main__":
    raise SystemExit(main())
