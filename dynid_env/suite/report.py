"""Tables, plots and the JSON summary of a finished suite run.

Tables (Markdown and CSV, in the paper's shapes):

* ``designs`` -- per criterion, the value of every Table 1 criterion at its
  optimum (the paper's Tables 2-3 for the chosen criteria);
* ``estimates`` -- per criterion x estimator x noise level x assumed Sigma, the
  mean estimate of each parameter over trials and its empirical standard
  deviation in percent of the mean (the paper's Table 4 layout);
* ``accuracy`` -- relative error of each parameter w.r.t. the truth (RMS over
  trials, %), the mean of those, and the number of failed cells.

Plots: ``tradeoff.png`` (F1 vs F2 of every design start), ``estimates.png``
(distribution of each estimator's relative errors), ``error_vs_noise.png``.
"""

from __future__ import annotations

import csv
import json
import platform
from collections import defaultdict
from pathlib import Path

import numpy as np

__all__ = ["ZERO_TRUTH", "group_estimates", "write_report"]


def _fmt(x, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def _write_table(out: Path, stem: str, header: list[str], rows: list[list], title: str) -> None:
    with (out / f"{stem}.csv").open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows([[("" if v is None else v) for v in r] for r in rows])
    lines = [f"## {title}", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) if v is None or isinstance(v, float) else str(v) for v in r) + " |"
              for r in rows]
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")


def _versions(spec) -> dict:
    from importlib.metadata import version

    from dynid_env.plugins import get_host

    host = get_host()
    plugins = {"criteria": {}, "estimators": {}}
    for kind, choices in (("criteria", spec.criteria), ("estimators", spec.estimators)):
        reg = getattr(host, kind)
        for c in choices:
            try:
                info = reg.info(c.name)
                plugins[kind][c.name] = {"dist": info.dist, "version": info.version}
            except Exception as exc:  # noqa: BLE001 - an unknown plugin already failed its cells
                plugins[kind][c.name] = {"error": str(exc)}
    deps = {}
    for name in ("dynid-env", "numpy", "scipy", "pybullet", "gymnasium", "osqp", "filterpy", "pluggy"):
        try:
            deps[name] = version(name)
        except Exception:  # noqa: BLE001
            deps[name] = None
    return {"python": platform.python_version(), "packages": deps, "plugins": plugins}


#: a truth below this share of the largest |truth| counts as zero (no relative error)
ZERO_TRUTH = 1e-9


def group_estimates(spec, records, truth, names):
    """Per (criterion, estimator, noise, assumed): stacked estimates and failures."""
    groups = defaultdict(lambda: {"theta": [], "std": [], "failed": []})
    for r in records:
        if r.get("kind") != "estimate" or "estimator" not in r:
            continue
        g = groups[(r["criterion"], r["estimator"], r["noise"], r["assumed"])]
        if r["status"] == "ok":
            g["theta"].append(r["theta"])
            if r.get("std") is not None:
                g["std"].append(r["std"])
        else:
            g["failed"].append(r.get("error", "?"))
    summary = []
    for (crit, est, level, assumed), g in sorted(groups.items()):
        theta = np.array(g["theta"]) if g["theta"] else np.empty((0, len(names)))
        item = {"criterion": crit, "estimator": est, "noise": list(spec.levels[level]), "noise_index": level,
                "assumed": spec.assumed[assumed] if spec.assumed[assumed] == "true" else list(spec.assumed[assumed]),
                "n_ok": int(theta.shape[0]), "n_failed": len(g["failed"]), "errors": sorted(set(g["failed"]))[:5]}
        if theta.shape[0]:
            mean = theta.mean(axis=0)
            emp_std = theta.std(axis=0, ddof=1) if theta.shape[0] > 1 else np.full(len(names), np.nan)
            # a relative error needs a truth that is not zero: parameters whose truth is zero to
            # rounding (a symmetric link's XY, say) get None and stay out of the mean
            nonzero = np.abs(truth) > ZERO_TRUTH * max(float(np.abs(truth).max()), np.finfo(float).tiny)
            rel_err = (theta - truth) / np.where(nonzero, np.abs(truth), np.nan)
            rel_rmse = 100 * np.sqrt((rel_err ** 2).mean(axis=0))
            item.update(mean=mean.tolist(), empirical_std=emp_std.tolist(),
                        rel_rmse_percent=[float(v) if k else None for v, k in zip(rel_rmse, nonzero)],
                        mean_rel_rmse_percent=float(rel_rmse[nonzero].mean()) if nonzero.any() else None,
                        reported_std=np.mean(g["std"], axis=0).tolist() if g["std"] else None,
                        rel_errors=rel_err.tolist())
        summary.append(item)
    return summary


def write_report(run) -> dict:
    """Write tables, plots and ``summary.json`` for a :class:`SuiteRun`; returns the summary."""
    from dynid_env.identification.identify import resolve_model

    spec, out = run.spec, run.out_dir
    model = resolve_model(spec.robot, spec.model)
    truth, names = np.asarray(model.theta), list(model.param_names)
    designs = [r for r in run.records if r.get("kind") == "design"]
    groups = group_estimates(spec, run.records, truth, names)

    crit_names = sorted({k for d in designs if d.get("status") == "ok" for k in d["criteria"]})
    _write_table(out, "designs", ["criterion", "status"] + crit_names,
                 [[d["criterion"], d["status"]] + [d.get("criteria", {}).get(k) for k in crit_names] for d in designs],
                 "Criterion values at each criterion's optimum")

    def level_label(g):
        s = "(" + ", ".join(_fmt(v) for v in g["noise"]) + ")"
        a = "true" if g["assumed"] == "true" else "(" + ", ".join(_fmt(v) for v in g["assumed"]) + ")"
        return s, a

    rows_est, rows_acc = [], []
    for g in groups:
        noise, assumed = level_label(g)
        base = [g["criterion"], g["estimator"], noise, assumed, g["n_ok"], g["n_failed"]]
        if g["n_ok"]:
            rows_est.append(base + [f"{m:.4g} ({100 * s / abs(m):.2g}%)" if np.isfinite(s) and m else f"{m:.4g}"
                                    for m, s in zip(g["mean"], g["empirical_std"])])
            rows_acc.append(base + [None if v is None else float(v) for v in g["rel_rmse_percent"]]
                            + [g["mean_rel_rmse_percent"]])
        else:
            rows_est.append(base + ["-"] * len(names))
            rows_acc.append(base + [None] * (len(names) + 1))
    head = ["criterion", "estimator", "noise", "assumed Sigma", "ok", "failed"]
    _write_table(out, "estimates", head + names, rows_est,
                 "Mean estimates over trials (empirical std in % of the mean)")
    _write_table(out, "accuracy", head + [f"{n} err%" for n in names] + ["mean err%"], rows_acc,
                 "Relative RMS error w.r.t. the truth, % (over trials)")
    plots = _plots(out, designs, groups, names)
    summary = {
        "suite": spec.to_dict(), "fingerprint": spec.fingerprint(), "versions": _versions(spec),
        "truth": dict(zip(names, truth.tolist())), "designs": designs,
        "groups": [{k: v for k, v in g.items() if k != "rel_errors"} for g in groups],
        "cells": len(run.records), "failed": len(run.failed), "computed": run.computed, "reused": run.reused,
        "wall_time": run.wall_time, "plots": plots,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    md = [f"# Suite {spec.name!r}", "", f"{len(run.records)} cells, {len(run.failed)} failed; "
          f"robot {spec.robot} ({spec.model} parameters), source {spec.source}, {spec.trials} trials.", ""]
    for stem in ("designs", "estimates", "accuracy"):
        md.append((out / f"{stem}.md").read_text())
    md += [f"![{p}]({p})" for p in plots]
    (out / "report.md").write_text("\n".join(md) + "\n")
    return summary


def _plots(out: Path, designs, groups, names) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    ok = [d for d in designs if d.get("status") == "ok"]
    if ok and all("cond" in d["criteria"] and "dopt" in d["criteria"] for d in ok):
        fig, ax = plt.subplots(figsize=(6, 4.5))
        for d in ok:
            xs = [s.get("cond") for s in d["starts"]]
            ys = [s.get("dopt") for s in d["starts"]]
            ax.scatter(xs, ys, label=d["criterion"], alpha=0.8)
        ax.set_xlabel("F1 = cond(W)")
        ax.set_ylabel("F2 = -log det(W' S^-1 W)")
        ax.set_title("Criteria trade-off of each design (every start)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / "tradeoff.png", dpi=120)
        plt.close(fig)
        written.append("tradeoff.png")
    with_err = [g for g in groups if g["n_ok"] and g["noise_index"] == 0]
    if with_err:
        crits = sorted({g["criterion"] for g in with_err})
        fig, axes = plt.subplots(len(crits), 1, figsize=(min(max(6, 1.35 * len(names)), 40), 3.2 * len(crits)),
                                 squeeze=False)
        for ax, crit in zip(axes[:, 0], crits):
            gs = [g for g in with_err if g["criterion"] == crit]
            width = 0.8 / len(gs)
            for k, g in enumerate(gs):
                err = 100 * np.asarray(g["rel_errors"])
                err = [col[np.isfinite(col)] for col in err.T]  # zero-truth parameters have no relative error
                pos = np.arange(len(names)) + (k - (len(gs) - 1) / 2) * width
                bp = ax.boxplot(err, positions=pos, widths=width * 0.9, patch_artist=True, showfliers=False)
                for box in bp["boxes"]:
                    box.set_facecolor(f"C{k}")
                ax.plot([], [], color=f"C{k}", lw=6, label=f"{g['estimator']} (Sigma {'true' if g['assumed'] == 'true' else g['assumed']})")
            ax.axhline(0, color="k", lw=0.5)
            ax.set_xticks(np.arange(len(names)), names)
            ax.set_ylabel("relative error %")
            ax.set_title(f"criterion {crit}: estimates over trials (first noise level)")
            ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "estimates.png", dpi=110)
        plt.close(fig)
        written.append("estimates.png")
    levels = sorted({g["noise_index"] for g in groups})
    if len(levels) > 1:
        fig, ax = plt.subplots(figsize=(6, 4))
        for key in sorted({(g["criterion"], g["estimator"], str(g["assumed"])) for g in groups}):
            pts = [(g["noise_index"], g.get("mean_rel_rmse_percent")) for g in groups
                   if (g["criterion"], g["estimator"], str(g["assumed"])) == key and g["n_ok"]]
            if pts:
                ax.plot(*zip(*sorted(pts)), marker="o", label=f"{key[0]} / {key[1]}")
        labels = {g["noise_index"]: "(" + ", ".join(_fmt(v, 3) for v in g["noise"]) + ")" for g in groups}
        ax.set_xticks(levels, [labels[i] for i in levels])
        ax.set_xlabel("true noise variances per joint")
        ax.set_ylabel("mean relative RMS error %")
        ax.set_yscale("log")
        ax.legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / "error_vs_noise.png", dpi=120)
        plt.close(fig)
        written.append("error_vs_noise.png")
    return written
