"""The plots of a suite report, readable at a glance: one panel per criterion, legends outside
the axes, at most :data:`MAX_LEGEND` entries per axis, error bars from the bootstrap CIs.

* ``tradeoff.png`` -- F1 vs F2 of every design start, per criterion;
* ``estimates.png`` -- distribution of each estimator's relative errors, one panel per criterion
  (first noise level);
* ``error_vs_noise.png`` -- mean relative error with its 95 % CI vs noise level, one panel per
  criterion, one line per estimator (x assumed Sigma).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["MAX_LEGEND", "write_plots"]

#: legend entries per axis; beyond this the extra series are drawn but named in the title only
MAX_LEGEND = 8


def _fmt(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}g}"


def _series_label(g) -> str:
    sigma = "" if g["assumed"] == "true" else f" (Sigma {', '.join(_fmt(v) for v in g['assumed'])})"
    return f"{g['estimator']}{sigma}"


def _legend(ax, n: int) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return
    ax.legend(handles[:MAX_LEGEND], labels[:MAX_LEGEND], fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0),
              borderaxespad=0.0, title=None if len(handles) <= MAX_LEGEND else f"first {MAX_LEGEND} of {len(handles)}")


def _save(fig, path: Path, dpi: int) -> None:
    from dynid_env.files import atomic_write

    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=dpi, bbox_inches="tight", format="png")


def write_plots(out: Path, designs, groups, ranking, names) -> list[str]:
    """Write the report's plots into ``out``; returns the file names written."""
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
        _legend(ax, len(ok))
        _save(fig, out / "tradeoff.png", 120)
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
                    box.set_facecolor(f"C{k % 10}")
                ax.plot([], [], color=f"C{k % 10}", lw=6, label=_series_label(g))
            ax.axhline(0, color="k", lw=0.5)
            ax.set_xticks(np.arange(len(names)), names)
            ax.set_ylabel("relative error %")
            ax.set_title(f"criterion {crit}: estimates over trials (first noise level)")
            _legend(ax, len(gs))
        _save(fig, out / "estimates.png", 110)
        plt.close(fig)
        written.append("estimates.png")
    levels = sorted({g["noise_index"] for g in groups})
    if len(levels) > 1:
        ci = {(t["noise_index"], t["assumed_index"], r["criterion"], r["estimator"]): r
              for t in ranking for r in t["rows"]}
        labels = {g["noise_index"]: "(" + ", ".join(_fmt(v) for v in g["noise"]) + ")" for g in groups}
        crits = sorted({g["criterion"] for g in groups})
        ncol = min(len(crits), 2)
        nrow = -(-len(crits) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol + 1.8, 3.6 * nrow), squeeze=False, sharey=True)
        for ax, crit in zip(axes.flat, crits):
            series = sorted({(g["estimator"], g["assumed_index"]) for g in groups if g["criterion"] == crit})
            for k, (est, a) in enumerate(series):
                pts = []
                for g in groups:
                    if (g["criterion"], g["estimator"], g["assumed_index"]) != (crit, est, a) or not g["n_ok"]:
                        continue
                    r = ci.get((g["noise_index"], a, crit, est), {})
                    v, (lo, hi) = r.get("value"), r.get("ci", [None, None])
                    if v is not None:
                        pts.append((g["noise_index"], v, v - (lo if lo is not None else v),
                                    (hi if hi is not None else v) - v, _series_label(g)))
                if not pts:
                    continue
                pts.sort()
                x = np.array([p[0] for p in pts]) + (k - (len(series) - 1) / 2) * 0.06  # dodge the bars
                ax.errorbar(x, [p[1] for p in pts], yerr=[[p[2] for p in pts], [p[3] for p in pts]], marker="o",
                            capsize=3, color=f"C{k % 10}", label=pts[0][4])
            ax.set_xticks(levels, [labels[i] for i in levels], fontsize=7)
            ax.set_title(f"criterion {crit}")
            ax.set_xlabel("true noise variances per joint")
            ax.set_yscale("log")
            ax.grid(True, which="both", alpha=0.3)
            _legend(ax, len(series))
        for ax in axes.flat[len(crits):]:
            ax.set_visible(False)
        for ax in axes[:, 0]:
            ax.set_ylabel("mean relative error % (95 % CI)")
        fig.tight_layout()
        _save(fig, out / "error_vs_noise.png", 110)
        plt.close(fig)
        written.append("error_vs_noise.png")
    return written
