"""Finite Fourier series excitation trajectories (Swevers et al.; paper eq. 12).

Per joint ``j`` with ``N`` harmonics and fundamental pulsation
:math:`\\omega_f = 2\\pi/T`:

.. math::

    q_j(t) &= \\sum_{l=1}^N \\frac{a_{j,l}}{\\omega_f l}\\sin(\\omega_f l t)
              - \\frac{b_{j,l}}{\\omega_f l}\\cos(\\omega_f l t) + q_{j0} \\\\
    \\dot q_j(t) &= \\sum_{l=1}^N a_{j,l}\\cos(\\omega_f l t) + b_{j,l}\\sin(\\omega_f l t) \\\\
    \\ddot q_j(t) &= \\omega_f \\sum_{l=1}^N l\\,(b_{j,l}\\cos(\\omega_f l t) - a_{j,l}\\sin(\\omega_f l t))

(the paper prints :math:`\\omega_f^l`; it means :math:`\\omega_f\\,l`).

q, q̇, q̈ are *linear* in the coefficients.  The per-joint coefficient vector is
``c_j = [a_j1..a_jN, b_j1..b_jN, q_j0]`` (length ``2N+1``) and the whole
trajectory is ``x = [c_1, ..., c_n]`` (joint-major, length ``n_dof*(2N+1)``).
:func:`fourier_basis` returns the matrices ``B`` with ``q[:, j] = Bq @ c_j``,
which makes limit constraints linear in ``x`` and gradients cheap.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from dynid_env.files import atomic_write, write_text
from dynid_env.errors import InputError, ShapeError
from dynid_env.input_checks import as_float_array, check_finite
from dynid_env.trajectory.limits import LimitReport, TrajectoryLimits

__all__ = [
    "FourierTrajectory",
    "TrajectoryLimits",
    "LimitReport",
    "fourier_basis",
    "boundary_matrix",
    "rest_coefficients",
    "time_grid",
    "read_samples_csv",
]

FORMAT_VERSION = 1


def time_grid(period: float, rate: float, *, oversample: int = 1) -> np.ndarray:
    """Sampling instants ``t_k = k / (rate*oversample)`` covering one period ``[0, T)``.

    Returns an array of shape ``(round(period*rate)*oversample,)``.  The end point
    ``T`` is left out because the trajectory is periodic (``q(T) = q(0)``).
    """
    period = _positive(period, "period")
    rate = _positive(rate, "rate")
    if int(oversample) != oversample or oversample < 1:
        raise InputError(f"expected oversample to be a positive integer, got {oversample!r}")
    m = int(round(period * rate))
    if m < 1:
        raise InputError(f"period*rate = {period * rate:g} gives no samples; expected at least 1")
    return np.arange(m * int(oversample)) / (rate * oversample)


def fourier_basis(t, n_harmonics: int, period: float):
    """Linear maps from one joint's coefficients to its samples.

    Parameters
    ----------
    t : array_like, shape (M,)
        Time instants (s).
    n_harmonics : int
        ``N``.
    period : float
        ``T`` (s); ``omega_f = 2 pi / T``.

    Returns
    -------
    Bq, Bdq, Bddq : ndarray, shape (M, 2N+1)
        ``q_j = Bq @ c_j``, ``dq_j = Bdq @ c_j``, ``ddq_j = Bddq @ c_j`` with
        ``c_j = [a_1..a_N, b_1..b_N, q0]``.
    """
    n = _harmonics(n_harmonics)
    period = _positive(period, "period")
    t = as_float_array(t, "t", ndim=1)
    check_finite(t, "t")
    wf = 2.0 * math.pi / period
    ell = np.arange(1, n + 1, dtype=float)
    phase = wf * t[:, None] * ell[None, :]
    s, c = np.sin(phase), np.cos(phase)
    m = t.shape[0]
    one = np.ones((m, 1))
    zero = np.zeros((m, 1))
    bq = np.hstack([s / (wf * ell), -c / (wf * ell), one])
    bdq = np.hstack([c, s, zero])
    bddq = np.hstack([-wf * ell * s, wf * ell * c, zero])
    return bq, bdq, bddq


def boundary_matrix(n_harmonics: int, period: float, t0: float = 0.0) -> np.ndarray:
    """Rows ``E`` of the boundary conditions of one joint: ``E c_j = [q_home_j, 0, 0]`` imposes
    ``q_j(t0) = q_home_j`` and ``dq_j(t0) = ddq_j(t0) = 0`` (at rest at the home posture).

    Returns an array of shape ``(3, 2N+1)``.  By periodicity the same holds at ``t0 + T``.
    Its solutions are ``c_j = q_home_j e_q0 + Z z`` (``e_q0`` the offset coefficient,
    ``Z`` a null-space basis of ``E``): see :func:`rest_coefficients`.
    """
    bq, bdq, bddq = fourier_basis(np.array([float(t0)]), n_harmonics, period)
    return np.vstack([bq, bdq, bddq])


def rest_coefficients(q_home, n_harmonics: int) -> np.ndarray:
    """Coefficients ``x`` (joint-major, length ``n_dof*(2N+1)``) of the trajectory resting at
    ``q_home`` (shape (n_dof,)): every ``a``, ``b`` zero and ``q0 = q_home``.

    A particular solution of the boundary conditions of :func:`boundary_matrix` at any ``t0``.
    """
    n = _harmonics(n_harmonics)
    q_home = np.atleast_1d(as_float_array(q_home, "q_home", ndim=1))
    c = np.zeros((q_home.shape[0], 2 * n + 1))
    c[:, 2 * n] = q_home
    return c.reshape(-1)


class FourierTrajectory:
    """A periodic joint trajectory given by a finite Fourier series.

    Parameters
    ----------
    a, b : array_like, shape (n_dof, N)
        Velocity amplitudes of the cosine/sine terms (rad/s), see module docstring.
    q0 : array_like, shape (n_dof,)
        Position offsets (rad).
    period : float
        ``T`` in seconds (``omega_f = 2 pi / T``).
    """

    def __init__(self, a, b, q0, period: float):
        a = np.atleast_2d(as_float_array(a, "a"))
        if a.ndim != 2:
            raise ShapeError(f"expected a of shape (n_dof, N), got {np.shape(a)}")
        n_dof, n = a.shape
        b = np.atleast_2d(as_float_array(b, "b", shape=(n_dof, n)))
        q0 = np.atleast_1d(as_float_array(q0, "q0", shape=(n_dof,)))
        for name, arr in (("a", a), ("b", b), ("q0", q0)):
            check_finite(arr, name)
        _harmonics(n)
        self.period = _positive(period, "period")
        self.a, self.b, self.q0 = a.copy(), b.copy(), q0.copy()

    # -- construction from the flat coefficient vector ---------------------------------
    @classmethod
    def from_vector(cls, x, n_dof: int, n_harmonics: int, period: float) -> "FourierTrajectory":
        """From ``x = [c_1, ..., c_n]``, ``c_j = [a_j (N), b_j (N), q_j0]``."""
        n = _harmonics(n_harmonics)
        x = as_float_array(x, "x", shape=(n_dof * (2 * n + 1),))
        c = x.reshape(n_dof, 2 * n + 1)
        return cls(c[:, :n], c[:, n:2 * n], c[:, 2 * n], period)

    def to_vector(self) -> np.ndarray:
        """The flat coefficient vector, shape ``(n_dof*(2N+1),)`` (see :meth:`from_vector`)."""
        return np.hstack([self.a, self.b, self.q0[:, None]]).reshape(-1)

    @property
    def n_dof(self) -> int:
        return int(self.a.shape[0])

    @property
    def n_harmonics(self) -> int:
        return int(self.a.shape[1])

    @property
    def omega_f(self) -> float:
        return 2.0 * math.pi / self.period

    # -- evaluation ---------------------------------------------------------------------
    def sample(self, t):
        """Analytic ``q, dq, ddq`` at times ``t`` (shape (M,)); each returned with shape (M, n_dof)."""
        bq, bdq, bddq = fourier_basis(t, self.n_harmonics, self.period)
        c = np.hstack([self.a, self.b, self.q0[:, None]]).T  # (2N+1, n_dof)
        return bq @ c, bdq @ c, bddq @ c

    def boundary_residual(self, t0: float = 0.0, q_home=0.0) -> float:
        """``max |q(t0) - q_home|, |dq(t0)|, |ddq(t0)|`` over joints (0 for an exact design).

        ``q_home``: a scalar or shape (n_dof,), the posture the trajectory should rest at.
        """
        q, dq, ddq = self.sample(np.array([float(t0)]))
        q = q - np.broadcast_to(np.asarray(q_home, dtype=float), (self.n_dof,))
        return float(np.max(np.abs(np.concatenate([q, dq, ddq], axis=None))))

    def check_limits(self, limits: TrajectoryLimits, t) -> LimitReport:
        """Margins to ``limits`` of the samples at ``t`` (see :class:`LimitReport`)."""
        limits = _as_limits(limits, self.n_dof)
        q, dq, ddq = self.sample(t)
        margin = {
            "position": np.minimum(limits.upper - q.max(axis=0), q.min(axis=0) - limits.lower),
            "velocity": limits.velocity - np.abs(dq).max(axis=0),
            "acceleration": limits.acceleration - np.abs(ddq).max(axis=0),
        }
        scale = {"position": np.maximum(np.abs(limits.lower), np.abs(limits.upper)),
                 "velocity": limits.velocity, "acceleration": limits.acceleration}
        rel = max(float(np.max(np.maximum(0.0, -margin[k]) / scale[k])) for k in margin)
        return LimitReport(margin=margin, n_samples=int(np.size(t)), relative_violation=rel)

    # -- persistence ----------------------------------------------------------------------
    def to_dict(self, *, limits: TrajectoryLimits | None = None, criteria: dict | None = None,
                metadata: dict | None = None) -> dict:
        """JSON-ready record: coefficients, period, harmonics and optional limits/criterion values."""
        rec = {
            "format": "dynid-env/fourier-trajectory",
            "version": FORMAT_VERSION,
            "n_dof": self.n_dof,
            "n_harmonics": self.n_harmonics,
            "period": self.period,
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "q0": self.q0.tolist(),
        }
        if limits is not None:
            rec["limits"] = _as_limits(limits, self.n_dof).to_dict()
        if criteria is not None:
            # JSON has no inf: a non-finite value (e.g. an infeasible F4) is written as a string
            rec["criteria"] = {str(k): (float(v) if math.isfinite(float(v)) else str(float(v)))
                               for k, v in criteria.items()}
        if metadata is not None:
            rec["metadata"] = metadata
        return rec

    @classmethod
    def from_dict(cls, rec: dict) -> "FourierTrajectory":
        if rec.get("format") != "dynid-env/fourier-trajectory":
            raise InputError(f"expected a record with format 'dynid-env/fourier-trajectory', got {rec.get('format')!r}")
        try:
            return cls(rec["a"], rec["b"], rec["q0"], rec["period"])
        except KeyError as exc:
            raise InputError(f"trajectory record lacks key {exc.args[0]!r}") from exc

    def save_json(self, path, **kwargs) -> Path:
        """Write :meth:`to_dict` (keyword arguments passed on) to ``path``."""
        path = Path(path)
        write_text(path, json.dumps(self.to_dict(**kwargs), indent=2))  # atomic: never a torn file
        return path

    @classmethod
    def load_json(cls, path) -> "FourierTrajectory":
        """Read a file written by :meth:`save_json`.  Limits/criteria: see :func:`load_json_record`."""
        return cls.from_dict(load_json_record(path))

    def save_csv(self, path, rate: float) -> Path:
        """Sample one period at ``rate`` Hz and write a CSV.

        Layout: two comment lines starting with ``#`` (format, ``period``,
        ``n_harmonics``, ``rate``), then the header
        ``t,q1..qn,dq1..dqn,ddq1..ddqn`` (s, rad, rad/s, rad/s²), one row per
        sample ``t_k = k/rate``, ``k = 0..round(T*rate)-1``.
        """
        path = Path(path)
        t = time_grid(self.period, rate)
        q, dq, ddq = self.sample(t)
        n = self.n_dof
        header = ["t"] + [f"q{j + 1}" for j in range(n)] + [f"dq{j + 1}" for j in range(n)] + [f"ddq{j + 1}" for j in range(n)]
        with atomic_write(path, "w", newline="") as fh:
            fh.write("# dynid-env fourier trajectory samples (t s, q rad, dq rad/s, ddq rad/s^2)\n")
            fh.write(f"# period={self.period!r} n_harmonics={self.n_harmonics} rate={float(rate)!r}\n")
            w = csv.writer(fh)
            w.writerow(header)
            for row in np.column_stack([t, q, dq, ddq]):
                w.writerow([repr(float(v)) for v in row])
        return path

    @classmethod
    def from_samples(cls, t, q, dq, ddq, n_harmonics: int, period: float) -> "FourierTrajectory":
        """Least-squares fit of the coefficients to samples (exact for samples of such a series)."""
        t = as_float_array(t, "t", ndim=1)
        m = t.shape[0]
        q = as_float_array(q, "q", shape=(m, None))
        dq = as_float_array(dq, "dq", shape=q.shape)
        ddq = as_float_array(ddq, "ddq", shape=q.shape)
        bq, bdq, bddq = fourier_basis(t, n_harmonics, period)
        big = np.vstack([bq, bdq, bddq])
        c, *_ = np.linalg.lstsq(big, np.vstack([q, dq, ddq]), rcond=None)
        return cls.from_vector(c.T.reshape(-1), q.shape[1], n_harmonics, period)

    @classmethod
    def load_csv(cls, path) -> "FourierTrajectory":
        """Rebuild a trajectory from a CSV written by :meth:`save_csv` (coefficients refitted)."""
        samples = read_samples_csv(path)
        meta = samples["meta"]
        if "period" not in meta or "n_harmonics" not in meta:
            raise InputError(f"{path}: the '# period=... n_harmonics=...' comment line is missing; "
                             f"use read_samples_csv for plain sample files")
        return cls.from_samples(samples["t"], samples["q"], samples["dq"], samples["ddq"],
                                int(meta["n_harmonics"]), float(meta["period"]))

    def __repr__(self) -> str:
        return f"FourierTrajectory(n_dof={self.n_dof}, n_harmonics={self.n_harmonics}, period={self.period:g})"


def load_json_record(path) -> dict:
    """The raw JSON record of a saved trajectory (coefficients, limits, criteria, metadata)."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError as exc:
        raise InputError(f"no trajectory file at {path}") from exc
    except json.JSONDecodeError as exc:
        raise InputError(f"{path} is not valid JSON: {exc}") from exc


def read_samples_csv(path) -> dict:
    """Read a trajectory CSV: returns ``{"t", "q", "dq", "ddq", "meta"}``, arrays of shape (M,) / (M, n)."""
    path = Path(path)
    meta = {}
    rows = []
    header = None
    try:
        lines = path.read_text().splitlines()
    except FileNotFoundError as exc:
        raise InputError(f"no CSV file at {path}") from exc
    for line in lines:
        if line.startswith("#"):
            for token in line[1:].split():
                if "=" in token:
                    k, v = token.split("=", 1)
                    meta[k] = v
            continue
        if not line.strip():
            continue
        if header is None:
            header = [h.strip() for h in line.split(",")]
            continue
        rows.append([float(v) for v in line.split(",")])
    if header is None or not rows:
        raise InputError(f"{path}: expected a header 't,q1..,dq1..,ddq1..' and at least one row")
    n3 = len(header) - 1
    if header[0] != "t" or n3 % 3 or n3 == 0:
        raise InputError(f"{path}: expected header 't,q1..qn,dq1..dqn,ddq1..ddqn', got {','.join(header)}")
    data = np.array(rows)
    if data.shape[1] != len(header):
        raise ShapeError(f"{path}: expected {len(header)} columns per row, got {data.shape[1]}")
    check_finite(data, str(path), header)
    n = n3 // 3
    return {"t": data[:, 0], "q": data[:, 1:1 + n], "dq": data[:, 1 + n:1 + 2 * n],
            "ddq": data[:, 1 + 2 * n:], "meta": meta, "columns": header}


def _as_limits(limits, n_dof: int) -> TrajectoryLimits:
    if not isinstance(limits, TrajectoryLimits):
        limits = TrajectoryLimits.from_model(limits)
    if limits.n_dof != n_dof:
        raise ShapeError(f"expected limits for {n_dof} joints, got {limits.n_dof}")
    return limits


def _positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"expected {name} to be a positive number, got {value!r}") from exc
    if not (v > 0 and math.isfinite(v)):
        raise InputError(f"expected {name} to be a positive finite number, got {value!r}")
    return v


def _harmonics(n) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise InputError(f"expected n_harmonics to be a positive integer, got {n!r}")
    return int(n)
