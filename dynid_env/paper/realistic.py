r"""A realistic version of the paper's arm for ``dynid paper --realistic``.

The ideal arm of the study is the model itself: URDF inertials, computed-torque tracking, exact
positions, derivatives from the Fourier reference.  :class:`RealisticArm` changes what a real
experiment would change, within stated tolerances:

* **Inertials and friction off their nominal values.**  Per link, drawn uniformly and seeded:
  mass :math:`m(1+\delta_m)`, centre of mass :math:`c(1+\delta_c)` (along the link axis, so the
  paper's 9-parameter model still holds), inertia tensor *about the centre of mass*
  :math:`I_c(1+\delta_I)`, viscous and Coulomb friction :math:`(1+\delta_f)`; tolerances
  :math:`|\delta_m| \le 5\%`, :math:`|\delta_c| \le 5\%`, :math:`|\delta_I| \le 10\%`,
  :math:`|\delta_f| \le 20\%`.  Scaling a positive-definite :math:`I_c` keeps the link physically
  consistent, so the simulator (which refuses inconsistent links) accepts every draw.  The truth
  of the identification is the perturbed arm's 9 parameters.
* **PID tracking** (the paper's "PID control law") instead of computed torque: the independent
  joint :class:`~dynid_env.experiment.controllers.PID` with its planar2 gains and no model
  feed-forward, velocity from the differentiated encoder.
* **Encoders**: the robot's 4096 counts per motor revolution through its gear ratio
  (quantisation), plus Gaussian position noise (``position_noise_std``, rad).
* **Derivatives from the measured positions**: after averaging and the 5 Hz filter, the velocity
  and acceleration are the exact (FFT) derivatives of the averaged measured position, not of the
  reference.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dynid_env.errors import InputError

__all__ = ["RealisticArm"]


@dataclass(frozen=True)
class RealisticArm:
    """Tolerances and sensors of the realistic arm (see the module docstring).

    Parameters
    ----------
    mass_tolerance, com_tolerance, inertia_tolerance, friction_tolerance : float
        Largest relative deviation of each link's mass, centre-of-mass distance, inertia about the
        centre of mass and friction coefficients from the URDF's.
    encoder_counts : int or "model"
        Counts per motor revolution ("model": the robot's own, 4096 for planar2).
    position_noise_std : float
        Encoder noise (rad) added after quantisation.
    seed : int
        Seed of the inertial draw (the study's seed is added to it).
    """

    mass_tolerance: float = 0.05
    com_tolerance: float = 0.05
    inertia_tolerance: float = 0.10
    friction_tolerance: float = 0.20
    encoder_counts: int | str = "model"
    position_noise_std: float = 2e-5
    seed: int = 0

    def __post_init__(self):
        for name in ("mass_tolerance", "com_tolerance", "inertia_tolerance", "friction_tolerance"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v < 1):
                raise InputError(f"RealisticArm.{name} must be in [0, 1), got {v!r}")
        if not (isinstance(self.position_noise_std, (int, float)) and self.position_noise_std >= 0):
            raise InputError(f"RealisticArm.position_noise_std must be >= 0 rad, got {self.position_noise_std!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    def perturb(self, robot, *, seed: int = 0):
        """``(robot.with_theta(theta'), deviations)``: the perturbed arm and the relative deviation
        drawn per link, ``{"link1": {"mass": ..., "com": ..., "inertia": ..., "friction": ...}, ...}``."""
        rng = np.random.default_rng([int(self.seed), int(seed), 16])
        theta = np.array(robot.theta, dtype=float)
        names = list(robot.param_names)
        deviations = {}
        for j in range(robot.n_dof):
            idx = {n[:-len(str(j + 1))]: i for i, n in enumerate(names) if n.endswith(str(j + 1))}
            m = theta[idx["M"]]
            if not m > 0:
                raise InputError(f"link {j + 1} has no mass; a realistic perturbation needs one")
            h = theta[[idx["MX"], idx["MY"], idx["MZ"]]]
            c = h / m
            i_o = _tensor(theta, idx)
            i_c = i_o - m * (np.dot(c, c) * np.eye(3) - np.outer(c, c))
            d = rng.uniform(-1, 1, size=4) * [self.mass_tolerance, self.com_tolerance, self.inertia_tolerance,
                                              self.friction_tolerance]
            m2, c2, i_c2 = m * (1 + d[0]), c * (1 + d[1]), i_c * (1 + d[2])
            i_o2 = i_c2 + m2 * (np.dot(c2, c2) * np.eye(3) - np.outer(c2, c2))
            theta[[idx["XX"], idx["XY"], idx["XZ"], idx["YY"], idx["YZ"], idx["ZZ"]]] = [
                i_o2[0, 0], i_o2[0, 1], i_o2[0, 2], i_o2[1, 1], i_o2[1, 2], i_o2[2, 2]]
            theta[[idx["MX"], idx["MY"], idx["MZ"]]] = m2 * c2
            theta[idx["M"]] = m2
            theta[idx["FV"]] *= 1 + d[3]
            theta[idx["FC"]] *= 1 + d[3]
            deviations[f"link{j + 1}"] = {"mass": float(d[0]), "com": float(d[1]), "inertia": float(d[2]),
                                          "friction": float(d[3])}
        return robot.with_theta(theta), deviations

    def backend_options(self) -> dict:
        """Options of :class:`~dynid_env.backends.pybullet_backend.PyBulletBackend` for the sensors."""
        return {"encoder_counts": self.encoder_counts, "position_noise_std": float(self.position_noise_std),
                "velocity": "encoder"}

    def controller(self):
        """The tracking controller: independent joint PID, no model feed-forward."""
        from dynid_env.experiment.controllers import PID

        return PID()

    def processing_settings(self, period: float):
        """The paper's averaging and filter; derivatives of the averaged measured position (FFT)."""
        from dynid_env.processing.pipeline import ProcessingSettings

        return ProcessingSettings(period=period, average=True, skip_periods=1, filter_order=2, cutoff_hz=5.0,
                                  derivative="fft")


def _tensor(theta, idx) -> np.ndarray:
    xx, xy, xz, yy, yz, zz = (theta[idx[k]] for k in ("XX", "XY", "XZ", "YY", "YZ", "ZZ"))
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
