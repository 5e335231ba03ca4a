"""The excitation-design problem as linear algebra: variables, W(z), dW/dz, limit rows.

Decision variables
------------------
Per joint the Fourier coefficients ``c_j`` (length ``2N+1``) must satisfy the
three boundary equalities ``E c_j = [q_home_j, 0, 0]`` (at rest at the home
posture at t0 and T, see :func:`~dynid_env.trajectory.fourier.boundary_matrix`).
They are eliminated analytically: ``c_j = q_home_j e_q0 + Z_j z_j`` with ``Z_j``
a basis of the null space of ``E`` (``2N-2`` columns), so every iterate meets the
boundary conditions to rounding error and the optimizer sees only
``n_dof*(2N-2)`` free variables; ``z = 0`` is the arm resting at ``q_home``.  The
columns of ``Z_j`` are scaled so that a unit step in any ``z`` moves the joint
by at most its limits, which keeps the problem well conditioned.

Samples are affine in ``z``: ``q[:, j] = q_home_j + Pq_j @ z_j``, ``dq[:, j] = Pdq_j @ z_j``
(likewise ddq), so the limits are the linear rows ``L_k,j z_j <= bound - home`` and the chain rule for any
function of ``W`` needs only the state derivatives of the regressor,
``dY/dq_j, dY/ddq_j, dY/dddq_j`` at each sample (taken by complex step, the
regressor being complex-safe with ``sign_eps > 0``).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from dynid_env.errors import InfeasibleError, InputError, ShapeError
from dynid_env.trajectory.fourier import (FourierTrajectory, TrajectoryLimits, boundary_matrix, fourier_basis,
                                          rest_coefficients, time_grid)
from dynid_env.trajectory.limits import home_posture

__all__ = ["DesignProblem", "joint_names"]


def joint_names(model):
    """The joint names of a robot model or of the robot under a base-parameter model (or None)."""
    names = getattr(model, "joint_names", None)
    if names is None:
        names = getattr(getattr(model, "model", None), "joint_names", None)
    return list(names) if names is not None else None

_KINDS = ("position", "velocity", "acceleration")


class DesignProblem:
    """Grid, bases and limit rows of one design setting.

    Parameters
    ----------
    model : linear-in-parameters model
        ``n_dof``, ``n_params``, ``regressor(q, dq, ddq, *, sign_eps)`` -> (M, n_dof, N_b).
    limits : TrajectoryLimits or an object with lower/upper/velocity/acceleration
    n_harmonics, period, rate : Fourier series and sampling grid (``M = round(T*rate)``).
    Sigma : None, per-joint variances (n_dof,), per-row variances (M*n_dof,) or a matrix.
    q_home : "mid" (default), "zero" or array (n_dof,)
        The posture the trajectory is centred on and rests at (see
        :func:`~dynid_env.trajectory.limits.home_posture`).
    torque : None or :class:`~dynid_env.design.torque.TorqueLimit`
        Torque rows of the nominal model (see :func:`~dynid_env.design.torque.torque_limit`).
    """

    def __init__(self, model, limits, *, n_harmonics: int = 5, period: float = 20.0, rate: float = 100.0,
                 Sigma=None, fine_factor: int = 10, q_home="mid", torque=None):
        self.model = model
        self.n_dof = int(model.n_dof)
        self.n_params = int(model.n_params)
        self.n_harmonics = int(n_harmonics)
        self.period = float(period)
        self.rate = float(rate)
        if not isinstance(limits, TrajectoryLimits):
            limits = TrajectoryLimits.from_model(limits)
        if limits.n_dof != self.n_dof:
            raise ShapeError(f"expected limits for {self.n_dof} joints, got {limits.n_dof}")
        self.limits = limits
        self.q_home = home_posture(limits, q_home, joint_names=joint_names(model))
        self.t = time_grid(self.period, self.rate)
        self.t_fine = time_grid(self.period, self.rate, oversample=fine_factor)
        self.n_samples = self.t.shape[0]
        self._check_feasible_setting()
        self.Sigma = self._expand_sigma(Sigma)

        E = boundary_matrix(self.n_harmonics, self.period)
        Z0 = scipy.linalg.null_space(E)  # (2N+1, 2N-2), orthonormal
        self.x_home = rest_coefficients(self.q_home, self.n_harmonics)
        bq, bdq, bddq = fourier_basis(self.t, self.n_harmonics, self.period)
        fq, fdq, fddq = fourier_basis(self.t_fine, self.n_harmonics, self.period)
        self.Z, self.P, self.P_fine = [], [], []
        for j in range(self.n_dof):
            bound = np.array([max(limits.upper[j] - self.q_home[j], self.q_home[j] - limits.lower[j]),
                              limits.velocity[j], limits.acceleration[j]])
            bound = np.where(np.isfinite(bound), bound, 1.0)
            peak = np.stack([np.abs(B @ Z0).max(axis=0) for B in (fq, fdq, fddq)])  # (3, nz)
            scale = (peak / bound[:, None]).max(axis=0)
            Zj = Z0 / scale
            self.Z.append(Zj)
            self.P.append(tuple(B @ Zj for B in (bq, bdq, bddq)))
            self.P_fine.append(tuple(B @ Zj for B in (fq, fdq, fddq)))
        self.nz_joint = Z0.shape[1]
        self.n_z = self.n_dof * self.nz_joint
        self.stride = 1
        self.weight = 1.0
        self.torque = torque
        #: workspace constraints, each :class:`~dynid_env.design.workspace.ClearanceRows` (floor, distances, plugins)
        self.workspace = []

    def view(self, stride: int) -> "DesignProblem":
        """The same problem on every ``stride``-th grid sample, rows weighted by ``sqrt(stride)``.

        ``W_view^T W_view`` is then a quadrature of the full ``W^T W`` (same scale),
        so every criterion keeps its meaning (cond, F2 and its omega2 alike) while
        each evaluation costs ``1/stride``.  Used for the search stages; limits and
        the final polish stay on the full grid.
        """
        import copy

        stride = int(stride)
        if stride == 1:
            return self
        if self.Sigma is not None and self.Sigma.ndim == 2:
            raise InputError("a grid view needs a diagonal Sigma (per-row variances)")
        v = copy.copy(self)
        v.stride = stride
        v.weight = float(np.sqrt(stride))
        v.P = [tuple(P[::stride] for P in Pj) for Pj in self.P]
        v.t = self.t[::stride]
        if self.Sigma is not None:
            v.Sigma = self.Sigma.reshape(self.n_samples, self.n_dof)[::stride].reshape(-1)
        return v

    # -- setting checks ------------------------------------------------------------------
    def _check_feasible_setting(self) -> None:
        # q_home strictly inside the position limits is checked by home_posture (naming the joint)
        if self.n_harmonics < 2:
            raise InfeasibleError(
                f"too few harmonics: with N = {self.n_harmonics} the 3 boundary equalities q = dq = ddq = 0 "
                f"leave 2N-2 = {2 * self.n_harmonics - 2} free coefficients per joint; use N >= 2 "
                f"(and enough for the {self.n_params} parameters)")
        if self.n_samples * self.n_dof < self.n_params:
            raise InfeasibleError(
                f"too few samples: M*n_dof = {self.n_samples}*{self.n_dof} < {self.n_params} parameters; "
                f"raise the sampling rate or the period")
        if self.n_dof * (2 * self.n_harmonics - 2) < 1:
            raise InfeasibleError("no free trajectory coefficient after the boundary equalities")

    def _expand_sigma(self, Sigma):
        if Sigma is None:
            return None
        S = np.asarray(Sigma, dtype=float)
        rows = self.n_samples * self.n_dof
        if S.ndim == 1 and S.shape[0] == self.n_dof:
            S = np.tile(S, self.n_samples)
        if S.ndim == 1 and S.shape[0] != rows:
            raise ShapeError(f"expected Sigma of shape ({self.n_dof},) per joint or ({rows},) per row, got {S.shape}")
        if S.ndim == 2 and S.shape != (rows, rows):
            raise ShapeError(f"expected Sigma of shape ({rows}, {rows}), got {S.shape}")
        if S.ndim not in (1, 2):
            raise ShapeError(f"expected Sigma 1-D or 2-D, got shape {S.shape}")
        if S.ndim == 1 and not (np.isfinite(S).all() and (S > 0).all()):
            raise InputError("expected Sigma variances to be finite and > 0")
        return S

    # -- limit rows ----------------------------------------------------------------------
    def max_feasible_scale(self, z) -> float:
        """Largest ``s`` with ``s z`` within the limits on the fine grid.

        The feasible set is convex and contains 0 (the arm resting at ``q_home``,
        strictly inside the limits), so every ``s' <= s`` is feasible too.
        """
        worst = 0.0
        for (j, k, sgn, bnd) in self.limit_signals():
            v = sgn * (self.P_fine[j][k] @ z[j * self.nz_joint:(j + 1) * self.nz_joint])
            top = float(v.max())
            if top > 0:
                worst = max(worst, np.inf if bnd <= 0 else top / bnd)
        return np.inf if worst == 0 else 1.0 / worst

    def certified_scale(self, z) -> float:
        """Largest ``s`` with ``s z`` within the limits at *every instant*, not only on the fine grid.

        Between two fine-grid samples (spacing ``h``) a signal can rise above its
        nearest sample by at most ``h**2 / 8 * max|s''|``, and a Fourier signal's
        ``max|s''|`` is at most the sum of its harmonics' amplitudes times
        ``(l omega_f)**2``.  Adding that margin to each fine-grid peak gives a
        bound that holds between samples too -- so any later check, at any rate
        (``dynid collect`` checks every millisecond), passes.
        """
        h = self.period / self.t_fine.shape[0]
        wl = 2.0 * np.pi / self.period * np.arange(1, self.n_harmonics + 1)
        zs = np.asarray(z, dtype=float).reshape(self.n_dof, self.nz_joint)
        worst = 0.0
        for (j, k, sgn, bnd) in self.limit_signals():
            c = self.Z[j] @ zs[j]  # [a_1..a_N, b_1..b_N, q0] (q = sum a/(l w) sin - b/(l w) cos + q0)
            amplitude = np.hypot(c[:self.n_harmonics], c[self.n_harmonics:2 * self.n_harmonics])
            curvature = float(np.sum(wl ** (k + 1) * amplitude))  # bound on |d^2/dt^2| of q, dq or ddq
            top = float((sgn * (self.P_fine[j][k] @ zs[j])).max()) + h * h / 8.0 * curvature
            if top > 0:
                worst = max(worst, np.inf if bnd <= 0 else top / bnd)
        return np.inf if worst == 0 else 1.0 / worst

    def z_bounds(self) -> np.ndarray:
        """``|z_i| <= b_i`` (n_z,) met by every trajectory within the kinematic limits (inf: none).

        A signal within ``|s(t)| <= r`` has ``rms(s) <= r``, so ``z_j^T G z_j <= r**2`` with
        ``G = P^T P / M_fine`` (the fine-grid Gram matrix of the joint's signal), which bounds each
        coordinate by ``r sqrt((G^-1)_ii)``; the smallest over the joint's limited signals is taken.
        The bounds cut nothing feasible; as SLSQP bounds they keep its first quasi-Newton steps
        (identity Hessian) from leaving the limits by orders of magnitude.
        """
        out = np.full(self.n_z, np.inf)
        mf = self.t_fine.shape[0]
        rooms = {}
        for (j, k, _, bnd) in self.limit_signals():
            rooms[(j, k)] = max(rooms.get((j, k), 0.0), bnd)
        for (j, k), room in rooms.items():
            P = self.P_fine[j][k]
            G = P.T @ P / mf
            b = room * np.sqrt(np.clip(np.diag(np.linalg.pinv(G)), 0.0, None))
            sl = slice(j * self.nz_joint, (j + 1) * self.nz_joint)
            out[sl] = np.minimum(out[sl], b)
        return out

    def limit_signals(self):
        """``(joint, kind, sign, bound)`` of every finite one-sided limit: ``sign * s_kind,j(t) <= bound``
        where ``s`` is the excursion from the home posture (``q - q_home``, ``dq``, ``ddq``); bound > 0."""
        lim = self.limits
        out = []
        for j in range(self.n_dof):
            up = (lim.upper[j] - self.q_home[j], lim.velocity[j], lim.acceleration[j])
            lo = (self.q_home[j] - lim.lower[j], lim.velocity[j], lim.acceleration[j])
            for k in range(3):
                for sgn, bnd in ((1.0, up[k]), (-1.0, lo[k])):
                    if np.isfinite(bnd):
                        out.append((j, k, sgn, float(bnd)))
        return out

    # -- states, W and its derivatives -----------------------------------------------------
    def states(self, z, fine: bool = False):
        """``q, dq, ddq`` each of shape (M, n_dof) on the grid (or the fine grid)."""
        P = self.P_fine if fine else self.P
        zs = np.asarray(z).reshape(self.n_dof, self.nz_joint)
        q, dq, ddq = (np.column_stack([P[j][k] @ zs[j] for j in range(self.n_dof)]) for k in range(3))
        return q + self.q_home, dq, ddq

    def coefficients(self, z) -> np.ndarray:
        """Flat Fourier coefficient vector ``x`` (joint-major, see :class:`FourierTrajectory`)."""
        zs = np.asarray(z).reshape(self.n_dof, self.nz_joint)
        return self.x_home + np.concatenate([self.Z[j] @ zs[j] for j in range(self.n_dof)])

    def trajectory(self, z) -> FourierTrajectory:
        return FourierTrajectory.from_vector(self.coefficients(z), self.n_dof, self.n_harmonics, self.period)

    def z_from_trajectory(self, traj: FourierTrajectory) -> np.ndarray:
        """Inverse of :meth:`coefficients` for a trajectory meeting the boundary conditions."""
        c = (traj.to_vector() - self.x_home).reshape(self.n_dof, -1)
        return np.concatenate([np.linalg.lstsq(self.Z[j], c[j], rcond=None)[0] for j in range(self.n_dof)])

    def observation_matrix(self, z, *, sign_eps: float = 0.0) -> np.ndarray:
        """``W(z)`` of shape (M*n_dof, N_b), sample-major; ``sign_eps = 0`` is the exact model."""
        q, dq, ddq = self.states(z)
        Y = self.model.regressor(q, dq, ddq, sign_eps=sign_eps)
        W = Y.reshape(-1, Y.shape[-1])
        return W * self.weight if self.stride > 1 else W

    def linearize(self, z, *, sign_eps: float):
        """``W(z)`` and the state derivatives ``D`` of shape (3*n_dof, M, n_dof, N_b).

        ``D[k*n_dof + j]`` is ``dY/ds_j`` for state ``s = (q, dq, ddq)[k]`` at each
        sample (see :mod:`dynid_env.model.regressor_derivatives`).
        """
        from dynid_env.model.regressor_derivatives import regressor_state_derivatives

        Y, D = regressor_state_derivatives(self.model, *self.states(z), sign_eps=sign_eps)
        W = Y.reshape(-1, Y.shape[-1])
        if self.stride > 1:
            return W * self.weight, D * self.weight
        return W, D

    def gradient(self, G, z, *, sign_eps: float) -> np.ndarray:
        """``dF/dz`` (n_z,) from ``G = dF/dW`` at ``z`` without the state derivatives ``D``
        (:func:`~dynid_env.design.state_gradient.state_gradient`); equals ``pullback(G, D)``."""
        from dynid_env.design.state_gradient import state_gradient

        G = np.asarray(G, dtype=float) * (self.weight if self.stride > 1 else 1.0)
        h = state_gradient(self.model, *self.states(z), G, sign_eps=sign_eps)
        return self._to_z(h[None])[0]

    def pullback(self, G, D) -> np.ndarray:
        """Chain rule: ``dF/dz`` (n_z,) from ``G = dF/dW`` (shape of W) and ``D`` of :meth:`linearize`."""
        G3 = np.asarray(G).reshape((1,) + D.shape[1:])
        return self._to_z(self._dense_h(G3, D))[0]

    @staticmethod
    def _dense_h(G, D):
        """``h[b, s, k] = sum_{r,c} D[s,k,r,c] G[b,k,r,c]`` (elementwise; the blocks are small)."""
        s, m = D.shape[:2]
        Dm = D.reshape(s, m, -1)
        return np.stack([(Dm * g.reshape(1, m, -1)).sum(axis=2) for g in G])

    def pullback_rows(self, J, D) -> np.ndarray:
        """``dg_i/dz`` for a stack of ``dg_i/dW``: dense ``(n, *W.shape)``, a
        :class:`~dynid_env.plugins.criterion.RankOneRows` or a list of those; returns (n_rows, n_z)."""
        from dynid_env.plugins.criterion import RankOneRows

        if isinstance(J, (list, tuple)):
            parts = [self.pullback_rows(b, D) for b in J]
            return np.vstack(parts) if parts else np.zeros((0, self.n_z))
        shape = D.shape[1:]  # (M, n, N_b)
        if isinstance(J, RankOneRows):
            L = J.left.reshape((-1,) + shape[:2])                    # (u, M, n)
            R = J.right                                              # (u, N_b)
            s3, m, n, nb = D.shape
            DR = (D.reshape(-1, nb) @ R.T).reshape(s3, m, n, R.shape[0])  # (3n, M, n, u): one BLAS call
            Lt = np.ascontiguousarray(L.transpose(1, 2, 0))          # (M, n, u)
            h = DR[:, :, 0, :] * Lt[None, :, 0, :]
            for r in range(1, n):
                h += DR[:, :, r, :] * Lt[None, :, r, :]
            unique = self._to_z_last(h)                              # (u, n_z)
            return unique[J.index] * J.coef[:, None]
        h = self._dense_h(np.asarray(J).reshape((-1,) + shape), D)
        return self._to_z(h)

    def _to_z_last(self, h) -> np.ndarray:
        """Like :meth:`_to_z` for ``h`` laid out (3n, M, b)."""
        n = self.n_dof
        out = np.empty((h.shape[2], self.n_z))
        for j in range(n):
            sl = slice(j * self.nz_joint, (j + 1) * self.nz_joint)
            out[:, sl] = sum(h[k * n + j].T @ self.P[j][k] for k in range(3))
        return out

    def _to_z(self, h) -> np.ndarray:
        """Map per-sample state sensitivities ``h`` (b, 3n, M) to ``dz`` (b, n_z)."""
        n = self.n_dof
        out = np.empty((h.shape[0], self.n_z))
        for j in range(n):
            sl = slice(j * self.nz_joint, (j + 1) * self.nz_joint)
            out[:, sl] = sum(h[:, k * n + j] @ self.P[j][k] for k in range(3))
        return out
