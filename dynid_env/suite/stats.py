r"""Which (criterion, estimator) is best, and how sure is that: the statistics of a suite report.

The accuracy measure of a group of trials is the **mean relative error**

.. math::  E = \frac{100}{|J|} \sum_{j \in J} \sqrt{\frac{1}{n} \sum_{k=1}^{n}
           \Big(\frac{\hat\theta_{kj} - \theta_j}{|\theta_j|}\Big)^2}  \quad [\%]

over the parameters :math:`J` whose truth is not zero and the :math:`n` trials.  Its 95 %
confidence interval is a percentile bootstrap that resamples *trials* (seeded, so a report
is reproducible).  Two groups of one table are compared **paired**: the same resampled trial
indices for both, so that trial-to-trial variation common to both (the same simulated data
for every estimator of a criterion) cancels in the difference.

Calibration says whether an estimator's reported uncertainty can be trusted:

* ``std_ratio`` -- the geometric mean over parameters of (mean reported std / empirical std
  of the estimates across trials): 1 is calibrated, 0.1 means the estimator claims ten times
  the precision it has;
* ``coverage95`` -- the share (%) of (trial, parameter) pairs whose interval
  :math:`\hat\theta \pm 1.96\,\hat\sigma` holds the truth: 95 % when calibrated.
"""

from __future__ import annotations

import numpy as np

__all__ = ["N_BOOTSTRAP", "mean_rel_error", "bootstrap", "calibration"]

#: bootstrap resamples per table
N_BOOTSTRAP = 2000


def _nanmean(x: np.ndarray, axis: int) -> np.ndarray:
    ok = np.isfinite(x)
    n = ok.sum(axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, np.where(ok, x, 0.0).sum(axis=axis) / np.maximum(n, 1), np.nan)


def mean_rel_error(rel: np.ndarray, idx: np.ndarray | None = None) -> np.ndarray:
    """:math:`E` (%) of ``rel`` (n_trials, n_params; NaN rows = failed trials, NaN columns =
    zero truth) for every row of ``idx`` (n_resamples, n_trials) of trial indices, or for all
    trials when ``idx`` is None (then a 0-d array)."""
    sq = rel ** 2 if idx is None else (rel ** 2)[idx]
    rms = np.sqrt(_nanmean(sq, axis=-2))
    cols = ~np.all(np.isnan(rel), axis=0)
    if not cols.any():
        return np.full(() if idx is None else idx.shape[0], np.nan)
    return 100 * _nanmean(rms[..., cols], axis=-1)


def bootstrap(table: dict, baseline, seed: int, n_boot: int = N_BOOTSTRAP) -> dict:
    """Point value, 95 % CI and paired difference against ``baseline`` for each group of one table.

    ``table`` maps a group id to ``rel`` (n_trials, n_params), rows aligned by trial (NaN row:
    that trial failed); ``baseline`` is one of its ids or None.  Returns, per id,
    ``{"value", "ci": [lo, hi], "diff", "diff_ci": [lo, hi]}`` (``diff`` = value - baseline's;
    None for the baseline itself or without one).
    """
    if not table:
        return {}
    n = next(iter(table.values())).shape[0]
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, n, size=(n_boot, n))
    boot = {gid: mean_rel_error(rel, idx) for gid, rel in table.items()}
    point = {gid: float(mean_rel_error(rel)) for gid, rel in table.items()}
    out = {}
    for gid in table:
        b = boot[gid]
        finite = b[np.isfinite(b)]
        ci = [float(v) for v in np.percentile(finite, [2.5, 97.5])] if finite.size else [None, None]
        item = {"value": point[gid] if np.isfinite(point[gid]) else None, "ci": ci, "diff": None, "diff_ci": [None, None]}
        if baseline is not None and baseline in table and gid != baseline:
            d = b - boot[baseline]
            d = d[np.isfinite(d)]
            if d.size and np.isfinite(point[gid]) and np.isfinite(point[baseline]):
                item["diff"] = point[gid] - point[baseline]
                item["diff_ci"] = [float(v) for v in np.percentile(d, [2.5, 97.5])]
        out[gid] = item
    return out


def calibration(theta: np.ndarray, std: np.ndarray | None, truth: np.ndarray) -> dict:
    """``{"std_ratio", "coverage95"}`` of estimates ``theta`` (n, p) with reported ``std`` (n, p)."""
    if std is None or theta.shape[0] < 2 or std.shape != theta.shape:
        return {"std_ratio": None, "coverage95": None}
    emp = theta.std(axis=0, ddof=1)
    rep = std.mean(axis=0)
    good = (emp > 0) & (rep > 0) & np.isfinite(emp) & np.isfinite(rep)
    ratio = float(np.exp(np.mean(np.log(rep[good] / emp[good])))) if good.any() else None
    inside = np.abs(theta - truth) <= 1.96 * std
    return {"std_ratio": ratio, "coverage95": float(100 * inside.mean())}
