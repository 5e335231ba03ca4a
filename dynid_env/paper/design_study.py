"""The paper's excitation-design study: Tables 2-3 and Figures 5-6, with the paper's numbers beside ours.

Setup (paper section 4.2, the numbers in :mod:`dynid_env.paper_setup`): the 9-parameter p_b
model of the planar 2-DOF arm, N = 5 harmonics, T = 20 s, 100 Hz (M = 2000), |q| <= 3.14 rad,
|dq| <= 5.2 rad/s, |ddq| <= 4.5 rad/s², Sigma = per-joint torque variances (5.0832,
0.0499) N²m², q = dq = ddq = 0 at t0.

* Table 2: F1 (cond) and F2 (-log det) of the optima of F1, F2 and F3 (goal
  attainment with the paper's goals :data:`~dynid_env.paper_setup.F3_GOALS` = (8, -75), "in
  Table 2, we selected omega1 = 8 and omega2 = -75"), and the variant "F3 own optima" whose goals
  are this run's best F1 and F2 optima (the paper says its goals "were obtained from the
  optimization results of the former criterion").
* Table 3: F3 with goals (5, -70), F4 with omega2 = -75 and with omega2 = -70.
* Figure 5: cond(W) of the F4 optimum versus the number of trajectory points M
  used to sample one period (the paper plots the same quantity without
  defining it further; this is our reading).
* Figure 6: the F4 (omega2 = -75) trajectory, q, dq, ddq per joint, with limits.

:func:`run_design_study` writes Markdown and CSV tables, the PNGs, the best
trajectory of every column as JSON and ``summary.json``.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path

import numpy as np

from dynid_env import paper_setup
from dynid_env.design.optimizer import design_trajectory
from dynid_env.files import atomic_write, write_text
from dynid_env.trajectory.fourier import TrajectoryLimits, time_grid
from dynid_env.trajectory.plot import plot_trajectory

__all__ = ["run_design_study", "PAPER_TABLE2", "PAPER_TABLE3", "PAPER_SETUP", "TARGETS"]

PAPER_SETUP = {"n_harmonics": paper_setup.N_HARMONICS, "period": paper_setup.PERIOD, "rate": paper_setup.RATE,
               **paper_setup.default_limits(), "sigma2": paper_setup.SIGMA2}

#: The paper's Table 2, (F1, F2) per trajectory 1..4.
PAPER_TABLE2 = {
    "F1": [(8.9564, -46.8065), (4.5228, -56.7127), (5.4290, -53.1933), (4.0043, -58.1891)],
    "F2": [(14.0528, -75.3467), (9.9266, -74.1939), (9.236, -69.6214), (10.8305, -77.0334)],
    "F3": [(7.9318, -75.6224), (7.8595, -76.3168), (7.9149, -75.7974), (7.9156, -75.9591)],
}
#: The paper's Table 3.
PAPER_TABLE3 = {
    "F3 (5, -70)": [(5.0354, -69.5180), (4.9852, -70.2078), (5.0671, -69.0545), (5.0431, -69.396)],
    "F4 omega2=-75": [(6.9067, -75.0035), (7.8303, -75.1107), (8.2943, -75.0018), (7.7889, -75.0008)],
    "F4 omega2=-70": [(6.5072, -70.01), (5.0119, -70.0229), (5.5365, -70.0113), (4.8974, -70.0218)],
}
#: Figures an independent implementation reached (issue 3), medians over 8 starts.
TARGETS = {"F1 cond": 2.7, "F2 dopt": -83.0, "F4 cond": 3.8, "F4 dopt (every start)": -75.0}


def run_design_study(out_dir, *, starts: int = 8, seed: int = 0, quick: bool = False, progress=None) -> dict:
    """Reproduce the paper's design study into ``out_dir``.

    Parameters
    ----------
    out_dir : path
        Created if missing.
    starts, seed : int
        Random starts per column; start ``i`` of every column uses ``default_rng([seed, i])``.
    quick : bool
        Smoke-test setting: 10 Hz (M = 200), at most 2 starts.  Sigma is scaled by
        200/2000 so that F2 = -log det keeps the scale of the full setup and the
        paper's omega2 values stay meaningful.
    progress : callable(str) or None
        Receives one line per finished start.

    Returns
    -------
    dict
        ``{"table2", "table3", "medians", "targets", "files", "wall_time", "setup"}``; the
        same document is written to ``summary.json``.
    """
    from dynid_env.model.planar2_paper import Planar2PaperModel

    t_start = time.perf_counter()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    setup = dict(PAPER_SETUP)
    if quick:
        setup["rate"] = 10.0
        starts = min(int(starts), 2)
    model = Planar2PaperModel()
    limits = TrajectoryLimits.symmetric(2, setup["position"], setup["velocity"], setup["acceleration"])
    sigma2 = np.asarray(setup["sigma2"]) * (setup["rate"] / PAPER_SETUP["rate"])
    common = {"limits": limits, "n_harmonics": setup["n_harmonics"], "period": setup["period"],
              "rate": setup["rate"], "Sigma": sigma2, "starts": int(starts), "seed": int(seed),
              # the paper optimises each criterion itself; the toolkit's F2 relaxation stays out of its study
              "relax": None}

    def run(label, criterion, options=None):
        def report(i, n, res):
            if progress is not None:
                progress(f"{label}: start {i + 1}/{n}  cond={res.criteria['cond']:.4f}  "
                         f"F2={res.criteria['dopt']:.4f}  {'ok' if res.feasible else 'infeasible'}  "
                         f"{res.wall_time:.1f}s")
        return design_trajectory(model, criterion, options=options, progress=report, **common)

    results = {}
    results["F1"] = run("F1 cond", "cond")
    results["F2"] = run("F2 dopt", "dopt")
    goal_f1 = float(np.min(results["F1"].values("cond")))
    goal_f2 = float(np.min(results["F2"].values("dopt")))
    results["F3"] = run(f"F3 paper goals {paper_setup.F3_GOALS}", "goal_attainment",
                        {"goal_cond": paper_setup.F3_GOALS[0], "goal_dopt": paper_setup.F3_GOALS[1]})
    results["F3 own optima"] = run("F3 goals from F1/F2 optima", "goal_attainment",
                                   {"goal_cond": goal_f1, "goal_dopt": goal_f2})
    results["F3 (5, -70)"] = run("F3 (5, -70)", "goal_attainment", {"goal_cond": 5.0, "goal_dopt": -70.0})
    results["F4 omega2=-75"] = run("F4 -75", "cond_dopt", {"omega2": paper_setup.F4_DOPT_BOUND})
    results["F4 omega2=-70"] = run("F4 -70", "cond_dopt", {"omega2": -70.0})

    files = []
    table2 = _table(results, PAPER_TABLE2, ["F1", "F2", "F3", "F3 own optima"])
    table3 = _table(results, PAPER_TABLE3, ["F3 (5, -70)", "F4 omega2=-75", "F4 omega2=-70"])
    notes2 = (f"F3: the paper's goals {paper_setup.F3_GOALS} (weights |goal|). 'F3 own optima': goals from "
              f"this run's best single-criterion optima, F1* = {goal_f1:.4f}, F2* = {goal_f2:.4f} (no paper column).")
    files += _write_table(out / "table2", "Table 2. F1 = cond(W) and F2 = -log det(W^T Sigma^-1 W) of each "
                          "criterion's optima", table2, notes2)
    files += _write_table(out / "table3", "Table 3. Influence of the goal / constraint values", table3,
                          "F3 weights |goal|; F4 = min cond s.t. F2 <= omega2.")
    for key, res in results.items():
        name = "traj_" + key.replace(" ", "_").replace("=", "").replace("(", "").replace(")", "").replace(",", "")
        path = out / f"{name}.json"
        res.trajectory.save_json(path, limits=limits, criteria=res.criteria,
                                 metadata={"criterion": res.criterion.name, "options": res.criterion.options,
                                           "start": res.best_index, "seed": int(seed)})
        files.append(str(path))
    f4 = results["F4 omega2=-75"]
    files.append(str(_figure5(out / "figure5_cond_vs_points.png", model, f4.trajectory, setup)))
    files.append(str(_figure6(out / "figure6_f4_trajectory.png", f4.trajectory, limits, setup)))

    medians = {
        "F1 cond": float(np.median(results["F1"].values("cond"))),
        "F2 dopt": float(np.median(results["F2"].values("dopt"))),
        "F4 cond": float(np.median(f4.values("cond"))),
        "F4 dopt (every start)": float(np.max(f4.values("dopt"))),
    }
    f3 = results["F3"]
    medians_f3 = {"F3 cond": float(np.median(f3.values("cond"))), "F3 dopt": float(np.median(f3.values("dopt")))}
    worst = {
        "grid_violation": max(s.grid["max_violation"] for r in results.values() for s in r.starts),
        "fine_relative_violation": max(s.fine["relative_violation"] for r in results.values() for s in r.starts),
        "boundary_residual": max(s.boundary_residual for r in results.values() for s in r.starts),
    }
    times = {k: float(np.median([s.wall_time for s in r.starts])) for k, r in results.items()}
    summary = {"setup": {**setup, "sigma2_used": sigma2.tolist(), "starts": int(starts), "seed": int(seed), "quick": bool(quick)},
               "table2": table2, "table3": table3, "medians": medians, "medians_f3": medians_f3,
               "f3_own_goals": [goal_f1, goal_f2], "targets": TARGETS,
               "targets_met": {k: medians[k] <= TARGETS[k] for k in TARGETS}, "worst_constraints": worst,
               "median_start_time_s": times, "columns": {k: r.to_dict() for k, r in results.items()},
               "files": files, "wall_time": time.perf_counter() - t_start}
    path = out / "summary.json"
    write_text(path, json.dumps(summary, indent=2, default=_json_default))
    summary["files"].append(str(path))
    return summary


def _table(results, paper, columns):
    rows = []
    n = max(len(results[c].starts) for c in columns)
    for i in range(max(n, 4)):
        row = {"trajectory": i + 1}
        for c in columns:
            starts = results[c].starts
            row[f"{c} F1"] = float(starts[i].criteria["cond"]) if i < len(starts) else None
            row[f"{c} F2"] = float(starts[i].criteria["dopt"]) if i < len(starts) else None
            p = paper[c][i] if i < len(paper.get(c, ())) else (None, None)
            row[f"{c} F1 paper"], row[f"{c} F2 paper"] = p
        rows.append(row)
    med = {"trajectory": "median"}
    for c in columns:
        med[f"{c} F1"] = float(np.median(results[c].values("cond")))
        med[f"{c} F2"] = float(np.median(results[c].values("dopt")))
        med[f"{c} F1 paper"] = float(np.median([p[0] for p in paper[c]])) if c in paper else None
        med[f"{c} F2 paper"] = float(np.median([p[1] for p in paper[c]])) if c in paper else None
    rows.append(med)
    return rows


def _fmt(v):
    if v is None:
        return ""
    if isinstance(v, str):
        return v
    return f"{v:.4f}" if isinstance(v, float) else str(v)


def _write_table(stem: Path, title: str, rows, note: str):
    keys = list(rows[0].keys())
    with atomic_write(stem.with_suffix(".csv"), newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else r[k]) for k in keys})
    lines = [f"**{title}** (ours | paper)", "", "| " + " | ".join(keys) + " |",
             "|" + "---|" * len(keys)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[k]) for k in keys) + " |")
    lines += ["", note, ""]
    write_text(stem.with_suffix(".md"), "\n".join(lines))
    return [str(stem.with_suffix(".csv")), str(stem.with_suffix(".md"))]


def _figure5(path: Path, model, traj, setup):
    """cond(W) of one trajectory sampled with M points over a period, M from 20 to 8000."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dynid_env.criteria import Condition

    counts = np.unique(np.round(np.logspace(np.log10(20), np.log10(8000), 25)).astype(int))
    conds = []
    for m in counts:
        t = time_grid(setup["period"], m / setup["period"])
        W = model.observation_matrix(*traj.sample(t))
        conds.append(Condition().evaluate(W))
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.semilogx(counts, conds, "o-")
    ax.axvline(setup["period"] * setup["rate"], color="gray", ls="--", label="M used in the design")
    ax.set_xlabel("number of trajectory points M over one period")
    ax.set_ylabel("cond(W)")
    ax.set_title("Figure 5: condition number vs trajectory points (F4 optimum)")
    ax.legend()
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=120, format="png")
    plt.close(fig)
    return path


def _figure6(path: Path, traj, limits, setup):
    plot_trajectory(traj, limits, path, title="Figure 6: trajectory of the multi-criteria embedded optimisation (F4)",
                    rate=setup["rate"])
    return path


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return repr(o)
