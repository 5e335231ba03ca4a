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

Kinematic limits, the alternative (:class:`SampleRows`)
    Linear rows at fine-grid samples: a coarse cover plus the local peaks near their bound and
    their neighbours; after each SLSQP run every fine-grid row is checked, violated ones are
    added and SLSQP re-runs from there.  Exact on the fine grid and cheap when SLSQP's QP is
    small (few joints), but each round restarts SLSQP, and the rows grow to thousands for
    many joints.

Torque limits (:class:`TorquePeaks`)
    ``sign * tau_j(t_m) / bound_j <= 1`` at the ``2N`` highest local maxima (fine-grid samples)
    of ``+tau_j`` and ``-tau_j``, re-located at every evaluation, nonlinear in ``z``, with
    Jacobians from the state derivatives of the torque at those samples.
"""

from __future__ import annotations

import numpy as np

from dynid_env.trajectory.fourier import fourier_basis

__all__ = ["PeakConstraints", "SampleRows", "TorquePeaks", "COVER_ROWS"]

#: rows of the coarse cover of :class:`SampleRows` besides the near-active ones (all signals together)
COVER_ROWS = 600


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
        # the distinct (joint, kind) signals once (both sides of a limit share them): one batched
        # product per evaluation instead of one per side
        pairs = sorted({(j, k) for (j, k, _, _) in self.signals})
        self._pair = np.array([pairs.index((j, k)) for (j, k, _, _) in self.signals], dtype=int)
        self._pair_joint = np.array([j for j, _ in pairs], dtype=int)
        self._Pu = np.stack([p.P_fine[j][k] for j, k in pairs]) if pairs else self.P             # (n_pair, Mf, nz)
        k = self.n_peaks
        self._Zrep = np.repeat(self.Zs, k, axis=0)                                                # (n_sig*K, 2N+1, nz)
        self._row_joint = np.repeat(self.joint, k)
        self._row_kind = np.repeat(self.kind, k)
        self._harm = 2.0 * np.pi / p.period * np.arange(1, p.n_harmonics + 1)

    def fine_values(self, z) -> np.ndarray:
        """``sign * s(t) / bound`` on the fine grid, shape (n_sig, M_fine) (feasible where <= 1)."""
        zs = np.asarray(z, dtype=float).reshape(self.problem.n_dof, -1)
        if not self.signals:
            return np.zeros((0, self.P.shape[1]))
        u = np.matmul(self._Pu, zs[self._pair_joint][:, :, None])[:, :, 0]                  # (n_pair, Mf)
        return u[self._pair] * self.scale[:, None]

    def max_violation(self, z) -> float:
        return float(self.fine_values(z).max(initial=-np.inf)) - 1.0 if self.signals else -1.0

    def _peaks(self, z):
        key = np.asarray(z).tobytes()
        if key == self._key:
            return self._val, self._rows
        p = self.problem
        v = self.fine_values(z)
        n_sig, mf = v.shape
        k = min(self.n_peaks, mf)
        # local maxima (periodic grid): few per signal, ranked per signal by value
        left = np.concatenate([v[:, -1:], v[:, :-1]], axis=1)
        right = np.concatenate([v[:, 1:], v[:, :1]], axis=1)
        sig_i, idx = np.nonzero((v >= left) & (v > right))
        vals = v[sig_i, idx]
        order = np.lexsort((-vals, sig_i))
        sig_i, idx = sig_i[order], idx[order]
        start = np.searchsorted(sig_i, np.arange(n_sig))
        count = np.bincount(sig_i, minlength=n_sig)
        rank = np.arange(k)[None, :]
        # pad with the lowest kept peak of the signal (its global maximum always is one)
        pos = start[:, None] + np.minimum(rank, np.maximum(np.minimum(count, k) - 1, 0)[:, None])
        top = np.where(count[:, None] > 0, idx[np.minimum(pos, max(idx.size - 1, 0))] if idx.size else 0, 0)
        # rows in rank order: row 0 of a signal is always its highest peak (the one that meets the
        # bound keeps its row; time order, whose rows shift when a peak appears, made SLSQP lose the
        # active set: median F2 -379 against -533 over kuka_iiwa's 8 starts)
        rows_sig = np.arange(n_sig)[:, None]
        a, c, b = left[rows_sig, top], v[rows_sig, top], right[rows_sig, top]
        curv = a - 2 * c + b
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = np.where(curv < 0, 0.5 * (a - b) / curv, 0.0)
        delta = np.clip(delta, -0.5, 0.5)
        t = ((top + delta) * self.h).reshape(-1)                                              # (n_sig*K,)
        B = self._basis_rows(t)                                                               # (n_sig*K, 2N+1)
        rows = np.matmul(B[:, None, :], self._Zrep)[:, 0, :]                                  # d peak / d z_j
        zs = np.asarray(z, dtype=float).reshape(p.n_dof, -1)[self._row_joint]
        val = np.einsum("rz,rz->r", rows, zs)
        self._key, self._val, self._rows = key, val, rows
        return val, rows

    def _basis_rows(self, t) -> np.ndarray:
        """Row ``r`` of the Fourier basis of kind ``self._row_kind[r]`` at ``t[r]`` (see
        :func:`~dynid_env.trajectory.fourier.fourier_basis`), without the other two kinds."""
        wl = self._harm
        ph = t[:, None] * wl[None, :]
        s, c = np.sin(ph), np.cos(ph)
        kind = self._row_kind[:, None]
        # q: [ s/(wl), -c/(wl), 1 ];  dq: [ c, s, 0 ];  ddq: [ -wl s, wl c, 0 ]
        fa = np.where(kind == 0, s / wl, np.where(kind == 1, c, -wl * s))
        fb = np.where(kind == 0, -c / wl, np.where(kind == 1, s, wl * c))
        last = (self._row_kind == 0).astype(float)[:, None]
        return np.concatenate([fa, fb, last], axis=1)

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


class SampleRows:
    """Fine-grid limit rows handed to SLSQP: a coarse cover plus rows near their bound."""

    def __init__(self, problem, n_cover: int | None = None):
        self.problem = problem
        self.signals = problem.limit_signals()
        if n_cover is None:
            # ~1200 cover rows in all: 100 instants per signal for a 2-joint arm, fewer for
            # many joints (SLSQP's QP cost grows with rows x variables^2)
            n_cover = max(24, COVER_ROWS // max(1, len(self.signals)))
        mf = problem.t_fine.shape[0]
        self.mf = mf
        stride = max(1, mf // n_cover)
        self.cover = set(range(0, mf, stride))
        self.rows = [set(self.cover) for _ in self.signals]

    def prune(self, z, keep: float = 0.1) -> None:
        """Drop rows that are neither in the cover nor within ``keep`` (relative) of their bound at ``z``."""
        for i, v in enumerate(self.relative_values(z)):
            near = set(np.flatnonzero(v > 1.0 - keep).tolist())
            self.rows[i] = (self.rows[i] & near) | self.cover

    def relative_values(self, z):
        """``sign*s(t)/bound`` on the fine grid per signal (feasible when <= 1)."""
        p = self.problem
        return [sgn * (p.P_fine[j][k] @ z[j * p.nz_joint:(j + 1) * p.nz_joint]) / bnd
                for (j, k, sgn, bnd) in self.signals]

    def add_near(self, z, delta: float) -> int:
        """Add the local peaks with slack < delta (and neighbours); return the number of new rows."""
        added = 0
        for rows, v in zip(self.rows, self.relative_values(z)):
            peak = (v >= np.roll(v, 1)) & (v >= np.roll(v, -1)) & (v > 1.0 - delta)
            idx = np.flatnonzero(peak)  # the peak and its neighbours cover a violated stretch
            new = set()
            for off in (-8, -3, -1, 0, 1, 3, 8):
                new.update(((idx + off) % self.mf).tolist())
            before = len(rows)
            rows.update(new)
            added += len(rows) - before
        return added

    def max_violation(self, z) -> float:
        return max(float(np.max(v)) for v in self.relative_values(z)) - 1.0

    def matrix(self, n_aux: int):
        p = self.problem
        blocks = []
        for rows, (j, k, sgn, bnd) in zip(self.rows, self.signals):
            idx = np.fromiter(sorted(rows), dtype=int)
            block = np.zeros((idx.size, p.n_z + n_aux))
            block[:, j * p.nz_joint:(j + 1) * p.nz_joint] = sgn * p.P_fine[j][k][idx] / bnd
            blocks.append(block)
        return np.vstack(blocks) if blocks else np.zeros((0, p.n_z + n_aux))

    @property
    def n_rows(self) -> int:
        return int(sum(len(r) for r in self.rows))


class TorquePeaks:
    """``1 - sign * tau_j(t_m) / bound_j >= 0`` at the ``K`` highest local maxima ``t_m`` of each
    constrained joint's ``+tau`` and ``-tau`` on the fine grid (see the module docstring).

    The torque is evaluated on the whole fine grid at each call (a real regressor call); the
    Jacobian rows only at the peak samples (complex step in the states).  Unlike a fixed set of
    sample rows, the rows follow the peaks as they move, so one SLSQP run meets the bound on the
    whole fine grid.
    """

    def __init__(self, problem, torque, n_peaks: int | None = None):
        self.problem, self.torque = problem, torque
        self.n_peaks = int(n_peaks or 2 * problem.n_harmonics)
        self.near = 0.5
        self.joints = torque.joints
        self.bound = torque.bound[self.joints]
        self.n_rows = 2 * self.joints.size * self.n_peaks
        self.eps = 0.01
        self._key = None

    def fine_relative(self, z, *, sign_eps: float) -> np.ndarray:
        """``tau / bound`` (signed) on the fine grid for the constrained joints, (M_fine, n_c)."""
        q, dq, ddq = self.problem.states(z, fine=True)
        return self.torque.torque(q, dq, ddq, sign_eps=sign_eps)[:, self.joints] / self.bound

    def max_violation(self, z, *, sign_eps: float) -> float:
        return float(np.abs(self.fine_relative(z, sign_eps=sign_eps)).max()) - 1.0

    def _eval(self, v):
        p = self.problem
        z = v[:p.n_z]
        key = (z.tobytes(), self.eps)
        if key == self._key:
            return self._g, self._J
        r = self.fine_relative(z, sign_eps=self.eps)                    # (Mf, n_c)
        sig = np.concatenate([r, -r], axis=1).T                          # (2 n_c, Mf): +tau, -tau
        left, right = np.roll(sig, 1, axis=1), np.roll(sig, -1, axis=1)
        score = np.where((sig >= left) & (sig > right), sig, -np.inf)
        k = min(self.n_peaks, sig.shape[1])
        top = np.argpartition(-score, k - 1, axis=1)[:, :k]             # (2 n_c, K)
        rows = np.arange(sig.shape[0])[:, None]
        valid = np.isfinite(score[rows, top])
        low = np.where(valid, score[rows, top], np.inf).argmin(axis=1)
        top = np.where(valid, top, top[np.arange(sig.shape[0]), low][:, None])
        g = 1.0 - sig[rows, top].reshape(-1)
        # Jacobian at the distinct samples of the peaks within reach of the bound; the rows of the
        # peaks below half the bound are left 0 (inactive; a rising one is near the bound, with its
        # row, an iterate later)
        near = (sig[rows, top] > self.near).reshape(-1)
        idx, inv = np.unique(np.where(near, top.reshape(-1), -1), return_inverse=True)
        has_far = idx.size and idx[0] < 0
        idx = idx[1:] if has_far else idx
        inv = inv - 1 if has_far else inv
        q, dq, ddq = (s[idx] for s in p.states(z, fine=True))
        _, D = self.torque.linearize(q, dq, ddq, sign_eps=self.eps)      # (3n, u, n)
        n = p.n_dof
        dtau = np.zeros((idx.size, self.joints.size, v.size))            # d tau_c(t_u) / dz / bound_c
        for j in range(n):
            sl = slice(j * p.nz_joint, (j + 1) * p.nz_joint)
            for kk in range(3):
                dtau[:, :, sl] += D[kk * n + j][:, self.joints, None] * p.P_fine[j][kk][idx][:, None, :]
        dtau /= self.bound[None, :, None]
        n_c = self.joints.size
        which = np.repeat(np.arange(2 * n_c), k)                         # signal of each row
        sign = np.where(which < n_c, 1.0, -1.0)
        J = np.zeros((g.size, v.size))
        J[near] = -sign[near, None] * dtau[inv[near], (which % n_c)[near]]
        self._key, self._g, self._J = key, g, J
        return g, J

    def fun(self, v):
        return self._eval(v)[0]

    def jac(self, v):
        return self._eval(v)[1]
