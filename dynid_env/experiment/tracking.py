"""How well the arm followed its reference, in the units the identification cares about.

Identification with the reference's derivatives (the default for periodic experiments) takes the
motion to be the reference: a tracking error then enters the regressor as a model error.  What
matters is not the error in radians but the torque it stands for, against the noise that is left
after averaging the periods.  :func:`tracking_report` measures, per joint,

* the largest and the RMS position error ``q - q_ref`` (rad);
* the largest velocity error ``dq - dq_ref`` (rad/s) when the recording has velocities;
* the torque the error stands for, ``tau(q, dq, ddq_ref) - tau(q_ref, dq_ref, ddq_ref)``
  (RMS, N m: the position and velocity parts of the model error; without recorded velocities
  ``dq_ref`` stands in for ``dq``).  The velocity part matters on friction-dominated links: a
  light wrist with URDF damping can follow its positions to a few mrad while its velocity error
  is worth newtons through ``Fv (dq - dq_ref)``.  A noisy velocity signal adds its noise through
  the friction too, so on a real log the figure is an upper bound.  The Coulomb term is taken at
  ``dq_ref`` on both sides: a zero crossing a few milliseconds early flips ``Fc sgn(dq)``
  whatever the controller does (and a smooth simulated friction differs from the model's sign
  there anyway), so it says nothing about tracking; and
* a threshold for it: 10 % of the sensor-noise standard deviation left after averaging ``P``
  periods, ``0.1 sigma / sqrt(P)`` (or, without a noise level, 0.1 % of the joint's RMS torque).

A joint above its threshold is ``large``: identify with measured or numerical derivatives
(``dynid identify --derivative measured|numerical``) or tune the controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynid_env.errors import InputError

__all__ = ["TrackingReport", "tracking_report"]


@dataclass(frozen=True)
class TrackingReport:
    """Per-joint tracking figures of one recording (see the module docstring)."""

    q_error_max: np.ndarray
    q_error_rms: np.ndarray
    tau_error_rms: np.ndarray
    threshold: np.ndarray
    basis: str
    dq_error_max: np.ndarray | None = None

    @property
    def large(self) -> np.ndarray:
        """Joints whose tracking error stands for more torque than the threshold."""
        return self.tau_error_rms > self.threshold

    def lines(self, joint_names=None) -> list[str]:
        """What ``dynid collect`` prints: one summary line, then a warning per joint above the threshold."""
        names = list(joint_names) if joint_names is not None else [f"joint {j + 1}" for j in range(self.q_error_max.size)]
        dq = ("" if self.dq_error_max is None
              else f", max |dq - dq_ref| {np.array2string(self.dq_error_max, precision=3)} rad/s")
        out = [f"tracking: max |q - q_ref| {np.array2string(self.q_error_max, precision=3)} rad{dq}, torque it stands "
               f"for (RMS) {np.array2string(self.tau_error_rms, precision=3)} N m (threshold {self.basis})"]
        for j in np.flatnonzero(self.large):
            out.append(f"warning: {names[j]} tracks its reference with an error worth {self.tau_error_rms[j]:.3g} N m "
                       f"(RMS), above {self.threshold[j]:.3g} N m: identify with --derivative measured or numerical "
                       f"rather than the reference's derivatives, or tune the controller")
        return out


def _coulomb_at(model, dq_ref, dq) -> np.ndarray | float:
    """``Fc (sgn(dq_ref) - sgn(dq))``: moves the model's Coulomb term from ``dq`` to ``dq_ref``."""
    if not hasattr(model, "_col") or "FC" not in getattr(model, "per_joint_names", ()):
        return 0.0
    return model.theta[model._col("FC")] * (np.sign(dq_ref) - np.sign(dq))


def tracking_report(recording, model, *, noise_std=None) -> TrackingReport:
    """Tracking figures of ``recording`` (which must carry ``q_ref, dq_ref, ddq_ref``) for ``model``.

    ``noise_std``: the torque sensors' standard deviation per joint (N m), scalar or (n_dof,);
    None uses 0.1 % of each joint's RMS measured torque as the threshold instead.
    """
    rec = recording
    if rec.q_ref is None or rec.dq_ref is None or rec.ddq_ref is None:
        raise InputError("tracking_report: the recording has no reference (q_ref, dq_ref, ddq_ref)")
    err = rec.q - rec.q_ref
    q_max = np.abs(err).max(axis=0)
    q_rms = np.sqrt(np.mean(err**2, axis=0))
    dq = rec.dq if rec.dq is not None else rec.dq_ref
    dq_max = None if rec.dq is None else np.abs(rec.dq - rec.dq_ref).max(axis=0)
    tau_err = (model.inverse_dynamics(rec.q, dq, rec.ddq_ref) + _coulomb_at(model, rec.dq_ref, dq)
               - model.inverse_dynamics(rec.q_ref, rec.dq_ref, rec.ddq_ref))
    tau_rms = np.sqrt(np.mean(tau_err**2, axis=0))
    periods = max(int(rec.n_periods or 1), 1)
    if noise_std is not None and np.all(np.asarray(noise_std, dtype=float) > 0):
        sigma = np.broadcast_to(np.asarray(noise_std, dtype=float), (rec.n_dof,))
        threshold = 0.1 * sigma / np.sqrt(periods)
        basis = f"10 % of the sensor noise left after averaging {periods} period(s)"
    else:
        threshold = 1e-3 * np.sqrt(np.mean(rec.tau_measured**2, axis=0))
        basis = "0.1 % of the RMS torque (no noise level given)"
    return TrackingReport(q_max, q_rms, tau_rms, np.asarray(threshold, dtype=float), basis, dq_max)
