r"""Noise characterisation (paper section 4.2, Figure 4).

An ordinary least-squares fit on a random, non-optimised trajectory leaves
per-joint torque residuals whose variances

.. math:: \hat\sigma_j^2 = \frac{1}{M - N/n}\sum_k \big(\tau_{j}(k) - \phi_j(k)\hat p_{LS}\big)^2

become the weights of WLS and the :math:`\Sigma` of the F2 criterion
(the paper finds :math:`\sigma_1^2 = 5.0832`, :math:`\sigma_2^2 = 0.0499` N²m²).
Use raw samples (no averaging, no torque filter) so the variances describe one
sample; :func:`dynid_env.identification.identify.identify` divides them by the number of
averaged periods.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynid_env.figures import finish_figure
from dynid_env.processing.pipeline import ProcessedData, ProcessingSettings, process_recording

__all__ = ["NoiseCharacterisation", "characterise_noise", "plot_noise", "raw_settings"]


def raw_settings(period: float | None = None) -> ProcessingSettings:
    """Processing for noise characterisation: raw torques, reference derivatives, no averaging."""
    return ProcessingSettings(period=period, average=False, cutoff_hz=None, derivative="reference")


@dataclass
class NoiseCharacterisation:
    """Result of :func:`characterise_noise`.

    ``sigma2`` (n_dof,) per-joint residual variances (N²m²), ``theta`` the LS
    estimate, ``t`` (M,), ``tau`` / ``tau_pred`` / ``residuals`` (M, n_dof).
    """

    sigma2: np.ndarray
    theta: np.ndarray
    param_names: list
    t: np.ndarray
    tau: np.ndarray
    tau_pred: np.ndarray
    residuals: np.ndarray
    processing: ProcessingSettings

    def to_dict(self) -> dict:
        return {"sigma2": [float(x) for x in self.sigma2], "theta": [float(x) for x in self.theta],
                "param_names": list(self.param_names), "n_samples": int(self.t.size),
                "processing": self.processing.to_dict()}


def characterise_noise(recording, model, settings: ProcessingSettings | None = None, *, reference=None,
                       host=None) -> NoiseCharacterisation:
    """LS fit on a (random-trajectory) recording -> per-joint residual variances.

    ``recording`` is a :class:`~dynid_env.experiment.recording.Recording` or :class:`ProcessedData`.
    """
    from dynid_env.identification.identify import build_data

    p = recording if isinstance(recording, ProcessedData) else process_recording(
        recording, settings or raw_settings(), reference=reference)
    data = build_data(model, p)
    if host is None:
        from dynid_env.plugins import get_host

        host = get_host()
    est = host.estimators.get("ols")().fit(data)
    n = model.n_dof
    pred = est.predict(data).reshape(-1, n)
    return NoiseCharacterisation(sigma2=est.sigma2_, theta=est.theta_, param_names=list(data.param_names), t=p.t,
                                 tau=p.tau, tau_pred=pred, residuals=p.tau - pred, processing=p.settings)


def plot_noise(nc: NoiseCharacterisation, path, *, title: str = "Random trajectory: LS fit for the noise model"):
    """Figure 4: measured vs LS-predicted torque and the residual with its std, per joint (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = nc.tau.shape[1]
    fig, axes = plt.subplots(n, 2, figsize=(11, 2.6 * n), squeeze=False, sharex=True)
    for j in range(n):
        ax = axes[j, 0]
        ax.plot(nc.t, nc.tau[:, j], lw=0.6, label="measured")
        ax.plot(nc.t, nc.tau_pred[:, j], lw=0.9, label="LS prediction")
        ax.set_ylabel(f"tau{j + 1} (N m)")
        ax.legend(loc="upper right", fontsize=7)
        ax = axes[j, 1]
        ax.plot(nc.t, nc.residuals[:, j], lw=0.5, color="C3")
        s = float(np.sqrt(nc.sigma2[j]))
        ax.axhline(s, color="k", lw=0.6, ls="--")
        ax.axhline(-s, color="k", lw=0.6, ls="--")
        ax.set_ylabel(f"residual {j + 1} (N m)")
        ax.set_title(f"sigma{j + 1}^2 = {nc.sigma2[j]:.4g} N^2 m^2", fontsize=8)
    return finish_figure(fig, axes, title, path)
