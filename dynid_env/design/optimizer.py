"""Excitation design: optimise Fourier trajectories for any criterion plugin.

The problem (paper eqs. 13-14, generalised to any criterion's formulation)::

    minimise    f(W(z), aux)                       (criterion objective)
    subject to  g(W(z), aux) >= 0                  (criterion constraints, e.g. F4's F2 <= omega2)
                lower <= q(t) <= upper, |dq(t)| <= dq_max, |ddq(t)| <= ddq_max  on the grid
                q = dq = ddq = 0 at t0             (eliminated: z spans their null space)

solved by SLSQP with analytic gradients (criterion gradient wrt W chained with
dW/dz, see :mod:`dynid_env.design.problem`).  The limits are linear in z; rather
than hand SLSQP one row per sample and limit (24 000 rows for the paper's
setup), an active-set loop passes only rows near their bound -- a coarse cover
plus the local peaks of every signal -- checks all rows of the 10x finer grid
after each solve, adds the violated ones and re-solves from there.  The grid is
a subset of the fine grid, so both are met at the end.

The Coulomb columns sgn(dq) are replaced by tanh(dq/eps) during the search
with eps decreasing (continuation, default 0.01 then 0.003 rad/s).  All stages
but the last run on every 4th sample with rows weighted by 2 (a quadrature of
the full W^T W, so cond, F2 and omega2 keep their meaning); the last stage runs
on the full grid.  Sharper eps make the sampled objective nearly piecewise
constant in the zero crossings and SQP stalls, so the search stays smooth and
every value reported in :class:`DesignResult` is recomputed with the exact
model (eps = 0).

Starts are random feasible points: a seeded random direction scaled into the
limits (the feasible set is convex and contains the zero trajectory).  Each
start screens 32 such candidates by merit, runs 20 SLSQP steps from the 4 best
on the search grid and continues from the best of those.  Start ``i`` of seed
``s`` uses ``numpy.random.default_rng([s, i])``, so a start is reproducible on
its own.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from dynid_env.design.problem import DesignProblem
from dynid_env.errors import InfeasibleError, InputError
from dynid_env.input_checks import reject_unknown
from dynid_env.trajectory.fourier import FourierTrajectory

__all__ = ["design_trajectory", "random_excitation", "DesignResult", "DesignStart", "resolve_criterion",
           "evaluate_all_criteria", "TABLE1_CRITERIA"]

#: Criteria reported for every optimum (the paper's Table 1 rows with default weights, F2 included).
TABLE1_CRITERIA = ("armstrong", "cond", "gautier_khalil", "presse_gautier", "dopt", "hadamard")

DEFAULT_SIGN_EPS = (0.01, 0.003)
#: weight of constraint violations in the merit used to rank candidate starts
_SCREEN_PENALTY = 0.1
#: rows of the coarse cover handed to SLSQP besides the near-active ones (all signals together)
_COVER_ROWS = 600
_log = logging.getLogger(__name__)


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
        ``max |q|, |dq|, |ddq|`` at t0.
    feasible : bool
        Limits met on the grid (violation <= 1e-6) and criterion constraints met (>= -tol).
    iterations, evaluations : int
        SLSQP iterations and objective evaluations, all stages and active-set rounds.
    wall_time : float
        Seconds for this start.
    status : str
        Solver message of the last stage.
    success : bool
        The last SLSQP run reported success.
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

    def to_dict(self) -> dict:
        return {
            "index": self.index, "seed": self.seed, "value": _num(self.value),
            "criteria": {k: _num(v) for k, v in self.criteria.items()},
            "constraints": {k: _num(v) for k, v in self.constraints.items()},
            "limits_grid": self.grid, "limits_fine": self.fine,
            "boundary_residual": self.boundary_residual, "feasible": self.feasible,
            "iterations": self.iterations, "evaluations": self.evaluations,
            "wall_time": self.wall_time, "status": self.status, "success": self.success,
            "active_rows": self.active_rows,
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
    reg = host.criteria
    try:
        return reg.get(name)
    except Exception as first:  # try aliases (F1..F4 etc.) before reporting the original error
        for other in reg.names():
            cls = reg.get(other)
            if name.lower() in (a.lower() for a in getattr(cls, "aliases", ())):
                return cls
        raise first


def evaluate_all_criteria(W, Sigma=None, *, host=None, extra=None) -> dict:
    """Exact values of every Table 1 criterion (default weights) at ``W``; ``extra`` adds instances."""
    out = {}
    for name in TABLE1_CRITERIA:
        crit = resolve_criterion(name, host=host)
        out[name] = crit.evaluate(W, Sigma=Sigma if crit.needs_sigma else None)
    for crit in extra or ():
        out[crit.name] = crit.evaluate(W, Sigma=Sigma if crit.needs_sigma else None)
    return out


def design_trajectory(model, criterion="cond", *, options: dict | None = None, limits=None, n_harmonics: int = 5,
                      period: float = 20.0, rate: float = 100.0, Sigma=None, starts: int = 1, seed: int = 0,
                      sign_eps=DEFAULT_SIGN_EPS, maxiter: int = 300, ftol: float = 1e-10,
                      start_scale=(0.7, 1.0), search_stride: int = 4, screen: int = 32, shortlist: int = 4,
                      shortlist_iterations: int = 20, finalists: int = 1, progress=None, host=None, initial=None,
                      **unknown) -> DesignResult:
    """Optimise an excitation trajectory for ``criterion`` under joint limits.

    Parameters
    ----------
    model : linear-in-parameters model (``n_dof``, ``n_params``, ``regressor``)
        E.g. :class:`~dynid_env.model.planar2_paper.Planar2PaperModel` or the result of
        :func:`~dynid_env.model.base_parameters.compute_base_parameters`.  A standard
        (rank-deficient) parameter set makes every ``W`` singular and raises.
    criterion : str, Criterion class or instance
        A registered name (``"cond"``, ``"dopt"``, ``"cond_dopt"``, aliases ``F1``..``F4``).
    options : dict
        Hyperparameters for the criterion (``{"omega2": -75}``).
    limits : TrajectoryLimits or an object with lower/upper/velocity/acceleration
        Defaults to ``model.limits``.
    n_harmonics, period, rate : int, float (s), float (Hz)
        Fourier series and sampling grid (``M = round(period*rate)`` samples).
    Sigma : None or array
        Noise variances: per joint (n_dof,), per row (M*n_dof,) or a full matrix.
    starts, seed : int
        Number of random feasible starts; start ``i`` uses ``default_rng([seed, i])``.
    sign_eps : sequence of float
        Continuation of the tanh width replacing sgn(dq) during the search.
    maxiter, ftol : SLSQP settings per stage.
    start_scale : (low, high)
        Random candidates are scaled to ``U(low, high)`` of their largest feasible amplitude.
    search_stride : int
        All continuation stages but the last use every ``search_stride``-th sample
        (rows weighted by its square root); the last stage uses the full grid.
    screen, shortlist, shortlist_iterations : int
        Each start draws ``screen`` random feasible candidates, keeps the
        ``shortlist`` best by merit (objective + 0.1 x constraint violations),
        runs ``shortlist_iterations`` SLSQP steps from each on the search grid and
        continues from the best.  ``screen=1`` gives a plain random start.
    finalists : int
        With ``finalists > 1`` that many shortlisted points are first converged on
        the search grid and the best continues (slightly better optima of
        multi-modal criteria for ~1.5x the time; default 1).
    progress : callable(index, starts, DesignStart) or None
        Called after each start (the CLI draws its progress bar with it).
    initial : FourierTrajectory or None
        Start the first run from this trajectory instead of a random point.

    Returns
    -------
    DesignResult

    Raises
    ------
    InfeasibleError
        Limits that exclude q = 0, too few harmonics or samples for the
        parameters, or no start meeting the criterion's constraints (e.g. an
        unattainable ``omega2``); the message names the constraint.
    """
    reject_unknown(unknown, "design_trajectory", [])
    t_all = time.perf_counter()
    crit = resolve_criterion(criterion, options, host=host)
    if limits is None:
        limits = getattr(model, "limits", None)
        if limits is None:
            raise InputError("the model has no limits; pass limits=TrajectoryLimits(...)")
    if int(starts) != starts or starts < 1:
        raise InputError(f"expected starts to be a positive integer, got {starts!r}")
    sign_eps = tuple(float(e) for e in np.atleast_1d(sign_eps))
    if not sign_eps or any(not e > 0 for e in sign_eps):
        raise InputError(f"expected sign_eps to be positive widths, got {sign_eps!r}")
    problem = DesignProblem(model, limits, n_harmonics=n_harmonics, period=period, rate=rate, Sigma=Sigma)
    sigma_for = problem.Sigma if crit.needs_sigma else None
    form = crit.formulation(Sigma=sigma_for)
    extra = [crit] if crit.name not in TABLE1_CRITERIA else []
    _check_identifiable(problem, np.random.default_rng([int(seed), 10_000]), start_scale)
    results = []
    for i in range(int(starts)):
        t0 = time.perf_counter()
        rng = np.random.default_rng([int(seed), i])
        nit_short = 0
        if i == 0 and initial is not None:
            z0 = problem.z_from_trajectory(initial)
        else:
            cands = _screened_starts(problem, crit, rng, start_scale, screen, sign_eps[0], search_stride,
                                     keep=shortlist)
            z0, nit_short = _shortlist(problem, crit, cands, eps=sign_eps[0], stride=search_stride,
                                       iterations=shortlist_iterations, finalists=finalists, maxiter=maxiter,
                                       ftol=ftol)
        run = _optimize(problem, crit, z0, sign_eps=sign_eps, maxiter=maxiter, ftol=ftol,
                        search_stride=search_stride)
        run["nit"] += nit_short
        res = _finish(problem, crit, form, run, index=i, seed=int(seed), host=host, extra=extra)
        res.wall_time = time.perf_counter() - t0
        results.append(res)
        if progress is not None:
            progress(i, int(starts), res)
    feasible = [r for r in results if r.feasible]
    if not feasible:
        raise InfeasibleError(_infeasible_message(crit, form, results))
    best = min(feasible, key=lambda r: (r.value, r.index))
    settings = {"n_dof": problem.n_dof, "n_params": problem.n_params, "n_harmonics": problem.n_harmonics,
                "period": problem.period, "rate": problem.rate, "n_samples": problem.n_samples,
                "limits": problem.limits.to_dict(), "seed": int(seed), "starts": int(starts),
                "sign_eps": list(sign_eps), "maxiter": maxiter, "ftol": ftol,
                "param_names": list(getattr(model, "param_names", [])),
                "sigma": None if problem.Sigma is None else _sigma_summary(problem)}
    return DesignResult(criterion=crit, starts=results, settings=settings,
                        wall_time=time.perf_counter() - t_all, best_index=best.index)


def random_excitation(model, *, limits=None, n_harmonics: int = 5, period: float = 20.0, rate: float = 100.0,
                      fill: float = 0.8, seed: int = 0):
    """A random, not optimised, trajectory of the same family: for measuring the noise (paper 4.2).

    A seeded random direction of the Fourier coefficients (``q = dq = ddq = 0``
    at t0, like every design) scaled so that its largest signal reaches ``fill``
    of its limit -- at every instant, as :meth:`DesignProblem.certified_scale`
    bounds it.  Returns ``(trajectory, criteria)``: a
    :class:`~dynid_env.trajectory.fourier.FourierTrajectory` and every Table 1
    criterion at it (on the ``rate`` grid, unit noise).
    """
    if not 0.0 < float(fill) <= 1.0:
        raise InputError(f"fill must be in (0, 1] (a share of the limits), got {fill}")
    problem = DesignProblem(model, limits if limits is not None else model.limits, n_harmonics=n_harmonics,
                            period=period, rate=rate)
    d, s = _random_direction(problem, np.random.default_rng(int(seed)), problem.certified_scale)
    z = d * s * float(fill)
    return problem.trajectory(z), evaluate_all_criteria(problem.observation_matrix(z, sign_eps=0.0))


# -- internals --------------------------------------------------------------------------
def _check_identifiable(problem: DesignProblem, rng, start_scale) -> None:
    """Fail early when W cannot have full column rank for any trajectory of this family."""
    W = problem.observation_matrix(_random_start(problem, rng, start_scale), sign_eps=0.0)
    rank = int(np.linalg.matrix_rank(W))
    if rank < problem.n_params:
        raise InfeasibleError(
            f"the observation matrix has rank {rank} < {problem.n_params} parameters at a random trajectory: "
            f"too few harmonics (N = {problem.n_harmonics}) or samples (M = {problem.n_samples}) for the "
            f"parameters, or the model's parameters are not identifiable (use compute_base_parameters)")


def _random_direction(problem: DesignProblem, rng, scale):
    """A seeded random direction ``d`` of z and ``scale(d)``, the largest feasible multiple of it."""
    for _ in range(20):
        d = rng.standard_normal(problem.n_z)
        s = scale(d)
        if math.isfinite(s) and s > 0:
            return d, s
    raise InfeasibleError("no random trajectory fits the limits (every direction is blocked); "
                          "check that the limits leave room around q = 0")


def _random_start(problem: DesignProblem, rng, start_scale) -> np.ndarray:
    lo, hi = start_scale
    d, s = _random_direction(problem, rng, problem.max_feasible_scale)
    return d * s * rng.uniform(lo, hi)


def _screened_starts(problem: DesignProblem, crit, rng, start_scale, screen: int, eps: float, stride: int,
                     keep: int):
    """The ``keep`` best of ``screen`` random feasible points by ``objective + 0.1 * sum(constraint violations)``.

    Screening costs one W evaluation per candidate on the search grid and lifts
    the median optimum a lot on multi-modal problems (cond-type criteria).
    """
    if screen <= 1:
        return [_random_start(problem, rng, start_scale)]
    grid = _view(problem, stride)
    form = _formulation(crit, grid)
    scored = []
    for k in range(int(screen)):
        z = _random_start(problem, rng, start_scale)
        W = grid.observation_matrix(z, sign_eps=eps)
        aux = np.asarray(form.initial_aux(W), dtype=float)
        merit = form.objective(W, aux)
        c = np.asarray(form.constraints(W, aux), dtype=float)
        merit += _SCREEN_PENALTY * float(np.sum(np.maximum(0.0, -c)))
        if math.isfinite(merit):
            scored.append((merit, k, z))
    scored.sort(key=lambda m: (m[0], m[1]))
    return [z for _, _, z in scored[:max(1, int(keep))]] or [_random_start(problem, rng, start_scale)]


def _shortlist(problem: DesignProblem, crit, candidates, *, eps, stride, iterations: int, finalists: int = 1,
               maxiter: int = 300, ftol: float = 1e-10):
    """Run ``iterations`` SLSQP steps from each candidate on the search grid and return the best end point.

    Ranked by the formulation's merit at the end point (objective + 0.1 * violations).
    With ``finalists > 1`` the best few are then converged on the search grid
    (first continuation stage) and the best of those is returned.
    """
    if len(candidates) == 1:
        return candidates[0], 0
    grid = _view(problem, stride)
    form = _formulation(crit, grid)

    def merit(v):
        W = grid.observation_matrix(v[:problem.n_z], sign_eps=eps)
        aux = v[problem.n_z:]
        c = np.asarray(form.constraints(W, aux), dtype=float)
        m = form.objective(W, aux) + _SCREEN_PENALTY * float(np.sum(np.maximum(0.0, -c)))
        return m if math.isfinite(m) else np.inf

    scored, nit = [], 0
    for k, z0 in enumerate(candidates):
        run = _optimize(problem, crit, z0, sign_eps=(eps, eps), maxiter=iterations, ftol=1e-8,
                        search_stride=stride, max_rounds=1, final_full_grid=False)
        nit += run["nit"]
        scored.append((merit(run["v"]), k, run["v"][:problem.n_z]))
    scored.sort(key=lambda m: (m[0], m[1]))
    if finalists <= 1:
        return scored[0][2], nit
    final = []
    for m, k, z0 in scored[:finalists]:
        run = _optimize(problem, crit, z0, sign_eps=(eps, eps), maxiter=maxiter, ftol=ftol,
                        search_stride=stride, final_full_grid=False)
        nit += run["nit"]
        final.append((merit(run["v"]), k, run["v"][:problem.n_z]))
    final.sort(key=lambda m: (m[0], m[1]))
    return final[0][2], nit


class _Evaluator:
    """Caches W(z) and its state derivatives for the current iterate (on ``problem``, possibly a grid view)."""

    def __init__(self, problem: DesignProblem, form, n_aux: int):
        self.problem, self.form, self.n_aux = problem, form, n_aux
        self.eps = None
        self._key = None
        self.n_eval = 0

    def set_grid(self, problem: DesignProblem, form, eps: float) -> None:
        self.problem, self.form, self.eps, self._key = problem, form, eps, None

    def _at(self, v, *, derivatives: bool = False):
        """``W`` at ``v`` (and the state derivatives ``self.D`` when asked); cached per iterate."""
        key = v.tobytes()
        if key != self._key:
            self.W = self.problem.observation_matrix(v[:self.problem.n_z], sign_eps=self.eps)
            self.D = None
            self._key = key
            self.n_eval += 1
        if derivatives and self.D is None:
            self.W, self.D = self.problem.linearize(v[:self.problem.n_z], sign_eps=self.eps)
        return self.W

    def objective(self, v) -> float:
        f = self.form.objective(self._at(v), v[self.problem.n_z:])
        # rank-deficient W: a large finite value keeps SLSQP's line search working
        return float(f) if math.isfinite(f) else 1e20

    def objective_grad(self, v) -> np.ndarray:
        W = self._at(v, derivatives=True)
        aux = v[self.problem.n_z:]
        if not math.isfinite(self.form.objective(W, aux)):
            return np.zeros_like(v)
        gw = self.form.objective_gradient(W, aux)
        if gw is None:
            return self._fd_gradient(v, lambda u: self.form.objective(self._at(u), u[self.problem.n_z:]))
        gW, ga = gw
        if not np.any(gW):
            gz = np.zeros(self.problem.n_z)  # epigraph objectives depend on aux only
        else:
            gz = self.problem.pullback(gW, self.D)
        return np.concatenate([gz, np.asarray(ga, dtype=float)])

    def constraints(self, v):
        W = self._at(v)
        c = np.asarray(self.form.constraints(W, v[self.problem.n_z:]), dtype=float)
        return np.where(np.isfinite(c), c, -1e20)

    def constraints_jac(self, v):
        W = self._at(v, derivatives=True)
        JW, Ja = self.form.constraints_jacobian(W, v[self.problem.n_z:])
        Jz = self.problem.pullback_rows(JW, self.D)
        return np.hstack([Jz, np.asarray(Ja, dtype=float).reshape(Jz.shape[0], self.n_aux)])

    def _fd_gradient(self, v, f, h=1e-6):
        g = np.empty_like(v)
        for i in range(v.size):
            e = np.zeros_like(v)
            e[i] = h
            g[i] = (f(v + e) - f(v - e)) / (2 * h)
        return g


class _ActiveSet:
    """Fine-grid limit rows handed to SLSQP: a coarse cover plus rows near their bound."""

    def __init__(self, problem: DesignProblem, n_cover: int | None = None):
        self.problem = problem
        self.signals = problem.limit_signals()
        if n_cover is None:
            # ~1200 cover rows in all: 100 instants per signal for a 2-joint arm, fewer for
            # many joints (SLSQP's QP cost grows with rows x variables^2)
            n_cover = max(24, _COVER_ROWS // max(1, len(self.signals)))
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


def _optimize(problem: DesignProblem, crit, z0, *, sign_eps, maxiter, ftol, search_stride: int = 1,
              max_rounds: int = 8, final_full_grid: bool = True):
    """Continuation over ``sign_eps`` (all but the last stage on a ``search_stride`` grid view),
    each stage an active-set loop of SLSQP runs (see module docstring)."""
    stages = [(eps, search_stride) for eps in sign_eps[:-1]] + [(sign_eps[-1], 1 if final_full_grid else search_stride)]
    if not final_full_grid:
        stages = stages[:1]
    grid0 = _view(problem, stages[0][1])
    form = _formulation(crit, grid0)
    n_aux = int(form.n_aux)
    ev = _Evaluator(problem, form, n_aux)
    W0 = grid0.observation_matrix(z0, sign_eps=stages[0][0])
    aux0 = np.asarray(form.initial_aux(W0), dtype=float).reshape(n_aux)
    v = np.concatenate([z0, aux0])
    n_con = int(np.size(form.constraints(W0, aux0)))
    active = _ActiveSet(problem)
    active.add_near(z0, 0.2)
    bounds = [(None, None)] * problem.n_z + list(form.aux_bounds())
    nit, status, success = 0, "not run", False
    for n_stage, (eps, stride) in enumerate(stages):
        if n_stage:
            active.prune(v[:problem.n_z])
        grid = _view(problem, stride)
        form = _formulation(crit, grid)
        ev.set_grid(grid, form, eps)
        if n_aux:
            # re-seat the auxiliary variables on the new grid/smoothing (keeps the start feasible)
            v[problem.n_z:] = form.initial_aux(ev._at(v))
        for _ in range(max_rounds):
            A = active.matrix(n_aux)
            cons = [{"type": "ineq", "fun": (lambda u, A=A: 1.0 - A @ u), "jac": (lambda u, A=A: -A)}]
            if n_con:
                cons.append({"type": "ineq", "fun": ev.constraints, "jac": ev.constraints_jac})
            res = minimize(ev.objective, v, jac=ev.objective_grad, method="SLSQP",
                           bounds=bounds if n_aux else None, constraints=cons,
                           options={"maxiter": maxiter, "ftol": ftol})
            nit += int(res.nit)
            status, success = str(res.message), bool(res.success)
            moved = not np.array_equal(res.x, v)
            v = np.asarray(res.x, dtype=float)
            viol = active.max_violation(v[:problem.n_z])
            _log.debug("eps=%g stride=%d rows=%d nit=%d f=%.6g viol=%.2e %s", eps, stride, A.shape[0], res.nit,
                       res.fun, viol, res.message)
            if viol <= 1e-10:
                break
            failed = not res.success and res.status != 9  # 9: iteration limit, worth another round
            if not moved or (viol > 0.05 and not res.success):
                # SLSQP relaxed an infeasible QP (e.g. an unattainable criterion constraint) and left the
                # limits far behind, or is stuck: pull the trajectory back inside by scaling it; rows are
                # added only where the pulled-back trajectory touches its bounds (a far-out point would
                # bloat the active set)
                _repair_limits(problem, v, n_aux, form, ev)
                if failed or not moved:
                    break
            active.add_near(v[:problem.n_z], 0.02)
        active.add_near(v[:problem.n_z], 0.05)
    # within the limits at every instant, not only on the fine grid (a margin of 1e-7 to 1e-5)
    _repair_limits(problem, v, n_aux, form, ev, certified=True)
    return {"v": v, "nit": nit, "nfev": ev.n_eval, "status": status, "success": success,
            "active_rows": int(sum(len(r) for r in active.rows))}


def _repair_limits(problem: DesignProblem, v, n_aux: int, form, ev, *, certified: bool = False) -> None:
    """Scale ``z = v[:n_z]`` in place into the limits on the fine grid -- or, ``certified``, at every
    instant (:meth:`DesignProblem.certified_scale`) -- and re-seat the auxiliary variables (the
    feasible set is star-shaped around the zero trajectory)."""
    z = v[:problem.n_z]
    s = problem.certified_scale(z) if certified else problem.max_feasible_scale(z)
    if s < 1.0:
        v[:problem.n_z] = z * s * (1.0 - 1e-12)
        if n_aux:
            v[problem.n_z:] = form.initial_aux(ev._at(v))


def _formulation(crit, grid: DesignProblem):
    return crit.formulation(Sigma=grid.Sigma if crit.needs_sigma else None)


def _view(problem: DesignProblem, stride: int) -> DesignProblem:
    if stride > 1 and problem.Sigma is not None and problem.Sigma.ndim == 2:
        return problem  # a full covariance matrix cannot be sub-sampled
    return problem.view(min(int(stride), max(1, problem.n_samples * problem.n_dof // (4 * problem.n_params))))


def _finish(problem: DesignProblem, crit, form, run, *, index, seed, host, extra) -> DesignStart:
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
    return DesignStart(index=index, seed=seed, trajectory=traj, z=z, value=value, criteria=values,
                       constraints=cons, grid=grid.to_dict(), fine=fine.to_dict(),
                       boundary_residual=traj.boundary_residual(), feasible=bool(feasible),
                       iterations=run["nit"], evaluations=run["nfev"], wall_time=0.0,
                       status=run["status"], success=run["success"], active_rows=run["active_rows"])


def _infeasible_message(crit, form, results) -> str:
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


def _sigma_summary(problem: DesignProblem):
    S = problem.Sigma
    if S.ndim == 1:
        per_joint = S[:problem.n_dof]
        if np.allclose(np.tile(per_joint, problem.n_samples), S):
            return {"per_joint_variance": per_joint.tolist()}
        return {"per_row_variance": "custom"}
    return {"matrix": "custom"}


def _num(v):
    v = float(v)
    return v if math.isfinite(v) else (None if math.isnan(v) else ("inf" if v > 0 else "-inf"))


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        out[k] = v if isinstance(v, (int, float, str, bool, type(None))) else repr(v)
    return out



