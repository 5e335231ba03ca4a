"""Markdown and CSV writers of the identification study's tables (Table 4 and its coverage check)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from dynid_env import paper_setup
from dynid_env.files import atomic_write, write_text

__all__ = ["write_table", "md_table", "write_table4", "write_coverage"]


def write_table(out: Path, stem: str, header: list, rows: list, title: str, note: str = "") -> None:
    """``stem``.csv and ``stem``.md (a titled Markdown table, floats to 4 significant digits)."""
    with atomic_write(out / f"{stem}.csv", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)
    write_text(out / f"{stem}.md", md_table(header, rows, title, note))


def md_table(header: list, rows: list, title: str, note: str = "") -> str:
    def fmt(x):
        if isinstance(x, float):
            return f"{x:.4g}"
        return str(x)

    lines = [f"## {title}", ""]
    if note:
        lines += [note, ""]
    lines.append("| " + " | ".join(header) + " |")
    lines.append("|" + "|".join("---" if i == 0 else "---:" for i in range(len(header))) + "|")
    lines += ["| " + " | ".join(fmt(x) for x in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def write_table4(out: Path, results: dict, recipe: dict, truth, source: str, periods: int, paper: dict,
                 paper_labels) -> None:
    """table4.md (estimates; both standard deviations) and table4.csv (one row per parameter and criterion)."""
    labels = list(results)
    header = ["index", "truth"]
    for label in labels:
        header += [f"{label} p_b", f"{label} z"]
    header += [f"{label} paper p_b" for label in paper_labels]
    rows = []
    for k in range(len(truth)):
        row = [f"p{k + 1}", float(truth[k])]
        for label in labels:
            row += [float(results[label].theta[k]), float(results[label].z_scores()[k])]
        rows.append(row + [paper[label][0][k] for label in paper_labels])
    k_avg = periods - 1
    md_estimates = md_table(
        header, rows, "Table 4: identified parameters",
        f"Simulated ({source}), WLS on {k_avg} averaged periods; z = (estimate - truth) / honest std. "
        f"F3: the paper's goals {paper_setup.F3_GOALS}; 'F3 own optima': goals from this run's F1/F2 optima.")
    header_s = ["index"]
    for label in labels:
        header_s += [f"{label} honest", f"{label} recipe"] + ([f"{label} paper"] if label in paper else [])
    rows_s = []
    for k in range(len(truth)):
        row = [f"p{k + 1}"]
        for label in labels:
            row += [float(results[label].rel_std[k]), recipe[label]["rel_std_recipe"][k]]
            row += [paper[label][1][k]] if label in paper else []
        rows_s.append(row)
    mean = ["mean"]
    for label in labels:
        mean += [float(np.mean(results[label].rel_std)), recipe[label]["mean_rel_std_recipe"]]
        mean += [paper[label][2]] if label in paper else []
    mean_p = ["mean, recipe with the paper's sigma2 post / 15"]
    for label in labels:
        mean_p += ["", recipe[label]["mean_rel_std_recipe_paper_sigma"]] + ([""] if label in paper else [])
    rows_s += [mean, mean_p]
    post = ", ".join(f"{label} ({r['sigma2_post'][0]:.4g}, {r['sigma2_post'][1]:.4g})" for label, r in recipe.items())
    md_std = md_table(
        header_s, rows_s, "Table 4 (continued): relative standard deviations (%)",
        f"'honest': the estimator's, from (W^T Sigma^-1 W)^-1 with Sigma = sigma^2 / K per raw-sample "
        f"variance sigma^2 measured on the random trajectory and K = {k_avg} averaged periods. 'recipe': "
        f"the paper's - Sigma = the residual variances after processing, divided by K again (post-"
        f"processing residual variances here: {post}; the paper's: {paper_setup.POST_PROCESSING_SIGMA2}). "
        f"Processing has already divided the noise by K and by the filter's 1/g, so the recipe counts "
        f"the averaging twice; see table4_coverage for which of the two the estimates obey.")
    with atomic_write(out / "table4.csv", newline="") as f:
        w = csv.writer(f)
        w.writerow(["parameter", "criterion", "truth", "estimate", "z", "rel_std_honest", "rel_std_recipe",
                    "rel_std_recipe_paper_sigma", "paper_estimate", "paper_rel_std"])
        for label in labels:
            r, rc = results[label], recipe[label]
            for k in range(len(truth)):
                ref = paper.get(label)
                w.writerow([f"p{k + 1}", label, float(truth[k]), float(r.theta[k]), float(r.z_scores()[k]),
                            float(r.rel_std[k]), rc["rel_std_recipe"][k], rc["rel_std_recipe_paper_sigma"][k],
                            ref[0][k] if ref else "", ref[1][k] if ref else ""])
    write_text(out / "table4.md", md_estimates + "\n" + md_std)


def write_coverage(out: Path, c: dict) -> None:
    """table4_coverage.md/.csv from the dict of the coverage check."""
    rows = [["honest (the estimator's)", c["honest"], c["rms_z_honest"]],
            ["recipe (the paper's)", c["recipe"], c["rms_z_recipe"]]]
    write_table(out, "table4_coverage", ["standard deviation", "fraction within +-2 std of the truth", "RMS of z"],
                 rows, "Table 4 (coverage): which standard deviation the estimates obey",
                 f"{c['runs']} re-simulations of the {c['criterion']} experiment (new sensor noise, seeds "
                 f"{c['seeds'][0]}..{c['seeds'][-1]}), {c['estimates']} estimates in all, z = (estimate - truth) / std. "
                 f"A calibrated std puts {c['expected']:.1%} within +-2 std and gives RMS z = 1.")
