"""Workspace constraints: the link origins stay above a floor (or mounting) plane.

.. math:: n^T p_i(q(t)) \\ge h \\qquad \\text{for every link origin } p_i \\text{ and every instant}

``p_i`` is the origin of link ``i`` (its joint frame) in the base frame by forward kinematics of
the model's chain, ``n`` the plane's unit normal (default +z) and ``h`` its offset (m).  Like the
torque limits (:class:`~dynid_env.design.limit_rows.TorquePeaks`), the constraint is nonlinear
in the coefficients: SLSQP gets one row per local minimum of each link's height on the fine
grid, re-located at every evaluation, with Jacobians by a complex step in ``q``; the end point
is scaled until the heights with a between-samples allowance (second differences) clear the
plane.  Links whose origin does not move (the first joint's) are checked once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynid_env.errors import InfeasibleError, InputError

__all__ = ["FloorPlane", "FloorConstraint", "link_origins"]


@dataclass(frozen=True)
class FloorPlane:
    """The half-space ``normal . p >= height`` the link origins must stay in (base frame, m)."""

    height: float = 0.0
    normal: tuple = (0.0, 0.0, 1.0)

    def unit_normal(self) -> np.ndarray:
        n = np.asarray(self.normal, dtype=float)
        norm = float(np.linalg.norm(n))
        if n.shape != (3,) or not norm > 0 or not np.isfinite(norm):
            raise InputError(f"expected the floor normal as 3 finite numbers, not all 0, got {self.normal!r}")
        return n / norm


def _chain(model):
    """The serial chain under a robot model or a base-parameter model (its ``joints``)."""
    for m in (model, getattr(model, "model", None)):
        if m is not None and getattr(m, "joints", None) is not None and hasattr(m.joints[0], "origin_p"):
            return m
    raise InputError(f"a floor constraint needs the robot's kinematic chain; {type(model).__name__} has none "
                     f"(use a robot model or its base-parameter model)")


def link_origins(model, q) -> np.ndarray:
    """Origins of the links (their joint frames) in the base frame, shape (M, n_dof, 3); complex-safe."""
    chain = _chain(model)
    q = np.atleast_2d(q)
    m = q.shape[0]
    dtype = np.result_type(q, float)
    R = np.broadcast_to(np.eye(3), (m, 3, 3)).astype(dtype)
    p = np.zeros((m, 3), dtype)
    out = np.empty((m, len(chain.joints), 3), dtype)
    for i, joint in enumerate(chain.joints):
        p = p + R @ joint.origin_p
        R = R @ joint.origin_R
        out[:, i] = p
        a = np.asarray(joint.axis, dtype=float)
        if joint.kind == "prismatic":
            p = p + (R @ a) * q[:, i:i + 1]
        else:
            K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            s, c = np.sin(q[:, i])[:, None, None], np.cos(q[:, i])[:, None, None]
            R = R @ (np.eye(3) + s * K + (1 - c) * (K @ K))
    return out


class FloorConstraint:
    """``(n.p_i - h) / scale >= 0`` rows at the lowest local minima of each moving link's height.

    ``scale`` (m) normalises the rows (the chain's reach); ``n_peaks`` minima per link.
    """

    def __init__(self, problem, plane: FloorPlane, n_peaks: int | None = None):
        self.problem, self.plane = problem, plane
        self.model = problem.model
        self.normal = plane.unit_normal()
        self.height = float(plane.height)
        self.n_peaks = int(n_peaks or 2 * problem.n_harmonics)
        h0 = self.heights(np.array([problem.q_home]))[0]
        bad = np.flatnonzero(h0 < self.height)
        if bad.size:
            j = int(bad[0])
            names = getattr(_chain(self.model), "link_names", None)
            name = f"link {j + 1}" + (f" ({names[j]!r})" if names else "")
            raise InfeasibleError(f"the origin of {name} at the home posture is {self.height - h0[j]:.4g} m below the "
                                  f"floor plane (height {self.height:g} m); choose another home posture or plane")
        rng = np.random.default_rng(0)
        lo = np.where(np.isfinite(problem.limits.lower), problem.limits.lower, -np.pi)
        hi = np.where(np.isfinite(problem.limits.upper), problem.limits.upper, np.pi)
        spread = self.heights(rng.uniform(lo, hi, size=(16, problem.n_dof))).std(axis=0)
        self.links = np.flatnonzero(spread > 1e-9)   # origins that move with q
        self.scale = max(1.0, float(np.abs(h0).max()))
        self.n_rows = self.links.size * self.n_peaks
        self._key = None

    def heights(self, q) -> np.ndarray:
        """``n . p_i`` per sample and link, (M, n_dof)."""
        return link_origins(self.model, q) @ self.normal

    def depth(self, z) -> np.ndarray:
        """``(h - n.p_i) / scale`` on the fine grid for the moving links (feasible where <= 0)."""
        q = self.problem.states(z, fine=True)[0]
        return (self.height - self.heights(q)[:, self.links]) / self.scale

    def max_violation(self, z, **_) -> float:
        return float(self.depth(z).max()) if self.links.size else -1.0

    def worst(self, z, *, between: bool = False) -> float:
        """Largest depth below the plane on the fine grid (m; <= 0 is clear), with the allowance."""
        if not self.links.size:
            return -np.inf
        q = self.problem.states(z, fine=True)[0]
        h = self.heights(q)[:, self.links]
        if between:
            d2 = np.abs(np.roll(h, -1, axis=0) - 2 * h + np.roll(h, 1, axis=0))
            local = np.maximum(d2, np.maximum(np.roll(d2, 1, axis=0), np.roll(d2, -1, axis=0)))
            h = h - local / 4.0
        return float((self.height - h).max())

    def _eval(self, v):
        p = self.problem
        z = v[:p.n_z]
        key = z.tobytes()
        if key == self._key:
            return self._g, self._J
        sig = self.depth(z).T                                             # (n_links, Mf): <= 0 feasible
        left, right = np.roll(sig, 1, axis=1), np.roll(sig, -1, axis=1)
        score = np.where((sig >= left) & (sig > right), sig, -np.inf)
        k = min(self.n_peaks, sig.shape[1])
        top = np.argpartition(-score, k - 1, axis=1)[:, :k]
        rows = np.arange(sig.shape[0])[:, None]
        # a link with fewer minima: its spare rows are the constant 1 (inactive, no gradient) rather
        # than copies of a minimum (duplicate rows make SLSQP's least-squares subproblem degenerate)
        valid = np.isfinite(score[rows, top]).reshape(-1)
        g = np.where(valid, -sig[rows, top].reshape(-1), 1.0)
        idx, inv = np.unique(top.reshape(-1), return_inverse=True)
        q = p.states(z, fine=True)[0][idx]
        n, u = p.n_dof, idx.size
        step = 1e-30
        qc = np.tile(q.astype(complex), (n, 1))
        for j in range(n):
            qc[j * u:(j + 1) * u, j] += 1j * step
        dh = (self.heights(qc)[:, self.links].imag / step).reshape(n, u, -1)   # d height / d q_j
        J = np.zeros((g.size, v.size))
        which = np.repeat(np.arange(self.links.size), k)
        for j in range(n):
            sl = slice(j * p.nz_joint, (j + 1) * p.nz_joint)
            J[:, sl] = (dh[j][inv, which] / self.scale * valid)[:, None] * p.P_fine[j][0][top.reshape(-1)]
        self._key, self._g, self._J = key, g, J
        return g, J

    def fun(self, v):
        return self._eval(v)[0]

    def jac(self, v):
        return self._eval(v)[1]
