r"""Physically consistent estimation: weighted least squares under link-wise LMIs (an SDP).

The estimate is a *standard* parameter vector :math:`\theta` (10 inertial
parameters per link, then friction) such that every link's pseudo-inertia
matrix is positive semidefinite,

.. math::

    J_l(\theta) = \begin{bmatrix} \tfrac12\operatorname{tr}(I_l)\,1 - I_l & h_l \\ h_l^T & m_l \end{bmatrix}
    \succeq \epsilon\,1_4, \qquad
    I_l = \begin{bmatrix} XX & XY & XZ \\ XY & YY & YZ \\ XZ & YZ & ZZ \end{bmatrix},\;
    h_l = (MX, MY, MZ)^T,\; m_l = M,

(equivalently: mass :math:`\ge 0` and an inertia about the centre of mass that
is positive semidefinite and satisfies the triangle inequalities -- Wensing,
Kim and Slotine, IEEE RA-L 2017), and friction :math:`\ge 0`.  It solves

.. math::

    \min_\theta\ \lVert R\,P\theta - c\rVert^2 + w\,\lVert D(\theta - \theta_0)\rVert^2,

where :math:`P` maps the standard parameters to the model's columns
(``theta_model = P theta``; the base map for base parameters),
:math:`[R\;c]` is the triangular factor of the QR decomposition of the whitened
data :math:`[\Sigma^{-1/2}W\;\;\Sigma^{-1/2}\tau]` (so
:math:`\lVert R P\theta - c\rVert^2` equals the WLS cost up to a constant and the
problem size does not grow with the samples), :math:`\theta_0` the prior (the
URDF's parameters), :math:`D = \operatorname{diag}(\lVert R P e_i\rVert)` the
data's own scale of each standard parameter and :math:`w` = ``prior_weight``:
the prior's information relative to that of the data, parameter by parameter.
Directions whose data information (eigenvalue of the scaled normal matrix
:math:`D^{-1}P^TR^TRPD^{-1}`) is below :math:`w` are decided by the prior; all
structurally unidentifiable ones (the base map's null space) are.

If the unconstrained minimiser already satisfies every constraint it is the
answer (closed form, exact); otherwise the problem is solved by CVXPY with the
Clarabel interior-point solver (``pip install "dynid-env[sdp]"``).

Reported
--------
``theta_`` : the model's parameters, ``P @ standard_theta_`` (base parameters for a base model).
``cov_`` : the WLS covariance :math:`(W^T\Sigma^{-1}W)^{-1}` of ``theta_`` (constraints and prior
ignored; a pseudo-inverse where the model itself is rank deficient).  Along the
directions that came from the prior it is large -- the data did not determine them.
``standard_theta_``, ``standard_cov_`` (the same covariance in standard coordinates,
pseudo-inverse: zero along the structurally unidentifiable directions),
``standard_names_``, ``link_names_``, ``link_min_eig_`` (smallest eigenvalue of each
``J_l``), ``prior_directions_`` (readable standard-parameter combinations decided by the
prior), ``n_structural_null_`` (how many of them are structural),
``data_fraction_`` (per model parameter, 1 = determined by the data, 0 = by the prior),
``prior_determined_`` (model parameters with a data fraction below 0.5),
``active_constraints_``, ``status_``, ``run_time_`` (s).
"""

from __future__ import annotations

import re
import time
import warnings

import numpy as np

from dynid_env.errors import (ConvergenceError, InfeasibleError, InputError, MissingExtraError,
                              RankDeficientError)
from dynid_env.plugins.estimator import Estimator

from dynid_env.estimators._weighted_lstsq import check_enough_rows, whiten

__all__ = ["PhysicallyConsistentWLS", "MissingExtraError", "solve_consistent", "pseudo_inertia_map",
           "standard_structure_from_names", "prior_scale", "link_min_eigenvalues", "SDP_EXTRA"]

SDP_EXTRA = "sdp"
_INERTIAL = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
_NAME = re.compile(r"^(XX|XY|XZ|YY|YZ|ZZ|MX|MY|MZ|M|FV|FC|IA)(\d+)$")
# Upper triangle of the 4x4 pseudo-inertia: (row, column) pairs.
_UPPER = [(i, j) for i in range(4) for j in range(i, 4)]


def _import_cvxpy():
    try:
        import cvxpy
    except ImportError as exc:
        raise MissingExtraError(
            "the physically consistent estimator ('sdp') needs cvxpy and clarabel, which are optional: "
            f'install them with  pip install "dynid-env[{SDP_EXTRA}]"  (or pip install "cvxpy>=1.5" clarabel)'
        ) from exc
    return cvxpy


def pseudo_inertia_map() -> np.ndarray:
    """``G`` of shape (16, 10): ``vec(J) = G @ (XX XY XZ YY YZ ZZ MX MY MZ M)`` (row-major 4x4)."""
    G = np.zeros((4, 4, 10))
    # Sigma = tr(I)/2 * 1 - I
    G[0, 0, [0, 3, 5]] = [-0.5, 0.5, 0.5]
    G[1, 1, [0, 3, 5]] = [0.5, -0.5, 0.5]
    G[2, 2, [0, 3, 5]] = [0.5, 0.5, -0.5]
    for (i, j), k in (((0, 1), 1), ((0, 2), 2), ((1, 2), 4)):
        G[i, j, k] = G[j, i, k] = -1.0
    for i, k in ((0, 6), (1, 7), (2, 8)):
        G[i, 3, k] = G[3, i, k] = 1.0
    G[3, 3, 9] = 1.0
    return G.reshape(16, 10)


_G = pseudo_inertia_map()


def link_min_eigenvalues(theta, link_columns) -> np.ndarray:
    """Smallest eigenvalue of each link's pseudo-inertia for standard vector ``theta``."""
    theta = np.asarray(theta, dtype=float)
    out = [np.linalg.eigvalsh((_G @ theta[cols]).reshape(4, 4))[0] for cols in np.asarray(link_columns)]
    return np.asarray(out, dtype=float)


def standard_structure_from_names(names):
    """``(link_columns, link_names, nonnegative_columns)`` read from standard names ``XX1 .. FC1 XX2 ..``.

    Links are the suffixes with all ten inertial names; nonnegative: ``FV``, ``FC``, ``IA``.
    Returns ``(None, (), nonneg)`` when no complete link is named (e.g. a pendulum's ``J, MGL``).
    """
    where = {}
    nonneg = []
    for i, nm in enumerate(names):
        m = _NAME.match(str(nm))
        if not m:
            continue
        kind, link = m.groups()
        if kind in ("FV", "FC", "IA"):
            nonneg.append(i)
        else:
            where.setdefault(link, {})[kind] = i
    links = [k for k in sorted(where, key=int) if len(where[k]) == 10]
    if not links:
        return None, (), np.asarray(nonneg, dtype=int)
    cols = np.array([[where[k][p] for p in _INERTIAL] for k in links], dtype=int)
    return cols, tuple(f"link{k}" for k in links), np.asarray(nonneg, dtype=int)


def _format_direction(v, names, k: int = 4) -> str:
    order = np.argsort(-np.abs(v))
    v = v / v[order[0]]
    return " ".join(f"{v[i]:+.3g}*{names[i]}" for i in order[:k] if abs(v[i]) > 1e-3)


def _kind(name) -> str:
    m = _NAME.match(str(name))
    if not m:
        return "other"
    k = m.group(1)
    return {"MX": "first moment", "MY": "first moment", "MZ": "first moment", "M": "mass", "FV": "viscous",
            "FC": "coulomb", "IA": "inertia"}.get(k, "inertia")


def prior_scale(AP, names=None) -> np.ndarray:
    """``D``: one data scale per *kind* of standard parameter, the median norm of its kind's columns of ``A P``.

    Kinds: inertia (``XX .. ZZ``, ``IA``), first moment (``MX MY MZ``), mass, viscous and
    Coulomb friction (from ``names``; without names, one kind).  So the prior holds each
    parameter as firmly as the data see a *typical* parameter of its kind: a barely excited
    parameter (a joint that hardly moves) is then decided by the prior, a well excited one by
    the data.  Columns at rounding level do not count; a kind with none gets 1 % of the
    largest norm.
    """
    d = np.linalg.norm(AP, axis=0)
    top = max(float(d.max()), 1e-300)
    seen = d > 1e-8 * top
    kinds = np.array([_kind(n) for n in names] if names is not None else ["other"] * d.size)
    out = np.empty_like(d)
    for kind in set(kinds.tolist()):
        sel = kinds == kind
        ok = sel & seen
        out[sel] = float(np.median(d[ok])) if ok.any() else 1e-2 * top
    return out


def solve_consistent(A, c, *, P=None, link_columns=None, nonnegative=None, prior=None, prior_weight=1e-4,
                     margin=0.0, scale=None, names=None, tol=1e-10, max_iter=500):
    r"""Solve :math:`\min \lVert A P\theta - c\rVert^2 + w\lVert D(\theta-\theta_0)\rVert^2` under the LMIs.

    Parameters
    ----------
    A : (k, n_params) ; c : (k,)
        The data term (``A`` = R of the whitened QR, or the inverse square root of a covariance).
    P : (n_params, n_standard), optional (identity)
    link_columns : (n_links, 10) int, optional
    nonnegative : int array, optional
    prior : (n_standard,), optional -- without it ``prior_weight`` is ignored.
    scale : (n_standard,), optional
        ``D``; default :func:`prior_scale` of ``A P`` and ``names``.
    names : standard parameter names, optional (for :func:`prior_scale`).

    Returns
    -------
    theta : (n_standard,) ; info : dict with ``status``, ``active`` (constraint labels),
    ``scale`` (D), ``H`` (the scaled normal matrix), ``weight`` (w used).
    """
    A = np.asarray(A, dtype=float)
    c = np.asarray(c, dtype=float)
    n_std = A.shape[1] if P is None else P.shape[1]
    AP = A if P is None else A @ P
    d = prior_scale(AP, names) if scale is None else np.asarray(scale, dtype=float)
    As = AP / d
    H = As.T @ As
    w = float(prior_weight) if prior is not None else 0.0
    x0 = np.zeros(n_std) if prior is None else np.asarray(prior, dtype=float) * d
    links = np.zeros((0, 10), dtype=int) if link_columns is None else np.asarray(link_columns, dtype=int)
    nonneg = np.zeros(0, dtype=int) if nonnegative is None else np.asarray(nonnegative, dtype=int)
    info = {"scale": d, "H": H, "weight": w}
    # Unconstrained minimiser x_u of the quadratic: if it is feasible it is the answer (exact, no solver).
    Hw = H + w * np.eye(n_std)
    ev = np.linalg.eigvalsh(Hw)
    if not ev[0] > 1e-12 * max(ev[-1], 1e-300):
        raise RankDeficientError("the data do not determine every parameter and no prior_theta (or a zero "
                                 "prior_weight) was given; give a prior (the URDF's parameters) or use base parameters")
    x_u = np.linalg.solve(Hw, As.T @ c + w * x0)
    th_u = x_u / d
    eig_ok = all(e >= margin for e in link_min_eigenvalues(th_u, links)) if links.size else True
    if eig_ok and np.all(th_u[nonneg] >= 0):
        info.update(status="unconstrained optimum feasible", active=[])
        return th_u, info
    cp = _import_cvxpy()
    x = cp.Variable(n_std)
    # The cost minus its minimum, (x - x_u)^T Hw (x - x_u): in chi-square units, O(1) near the answer,
    # so the solver's tolerances mean the same for any number of samples.
    Lt = np.linalg.cholesky(Hw).T
    objective = cp.sum_squares(Lt @ x - Lt @ x_u)
    cons, labels = [], []
    for li, cols in enumerate(links):
        # J = G theta_l = G diag(1/d_l) x_l ; constrain its upper triangle to that of a PSD matrix
        # (scaled by alpha so that the PSD slack S is O(1): the cone is invariant to alpha > 0)
        J_u = (_G @ th_u[cols]).reshape(4, 4)
        J_0 = (_G @ (x0[cols] / d[cols])).reshape(4, 4)
        alpha = 1.0 / max(float(np.abs(J_u).max()), float(np.abs(J_0).max()), margin, 1e-12)
        M = (alpha * _G / d[cols]).reshape(4, 4, 10)
        S = cp.Variable((4, 4), PSD=True)
        rows = np.array([M[i, j] for i, j in _UPPER])
        cons.append(rows @ x[cols] - np.array([alpha * margin if i == j else 0.0 for i, j in _UPPER])
                    == cp.hstack([S[i, j] for i, j in _UPPER]))
        labels.append(li)
    if nonneg.size:
        cons.append(x[nonneg] >= 0)
    prob = cp.Problem(cp.Minimize(objective), cons)
    try:
        with warnings.catch_warnings():
            # an inaccurate solve is reported through status_ ("optimal_inaccurate"), not a warning
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            prob.solve(solver=cp.CLARABEL, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=max_iter)
    except cp.error.SolverError as exc:
        raise ConvergenceError(f"sdp: the conic solver failed: {exc}") from exc
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        raise InfeasibleError("sdp: the consistency constraints admit no parameter vector (check margin)")
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise ConvergenceError(f"sdp: the conic solver stopped with status {prob.status!r}")
    theta = np.asarray(x.value, dtype=float) / d
    info["status"] = prob.status
    return theta, info


class PhysicallyConsistentWLS(Estimator):
    """WLS over standard parameters with every link's pseudo-inertia PSD and friction >= 0 (CVXPY + Clarabel).

    See the module docstring for the problem, and ``docs/physical-consistency.md``.

    Parameters
    ----------
    prior_weight : float, default 1e-4
        ``w``: the prior's information relative to the data's, per standard parameter.
        Only used when the data carry ``prior_theta``.
    margin : float, default 1e-8
        ``epsilon``: each pseudo-inertia must satisfy ``J >= epsilon * 1`` (kg m^2 and kg).
    use_prior : bool, default True
        Use ``data.prior_theta`` (False: pure constrained WLS; needs full-rank data).
    tol : float, default 1e-10
        Clarabel's gap and feasibility tolerances.

    Without link structure in the data (``link_columns`` and no ``XXj .. Mj`` names, as in
    the conformance checker's pendulum) the only constraints are friction (and ``IA``) >= 0;
    ``link_names_`` is then empty.
    """

    name = "sdp"
    recovery_rtol = 1e-6
    _defaults = {"prior_weight": 1e-4, "margin": 1e-8, "use_prior": True, "tol": 1e-10}

    def _check_options(self):
        for key in ("prior_weight", "margin"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v < 0:
                raise InputError(f"sdp: {key} must be a finite number >= 0, got {v!r}")
        if not isinstance(self.tol, (int, float)) or not 0 < self.tol < 1:
            raise InputError(f"sdp: tol must be in (0, 1), got {self.tol!r}")

    def _fit(self, data) -> None:
        self._check_options()
        t0 = time.perf_counter()
        check_enough_rows(data.n_rows, data.n_params, "sdp")
        Wn, tn = whiten(data.W, data.tau, data.Sigma)
        # One QR of [Wn tn]: ||Wn theta - tn||^2 = ||R theta - c||^2 + const, R square.
        Rfull = np.linalg.qr(np.column_stack([Wn, tn]), mode="r")
        n = data.n_params
        R, c = Rfull[:n, :n], Rfull[:n, n]
        P = data.standard_map
        std_names = data.standard_names
        links, link_names, nonneg = data.link_columns, data.link_names, data.nonnegative_columns
        if links is None:
            links_n, link_names_n, nonneg_n = standard_structure_from_names(std_names)
            links, link_names = links_n, link_names_n
            if nonneg is None:
                nonneg = nonneg_n
        prior = data.prior_theta if self.use_prior else None
        theta_s, info = solve_consistent(R, c, P=P, link_columns=links, nonnegative=nonneg, prior=prior,
                                         prior_weight=self.prior_weight, margin=float(self.margin),
                                         names=std_names, tol=float(self.tol))
        theta = theta_s if P is None else P @ theta_s
        self._report(data, R, P, theta_s, info, links, link_names, nonneg, std_names)
        cov = self._model_cov(R)
        self.run_time_ = time.perf_counter() - t0
        self._finish(data, theta, cov)

    @staticmethod
    def _model_cov(R):
        """(R^T R)^+ via the column-equilibrated SVD (rank tolerance 1e-10)."""
        norms = np.linalg.norm(R, axis=0)
        norms = np.where(norms > 0, norms, 1.0)
        _, s, Vt = np.linalg.svd(R / norms, full_matrices=False)
        keep = s > 1e-10 * max(s[0], 1e-300)
        V = Vt[keep].T / s[keep]
        return (V @ V.T) / np.outer(norms, norms)

    def _report(self, data, R, P, theta_s, info, links, link_names, nonneg, std_names):
        d, H, w = info["scale"], info["H"], info["weight"]
        lam, V = np.linalg.eigh(H)
        tiny = 1e-10 * max(lam[-1], 1e-300)
        structural = lam <= tiny
        weak = lam < max(w, tiny) if w > 0 else structural
        self.standard_theta_ = theta_s
        self.standard_names_ = tuple(std_names)
        Vd = V[:, ~structural] / np.sqrt(lam[~structural])
        self.standard_cov_ = (Vd @ Vd.T) / np.outer(d, d)
        self.link_names_ = tuple(link_names) if links is not None else ()
        self.link_min_eig_ = link_min_eigenvalues(theta_s, links) if links is not None else np.zeros(0)
        self.n_structural_null_ = int(structural.sum())
        self.prior_directions_ = [_format_direction(V[:, k] / d, std_names) for k in np.flatnonzero(weak & ~structural)]
        # Per model parameter: the share of its (scaled) row carried by data-determined directions.
        G = (np.eye(R.shape[1]) if P is None else P) / d
        proj = (G @ V) ** 2
        post = np.where(structural, 0.0, lam / (lam + w)) if w > 0 else (~structural).astype(float)
        with np.errstate(invalid="ignore", divide="ignore"):
            frac = (proj @ post) / proj.sum(axis=1)
        self.data_fraction_ = np.nan_to_num(frac, nan=0.0)
        self.prior_determined_ = [nm for nm, f in zip(data.param_names, self.data_fraction_) if f < 0.5]
        active = []
        for name, e in zip(self.link_names_, self.link_min_eig_):
            if e <= float(self.margin) + 1e-7 * max(1.0, float(np.abs(theta_s).max())):
                active.append(f"{name}: pseudo-inertia on the boundary (min eigenvalue {e:.3g})")
        for i in (nonneg if nonneg is not None else []):
            if theta_s[i] <= 1e-9 * max(1.0, float(np.abs(theta_s).max())):
                active.append(f"{std_names[i]} >= 0")
        self.active_constraints_ = active
        self.status_ = info["status"]
