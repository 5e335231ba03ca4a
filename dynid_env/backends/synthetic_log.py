r"""A real-like controller log made from the simulator's model, with the defects real loggers have.

:func:`write_real_like_log` moves a robot along a Fourier excitation (1.5
periods by default, so the log is *not* a whole number of periods) and writes
what a torque-sensed arm's own logger would: a CSV with a microsecond clock,
joint positions, measured velocities and link-side torques, plus the column
mapping for :func:`dynid_env.experiment.log_import.load_foreign_csv` and the true
parameters.  The torques are the rigid-body model's (the model PyBullet agrees
with to 1e-12, ``dynid model ROBOT --check``) with friction

.. math:: \tau_{f,j} = F_{V,j}\,\dot q_j + F_{C,j}\,\mathrm{sgn}(\dot q_j) + \mathrm{OFF}_j

(an unknown Coulomb offset), plus what a log has and a model has not:

* logger jitter: steps of ``rate``'s period scattered by ``jitter``, and with
  probability ``skip_probability`` a skip of ``skip_steps`` ticks (up to
  ``max_step``), so steps range from 0.7 to 8.8 ms at 1 kHz;
* stale rows: with probability ``stale_probability`` a row repeats every value
  of the previous row under its new time stamp (runs up to ``max_stale_run``);
* a delay between signals: the torque in the row stamped ``t`` was measured
  at ``t - tau_delay``;
* position-locked torque ripple ``ripple_amplitude * sin(ripple_cycles * q_j + phi_j)``
  (``ripple_cycles`` per radian; tens of Hz at the excitation's speeds);
* white sensor noise on the torque and the velocity, encoder quantisation.

Run ``python -m dynid_env.backends.synthetic_log OUT_DIR`` to write ``log.csv``,
``mapping.toml`` and ``truth.json`` there (``--help`` for the options).
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from dynid_env.files import atomic_write, write_text
from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["LogDefects", "SyntheticLog", "write_real_like_log", "excitation", "true_parameters"]


@dataclass(frozen=True)
class LogDefects:
    """What makes the log real-like; every field can be set to 0 to switch that defect off."""

    rate: float = 1000.0
    jitter: float = 0.1
    min_step: float = 0.7e-3
    skip_probability: float = 0.025
    max_step: float = 8.8e-3
    stale_probability: float = 0.02
    max_stale_run: int = 4
    tau_delay: float = 0.004
    ripple_amplitude: float = 0.15
    ripple_cycles: float = 64.0
    torque_noise_std: float = 0.1
    velocity_noise_std: float = 0.002
    encoder_counts: int = 2**20

    @classmethod
    def none(cls) -> "LogDefects":
        """A clean log: uniform 1 kHz, no stale rows, no delay, no ripple, no noise."""
        return cls(jitter=0.0, skip_probability=0.0, stale_probability=0.0, tau_delay=0.0, ripple_amplitude=0.0,
                   torque_noise_std=0.0, velocity_noise_std=0.0, encoder_counts=0)


@dataclass
class SyntheticLog:
    """The files written and the truth: ``theta`` is the standard parameter vector of ``model``
    (``coulomb_offset=True``), ``times`` the logger's time stamps (s, from 0)."""

    log_path: Path
    mapping_path: Path
    truth_path: Path
    robot: str
    model: object
    theta: np.ndarray
    times: np.ndarray
    defects: LogDefects
    info: dict = field(default_factory=dict)


def true_parameters(model, rng) -> np.ndarray:
    """The URDF's inertial parameters with seeded friction: FV in [0.2, 0.6], FC in [0.3, 1.0], OFF in [-0.4, 0.4]."""
    theta = model.theta.copy()
    n = model.n_dof
    names = list(model.param_names)
    for j in range(n):
        theta[names.index(f"FV{j + 1}")] = rng.uniform(0.2, 0.6)
        theta[names.index(f"FC{j + 1}")] = rng.uniform(0.3, 1.0)
        if f"OFF{j + 1}" in names:
            theta[names.index(f"OFF{j + 1}")] = rng.uniform(-0.4, 0.4)
    return theta


def excitation(model, period: float, rng, *, n_harmonics: int = 5, fill: float = 0.6, acceleration: float = 3.0):
    """A random Fourier trajectory centred in each joint's range, filling ``fill`` of its half-range,
    its velocity limit and ``acceleration`` (rad/s²), whichever binds first."""
    from dynid_env.trajectory.fourier import FourierTrajectory

    n = model.n_dof
    decay = 1.0 / np.arange(1, n_harmonics + 1)
    base = FourierTrajectory(rng.normal(size=(n, n_harmonics)) * decay, rng.normal(size=(n, n_harmonics)) * decay,
                             np.zeros(n), period)
    t = np.linspace(0.0, period, 4000, endpoint=False)
    q, dq, ddq = base.sample(t)
    lo, hi = model.limits.lower, model.limits.upper
    finite = np.isfinite(lo) & np.isfinite(hi)
    half = np.where(finite, 0.5 * (hi - lo), np.pi)
    centre = np.where(finite, 0.5 * (hi + lo), 0.0)
    vmax = np.where(np.isfinite(model.limits.velocity), model.limits.velocity, 2.0)
    amax = np.minimum(model.limits.acceleration, acceleration)
    scale = fill * np.minimum.reduce([half / (0.5 * np.ptp(q, axis=0)), vmax / np.abs(dq).max(axis=0),
                                      amax / np.abs(ddq).max(axis=0)])
    mid = 0.5 * (q.max(axis=0) + q.min(axis=0)) * scale
    return FourierTrajectory(base.a * scale[:, None], base.b * scale[:, None], centre - mid, period)


def _logger_times(duration: float, d: LogDefects, rng) -> np.ndarray:
    nominal = 1.0 / d.rate
    n = int(duration * d.rate * 1.1) + 10
    steps = nominal * (1.0 + d.jitter * rng.standard_normal(n))
    if d.jitter:
        steps = np.clip(steps, d.min_step, 2 * nominal - d.min_step)
    skips = rng.random(n) < d.skip_probability
    steps[skips] = rng.uniform(2 * nominal, d.max_step, int(skips.sum()))
    t = np.concatenate([[0.0], np.cumsum(steps)])
    return t[t <= duration]


def _stale_mask(m: int, d: LogDefects, rng) -> np.ndarray:
    stale = np.zeros(m, dtype=bool)
    starts = np.flatnonzero(rng.random(m) < d.stale_probability)
    for k in starts[starts > 0]:
        stale[k:k + int(rng.integers(1, d.max_stale_run + 1))] = True
    return stale


def write_real_like_log(out_dir, *, robot: str = "franka_panda", duration: float = 21.0, periods: float = 1.5,
                        seed: int = 0, defects: LogDefects | None = None, **unknown) -> SyntheticLog:
    """Write ``log.csv``, ``mapping.toml`` and ``truth.json`` into ``out_dir``; return what was written.

    Parameters
    ----------
    robot : built-in robot name or URDF path.
    duration : length of the log (s); ``periods`` periods of the excitation fit in it.
    seed : seeds the excitation, the friction values and every defect.
    defects : :class:`LogDefects` (default: the real-like ones).
    """
    from dynid_env.model.robots import load_robot

    reject_unknown(unknown, "write_real_like_log", ["robot", "duration", "periods", "seed", "defects"])
    d = defects or LogDefects()
    if not duration > 0 or not periods > 0:
        raise InputError(f"duration and periods must be positive, got {duration!r}, {periods!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    model = load_robot(robot, coulomb_offset=True)
    theta = true_parameters(model, rng)
    traj = excitation(model, duration / periods, rng)
    n = model.n_dof
    t = _logger_times(duration, d, rng)
    q, dq, _ = traj.sample(t)
    # The torque of row k was measured tau_delay before its time stamp.
    qd, dqd, ddqd = traj.sample(t - d.tau_delay)
    tau = model.regressor(qd, dqd, ddqd) @ theta
    phase = rng.uniform(0, 2 * np.pi, n)
    tau += d.ripple_amplitude * np.sin(d.ripple_cycles * qd + phase)
    tau += d.torque_noise_std * rng.standard_normal(tau.shape)
    dq_meas = dq + d.velocity_noise_std * rng.standard_normal(dq.shape)
    q_meas = q
    if d.encoder_counts:
        step = 2 * np.pi / d.encoder_counts
        q_meas = np.round(q / step) * step
    stale = _stale_mask(t.size, d, rng)
    for arr in (q_meas, dq_meas, tau):
        for k in np.flatnonzero(stale):
            arr[k] = arr[k - 1]
    stamp_us = np.round(t * 1e6).astype(np.int64) + 48_213_000_000  # the controller's clock since boot
    log_path, mapping_path, truth_path = out / "log.csv", out / "mapping.toml", out / "truth.json"
    header = (["stamp_us", "mode"] + [f"q{j + 1}" for j in range(n)] + [f"dq{j + 1}" for j in range(n)]
              + [f"tau{j + 1}" for j in range(n)])
    with atomic_write(log_path) as fh:
        fh.write(",".join(header) + "\n")
        for k in range(t.size):
            cells = [str(stamp_us[k]), "RUN"] + [repr(float(v)) for v in (*q_meas[k], *dq_meas[k], *tau[k])]
            fh.write(",".join(cells) + "\n")
    cols = lambda p: "[" + ", ".join(f'"{p}{j + 1}"' for j in range(n)) + "]"  # noqa: E731
    write_text(
        mapping_path,
        "# Column mapping of the real-like log (docs/real-log.md)\n"
        "sampling_tolerance = 20     # skipped ticks and stale runs: steps up to 21 ms between fresh rows are interpolated\n\n"
        "[time]\ncolumn = \"stamp_us\"\nunit = \"us\"\n\n"
        f"[q]\ncolumns = {cols('q')}\nunit = \"rad\"\n\n"
        f"[dq]\ncolumns = {cols('dq')}\nunit = \"rad/s\"\n\n"
        f"[tau]\ncolumns = {cols('tau')}\nunit = \"N*m\"\n"
        f"shift = {-d.tau_delay!r}            # the torque arrives {1e3 * d.tau_delay:g} ms after the encoders\n\n"
        f"[resample]\nrate = {d.rate!r}\nmethod = \"pchip\"\n\n"
        f"[metadata]\nrobot = \"{robot}\"\n")
    info = {"rows": int(t.size), "stale_rows": int(stale.sum()), "step_min": float(np.diff(t).min()),
            "step_max": float(np.diff(t).max()), "period": duration / periods, "seed": seed}
    truth = {"robot": robot, "coulomb_offset": True, "param_names": list(model.param_names),
             "theta": [float(x) for x in theta], "defects": asdict(d), "trajectory": traj.to_dict(), **info}
    write_text(truth_path, json.dumps(truth, indent=1))
    return SyntheticLog(log_path=log_path, mapping_path=mapping_path, truth_path=truth_path, robot=robot,
                        model=model, theta=theta, times=t, defects=d, info=info)


def main(argv=None) -> int:  # pragma: no cover - exercised through docs/real-log.md's test
    p = argparse.ArgumentParser(prog="python -m dynid_env.backends.synthetic_log",
                                description="Write a real-like controller log (log.csv, mapping.toml, truth.json).")
    p.add_argument("out_dir")
    p.add_argument("--robot", default="franka_panda")
    p.add_argument("--duration", type=float, default=21.0)
    p.add_argument("--periods", type=float, default=1.5)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    log = write_real_like_log(a.out_dir, robot=a.robot, duration=a.duration, periods=a.periods, seed=a.seed)
    i = log.info
    print(f"wrote {log.log_path}: {i['rows']} rows ({i['stale_rows']} stale), steps "
          f"{1e3 * i['step_min']:.2f}-{1e3 * i['step_max']:.2f} ms; {log.mapping_path}; {log.truth_path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
