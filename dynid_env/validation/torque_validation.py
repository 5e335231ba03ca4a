r"""Model validation (paper section 5, Table 6, Figures 7 and 8).

The identified parameters predict the torques of a *different* trajectory from
its measured positions, :math:`\hat\tau(k) = \phi(q_m(k), \dot q(k), \ddot q(k))\hat p`,
and the per-joint RMS of the residual

.. math:: \mathrm{RMS}_j = \sqrt{\tfrac1M \sum_k (\tau_{m,j}(k) - \hat\tau_j(k))^2}

measures what the model leaves unexplained.  On raw samples of a perfect
model that is the torque-sensor noise std.  The relative error
:math:`\|r\| / \|\tau_m\|`, overall and per joint, compares arms and joints
of different torque scales.

A real log has no reference trajectory: :func:`log_validation_settings` takes
velocities and accelerations from the identification's own processing (filtered
position, or the measured velocity) and compares the raw or the filtered torque.
A window of the recording (``window=(start, end)``) is sliced from the log
processed whole, so its edges carry no filter transient.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynid_env.errors import InputError
from dynid_env.figures import finish_figure
from dynid_env.processing.pipeline import ProcessedData, ProcessingSettings, process_recording

__all__ = ["ValidationResult", "validate_model", "validation_settings", "log_validation_settings", "plot_torques"]


def validation_settings(period: float | None = None) -> ProcessingSettings:
    """Raw samples: no averaging, no torque filter, velocities/accelerations from the reference."""
    return ProcessingSettings(period=period, average=False, cutoff_hz=None, derivative="reference")


def log_validation_settings(identification: ProcessingSettings, *, raw: bool = True,
                            derivative: str | None = None) -> ProcessingSettings:
    """For a recording without a reference: the identification's processing without averaging;
    ``raw=True`` leaves the torque (and so the prediction) unfiltered, the kinematics as identified.
    ``derivative`` overrides the identification's (whose ``"fft"`` needs averaging: it becomes
    ``"numerical"``)."""
    d = dict(identification.to_dict(), average=False, skip_periods=0, period=None)
    d["derivative"] = derivative or ("numerical" if d["derivative"] == "fft" else d["derivative"])
    if raw:
        d["filter_torque"] = False
    return ProcessingSettings.from_dict(d)


@dataclass
class ValidationResult:
    """``rms`` (n_dof,) in N m; ``t`` (M,), ``q``, ``tau``, ``tau_pred``, ``residuals`` (M, n_dof);
    ``span`` the window validated, ``(t_first, t_last + dt)`` in s."""

    rms: np.ndarray
    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    tau_pred: np.ndarray
    residuals: np.ndarray
    processing: ProcessingSettings
    span: tuple[float, float] | None = None

    @property
    def relative_error(self) -> float:
        """``||r|| / ||tau||`` over every joint and sample."""
        return float(np.linalg.norm(self.residuals) / np.linalg.norm(self.tau))

    @property
    def relative_error_per_joint(self) -> np.ndarray:
        """``||r_j|| / ||tau_j||`` per joint (n_dof,)."""
        return np.linalg.norm(self.residuals, axis=0) / np.linalg.norm(self.tau, axis=0)

    def table(self, label: str = "validation") -> str:
        rel = self.relative_error_per_joint
        rows = [f"| joint | RMS {label} (N m) | relative error (%) |", "|---|---:|---:|"]
        rows += [f"| joint{j + 1} | {r:.4g} | {100 * e:.3g} |" for j, (r, e) in enumerate(zip(self.rms, rel))]
        rows.append(f"| all | {float(np.sqrt(np.mean(self.residuals ** 2))):.4g} | {100 * self.relative_error:.3g} |")
        return "\n".join(rows)

    def to_dict(self) -> dict:
        return {"rms": [float(x) for x in self.rms], "n_samples": int(self.t.size),
                "relative_error": self.relative_error,
                "relative_error_per_joint": [float(x) for x in self.relative_error_per_joint],
                "window": None if self.span is None else [float(x) for x in self.span],
                "processing": self.processing.to_dict()}


def validate_model(model, theta, recording, settings: ProcessingSettings | None = None, *,
                   reference=None, window=None) -> ValidationResult:
    """Predict the torques of ``recording`` with ``theta`` and report the RMS residual per joint.

    Parameters
    ----------
    model : linear model whose ``param_names`` match ``theta``
    theta : (N,) identified parameters
    recording : Recording or ProcessedData (processed with ``settings``, default :func:`validation_settings`)
    window : (start, end) in s, optional: validate on the samples with ``start <= t < end`` only,
        sliced from the recording processed whole.
    """
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (len(model.param_names),):
        raise InputError(f"expected theta of shape ({len(model.param_names)},) for {model.param_names}, got {theta.shape}")
    p = recording if isinstance(recording, ProcessedData) else process_recording(
        recording, settings or validation_settings(), reference=reference)
    if window is not None:
        p = p.window(*window)
    # A filtered measured torque is compared with an equally filtered prediction (filtered over the
    # whole processed series, then sliced).
    pred = p.filtered_regressor(model) @ theta
    r = p.tau - pred
    return ValidationResult(rms=np.sqrt(np.mean(r**2, axis=0)), t=p.t, q=p.q, tau=p.tau, tau_pred=pred, residuals=r,
                            processing=p.settings, span=p.span)


def plot_torques(v: ValidationResult, path, *, title: str = "Measured, predicted and residual torques",
                 show_position: bool = False, window: tuple[float, float] | None = None):
    """Figures 7/8: per joint, measured vs predicted torque and the residual (and the measured position) as PNG.

    ``window=(t0, t1)`` plots only that time span (e.g. one period); the RMS in
    the titles is always that of the whole validation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = v.tau.shape[1]
    sel = slice(None) if window is None else (v.t >= window[0]) & (v.t <= window[1])
    if window is not None and not np.any(sel):
        raise InputError(f"window {window} holds no sample (t from {v.t[0]:g} to {v.t[-1]:g} s)")
    t, q, tau, pred, res = v.t[sel], v.q[sel], v.tau[sel], v.tau_pred[sel], v.residuals[sel]
    cols = 3 if show_position else 2
    fig, axes = plt.subplots(n, cols, figsize=(4.2 * cols, 2.6 * n), squeeze=False, sharex=True)
    for j in range(n):
        c = 0
        if show_position:
            axes[j, 0].plot(t, q[:, j], lw=0.8, color="C2")
            axes[j, 0].set_ylabel(f"q{j + 1} (rad)")
            c = 1
        ax = axes[j, c]
        ax.plot(t, tau[:, j], lw=0.6, label="measured")
        ax.plot(t, pred[:, j], lw=0.9, label="predicted")
        ax.set_ylabel(f"tau{j + 1} (N m)")
        ax.legend(loc="upper right", fontsize=7)
        ax = axes[j, c + 1]
        ax.plot(t, res[:, j], lw=0.5, color="C3")
        ax.set_ylabel(f"residual {j + 1} (N m)")
        ax.set_title(f"RMS = {v.rms[j]:.4g} N m", fontsize=8)
    return finish_figure(fig, axes, title, path)
