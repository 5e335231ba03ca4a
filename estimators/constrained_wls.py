r"""Weighted least squares under bounds and linear inequalities, solved with OSQP.

.. math::

    \min_\theta \tfrac12 (W\theta - \tau)^T\Sigma^{-1}(W\theta - \tau)
    \quad\text{s.t.}\quad l \le A\theta \le u,

i.e. the QP with :math:`P = W^T\Sigma^{-1}W`, :math:`q = -W^T\Sigma^{-1}\tau`.
The constraint rows come from three sources, each named so an infeasible
problem can say which ones clash:

* ``positive_friction`` (default True): every parameter whose name is a
  friction coefficient (``FV*``, ``FC*``, ``Fv*``, ``Fc*``) is ``>= 0``;
* ``positive_mass`` (default True): parameters named ``M<j>`` (a link mass,
  identifiable on its own) are ``>= 0``;
* ``bounds``: ``{name: (low, high)}`` (``None`` = unbounded side), and
  ``A, lb, ub``: extra rows ``lb <= A theta <= ub``.

Covariance: the unconstrained :math:`(W^T\Sigma^{-1}W)^{-1}` projected on the
subspace left free by the active constraints,
:math:`Z (Z^T W^T\Sigma^{-1}W Z)^{-1} Z^T` (active directions have zero variance).
"""

from __future__ import annotations

import contextlib
import os
import re
import sys

import numpy as np

from dynid_env.errors import ConvergenceError, InfeasibleError, InputError, ShapeError
from dynid_env.plugins.estimator import Estimator

from dynid_env.estimators._weighted_lstsq import check_enough_rows, check_rank, solve_svd, whiten

__all__ = ["ConstrainedWLS"]

_FRICTION = re.compile(r"^(F[VC]|f[vc]|F[vc])_?\d*$")
_MASS = re.compile(r"^[Mm]_?\d+$")


@contextlib.contextmanager
def _quiet_c_stdout():
    """Silence OSQP's C-level prints (it prints polishing notes even with verbose=False).

    Library code must not print; Python-level redirection cannot catch C
    ``printf``, so file descriptor 1 is pointed at /dev/null for the solve.
    """
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # pytest capture or no real stdout
        fd = 1
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            try:
                yield
            finally:
                os.dup2(saved, fd)
    finally:
        os.close(saved)


class ConstrainedWLS(Estimator):
    """WLS with bound and linear-inequality constraints (OSQP).

    Parameters
    ----------
    positive_friction, positive_mass : bool, default True
        Add ``>= 0`` for parameters named as friction coefficients / link masses.
    nonnegative : sequence of str
        Further parameters constrained ``>= 0`` (e.g. the paper set's ``p1, p3, p6..p9``).
    bounds : dict or None
        ``{param_name: (low, high)}``; ``None`` entries are unbounded.
    A, lb, ub : array_like or None
        Extra constraints ``lb <= A @ theta <= ub`` (A of shape (n_cons, n_params)).
    eps : float, default 1e-10
        OSQP absolute and relative tolerance (solution polished).
    """

    name = "cwls"
    recovery_rtol = 1e-6
    sigma_weighted = True
    _defaults = {"positive_friction": True, "positive_mass": True, "nonnegative": (), "bounds": None,
                 "A": None, "lb": None, "ub": None, "eps": 1e-10}

    def constraints(self, names):
        """Return ``(A, l, u, labels)`` of the constraint rows for parameters ``names``."""
        n = len(names)
        rows, lo, hi, labels = [], [], [], []

        def bound(i, low, high, why):
            e = np.zeros(n)
            e[i] = 1.0
            rows.append(e)
            lo.append(-np.inf if low is None else float(low))
            hi.append(np.inf if high is None else float(high))
            labels.append(why)

        for i, nm in enumerate(names):
            if self.positive_friction and _FRICTION.match(nm):
                bound(i, 0.0, None, f"{nm} >= 0 (positive friction)")
            if self.positive_mass and _MASS.match(nm):
                bound(i, 0.0, None, f"{nm} >= 0 (positive mass)")
        for nm in self.nonnegative or ():
            if nm not in names:
                raise InputError(f"cwls: nonnegative names unknown parameter {nm!r} (parameters: {', '.join(names)})")
            if not ((self.positive_friction and _FRICTION.match(nm)) or (self.positive_mass and _MASS.match(nm))):
                bound(list(names).index(nm), 0.0, None, f"{nm} >= 0 (nonnegative)")
        for nm, lh in (self.bounds or {}).items():
            if nm not in names:
                import difflib

                close = difflib.get_close_matches(nm, list(names), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                raise InputError(f"cwls: bounds name unknown parameter {nm!r}{hint} (parameters: {', '.join(names)})")
            low, high = lh
            if low is not None and high is not None and low > high:
                raise InfeasibleError(f"cwls: bound on {nm} is empty: low {low} > high {high}")
            bound(list(names).index(nm), low, high, f"{low} <= {nm} <= {high} (user bound)")
        if self.A is not None:
            A = np.atleast_2d(np.asarray(self.A, dtype=float))
            if A.shape[1] != n:
                raise ShapeError(f"cwls: expected A of shape (n_cons, {n}), got {A.shape}")
            lb = np.full(A.shape[0], -np.inf) if self.lb is None else np.broadcast_to(np.asarray(self.lb, float), A.shape[:1])
            ub = np.full(A.shape[0], np.inf) if self.ub is None else np.broadcast_to(np.asarray(self.ub, float), A.shape[:1])
            for r, a, b in zip(A, lb, ub):
                if a > b:
                    raise InfeasibleError(f"cwls: linear constraint row {len(labels)} is empty: lb {a} > ub {b}")
                rows.append(r)
                lo.append(a)
                hi.append(b)
                labels.append(f"{a} <= A[{len(labels) - 0}] @ theta <= {b} (user inequality)")
        if not rows:
            return np.zeros((0, n)), np.zeros(0), np.zeros(0), []
        return np.array(rows), np.array(lo), np.array(hi), labels

    def _fit(self, data) -> None:
        import osqp
        import scipy.sparse as sp

        names = data.param_names
        check_enough_rows(data.n_rows, data.n_params, "cwls")
        Wn, tn = whiten(data.W, data.tau, data.Sigma)
        svd = check_rank(Wn, names, "cwls")
        A, lo, hi, labels = self.constraints(names)
        F = Wn.T @ Wn
        n = data.n_params
        # A convex QP whose unconstrained optimum is feasible has that optimum as its solution.
        theta_u, cov_u = solve_svd(*svd, tn)
        if A.shape[0] == 0 or np.all((A @ theta_u >= lo) & (A @ theta_u <= hi)):
            self.status_ = "unconstrained optimum feasible"
            self.active_constraints_ = []
            self._finish(data, theta_u, cov_u)
            return
        # Scale columns so OSQP sees a well-conditioned Hessian (parameters span decades).
        scale = 1.0 / np.linalg.norm(Wn, axis=0)
        Ws = Wn * scale
        H = Ws.T @ Ws
        g = -Ws.T @ tn
        As = A * scale  # theta = scale * x
        solver = osqp.OSQP()
        solver.setup(P=sp.triu(sp.csc_matrix(H), format="csc"), q=g, A=sp.csc_matrix(As), l=lo, u=hi,
                     eps_abs=float(self.eps), eps_rel=float(self.eps), polishing=True, max_iter=200000, verbose=False)
        with _quiet_c_stdout():
            res = solver.solve(raise_error=False)
        status = str(res.info.status)
        if "infeasible" in status and "dual" not in status:
            cert = getattr(res, "prim_inf_cert", None)
            clash = [labels[i] for i in np.flatnonzero(np.abs(cert) > 1e-6 * np.abs(cert).max())] if cert is not None and labels else labels
            raise InfeasibleError(
                f"cwls: the constraints admit no parameter vector (OSQP: {status}); "
                f"conflicting constraints: {'; '.join(clash)}. Relax or remove one of them"
            )
        if status not in ("solved", "solved inaccurate"):
            raise ConvergenceError(f"cwls: OSQP stopped with status {status!r} after {res.info.iter} iterations")
        x = np.asarray(res.x, dtype=float)
        theta = x * scale
        self.status_ = status
        # Active constraints: within tolerance of either side.
        Ax = A @ theta
        tol = 1e-7 * (1 + np.abs(Ax))
        active = (np.abs(Ax - lo) <= tol) | (np.abs(Ax - hi) <= tol)
        self.active_constraints_ = [labels[i] for i in np.flatnonzero(active)]
        if active.any():
            Aa = A[active]
            _, sv, Vt = np.linalg.svd(Aa)
            rank = int((sv > 1e-12 * sv[0]).sum())
            Z = Vt[rank:].T
            cov = Z @ np.linalg.solve(Z.T @ F @ Z, Z.T) if Z.shape[1] else np.zeros((n, n))
        else:
            cov = np.linalg.inv(F)
        self._finish(data, theta, cov)
