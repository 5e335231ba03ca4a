"""Tables, plots and the JSON summary of a finished suite run.

Tables (Markdown and CSV, in the paper's shapes):

* ``ranking`` -- the answer to "which is best?": per noise level and assumed Sigma, every
  (criterion, estimator) ranked by mean relative error with its bootstrap 95 % CI (resampling
  trials, seeded), the paired difference to the baseline (``[report] baseline``, default the
  first criterion with ``wls``) with its CI and a verdict, and the calibration of the reported
  std (:mod:`dynid_env.suite.stats`);
* ``designs`` -- per criterion, the value of every Table 1 criterion at its
  optimum (the paper's Tables 2-3 for the chosen criteria);
* ``estimates`` -- per criterion x estimator x noise level x assumed Sigma, the
  mean estimate of each parameter over trials and its empirical standard
  deviation in percent of the mean (the paper's Table 4 layout);
* ``accuracy`` -- relative error of each parameter w.r.t. the truth (RMS over
  trials, %), the mean of those with its CI, the calibration, and the number of failed cells;
* ``failures`` -- every distinct failure reason with its count, per criterion and estimator.

Plots (:mod:`dynid_env.suite.plots`): ``tradeoff.png``, ``estimates.png``, ``error_vs_noise.png``.
"""

from __future__ import annotations

import csv
import io
import json
import platform
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from dynid_env.files import write_text
from dynid_env.suite.cells import stable_seed
from dynid_env.suite.stats import bootstrap, calibration

__all__ = ["ZERO_TRUTH", "group_estimates", "rank_groups", "failure_reasons", "write_report"]


def _fmt(x, digits: int = 4) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    return f"{x:.{digits}g}"


def _markdown(header: list[str], rows: list[list], title: str, intro: str = "") -> str:
    lines = [f"## {title}", ""] + ([intro, ""] if intro else [])
    lines += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_fmt(v) if v is None or isinstance(v, float) else str(v).replace("|", "\\|")
                                for v in r) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _write_table(out: Path, stem: str, header: list[str], rows: list[list], title: str, intro: str = "") -> None:
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows([[("" if v is None else v) for v in r] for r in rows])
    write_text(out / f"{stem}.csv", buf.getvalue())
    write_text(out / f"{stem}.md", _markdown(header, rows, title, intro))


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
    groups = defaultdict(lambda: {"theta": [], "std": [], "trials": [], "failed": [], "env": Counter()})
    for r in records:
        if r.get("kind") != "estimate" or "estimator" not in r:
            continue
        g = groups[(r["criterion"], r["estimator"], r["noise"], r["assumed"])]
        g["env"][str(r.get("env"))] += 1
        if r["status"] == "ok":
            g["theta"].append(r["theta"])
            g["trials"].append(r.get("trial"))
            g["std"].append(r.get("std"))
        else:
            g["failed"].append(r.get("error", "?"))
    summary = []
    for (crit, est, level, assumed), g in sorted(groups.items()):
        theta = np.array(g["theta"]) if g["theta"] else np.empty((0, len(names)))
        item = {"criterion": crit, "estimator": est, "noise": list(spec.levels[level]), "noise_index": level,
                "assumed_index": assumed, "assumed": spec.assumed[assumed] if spec.assumed[assumed] == "true" else list(spec.assumed[assumed]),
                "n_ok": int(theta.shape[0]), "n_failed": len(g["failed"]), "errors": sorted(set(g["failed"]))[:5],
                "failures": dict(Counter(g["failed"]).most_common()), "environments": dict(g["env"])}
        if theta.shape[0]:
            # reported std only when every ok trial reported one (else calibration is undefined)
            stds = np.array(g["std"], dtype=float) if all(v is not None for v in g["std"]) else None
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
                        reported_std=np.mean(stds, axis=0).tolist() if stds is not None else None,
                        **calibration(theta, stds, truth), trials=list(g["trials"]), rel_errors=rel_err.tolist())
        summary.append(item)
    return summary


def _label(values) -> str:
    return "true" if values == "true" else "(" + ", ".join(_fmt(v) for v in values) + ")"


def rank_groups(spec, groups, *, n_boot: int | None = None) -> list[dict]:
    """Per (noise level, assumed Sigma): the groups ranked by mean relative error, with bootstrap
    95 % CIs and the paired difference to the baseline (``spec.split_baseline()``).

    Returns one dict per table: ``noise_index``, ``assumed_index``, ``baseline`` and ``rows``
    (``rank``, ``criterion``, ``estimator``, ``value``, ``ci``, ``diff``, ``diff_ci``,
    ``verdict`` -- "baseline", "better", "worse" or "not distinguishable" --, calibration, counts).
    """
    kw = {} if n_boot is None else {"n_boot": n_boot}
    base_crit, base_est = spec.split_baseline()
    tables = []
    by_table = defaultdict(list)
    for g in groups:
        by_table[(g["noise_index"], g.get("assumed_index", 0))].append(g)
    for (level, a), gs in sorted(by_table.items()):
        trials = sorted({t for g in gs if g["n_ok"] for t in g["trials"] if t is not None})
        pos = {t: i for i, t in enumerate(trials)}
        data = {}
        for g in gs:
            if not g["n_ok"] or not trials:
                continue
            rel = np.full((len(trials), len(g["rel_errors"][0])), np.nan)
            for t, row in zip(g["trials"], g["rel_errors"]):
                if t is not None:
                    rel[pos[t]] = row
            data[(g["criterion"], g["estimator"])] = rel
        base = (base_crit, base_est) if (base_crit, base_est) in data else None
        stats = bootstrap(data, base, stable_seed(spec.seed, "bootstrap", level, a), **kw)
        rows = []
        for g in gs:
            gid = (g["criterion"], g["estimator"])
            st = stats.get(gid, {"value": None, "ci": [None, None], "diff": None, "diff_ci": [None, None]})
            if gid == base:
                verdict = "baseline"
            elif st["diff_ci"][0] is None:
                verdict = "-"
            elif st["diff_ci"][1] < 0:
                verdict = "better"
            elif st["diff_ci"][0] > 0:
                verdict = "worse"
            else:
                verdict = "not distinguishable"
            rows.append({"criterion": g["criterion"], "estimator": g["estimator"], **st, "verdict": verdict,
                         "std_ratio": g.get("std_ratio"), "coverage95": g.get("coverage95"),
                         "n_ok": g["n_ok"], "n_failed": g["n_failed"]})
        rows.sort(key=lambda r: (r["value"] is None, r["value"] if r["value"] is not None else 0.0,
                                 r["criterion"], r["estimator"]))
        for i, r in enumerate(rows, 1):
            r["rank"] = i if r["value"] is not None else None
        tables.append({"noise_index": level, "noise": list(spec.levels[level]), "assumed_index": a,
                       "assumed": gs[0]["assumed"], "baseline": f"{base_crit}+{base_est}",
                       "baseline_present": base is not None, "rows": rows})
    return tables


def failure_reasons(records) -> list[dict]:
    """Every distinct failure reason with its count, per kind, criterion and estimator (most first)."""
    counts = Counter((r.get("kind", "?"), r.get("criterion", "?"), r.get("estimator", "-"),
                      str(r.get("error", "?"))[:300]) for r in records if r.get("status") != "ok")
    return [{"kind": k, "criterion": c, "estimator": e, "reason": why, "count": n}
            for (k, c, e, why), n in sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))]


def _environments(run) -> dict:
    counts = Counter(str(r.get("env")) for r in run.records)
    envs = {}
    for env_id, n in sorted(counts.items()):
        detail = (run.environments or {}).get(env_id)
        envs[env_id] = {"cells": n, **(detail if detail else {"note": "not recorded (an older dynid-env)"})}
    return envs


def write_report(run) -> dict:
    """Write tables, plots and ``summary.json`` for a :class:`SuiteRun`; returns the summary."""
    from dynid_env.identification.identify import resolve_model
    from dynid_env.suite.plots import write_plots

    spec, out = run.spec, run.out_dir
    model = resolve_model(spec.robot, spec.model)
    truth, names = np.asarray(model.theta), list(model.param_names)
    designs = [r for r in run.records if r.get("kind") == "design"]
    groups = group_estimates(spec, run.records, truth, names)
    ranking = rank_groups(spec, groups)
    failures = failure_reasons(run.records)

    crit_names = sorted({k for d in designs if d.get("status") == "ok" for k in d["criteria"]})
    _write_table(out, "designs", ["criterion", "status"] + crit_names,
                 [[d["criterion"], d["status"]] + [d.get("criteria", {}).get(k) for k in crit_names] for d in designs],
                 "Criterion values at each criterion's optimum")

    rank_rows = []
    for tab in ranking:
        for r in tab["rows"]:
            rank_rows.append([_label(tab["noise"]), _label(tab["assumed"]), r["rank"] if r["rank"] else "-",
                              r["criterion"], r["estimator"], r["value"], r["ci"][0], r["ci"][1], r["diff"],
                              r["diff_ci"][0], r["diff_ci"][1], r["verdict"], r["std_ratio"], r["coverage95"],
                              r["n_ok"], r["n_failed"]])
    base_txt = ranking[0]["baseline"] if ranking else spec.baseline
    _write_table(out, "ranking", ["noise", "assumed Sigma", "rank", "criterion", "estimator", "mean err%",
                                  "CI low", "CI high", "diff vs baseline", "diff CI low", "diff CI high", "verdict",
                                  "std ratio", "coverage95%", "ok", "failed"], rank_rows,
                 "Which is best? Ranking by mean relative error",
                 f"Mean relative error (%) with a bootstrap 95 % CI over trials; the difference to the baseline "
                 f"`{base_txt}` is paired (same resampled trials), and the verdict says whether its CI excludes 0. "
                 "std ratio = reported std / empirical std across trials (1 = calibrated); coverage95 = share of "
                 "95 % intervals that hold the truth (95 % = calibrated).")

    rows_est, rows_acc = [], []
    for g in groups:
        noise, assumed = _label(g["noise"]), _label(g["assumed"])
        base = [g["criterion"], g["estimator"], noise, assumed, g["n_ok"], g["n_failed"]]
        if g["n_ok"]:
            rows_est.append(base + [f"{m:.4g} ({100 * s / abs(m):.2g}%)" if np.isfinite(s) and m else f"{m:.4g}"
                                    for m, s in zip(g["mean"], g["empirical_std"])])
            rows_acc.append(base + [None if v is None else float(v) for v in g["rel_rmse_percent"]]
                            + [g["mean_rel_rmse_percent"], g.get("std_ratio"), g.get("coverage95")])
        else:
            rows_est.append(base + ["-"] * len(names))
            rows_acc.append(base + [None] * (len(names) + 3))
    head = ["criterion", "estimator", "noise", "assumed Sigma", "ok", "failed"]
    _write_table(out, "estimates", head + names, rows_est,
                 "Mean estimates over trials (empirical std in % of the mean)")
    _write_table(out, "accuracy", head + [f"{n} err%" for n in names] + ["mean err%", "std ratio", "coverage95%"],
                 rows_acc, "Relative RMS error w.r.t. the truth, % (over trials)")
    _write_table(out, "failures", ["kind", "criterion", "estimator", "count", "reason"],
                 [[f["kind"], f["criterion"], f["estimator"], f["count"], f["reason"]] for f in failures],
                 "Failures: every reason with its count")
    plots = write_plots(out, designs, groups, ranking, names)
    environments = _environments(run)
    summary = {
        "suite": spec.to_dict(), "fingerprint": spec.fingerprint(), "versions": _versions(spec),
        "environment_id": run.environment_id, "environments": environments,
        "mixed_environments": len(environments) > 1,
        "truth": dict(zip(names, truth.tolist())), "designs": designs,
        "groups": [{k: v for k, v in g.items() if k not in ("rel_errors", "trials")} for g in groups],
        "ranking": ranking, "failures": failures,
        "cells": len(run.records), "failed": len(run.failed), "computed": run.computed, "reused": run.reused,
        "complete": run.complete, "notes": list(run.notes), "wall_time": run.wall_time, "plots": plots,
    }
    write_text(out / "summary.json", json.dumps(summary, indent=2, default=float))
    md = [f"# Suite {spec.name!r}", "", f"{len(run.records)} cells, {len(run.failed)} failed; "
          f"robot {spec.robot} ({spec.model} parameters), source {spec.source}, {spec.trials} trials.", ""]
    if not run.complete:
        md += [f"**Partial run**: {len(run.records)} of {spec.n_cells} cells (`--resume` goes on).", ""]
    if len(environments) > 1:
        md += ["**Mixed results**: the cells come from " + ", ".join(
            f"{n['cells']} cells of environment {k}" for k, n in environments.items())
            + " (package versions and plugin code in summary.json).", ""]
    for stem in ("ranking", "designs", "estimates", "accuracy") + (("failures",) if failures else ()):
        md.append((out / f"{stem}.md").read_text())
    md += [f"![{p}]({p})" for p in plots]
    write_text(out / "report.md", "\n".join(md) + "\n")
    return summary
