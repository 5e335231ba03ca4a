"""Workspace constraints in the design: clearances of the arm kept >= 0 on the fine grid.

Every workspace constraint (:class:`~dynid_env.plugins.workspace.WorkspaceConstraint`: the
built-in floor plane and minimum distances, or a plugin's) gives clearances ``c_k(q)`` in metres,
``>= 0`` allowed.  :class:`ClearanceRows` turns one into SLSQP constraints the same way for all:

.. math:: c_k(q(t)) / s \\ge 0 \\quad \\text{at the lowest local minima of each signal } k

on the fine grid, re-located at every evaluation (``s``: the clearances' scale at home, at least
1 m), with Jacobians by a complex step in ``q`` chained through the position basis.  The end
point is scaled until the clearances minus a between-samples allowance (a quarter of the local
second difference) are >= 0 (:func:`~dynid_env.design.starts.feasible_scale`).  Signals that do
not move with ``q`` (the first link's origin, two spheres on one link) are checked once, at home.

The floor:

.. math:: n^T p_i(q(t)) - h \\ge 0 \\qquad \\text{for every link origin } p_i

``p_i`` is the origin of link ``i`` (its joint frame) in the base frame, ``n`` the plane's unit
normal (default +z) and ``h`` its offset (m).  Distances between links are
:mod:`dynid_env.design.collision`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynid_env.errors import InfeasibleError, InputError
from dynid_env.model.kinematics import chain_of
from dynid_env.plugins.workspace import WorkspaceConstraint, check_number

__all__ = ["FloorPlane", "Floor", "FloorConstraint", "ClearanceRows", "link_origins", "resolve_workspace",
           "workspace_report"]


@dataclass(frozen=True)
class FloorPlane:
    """The half-space ``normal . p >= height`` the link origins must stay in (base frame, m)."""

    height: float = 0.0
    normal: tuple = (0.0, 0.0, 1.0)

    def unit_normal(self) -> np.ndarray:
        n = np.asarray(self.normal, dtype=float)
        norm = float(np.linalg.norm(n)) if n.shape == (3,) else 0.0
        if not norm > 0 or not np.isfinite(norm):
            raise InputError(f"expected the floor normal as 3 finite numbers, not all 0, got {self.normal!r}")
        return n / norm


def _chain(model):
    """The serial chain under a robot model or a base-parameter model (its ``joints``)."""
    return chain_of(model)


def link_origins(model, q) -> np.ndarray:
    """Origins of the link frames in the base frame, shape (M, n_dof, 3); complex-safe.

    A prismatic link's origin includes its slide (the link's own frame, as
    :func:`~dynid_env.model.kinematics.link_frames` gives it)."""
    from dynid_env.model.kinematics import link_frames

    return link_frames(model, q)[1]


class Floor(WorkspaceConstraint):
    """Every link origin above a plane: clearance ``n . p_i - height`` (m) per link."""

    name = "floor"
    summary = "every link origin above the plane n . p >= height (base frame, m)"
    defaults = {"height": 0.0, "normal": (0.0, 0.0, 1.0)}

    def _validate(self) -> None:
        self.height = check_number(self.height, "the floor height (m)")
        try:
            normal = tuple(float(v) for v in self.normal)
        except (TypeError, ValueError):
            raise InputError(f"expected the floor normal as 3 finite numbers, not all 0, got {self.normal!r}") from None
        self.unit = FloorPlane(self.height, normal).unit_normal()
        self.normal = tuple(float(v) for v in self.unit)
        self.options.update(height=self.height, normal=self.normal)

    def bind(self, model) -> None:
        self.model = model
        names = getattr(_chain(model), "link_names", None) or [None] * len(_chain(model).joints)
        self._labels = [f"link {j + 1}" + (f" ({n!r})" if n else "") for j, n in enumerate(names)]

    @property
    def labels(self) -> list[str]:
        return [f"the origin of {name}" for name in self._labels]

    def clearance(self, q):
        return link_origins(self.model, q) @ self.unit - self.height

    def home_message(self, k: int, value: float) -> str:
        return (f"the origin of {self._labels[k]} at the home posture is {-value:.4g} m below the floor plane "
                f"(height {self.height:g} m); choose another home posture or plane")


def resolve_workspace(items=(), *, floor=None, host=None) -> list[WorkspaceConstraint]:
    """Constraint instances from ``floor`` (a height or :class:`FloorPlane`) and ``items``.

    Each item is a :class:`WorkspaceConstraint` instance, a registered name, ``(name, options)``
    or a mapping ``{"name": ..., **options}``; names are looked up in the plugin host's
    ``workspace_constraints`` registry (an unknown one lists what exists).
    """
    out = []
    if floor is not None:
        plane = floor if isinstance(floor, FloorPlane) else FloorPlane(height=check_number(floor, "floor (m)"))
        out.append(Floor(height=plane.height, normal=plane.normal))
    if items is None or isinstance(items, (str, WorkspaceConstraint, dict)):
        items = [] if items is None else [items]
    for item in items:
        if isinstance(item, WorkspaceConstraint):
            out.append(item)
            continue
        if isinstance(item, str):
            name, options = item, {}
        elif isinstance(item, dict) and "name" in item:
            name, options = item["name"], {k: v for k, v in item.items() if k != "name"}
        elif isinstance(item, (tuple, list)) and len(item) == 2 and isinstance(item[1], dict):
            name, options = item
        else:
            raise InputError(f"expected a workspace constraint as an instance, a name, (name, options) or "
                             f"{{'name': ..., ...}}, got {item!r}")
        if host is None:
            from dynid_env.plugins.registry import get_host

            host = get_host()
        out.append(host.workspace_constraints.get(name)(**options))
    return out


class ClearanceRows:
    """SLSQP rows ``c_k / scale >= 0`` at the lowest local minima of each moving signal of a constraint.

    The protocol the optimiser uses for every workspace constraint: ``n_rows``, ``fun(v)``,
    ``jac(v)`` (``v = [z, aux]``), ``max_violation(z)``, ``worst(z, between=)`` (the largest
    violation on the fine grid in m, <= 0 clear) and ``describe(z)`` (for summary.json).
    Raises :class:`InfeasibleError` when the home posture already violates the constraint.
    The constraint is bound to ``problem.model`` unless it is bound already.
    """

    def __init__(self, problem, constraint: WorkspaceConstraint, n_peaks: int | None = None):
        self.problem, self.constraint = problem, constraint
        if getattr(constraint, "model", None) is None:
            # an instance already bound keeps its robot: the paper's planar2 model has no chain of
            # its own, so `dynid design` binds the constraints to the robot it loaded
            constraint.bind(problem.model)
        self.n_peaks = int(n_peaks or 2 * problem.n_harmonics)
        c0 = self._clearance(np.array([problem.q_home]))[0]
        for k in np.flatnonzero(c0 < 0)[:1]:
            raise InfeasibleError(constraint.home_message(int(k), float(c0[k])))
        rng = np.random.default_rng(0)
        lo = np.where(np.isfinite(problem.limits.lower), problem.limits.lower, -np.pi)
        hi = np.where(np.isfinite(problem.limits.upper), problem.limits.upper, np.pi)
        spread = self._clearance(rng.uniform(lo, hi, size=(16, problem.n_dof))).std(axis=0)
        self.links = np.flatnonzero(spread > 1e-9)   # signals that move with q (for the floor: link origins)
        self.scale = max(1.0, float(np.abs(c0).max()))
        self.n_rows = self.links.size * self.n_peaks
        self._key = None

    def _clearance(self, q) -> np.ndarray:
        c = self.constraint.clearance(q)
        if c.shape != (np.atleast_2d(q).shape[0], len(self.constraint.labels)):
            raise InputError(f"workspace constraint {self.constraint.name!r}: expected clearance(q) of shape "
                             f"({np.atleast_2d(q).shape[0]}, {len(self.constraint.labels)}), got {c.shape}")
        return c

    def depth(self, z) -> np.ndarray:
        """``-c_k / scale`` on the fine grid for the moving signals (feasible where <= 0)."""
        q = self.problem.states(z, fine=True)[0]
        return -self._clearance(q)[:, self.links] / self.scale

    def max_violation(self, z, **_) -> float:
        return float(self.depth(z).max()) if self.links.size else -1.0

    def worst(self, z, *, between: bool = False) -> float:
        """Largest violation on the fine grid (m; <= 0 is clear), with the between-samples allowance."""
        if not self.links.size:
            return -np.inf
        c = self._clearance(self.problem.states(z, fine=True)[0])[:, self.links]
        if between:
            d2 = np.abs(np.roll(c, -1, axis=0) - 2 * c + np.roll(c, 1, axis=0))
            c = c - np.maximum(d2, np.maximum(np.roll(d2, 1, axis=0), np.roll(d2, -1, axis=0))) / 4.0
        return float(-c.min())

    def describe(self, z) -> dict:
        """The constraint's record, the smallest clearance on the fine grid (m) and per signal."""
        c = self._clearance(self.problem.states(z, fine=True)[0]).min(axis=0)
        return {**self.constraint.describe(), "clearance": float(c.min()) if c.size else None,
                "clearances": dict(zip(self.constraint.labels, (float(v) for v in c)))}

    def _eval(self, v):
        p = self.problem
        z = v[:p.n_z]
        key = z.tobytes()
        if key == self._key:
            return self._g, self._J
        sig = self.depth(z).T                                             # (n_signals, Mf): <= 0 feasible
        left, right = np.roll(sig, 1, axis=1), np.roll(sig, -1, axis=1)
        score = np.where((sig >= left) & (sig > right), sig, -np.inf)
        k = min(self.n_peaks, sig.shape[1])
        top = np.argpartition(-score, k - 1, axis=1)[:, :k]
        rows = np.arange(sig.shape[0])[:, None]
        # a signal with fewer minima: its spare rows are the constant 1 (inactive, no gradient) rather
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
        dc = (self._clearance(qc)[:, self.links].imag / step).reshape(n, u, -1)   # d c / d q_j
        J = np.zeros((g.size, v.size))
        which = np.repeat(np.arange(self.links.size), k)
        for j in range(n):
            sl = slice(j * p.nz_joint, (j + 1) * p.nz_joint)
            J[:, sl] = (dc[j][inv, which] / self.scale * valid)[:, None] * p.P_fine[j][0][top.reshape(-1)]
        self._key, self._g, self._J = key, g, J
        return g, J

    def fun(self, v):
        return self._eval(v)[0]

    def jac(self, v):
        return self._eval(v)[1]


class FloorConstraint(ClearanceRows):
    """The rows of a :class:`Floor` (kept for callers of the single-floor API)."""

    def __init__(self, problem, plane: FloorPlane, n_peaks: int | None = None):
        super().__init__(problem, Floor(height=plane.height, normal=plane.normal), n_peaks)
        self.height, self.normal = self.constraint.height, self.constraint.unit


def workspace_report(problem, z):
    """``(records, ok)``: :meth:`ClearanceRows.describe` of each constraint at ``z`` and whether
    every clearance is >= 0 on the fine grid (a 1e-9 m tolerance); ``(None, True)`` without any."""
    if not problem.workspace:
        return None, True
    records = [ws.describe(z) for ws in problem.workspace]
    return records, all(ws.worst(z) <= 1e-9 for ws in problem.workspace)
