r"""The paper's figures computed the paper's way, beside the project's own: the helpers of Tables 4 and 6.

Three things make a simulated figure comparable with one the paper prints:

* **Processed torque** (Table 6).  The paper's RMS are on torque after averaging ``K`` periods and
  the 5 Hz zero-phase Butterworth (its F4 column is the square root of the residual variances it
  states after processing, (0.0516, 0.0161) N²m²).  White sensor noise of variance
  :math:`\sigma_j^2` per raw sample leaves, after both,

  .. math::

      \sigma_{j,\mathrm{proc}}^2 = \frac{g\,\sigma_j^2}{K}, \qquad
      g = \frac1M \sum_{k=0}^{M-1} \bigl|H(e^{2\pi i k/M})\bigr|^4,

  with :math:`H` the Butterworth's transfer function (``filtfilt`` applies :math:`|H|^2`, the
  noise power goes through it squared) and ``M`` the samples of one averaged period, filtered as a
  periodic signal (:func:`filter_noise_gain`).  For 2nd order, 5 Hz at 100 Hz, :math:`g \approx
  0.083` (the analogue value :math:`3\pi f_c / (4\sqrt2 f_s)`).  :func:`noise_only_rms` gives
  the RMS a perfect model would leave: :math:`\sqrt{\sigma_j^2}` raw,
  :math:`\sqrt{g\sigma_j^2/K}` processed.
* **The paper's standard deviations** (Table 4).  Its relative standard deviations (about 1.4 %)
  are reproduced by using as :math:`\Sigma` the residual variances *after* processing, divided
  once more by the number of periods (:func:`recipe_covariance`).  Processing has already divided
  the noise by ``K`` (and by ``1/g``); dividing again counts the averaging twice, so the recipe's
  standard deviations are about :math:`\sqrt{g/K}` of the estimator's on an exact model.
* **The abstract's statistics** (:func:`abstract_statistics`): "the mean relative standard
  deviation was 0.04 and 0.3 lower than in F1 and F3" is
  :math:`\bar\sigma_{F1} - \bar\sigma_{F4}` and :math:`\bar\sigma_{F3} - \bar\sigma_{F4}` of
  Table 4's means (1.41 - 1.37, 1.67 - 1.37); "the average of RMS is 0.038" is the mean over the
  joints of Table 6's validation minus F4 RMS ((0.235 - 0.227 + 0.195 - 0.127) / 2).
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError

__all__ = ["filter_noise_gain", "rms_sampling_spread", "noise_only_rms", "recipe_covariance", "relative_std", "abstract_statistics",
           "PAPER_ABSTRACT", "ABSTRACT_FORMULAS"]

#: the abstract's three figures
PAPER_ABSTRACT = {"mean_rel_std_F1_minus_F4": 0.04, "mean_rel_std_F3_minus_F4": 0.3,
                  "mean_rms_validation_minus_F4": 0.038}
#: what each of them compares
ABSTRACT_FORMULAS = {
    "mean_rel_std_F1_minus_F4": "mean_i sigma_i(F1) - mean_i sigma_i(F4), Table 4 (%)",
    "mean_rel_std_F3_minus_F4": "mean_i sigma_i(F3) - mean_i sigma_i(F4), Table 4 (%)",
    "mean_rms_validation_minus_F4": "mean_j [RMS_j(validation) - RMS_j(F4)], Table 6 (N m)",
}


def filter_noise_gain(fs: float, cutoff_hz: float, order: int, n_samples: int) -> float:
    r"""Variance gain :math:`g` of the zero-phase Butterworth on white noise over one period.

    ``filtfilt`` of a periodic signal of ``n_samples`` is (up to the transients the 3-fold
    extension removes) the circular filter with frequency response :math:`|H|^2`, so white noise
    of variance :math:`s^2` comes out with variance :math:`g s^2`,
    :math:`g = \frac1M\sum_k |H(e^{2\pi ik/M})|^4`.
    """
    import scipy.signal as ss

    if not 0 < cutoff_hz < 0.5 * fs:
        raise InputError(f"cutoff_hz must be in (0, {0.5 * fs:g}) Hz, got {cutoff_hz!r}")
    if int(n_samples) < 2 or int(order) < 1:
        raise InputError(f"n_samples must be >= 2 and order >= 1, got {n_samples!r}, {order!r}")
    sos = ss.butter(int(order), cutoff_hz, btype="low", fs=fs, output="sos")
    _, h = ss.sosfreqz(sos, worN=int(n_samples), whole=True)
    return float(np.mean(np.abs(h) ** 4))


def rms_sampling_spread(fs: float, cutoff_hz: float, order: int, n_samples: int) -> float:
    r"""Relative standard deviation of the RMS of one period of filtered white noise.

    The filtered samples are correlated; over one period of ``M`` samples the sample variance
    has relative variance :math:`2\sum_k \rho_k^2 / M` with
    :math:`\sum_k \rho_k^2 = \overline{|H|^8} / g^2` (Parseval), so the RMS scatters by
    :math:`\sqrt{\overline{|H|^8} / (2 M g^2)}` - about 5 % for one 2000-sample period at 5 Hz /
    100 Hz, whatever ``K``: a single run's processed RMS is within 10 % of its expectation about
    95 % of the time.
    """
    import scipy.signal as ss

    g = filter_noise_gain(fs, cutoff_hz, order, n_samples)
    sos = ss.butter(int(order), cutoff_hz, btype="low", fs=fs, output="sos")
    _, h = ss.sosfreqz(sos, worN=int(n_samples), whole=True)
    return float(np.sqrt(np.mean(np.abs(h) ** 8) / (2 * int(n_samples) * g * g)))


def noise_only_rms(sigma2, *, n_periods: int = 1, gain: float = 1.0) -> np.ndarray:
    r"""RMS a perfect model leaves on white noise of per-sample variances ``sigma2`` (n_dof,):
    :math:`\sqrt{g\sigma_j^2/K}` (raw samples: ``n_periods=1, gain=1``)."""
    s2 = np.asarray(sigma2, dtype=float)
    if int(n_periods) < 1 or not gain > 0:
        raise InputError(f"n_periods must be >= 1 and gain > 0, got {n_periods!r}, {gain!r}")
    return np.sqrt(gain * s2 / int(n_periods))


def recipe_covariance(W, residuals, n_dof: int, n_periods: int, sigma2_post=None):
    r"""The paper's covariance: :math:`(W^T \Sigma_r^{-1} W)^{-1}`, :math:`\Sigma_r = \hat\sigma^2_{post}/K`.

    Parameters
    ----------
    W : (n_samples * n_dof, N) the processed (filtered, averaged) observation matrix
    residuals : (n_samples * n_dof,) processed torque minus ``W @ theta``
    n_periods : K, the periods averaged
    sigma2_post : (n_dof,), optional
        Post-processing residual variances to use instead of those of ``residuals`` (e.g. the
        paper's stated (0.0516, 0.0161)).

    Returns
    -------
    cov : (N, N), sigma2_post : (n_dof,)
    """
    from dynid_env.plugins.estimator import per_joint_variance

    W = np.asarray(W, dtype=float)
    if sigma2_post is None:
        sigma2_post = per_joint_variance(np.asarray(residuals, dtype=float), n_dof, W.shape[1])
    s2 = np.asarray(sigma2_post, dtype=float)
    if s2.shape != (n_dof,):
        raise InputError(f"expected sigma2_post of shape ({n_dof},), got {s2.shape}")
    w = 1.0 / np.tile(s2 / int(n_periods), W.shape[0] // n_dof)
    return np.linalg.inv(W.T @ (W * w[:, None])), s2


def relative_std(cov, theta) -> np.ndarray:
    """100 * sqrt(diag(cov)) / |theta|, in % (the estimators' ``rel_std_``)."""
    std = np.sqrt(np.clip(np.diag(np.asarray(cov, dtype=float)), 0.0, None))
    theta = np.asarray(theta, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(theta != 0, 100.0 * std / np.abs(theta), np.inf)


def abstract_statistics(mean_rel_std: dict, rms_identification, rms_validation) -> dict:
    """The abstract's three figures from a Table 4 (``{"F1": mean %, "F3": ..., "F4": ...}``) and a
    Table 6 (RMS per joint on the F4 and on the validation trajectory); see :data:`ABSTRACT_FORMULAS`."""
    missing = [k for k in ("F1", "F3", "F4") if k not in mean_rel_std]
    if missing:
        raise InputError(f"mean_rel_std needs the criteria {missing}; got {sorted(mean_rel_std)}")
    rid, rval = np.asarray(rms_identification, dtype=float), np.asarray(rms_validation, dtype=float)
    if rid.shape != rval.shape:
        raise InputError(f"rms_identification and rms_validation differ in shape: {rid.shape} vs {rval.shape}")
    return {"mean_rel_std_F1_minus_F4": float(mean_rel_std["F1"] - mean_rel_std["F4"]),
            "mean_rel_std_F3_minus_F4": float(mean_rel_std["F3"] - mean_rel_std["F4"]),
            "mean_rms_validation_minus_F4": float(np.mean(rval - rid))}
