"""The limit constraints handed to SLSQP: moving peaks of the kinematic signals, torque rows.

Kinematic limits (:class:`PeakConstraints`)
    Every limited signal ``sign * s(t) / bound`` (``s`` = ``q - q_home``, ``dq`` or ``ddq`` of a
    joint) is a trigonometric polynomial of degree ``N`` in ``t``, so it has at most ``N`` local
    maxima per period.  Instead of one row per fine-grid sample (24 000 for the paper's setup),
    or an active set of samples that must be re-solved whenever a peak moves, SLSQP gets one
    constraint per peak: ``1 - s(t*) / bound >= 0`` at the ``N`` highest local maxima ``t*`` of
    the signal, located on the 10x fine grid and refined by a parabola through the neighbouring
    samples.  The value at a maximum is smooth in ``z`` with gradient ``d s(t*) / dz`` (the
    envelope theorem), so the constraint follows its peak as it moves: ``N`` rows per signal,
    one SLSQP run per stage.  If a signal has fewer than ``N`` maxima the list is padded with its
    lowest one.

Torque limits (:class:`TorqueRows`)
    ``|tau_j(t_m)| / bound_j <= 1`` at fine-grid samples near their bound (local peaks and
    neighbours), nonlinear in ``z``, with Jacobians from the state derivatives of the torque.
    Rows are added after each solve where the fine grid shows a new peak near or over the bound.
"""

from __future__ import annotations

import numpy as np

from dynid_env.trajectory.fourier import fourier_basis

__all__ = ["PeakConstraints", "TorqueRows"]


class PeakConstraints:
    """``1 - peak_i(z) >= 0`` for the ``N`` highest local maxima of every limited signal."""

    def __init__(self, problem, n_peaks: int | None = None):
        self.problem = p = problem
        self.signals = p.limit_signals()
        self.n_peaks = int(n_peaks or p.n_harmonics)
        self.joint = np.array([j for (j, _, _, _) in self.signals], dtype=int)
        self.kind = np.array([k for (_, k, _, _) in self.signals], dtype=int)
        self.scale = np.array([sgn / bnd for (_, _, sgn, bnd) in self.signals])
        # (n_sig, M_fine, nz): the fine-grid samples of each signal, relative to its bound
        if self.signals:
            self.P = np.stack([p.P_fine[j][k] * c for (j, k, _, _), c in zip(self.signals, self.scale)])
            self.Zs = np.stack([p.Z[j] * c for (j, _, _, _), c in zip(self.signals, self.scale)])
        else:
            self.P = np.zeros((0, p.t_fine.shape[0], p.nz_joint))
            self.Zs = np.zeros((0, 2 * p.n_harmonics + 1, p.nz_joint))
        self.h = p.period / p.t_fine.shape[0]
        self.n_rows = len(self.signals) * self.n_peaks
        self._key = None

    def fine_values(self, z) -> np.ndarray:
        """``sign * s(t) / bound`` on the fine grid, shape (n_sig, M_fine) (feasible where <= 1)."""
        zs = np.asarray(z, dtype=float).reshape(self.problem.n_dof, -1)[self.joint]   # (n_sig, nz)
        return np.einsum("smz,sz->sm", self.P, zs)

    def max_violation(self, z) -> float:
        return float(self.fine_values(z).max(initial=-np.inf)) - 1.0 if self.signals else -1.0

    def _peaks(self, z):
        key = np.asarray(z).tobytes()
        if key == self._key:
            return self._val, self._rows
        p = self.problem
        v = self.fine_values(z)
        n_sig, mf = v.shape
        left, right = np.roll(v, 1, axis=1), np.roll(v, -1, axis=1)
        is_max = (v >= left) & (v > right)
        score = np.where(is_max, v, -np.inf)
        k = min(self.n_peaks, mf)
        top = np.argpartition(-score, k - 1, axis=1)[:, :k]                     # (n_sig, K)
        rows_sig = np.arange(n_sig)[:, None]
        valid = np.isfinite(score[rows_sig, top])
        # pad with the lowest valid peak of the signal (its global maximum always is one)
        low = np.where(valid, score[rows_sig, top], np.inf).argmin(axis=1)
        top = np.where(valid, top, top[np.arange(n_sig), low][:, None])
        a, c, b = left[rows_sig, top], v[rows_sig, top], right[rows_sig, top]
        curv = a - 2 * c + b
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(curv < 0, 0.5 * (a - b) / curv, 0.0)
        delta = np.clip(delta, -0.5, 0.5)
        t = (top + delta) * self.h                                               # (n_sig, K)
        bases = fourier_basis(t.reshape(-1), p.n_harmonics, p.period)           # 3 x (n_sig*K, 2N+1)
        B = np.stack(bases)[np.repeat(self.kind, k), np.arange(n_sig * k)]      # (n_sig*K, 2N+1)
        rows = np.einsum("rc,rcz->rz", B, np.repeat(self.Zs, k, axis=0))       # d peak / d z_j
        zs = np.asarray(z, dtype=float).reshape(p.n_dof, -1)[np.repeat(self.joint, k)]
        val = np.einsum("rz,rz->r", rows, zs)
        self._key, self._val, self._rows = key, val, rows
        return val, rows

    def fun(self, v) -> np.ndarray:
        val, _ = self._peaks(v[:self.problem.n_z])
        return 1.0 - val

    def jac(self, v) -> np.ndarray:
        p = self.problem
        _, rows = self._peaks(v[:p.n_z])
        J = np.zeros((self.n_rows, v.size))
        nz = p.nz_joint
        cols = (np.repeat(self.joint, self.n_peaks) * nz)[:, None] + np.arange(nz)[None, :]
        np.put_along_axis(J, cols, -rows, axis=1)
        return J


class TorqueRows:
    """Torque constraints at a growing set of fine-grid samples (see the module docstring)."""

    def __init__(self, problem, torque):
        self.problem, self.torque = problem, torque
        self.mf = problem.t_fine.shape[0]
        self.samples = np.zeros(0, dtype=int)   # fine-grid sample indices with rows
        self.eps = 0.01
        self._key = None

    @property
    def n_rows(self) -> int:
        return 2 * self.samples.size * self.torque.joints.size

    def _states(self, z, idx):
        p = self.problem
        zs = np.asarray(z, dtype=float).reshape(p.n_dof, p.nz_joint)
        return tuple(np.column_stack([p.P_fine[j][k][idx] @ zs[j] for j in range(p.n_dof)])
                     + (p.q_home if k == 0 else 0.0) for k in range(3))

    def fine_relative(self, z, *, sign_eps: float) -> np.ndarray:
        """``tau / bound`` (signed) on the whole fine grid, (M_fine, n); 0 on free joints."""
        q, dq, ddq = self.problem.states(z, fine=True)
        tau = self.torque.torque(q, dq, ddq, sign_eps=sign_eps)
        return np.where(np.isfinite(self.torque.bound), tau / np.where(np.isfinite(self.torque.bound),
                                                                         self.torque.bound, 1.0), 0.0)

    def max_violation(self, z, *, sign_eps: float) -> float:
        return float(np.abs(self.fine_relative(z, sign_eps=sign_eps)).max()) - 1.0

    def add_near(self, z, delta: float, *, sign_eps: float) -> int:
        """Add the samples of local peaks of ``|tau|/bound`` above ``1 - delta`` (and neighbours)."""
        r = np.abs(self.fine_relative(z, sign_eps=sign_eps))[:, self.torque.joints]
        peak = (r >= np.roll(r, 1, axis=0)) & (r >= np.roll(r, -1, axis=0)) & (r > 1.0 - delta)
        idx = np.flatnonzero(peak.any(axis=1))
        new = np.unique(np.concatenate([(idx + off) % self.mf for off in (-2, -1, 0, 1, 2)] + [self.samples]))
        added = new.size - self.samples.size
        self.samples = new
        self._key = None
        return int(added)

    def _eval(self, v):
        p = self.problem
        key = (v[:p.n_z].tobytes(), self.eps)
        if key == self._key:
            return self._g, self._J
        idx = self.samples
        q, dq, ddq = self._states(v[:p.n_z], idx)
        tau, D = self.torque.linearize(q, dq, ddq, sign_eps=self.eps)   # (m, n), (3n, m, n)
        jn = self.torque.joints
        bound = self.torque.bound[jn]
        g = np.concatenate([(1.0 - tau[:, jn] / bound).reshape(-1), (1.0 + tau[:, jn] / bound).reshape(-1)])
        n = p.n_dof
        dtau = np.zeros((idx.size, jn.size, v.size))                          # d tau_i(t_m) / dz
        for j in range(n):
            sl = slice(j * p.nz_joint, (j + 1) * p.nz_joint)
            for k in range(3):
                # D[k*n+j] (m, n): d tau_i / d s_kj ; rows P_fine[j][k][idx] (m, nz)
                dtau[:, :, sl] += D[k * n + j][:, jn, None] * p.P_fine[j][k][idx][:, None, :]
        dtau /= bound[None, :, None]
        J = np.concatenate([-dtau.reshape(-1, v.size), dtau.reshape(-1, v.size)])
        self._key, self._g, self._J = key, g, J
        return g, J

    def fun(self, v):
        return self._eval(v)[0]

    def jac(self, v):
        return self._eval(v)[1]
