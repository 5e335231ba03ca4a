"""What a design run returns (:class:`DesignResult`, :class:`DesignStart`, :class:`DesignProgress`)
and the criterion look-up and evaluation shared by the design stage."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from dynid_env.errors import InputError
from dynid_env.trajectory.fourier import FourierTrajectory

__all__ = ["DesignResult", "infeasible_message", "DesignStart", "DesignProgress", "resolve_criterion", "evaluate_all_criteria",
           "TABLE1_CRITERIA"]

#: Criteria reported for every optimum (the paper's Table 1 rows with default weights, F2 included).
TABLE1_CRITERIA = ("armstrong", "cond", "gautier_khalil", "presse_gautier", "dopt", "hadamard")


@dataclass(frozen=True)
class DesignProgress:
    """A report from inside a running start (see ``progress_interval`` of
    :func:`~dynid_env.design.optimizer.design_trajectory`).

    Attributes
    ----------
    index, starts : the start running and the number of starts
    stage : int, the continuation stage (0-based) ; eps : its tanh width
    iteration : SLSQP iterations of this start so far
    value : float, the formulation's objective at the current iterate (smoothed model, search grid)
    elapsed : seconds since the start began
    phase : "search" (screening, shortlist, continuation) or "hop k/n" (basin hopping)
    """

    index: int
    starts: int
    stage: int
    eps: float
    iteration: int
    value: float
    elapsed: float
    phase: str = "search"


@dataclass
class DesignStart:
    """One optimisation start.

    Attributes
    ----------
    trajectory : FourierTrajectory
    value : float
        The design criterion's exact value (``criterion.evaluate``, lower is better).
    criteria : dict
        Exact values of every Table 1 criterion (``TABLE1_CRITERIA``) and of the design criterion.
    constraints : dict
        The criterion's own constraints (``>= 0`` met), exact model.
    grid, fine : dict
        :meth:`LimitReport.to_dict` of the limits on the sampling grid and on the 10x grid.
    boundary_residual : float
        ``max |q - q_home|, |dq|, |ddq|`` at t0.
    feasible : bool
        Limits met on the grid (violation <= 1e-6), torques within their design bound (if any)
        and criterion constraints met (>= -tol).
    iterations, evaluations : int
        SLSQP iterations and objective evaluations, all stages and active-set rounds.
    wall_time : float
        Seconds for this start.
    status : str
        Solver message of the last stage.
    success : bool
        The last SLSQP run reported success.
    active_rows : int
        Limit rows handed to SLSQP in the last stage (kinematic peaks and torque samples).
    torque : dict or None
        With torque limits: ``fraction``, ``peak`` (max |tau| per joint on the fine grid, exact
        model, N*m), ``relative`` (peak / effort limit per joint, None where unlimited).
    workspace : list of dict or None
        With workspace constraints: per constraint its record (``name`` and options, e.g. the
        floor's ``height`` and ``normal``), the smallest ``clearance`` (m, >= 0 kept) on the fine
        grid and ``clearances`` per signal (link origin, pair).
    """

    index: int
    seed: int
    trajectory: FourierTrajectory
    z: np.ndarray
    value: float
    criteria: dict
    constraints: dict
    grid: dict
    fine: dict
    boundary_residual: float
    feasible: bool
    iterations: int
    evaluations: int
    wall_time: float
    status: str
    success: bool
    active_rows: int = 0
    torque: dict | None = None
    workspace: list | None = None

    def to_dict(self) -> dict:
        return {
            "index": self.index, "seed": self.seed, "value": _num(self.value),
            "criteria": {k: _num(v) for k, v in self.criteria.items()},
            "constraints": {k: _num(v) for k, v in self.constraints.items()},
            "limits_grid": self.grid, "limits_fine": self.fine,
            "boundary_residual": self.boundary_residual, "feasible": self.feasible,
            "iterations": self.iterations, "evaluations": self.evaluations,
            "wall_time": self.wall_time, "status": self.status, "success": self.success,
            "active_rows": self.active_rows, "torque": self.torque, "workspace": self.workspace,
        }


@dataclass
class DesignResult:
    """All starts of one design run and the best feasible one.

    ``best`` is the feasible start with the lowest criterion value;
    ``trajectory``, ``value`` and ``criteria`` forward to it.
    """

    criterion: object
    starts: list
    settings: dict
    wall_time: float
    best_index: int = field(default=0)

    @property
    def best(self) -> DesignStart:
        return self.starts[self.best_index]

    @property
    def trajectory(self) -> FourierTrajectory:
        return self.best.trajectory

    @property
    def value(self) -> float:
        return self.best.value

    @property
    def criteria(self) -> dict:
        return self.best.criteria

    def values(self, key: str) -> np.ndarray:
        """One criterion's exact value at every start, shape (starts,)."""
        return np.array([s.criteria[key] for s in self.starts])

    def to_dict(self) -> dict:
        return {
            "criterion": self.criterion.name, "options": _jsonable(self.criterion.options),
            "settings": self.settings, "wall_time": self.wall_time, "best_index": self.best_index,
            "starts": [s.to_dict() for s in self.starts],
        }


def resolve_criterion(criterion, options: dict | None = None, *, host=None):
    """A criterion instance from a name (via the plugin host), a class or an instance."""
    from dynid_env.plugins.criterion import Criterion

    options = dict(options or {})
    if isinstance(criterion, Criterion):
        if options:
            raise InputError("options given together with a criterion instance; pass the class or a name")
        return criterion
    if isinstance(criterion, type) and issubclass(criterion, Criterion):
        return criterion(**options)
    if isinstance(criterion, str):
        if host is None:
            from dynid_env.plugins import get_host

            host = get_host()
        cls = _lookup(host, criterion)
        return cls(**options)
    raise InputError(f"expected a criterion name, class or instance, got {type(criterion).__name__}")


def _lookup(host, name: str):
    # the registry resolves names and aliases (F1..F4), and refuses an ambiguous alias
    return host.criteria.get(name)


def evaluate_all_criteria(W, Sigma=None, *, host=None, extra=None) -> dict:
    """Exact values of every Table 1 criterion (default weights) at ``W``; ``extra`` adds instances."""
    out = {}
    for name in TABLE1_CRITERIA:
        crit = resolve_criterion(name, host=host)
        out[name] = crit.evaluate(W, Sigma=Sigma if crit.needs_sigma else None)
    for crit in extra or ():
        out[crit.name] = crit.evaluate(W, Sigma=Sigma if crit.needs_sigma else None)
    return out


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else (None if math.isnan(v) else ("inf" if v > 0 else "-inf"))


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        out[k] = v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)
    return out


def infeasible_message(crit, form, results) -> str:
    failed = [r for r in results if r.status.startswith("failed: ")]
    if failed and len(failed) == len(results):
        return (f"criterion {crit.name!r}: every start failed ({len(failed)}); the first: "
                f"{failed[0].status[len('failed: '):]}. Fix the criterion (check_criterion finds such bugs)")
    worst = {}
    for r in results:
        for name, c in r.constraints.items():
            worst[name] = max(worst.get(name, -np.inf), c)
    bad = [f"{name} (best slack {val:.4g} over {len(results)} start(s))" for name, val in worst.items() if val < 0]
    if bad:
        return (f"criterion {crit.name!r} {crit.options}: no start met the constraint " + "; ".join(bad)
                + ". The target is probably unattainable under these limits; relax it (e.g. a larger omega2) "
                  "or widen the limits")
    if any(not math.isfinite(r.criteria.get("cond", np.inf)) for r in results):
        return ("the observation matrix is rank deficient at every optimum: too few harmonics or samples for "
                "the parameters, or the model has unidentifiable (non-base) parameters; use base parameters")
    viol = max(r.grid["max_violation"] for r in results)
    return f"no start met the joint limits on the grid (largest violation {viol:.3g}); widen the limits"


def finish_start(problem, crit, form, run, *, index, seed, host, extra) -> DesignStart:
    """The :class:`DesignStart` of a start's run (a dict of the optimizer's): every value of the exact
    model, the limit margins, torque peaks, workspace clearances and the verdict."""
    z = run["v"][:problem.n_z]
    aux = run["v"][problem.n_z:]
    W = problem.observation_matrix(z, sign_eps=0.0)
    sigma = problem.Sigma if crit.needs_sigma else None
    value = crit.evaluate(W, Sigma=sigma)
    values = evaluate_all_criteria(W, problem.Sigma, host=host, extra=extra)
    cons = form.report(W, aux)
    traj = problem.trajectory(z)
    grid = traj.check_limits(problem.limits, problem.t)
    fine = traj.check_limits(problem.limits, problem.t_fine)
    tol = float(getattr(crit, "tol", 1e-6))
    feasible = (grid.max_violation <= 1e-6 and math.isfinite(values["cond"])
                and all(c >= -tol for c in cons.values()))
    # a criterion that returned NaN anywhere on the way, or at the end, fails the start: its
    # optimiser was steered by (or stopped on) a number that means nothing
    failure = run.get("nonfinite")
    if failure is None and value != value:
        failure = "the criterion's value at the final trajectory is NaN"
    status = run["status"] if failure is None else f"failed: {failure} (SLSQP: {run['status']})"
    feasible = feasible and failure is None
    torque = None
    if problem.torque is not None:
        tl = problem.torque
        tau = np.abs(tl.torque(*problem.states(z, fine=True), sign_eps=0.0)).max(axis=0)
        effort = problem.limits.effort
        torque = {"fraction": tl.fraction, "peak": tau.tolist(),
                  "relative": [float(t / e) if math.isfinite(e) else None for t, e in zip(tau, effort)]}
        feasible = feasible and bool(np.all(tau[tl.joints] <= tl.bound[tl.joints] * (1 + 1e-6)))
    from dynid_env.design.workspace import workspace_report

    workspace, clear = workspace_report(problem, z)
    feasible = feasible and clear
    return DesignStart(index=index, seed=seed, trajectory=traj, z=z, value=value, criteria=values,
                       constraints=cons, grid=grid.to_dict(), fine=fine.to_dict(),
                       boundary_residual=traj.boundary_residual(q_home=problem.q_home), feasible=bool(feasible),
                       iterations=run["nit"], evaluations=run["nfev"], wall_time=0.0,
                       status=status, success=run["success"] and failure is None, active_rows=run["active_rows"],
                       torque=torque, workspace=workspace)


def sigma_summary(problem):
    """What ``settings`` records of the problem's noise variances."""
    S = problem.Sigma
    if S.ndim == 1:
        per_joint = S[:problem.n_dof]
        if np.allclose(np.tile(per_joint, problem.n_samples), S):
            return {"per_joint_variance": per_joint.tolist()}
        return {"per_row_variance": "custom"}
    return {"matrix": "custom"}


