r"""Physical consistency of standard parameters, link by link, and of identification results.

A link's ten inertial parameters (``XX XY XZ YY YZ ZZ`` about the link frame
origin, ``MX MY MZ`` = m c, ``M``) are physically consistent -- some rigid
body of non-negative mass density has them -- exactly when its pseudo-inertia

.. math:: J = \begin{bmatrix} \tfrac12\operatorname{tr}(I)\,1 - I & h \\ h^T & m \end{bmatrix} \succeq 0

(Wensing, Kim, Slotine 2017), i.e. when :math:`m \ge 0`, and for :math:`m > 0`
the inertia about the centre of mass :math:`I_c = I - m(c^Tc\,1 - cc^T)` has
non-negative principal moments :math:`\lambda_1 \le \lambda_2 \le \lambda_3` with
:math:`\lambda_1 + \lambda_2 \ge \lambda_3` (the triangle inequalities).

:func:`consistency_report` checks a standard vector; :func:`check_result` checks
a result in *any* parameterisation (base parameters, the paper's nine): those
say nothing about single links, so it computes the physically consistent
standard vector that reproduces them best -- in the metric of their
covariance, closest to the URDF's parameters where they cannot tell (the SDP of
:mod:`dynid_env.estimators.physically_consistent`) -- and reports how far its
base parameters are from the result's (in standard deviations).  A mismatch of
zero means the result is realisable by a physical arm; the per-link figures
are then those of *one* such arm, the one nearest the URDF.

:func:`standard_structure` gives the link structure of a model as
:class:`~dynid_env.plugins.estimator.IdentificationData` fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dynid_env.errors import InputError, ModelError
from dynid_env.estimators.physically_consistent import pseudo_inertia_map, solve_consistent

__all__ = ["LinkConsistency", "ConsistencyReport", "ResultConsistency", "standard_structure", "robot_of",
           "link_consistency", "consistency_report", "check_result", "closest_consistent",
           "format_consistency_report", "DEFAULT_TOL"]

#: Relative tolerance of the checks (eigenvalues compared with ``-tol * max(1, |J|)``).
DEFAULT_TOL = 1e-9
_G = pseudo_inertia_map()


def robot_of(model):
    """The :class:`~dynid_env.model.robot_model.RobotModel` behind ``model`` (itself, a base model's, the paper model's)."""
    if hasattr(model, "joints") and hasattr(model, "per_joint_names"):
        return model
    inner = getattr(model, "model", None)
    if inner is not None and hasattr(inner, "joints"):
        return inner
    from dynid_env.model.planar2_paper import Planar2PaperModel

    if isinstance(model, Planar2PaperModel):
        from dynid_env.model.robots import load_robot

        spec = getattr(model, "spec", None)
        if spec is not None:
            return load_robot(spec.robot, tip_link=spec.tip_link)
        return load_robot(getattr(model, "name", None) or "planar2")
    raise ModelError(f"cannot tell which links the parameters of a {type(model).__name__} belong to; "
                     "give a RobotModel, a BaseParameterModel or the planar2 paper model")


def _standard_map(model, robot) -> np.ndarray | None:
    """``P`` with ``model_theta = P @ standard_theta`` (None when the model is the robot itself)."""
    if model is robot:
        return None
    if hasattr(model, "index") and hasattr(model, "K"):
        P = np.zeros((model.n_params, robot.n_params))
        P[np.arange(model.n_params), model.index] = 1.0
        P[:, model.dependent] = model.K
        return P
    kwargs = {"param_names": robot.param_names} if "param_names" in model.from_standard.__code__.co_varnames else {}
    base = np.asarray(model.from_standard(np.zeros(robot.n_params), **kwargs), dtype=float)
    P = np.zeros((base.size, robot.n_params))
    for i in range(robot.n_params):
        e = np.zeros(robot.n_params)
        e[i] = 1.0
        try:
            P[:, i] = np.asarray(model.from_standard(e, **kwargs)) - base
        except InputError:
            pass  # a parameter the model assumes zero (the paper's MY1, MY2): no column
    return P


def standard_structure(model) -> dict:
    """The standard-parameter structure of ``model`` as :class:`IdentificationData` keyword arguments.

    ``standard_map`` (None for a standard model), ``standard_names``, ``link_columns``,
    ``link_names``, ``nonnegative_columns`` (FV, FC, IA) and ``prior_theta`` (the URDF's
    standard parameters).  ``{}`` for a model without links (e.g. the checker's pendulum).
    """
    try:
        robot = robot_of(model)
    except ModelError:
        return {}
    k = robot.n_per_joint
    links = np.array([np.arange(10) + k * j for j in range(robot.n_dof)], dtype=int)
    nonneg = [i for i, nm in enumerate(robot.param_names) if nm.rstrip("0123456789") in ("FV", "FC", "IA")]
    return {"standard_map": _standard_map(model, robot), "standard_names": tuple(robot.param_names),
            "link_columns": links, "link_names": tuple(robot.link_names),
            "nonnegative_columns": np.asarray(nonneg, dtype=int), "prior_theta": np.asarray(robot.theta, float)}


@dataclass
class LinkConsistency:
    """Mass properties of one link and how far they are from being physically possible.

    ``com`` (m) and ``inertia_com`` (kg m^2, axes of the link frame) are NaN for a
    non-positive mass; ``principal_moments`` ascending; ``triangle_margin`` =
    ``lambda1 + lambda2 - lambda3`` (>= 0 when the triangle inequalities hold);
    ``pseudo_min_eig`` the smallest eigenvalue of the pseudo-inertia ``J``.
    """

    name: str
    mass: float
    com: np.ndarray
    inertia_com: np.ndarray
    principal_moments: np.ndarray
    triangle_margin: float
    pseudo_min_eig: float
    consistent: bool


@dataclass
class ConsistencyReport:
    """Per-link consistency of a standard vector; ``method`` says how the vector was obtained."""

    links: list
    tol: float = DEFAULT_TOL
    method: str = "the standard parameters as given"
    notes: list = field(default_factory=list)

    @property
    def consistent(self) -> bool:
        return all(link.consistent for link in self.links)

    @property
    def worst(self) -> LinkConsistency | None:
        return min(self.links, key=lambda link: link.pseudo_min_eig, default=None)

    def to_dict(self) -> dict:
        return {"consistent": self.consistent, "method": self.method, "tol": self.tol, "notes": list(self.notes),
                "links": [{"name": k.name, "mass": k.mass, "com": k.com.tolist(), "inertia_com": k.inertia_com.tolist(),
                           "principal_moments": k.principal_moments.tolist(), "triangle_margin": k.triangle_margin,
                           "pseudo_min_eig": k.pseudo_min_eig, "consistent": k.consistent} for k in self.links]}


def link_consistency(name: str, params, *, tol: float = DEFAULT_TOL) -> LinkConsistency:
    """Check one link's ``XX XY XZ YY YZ ZZ MX MY MZ M`` (shape (10,))."""
    p = np.asarray(params, dtype=float)
    if p.shape != (10,):
        raise InputError(f"expected the 10 inertial parameters of link {name!r}, got shape {p.shape}")
    J = (_G @ p).reshape(4, 4)
    jmin = float(np.linalg.eigvalsh(J)[0])
    m = float(p[9])
    I = np.array([[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]])
    if m > 0:
        c = p[6:9] / m
        Ic = I - m * (c @ c * np.eye(3) - np.outer(c, c))
        lam = np.linalg.eigvalsh(Ic)
        tri = float(lam[0] + lam[1] - lam[2])
    else:
        c = np.full(3, np.nan)
        Ic = np.full((3, 3), np.nan)
        lam = np.full(3, np.nan)
        tri = float("nan")
    scale = max(1.0, float(np.abs(J).max()))
    return LinkConsistency(name, m, c, Ic, lam, tri, jmin, bool(jmin >= -tol * scale))


def consistency_report(theta, model, *, tol: float = DEFAULT_TOL, method: str | None = None) -> ConsistencyReport:
    """Check the standard vector ``theta`` (shape (robot.n_params,)) of ``model``'s robot, link by link."""
    robot = robot_of(model)
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (robot.n_params,):
        raise InputError(f"expected a standard vector of shape ({robot.n_params},) ({', '.join(robot.param_names[:3])}"
                         f" ...), got {theta.shape}; for base parameters use check_result")
    k = robot.n_per_joint
    links = [link_consistency(nm, theta[k * j:k * j + 10], tol=tol) for j, nm in enumerate(robot.link_names)]
    rep = ConsistencyReport(links, tol, method or "the standard parameters as given")
    bad = [i for i, nm in enumerate(robot.param_names) if nm.rstrip("0123456789") in ("FV", "FC", "IA") and theta[i] < 0]
    if bad:
        rep.notes.append("negative friction / rotor inertia: " + ", ".join(f"{robot.param_names[i]}={theta[i]:.3g}" for i in bad))
    return rep


def _inverse_sqrt(cov) -> np.ndarray:
    cov = 0.5 * (np.asarray(cov, float) + np.asarray(cov, float).T)
    ev, V = np.linalg.eigh(cov)
    keep = ev > 1e-14 * max(float(ev[-1]), 1e-300)
    if not keep.any():
        raise InputError("the result's covariance is zero: cannot weigh its parameters")
    return (V[:, keep] / np.sqrt(ev[keep])).T


def closest_consistent(theta, cov, model, *, prior_weight: float = 1e-8, margin: float = 1e-8):
    r"""The consistent standard vector whose model parameters best match ``theta`` in the metric of ``cov``.

    Solves :math:`\min \lVert C^{-1/2}(P\theta_s - \hat\theta)\rVert^2 + w\lVert D(\theta_s - \theta_{URDF})\rVert^2`
    under the link LMIs and friction >= 0 -- for a WLS result exactly the problem the ``sdp``
    estimator solves on the data.  Returns ``(theta_standard, P @ theta_standard)``.
    """
    s = standard_structure(model)
    if not s:
        raise ModelError(f"{type(model).__name__} has no link structure to check")
    theta = np.asarray(theta, dtype=float)
    A = _inverse_sqrt(cov)
    ts, _ = solve_consistent(A, A @ theta, P=s["standard_map"], link_columns=s["link_columns"],
                             nonnegative=s["nonnegative_columns"], prior=s["prior_theta"], prior_weight=prior_weight,
                             margin=margin, names=s["standard_names"])
    P = s["standard_map"]
    return ts, (ts if P is None else P @ ts)


@dataclass
class ResultConsistency:
    """:func:`check_result`'s answer: the standard vector checked, its report and the match to the result."""

    standard_theta: np.ndarray
    report: ConsistencyReport
    max_mismatch_std: float  # max |P theta_s - theta| / std over the result's parameters
    worst_parameter: str
    param_names: list

    @property
    def realisable(self) -> bool:
        """The result is reproduced (within 0.05 std: the prior's pull is far smaller than the noise) by a consistent arm."""
        return bool(self.report.consistent and self.max_mismatch_std <= 0.05)


def check_result(result, model, *, prior_weight: float = 1e-8, tol: float = DEFAULT_TOL) -> ResultConsistency:
    """Check an identification result (``theta``, ``cov``, ``param_names``) of ``model`` for physical consistency.

    A standard-parameter result is checked as it is; any other (base, paper) through
    :func:`closest_consistent` (see the module docstring for what that can and cannot say).
    """
    theta = np.asarray(result.theta, dtype=float)
    cov = np.asarray(result.cov, dtype=float)
    names = list(result.param_names)
    robot = robot_of(model)
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    if model is robot:
        rep = consistency_report(theta, robot, tol=tol)
        return ResultConsistency(theta, rep, 0.0, "", names)
    ts, fit = closest_consistent(theta, cov, model, prior_weight=prior_weight)
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(std > 0, np.abs(fit - theta) / std, 0.0)
    k = int(np.argmax(z))
    method = ("the physically consistent standard vector that reproduces the result's parameters best "
              f"(weighted by their covariance) and is closest to the URDF elsewhere (SDP, prior weight {prior_weight:g})")
    rep = consistency_report(ts, robot, tol=tol, method=method)
    return ResultConsistency(ts, rep, float(z[k]), names[k], names)


def format_consistency_report(obj) -> str:
    """Text table of a :class:`ConsistencyReport` or :class:`ResultConsistency` (e.g. for ``dynid identify``)."""
    res = obj if isinstance(obj, ResultConsistency) else None
    rep = res.report if res is not None else obj
    lines = [f"physical consistency ({rep.method}):"]
    lines.append(f"  {'link':<16s} {'mass':>9s} {'CoM (m)':>26s} {'principal moments at CoM':>32s} "
                 f"{'triangle':>10s} {'min eig J':>10s}")
    for k in rep.links:
        com = " ".join(f"{v:+.4f}" for v in k.com)
        pm = " ".join(f"{v:.3e}" for v in k.principal_moments)
        lines.append(f"  {k.name[:16]:<16s} {k.mass:9.4g} {com:>26s} {pm:>32s} {k.triangle_margin:10.3g} "
                     f"{k.pseudo_min_eig:10.3g}  {'ok' if k.consistent else 'INCONSISTENT'}")
    lines.extend(f"  note: {n}" for n in rep.notes)
    if rep.consistent:
        verdict = "every link physically consistent"
    else:
        w = rep.worst
        verdict = f"NOT physically consistent: worst link {w.name!r}, min eigenvalue of J {w.pseudo_min_eig:.3g}"
    if res is not None and res.max_mismatch_std > 0:
        if res.realisable:
            verdict += "; the result is reproduced by this consistent arm"
        else:
            verdict += (f"; no consistent arm reproduces the result exactly: the closest differs by "
                        f"{res.max_mismatch_std:.3g} std (at {res.worst_parameter})")
    lines.append("  " + verdict)
    return "\n".join(lines)
