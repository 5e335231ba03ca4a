"""Excitation design: optimise Fourier trajectories for any criterion plugin.

The problem (paper eqs. 13-14, generalised to any criterion's formulation)::

    minimise    f(W(z), aux)                       (criterion objective)
    subject to  g(W(z), aux) >= 0                  (criterion constraints, e.g. F4's F2 <= omega2)
                lower <= q(t) <= upper, |dq(t)| <= dq_max, |ddq(t)| <= ddq_max  at every instant
                |tau(t)| <= f * effort             (nominal model, fine grid; f = torque_fraction)
                q = q_home, dq = ddq = 0 at t0     (eliminated: z spans their null space)

solved by SLSQP with analytic gradients (criterion gradient wrt W chained with
dW/dz, see :mod:`dynid_env.design.problem`).  The kinematic limits are linear in
z; rather than hand SLSQP one row per sample and limit (24 000 rows for the
paper's setup), each limited signal contributes one constraint per local
maximum, following its peak as it moves (:mod:`dynid_env.design.limit_rows`).
Torque limits likewise: one constraint per local peak of each joint's torque on
the fine grid.  The end point is scaled into the
limits at every instant (:meth:`DesignProblem.certified_scale`) and into the
torque bound on the fine grid (:func:`dynid_env.design.starts.feasible_scale`).

The Coulomb columns sgn(dq) are replaced by tanh(dq/eps) during the search
with eps decreasing (continuation, default 0.01 then 0.003 rad/s).  All stages
but the last run on every 4th sample with rows weighted by 2 (a quadrature of
the full W^T W, so cond, F2 and omega2 keep their meaning); the last stage runs
on the full grid.  Sharper eps make the sampled objective nearly piecewise
constant in the zero crossings and SQP stalls, so the search stays smooth and
every value reported in :class:`DesignResult` is recomputed with the exact
model (eps = 0).

Starts are random feasible points: a seeded random direction scaled into the
limits (the feasible set is star-shaped around the arm resting at q_home).  Each
start screens 32 such candidates by merit, runs 20 SLSQP steps from the 4 best
on the search grid and continues from the best of those.  Start ``i`` of seed
``s`` uses ``numpy.random.default_rng([s, i])``, so a start is reproducible on
its own.

A criterion with a relaxation (:meth:`Criterion.relaxation`; F2's is a ridge-relaxed
F2) is searched with it first: the screening (64 candidates), the shortlist, and the
first continuation stage of the 2 best shortlisted points, the better of which the
criterion itself then finishes (``relax="auto"``; docs/design.md, "Reliability").
"""

from __future__ import annotations

import logging
import math
import time

import numpy as np
from scipy.optimize import minimize

from dynid_env.design.evaluator import Evaluator
from dynid_env.design.hopping import hop, resolve_hops
from dynid_env.design.limit_rows import PeakConstraints, SampleRows, TorquePeaks
from dynid_env.design.problem import DesignProblem, joint_names
from dynid_env.design.random_trajectory import random_excitation
from dynid_env.design.relaxation import (DEFAULT_SCREEN, RELAXED_FINALISTS, RELAXED_SCREEN, relaxed_phase,
                                          resolve_relaxation)
from dynid_env.design.results import (TABLE1_CRITERIA, infeasible_message, DesignProgress, DesignResult, DesignStart,
                                      evaluate_all_criteria, finish_start, resolve_criterion, sigma_summary)
from dynid_env.design.starts import (SCREEN_PENALTY, check_identifiable, feasible_scale, formulation, grid_view,
                                     screened_starts)
from dynid_env.design.torque import DEFAULT_TORQUE_FRACTION, torque_limit
from dynid_env.errors import InfeasibleError, InputError
from dynid_env.input_checks import reject_unknown
from dynid_env.trajectory.limits import TrajectoryLimits

__all__ = ["design_trajectory", "random_excitation", "DesignResult", "DesignStart", "DesignProgress",
           "resolve_criterion", "evaluate_all_criteria", "TABLE1_CRITERIA", "DEFAULT_SIGN_EPS",
           "DEFAULT_TORQUE_FRACTION", "build_problem", "resolve_limit_rows"]

DEFAULT_SIGN_EPS = (0.01, 0.003)
_log = logging.getLogger(__name__)


def design_trajectory(model, criterion="cond", *, options: dict | None = None, limits=None, n_harmonics: int = 5,
                      period: float = 20.0, rate: float = 100.0, Sigma=None, starts: int = 1, seed: int = 0,
                      q_home="mid", torque_fraction=DEFAULT_TORQUE_FRACTION, theta=None,
                      sign_eps=DEFAULT_SIGN_EPS, maxiter: int = 300, ftol: float = 1e-10,
                      start_scale=(0.7, 1.0), search_stride: int = 4, screen: int | None = None, shortlist: int = 4,
                      shortlist_iterations: int = 20, finalists: int | None = None, relax="auto", progress=None,
                      progress_interval: float | None = None, limit_rows: str = "auto", floor=None, host=None,
                      initial=None, workspace=None, hops=0, **unknown) -> DesignResult:
    """Optimise an excitation trajectory for ``criterion`` under joint and torque limits.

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
    limits : TrajectoryLimits or an object with lower/upper/velocity/acceleration[/effort]
        Defaults to ``model.limits`` (a robot's URDF limits, effort included);
        :func:`~dynid_env.trajectory.limits.override_limits` overrides some of them.
    n_harmonics, period, rate : int, float (s), float (Hz)
        Fourier series and sampling grid (``M = round(period*rate)`` samples).
    Sigma : None or array
        Noise variances: per joint (n_dof,), per row (M*n_dof,) or a full matrix.
    starts, seed : int
        Number of random feasible starts; start ``i`` uses ``default_rng([seed, i])``.
    q_home : "mid" (default), "zero" or array (n_dof,)
        The posture the excitation is centred on; it starts and ends at rest there
        (``q(0) = q(T) = q_home``, ``dq = ddq = 0``).  "mid": the middle of each joint's range
        (see :func:`~dynid_env.trajectory.limits.home_posture`).
    torque_fraction : float in (0, 1] or None
        The nominal model's torques (friction included) stay within this share of each joint's
        effort limit (``limits.effort``; joints without one are free).  None: no torque limits.
    theta : array or None
        Parameters of ``model`` for the torque limits (default: the model's nominal ones,
        e.g. a base-parameter model's URDF values).
    sign_eps : sequence of float
        Continuation of the tanh width replacing sgn(dq) during the search.
    maxiter, ftol : SLSQP settings per stage.
    start_scale : (low, high)
        Random candidates are scaled to ``U(low, high)`` of their largest feasible amplitude.
    search_stride : int
        All continuation stages but the last use every ``search_stride``-th sample
        (rows weighted by its square root); the last stage uses the full grid.
    screen, shortlist, shortlist_iterations : int
        Each start draws ``screen`` random feasible candidates (default 32; 64 with a
        relaxation), keeps the ``shortlist`` best by merit (objective + 0.1 x constraint
        violations), runs ``shortlist_iterations`` SLSQP steps from each on the search grid and
        continues from the best.  ``screen=1`` gives a plain random start.
    finalists : int
        With ``finalists > 1`` that many shortlisted points are first converged on
        the search grid and the best continues (default 1; 2 with a relaxation).
    relax : "auto" (default), None or a criterion (a registered name, class or instance)
        The criterion screening, the shortlist and the first continuation stage search with
        before the last stages finish with ``criterion``: "auto" takes the criterion's own
        :meth:`~dynid_env.plugins.criterion.Criterion.relaxation` (F2: a ridge-relaxed F2, which
        lifts the median kuka_iiwa optimum by about 8, docs/design.md; none for the other
        built-ins), None searches with ``criterion`` throughout.  Not used from ``initial``.
    progress : callable(index, starts, report) or None
        Called with a :class:`DesignStart` after each start (the CLI draws its progress bar
        with it) and, if ``progress_interval`` is set, with a :class:`DesignProgress` at most
        every ``progress_interval`` seconds inside a start that runs longer than that.
    floor : None, float or :class:`~dynid_env.design.workspace.FloorPlane`
        Keep every link origin above this plane (a float: the height of a horizontal plane in
        the base frame, m) on the fine grid, with a between-samples allowance.
    workspace : None or list of workspace constraints
        More of them (:func:`~dynid_env.design.workspace.resolve_workspace`: instances such as
        :class:`~dynid_env.design.collision.MinDistance`, registered names, ``(name, options)``).
    limit_rows : "auto", "peaks" or "samples"
        How the kinematic limits reach SLSQP: one constraint per local peak of each signal, or
        an active set of fine-grid sample rows (see :func:`resolve_limit_rows`; "auto": samples
        for at most 24 free variables, peaks otherwise).
    initial : FourierTrajectory or None
        Start the first run from this trajectory instead of a random point.
    hops : int or dict
        Basin hopping after each start: that many perturb-and-repolish steps, or a dict of
        :func:`~dynid_env.design.hopping.hop`'s settings (default 0: none; see docs/design.md).

    Returns
    -------
    DesignResult

    Raises
    ------
    InfeasibleError
        A home posture on or outside a joint's limits, a static torque at home above its bound,
        too few harmonics or samples for the parameters, or no start meeting the criterion's
        constraints (e.g. an unattainable ``omega2``); the message names the joint or constraint.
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
    if progress_interval is not None and not float(progress_interval) > 0:
        raise InputError(f"expected progress_interval > 0 seconds or None, got {progress_interval!r}")
    problem = build_problem(model, limits, n_harmonics=n_harmonics, period=period, rate=rate, Sigma=Sigma,
                            q_home=q_home, torque_fraction=torque_fraction, theta=theta, floor=floor,
                            workspace=workspace, host=host)
    sigma_for = problem.Sigma if crit.needs_sigma else None
    form = crit.formulation(Sigma=sigma_for)
    extra = [crit] if crit.name not in TABLE1_CRITERIA else []
    resolve_limit_rows(limit_rows, problem)
    hopping = resolve_hops(hops)
    relaxed = resolve_relaxation(relax, crit, form, sigma_for, host=host)
    search = relaxed if relaxed is not None else crit
    if screen is None:
        screen = RELAXED_SCREEN if relaxed is not None else DEFAULT_SCREEN
    if finalists is None:
        finalists = RELAXED_FINALISTS if relaxed is not None else 1
    check_identifiable(problem, np.random.default_rng([int(seed), 10_000]), start_scale)
    results = []
    for i in range(int(starts)):
        t0 = time.perf_counter()
        tick = _ticker(progress, progress_interval, i, int(starts), t0)
        rng = np.random.default_rng([int(seed), i])
        nit_short, first = 0, None
        if i == 0 and initial is not None:
            z0 = problem.z_from_trajectory(initial)
        else:
            cands = screened_starts(problem, search, rng, start_scale, screen, sign_eps[0], search_stride,
                                    keep=shortlist)
            stick = tick
            if tick is not None and relaxed is not None:
                def stick(stage, eps, iteration, value_fn, phase="search"):
                    tick(stage, eps, iteration, value_fn, phase=relaxed_phase(relaxed))
            z0, nit_short, converged = _shortlist(problem, search, cands, eps=sign_eps[0], stride=search_stride,
                                                  iterations=shortlist_iterations, finalists=finalists,
                                                  maxiter=maxiter, ftol=ftol, tick=stick, limit_rows=limit_rows)
            first = relaxed
        # finalists have been through the first stage: the remaining ones finish them
        run = _optimize(problem, crit, z0, sign_eps=(sign_eps[1:] or sign_eps) if converged else sign_eps,
                        maxiter=maxiter, ftol=ftol, search_stride=search_stride, tick=tick, nit0=nit_short,
                        limit_rows=limit_rows, first=None if converged else first)
        run["nit"] += nit_short
        if hopping["hops"]:
            run = hop(problem, crit, run, np.random.default_rng([int(seed), i, 1]), _optimize, sign_eps=sign_eps,
                      ftol=ftol, tick=tick, search_stride=search_stride, limit_rows=limit_rows, **hopping)
        res = finish_start(problem, crit, form, run, index=i, seed=int(seed), host=host, extra=extra)
        res.wall_time = time.perf_counter() - t0
        results.append(res)
        if progress is not None:
            progress(i, int(starts), res)
    feasible = [r for r in results if r.feasible]
    if not feasible:
        raise InfeasibleError(infeasible_message(crit, form, results))
    best = min(feasible, key=lambda r: (r.value, r.index))
    settings = {"n_dof": problem.n_dof, "n_params": problem.n_params, "n_harmonics": problem.n_harmonics,
                "period": problem.period, "rate": problem.rate, "n_samples": problem.n_samples,
                "limits": problem.limits.to_dict(), "q_home": problem.q_home.tolist(),
                "torque_fraction": None if problem.torque is None else problem.torque.fraction,
                "seed": int(seed), "starts": int(starts), "hops": hopping, "screen": int(screen),
                "finalists": int(finalists),
                "relaxation": None if relaxed is None else {"criterion": relaxed.name, "options": relaxed.options},
                "sign_eps": list(sign_eps), "maxiter": maxiter, "ftol": ftol,
                "limit_rows": resolve_limit_rows(limit_rows, problem),
                "param_names": list(getattr(model, "param_names", [])),
                "sigma": None if problem.Sigma is None else sigma_summary(problem),
                "workspace": [ws.constraint.describe() for ws in problem.workspace]}
    return DesignResult(criterion=crit, starts=results, settings=settings,
                        wall_time=time.perf_counter() - t_all, best_index=best.index)


def build_problem(model, limits, *, n_harmonics=5, period=20.0, rate=100.0, Sigma=None, q_home="mid",
                  torque_fraction=DEFAULT_TORQUE_FRACTION, theta=None, floor=None, workspace=None,
                  host=None) -> DesignProblem:
    """The :class:`DesignProblem` of a setting, torque limits and workspace constraints (a floor plane,
    distances, plugins) included (all checked at ``q_home``)."""
    limits = TrajectoryLimits.from_model(limits)
    if limits.n_dof != int(model.n_dof):
        raise InputError(f"expected limits for {model.n_dof} joints, got {limits.n_dof}")
    torque = torque_limit(model, limits, fraction=torque_fraction, theta=theta)
    problem = DesignProblem(model, limits, n_harmonics=n_harmonics, period=period, rate=rate, Sigma=Sigma,
                            q_home=q_home, torque=torque)
    if torque is not None:
        torque.check_home(problem.q_home, joint_names(model))
    if floor is not None or workspace:
        from dynid_env.design.workspace import ClearanceRows, resolve_workspace

        problem.workspace = [ClearanceRows(problem, c) for c in resolve_workspace(workspace, floor=floor, host=host)]
    return problem


def _ticker(progress, interval, index, starts, t0):
    """A function ``tick(stage, eps, iteration, value_fn)`` reporting a :class:`DesignProgress`
    at most every ``interval`` s (None without a callback or an interval)."""
    if progress is None or interval is None:
        return None
    last = [t0]

    def tick(stage, eps, iteration, value_fn, phase="search"):
        now = time.perf_counter()
        if now - last[0] >= interval:
            last[0] = now
            progress(index, starts, DesignProgress(index=index, starts=starts, stage=stage, eps=eps,
                                                   iteration=iteration, value=float(value_fn()),
                                                   elapsed=now - t0, phase=phase))
    return tick


def _shortlist(problem: DesignProblem, crit, candidates, *, eps, stride, iterations: int, finalists: int = 1,
               maxiter: int = 300, ftol: float = 1e-10, tick=None, limit_rows: str = "auto"):
    """Run ``iterations`` SLSQP steps from each candidate on the search grid; return the best end point,
    the iterations and whether it has been through the first continuation stage.

    Ranked by the formulation's merit at the end point (objective + 0.1 * violations).
    With ``finalists > 1`` the best few are then converged on the search grid
    (the first continuation stage) and the best of those is returned.
    """
    if len(candidates) == 1:
        return candidates[0], 0, False
    grid = grid_view(problem, stride)
    form = formulation(crit, grid)

    def merit(v):
        W = grid.observation_matrix(v[:problem.n_z], sign_eps=eps)
        aux = v[problem.n_z:]
        c = np.asarray(form.constraints(W, aux), dtype=float)
        m = form.objective(W, aux) + SCREEN_PENALTY * float(np.sum(np.maximum(0.0, -c)))
        return m if math.isfinite(m) else np.inf

    scored, nit = [], 0
    for k, z0 in enumerate(candidates):
        # without the torque rows: the end point is scaled into the torque limits before it is ranked
        run = _optimize(problem, crit, z0, sign_eps=(eps, eps), maxiter=iterations, ftol=1e-8,
                        search_stride=stride, max_rounds=1, final_full_grid=False, tick=tick, nit0=nit, torque=False,
                        limit_rows=limit_rows)
        nit += run["nit"]
        scored.append((merit(run["v"]), k, run["v"][:problem.n_z]))
    scored.sort(key=lambda m: (m[0], m[1]))
    if finalists <= 1:
        return scored[0][2], nit, False
    final = []
    for m, k, z0 in scored[:finalists]:
        run = _optimize(problem, crit, z0, sign_eps=(eps, eps), maxiter=maxiter, ftol=ftol,
                        search_stride=stride, final_full_grid=False, tick=tick, nit0=nit, limit_rows=limit_rows)
        nit += run["nit"]
        final.append((merit(run["v"]), k, run["v"][:problem.n_z]))
    final.sort(key=lambda m: (m[0], m[1]))
    return final[0][2], nit, True


def _optimize(problem: DesignProblem, crit, z0, *, sign_eps, maxiter, ftol, search_stride: int = 1,
              max_rounds: int = 8, final_full_grid: bool = True, tick=None, nit0: int = 0, torque: bool = True,
              limit_rows: str = "auto", first=None):
    """Continuation over ``sign_eps`` (all but the last stage on a ``search_stride`` grid view), each
    stage SLSQP under the limit constraints: one run with peak constraints, an active-set loop of
    runs with sample rows (see the module docstring and :mod:`dynid_env.design.limit_rows`).
    ``first``: the criterion of the first stage (a relaxation of ``crit``, see
    :func:`~dynid_env.design.relaxation.resolve_relaxation`); with a single ``sign_eps`` it gets a search-grid stage of its own."""
    stages = [(eps, search_stride) for eps in sign_eps[:-1]] + [(sign_eps[-1], 1 if final_full_grid else search_stride)]
    if not final_full_grid:
        stages = stages[:1]
    elif first is not None and len(stages) == 1:
        stages = [(sign_eps[0], search_stride)] + stages
    grid0 = grid_view(problem, stages[0][1])
    form = formulation(first if first is not None else crit, grid0)
    n_aux = int(form.n_aux)
    W0 = grid0.observation_matrix(z0, sign_eps=stages[0][0])
    aux0 = np.asarray(form.initial_aux(W0), dtype=float).reshape(n_aux)
    v = np.concatenate([z0, aux0])
    n_con = int(np.size(form.constraints(W0, aux0)))
    if first is not None and int(np.size(formulation(crit, grid0).constraints(W0, aux0))) != n_con:
        raise InputError(f"the relaxation {first.name!r} of criterion {crit.name!r} has {n_con} constraints, the "
                         f"criterion a different number; a relaxation must pose a problem of the same shape")
    ev = Evaluator(problem, form, n_aux, needs_D=n_con > 0)
    samples = resolve_limit_rows(limit_rows, problem) == "samples"
    if samples:
        rows = SampleRows(problem)
        rows.add_near(z0, 0.2)
    else:
        rows = PeakConstraints(problem)
        max_rounds = 1
    trows = None
    if torque and problem.torque is not None and problem.torque.joints.size:
        trows = TorquePeaks(problem, problem.torque)
    wrows = [w for w in problem.workspace if w.links.size] if torque else []
    if samples:
        bounds = [(None, None)] * problem.n_z + list(form.aux_bounds())
    else:
        bounds = [(-b, b) if np.isfinite(b) else (None, None) for b in problem.z_bounds()] + list(form.aux_bounds())
    nit, status, success = 0, "not run", False
    for n_stage, (eps, stride) in enumerate(stages):
        if samples and n_stage:
            rows.prune(v[:problem.n_z])
        grid = grid_view(problem, stride)
        form = formulation(first if (first is not None and n_stage == 0) else crit, grid)
        ev.set_grid(grid, form, eps)
        if trows is not None:
            trows.eps = eps
        if n_aux:
            # re-seat the auxiliary variables on the new grid/smoothing (keeps the start feasible)
            v[problem.n_z:] = form.initial_aux(ev._at(v))
        # torque rows on demand: only once the torques come within reach of their bound
        use_t = trows is not None and trows.max_violation(v[:problem.n_z], sign_eps=eps) > TORQUE_ON_DEMAND - 1.0
        # without criterion constraints a stage never ends worse than it began: SLSQP returns its last
        # iterate, which after a failed line search (and the repair that scales it back into the
        # limits) can be far worse than its start (a relaxed stage's end point, F2 -352 -> -152)
        keep = None
        if n_con == 0 and rows.max_violation(v[:problem.n_z]) <= 1e-9 and (
                trows is None or trows.max_violation(v[:problem.n_z], sign_eps=eps) <= 1e-9):
            keep = (v.copy(), ev.objective(v))  # a feasible start (not, e.g., a user's trajectory beyond the limits)
        rounds = max_rounds
        while rounds > 0:
            rounds -= 1
            if samples:
                A = rows.matrix(n_aux)
                cons = [{"type": "ineq", "fun": (lambda u, A=A: 1.0 - A @ u), "jac": (lambda u, A=A: -A)}]
            else:
                cons = [{"type": "ineq", "fun": rows.fun, "jac": rows.jac}]
            if use_t:
                cons.append({"type": "ineq", "fun": trows.fun, "jac": trows.jac})
            cons += [{"type": "ineq", "fun": w.fun, "jac": w.jac} for w in wrows]
            if n_con:
                cons.append({"type": "ineq", "fun": ev.constraints, "jac": ev.constraints_jac})
            callback = None
            if tick is not None:
                count = [nit0 + nit]

                def callback(xk, stage=n_stage, eps=eps, count=count):
                    count[0] += 1
                    if first is not None and stage == 0:
                        tick(stage, eps, count[0], lambda: ev.objective(xk), phase=relaxed_phase(first))
                    else:
                        tick(stage, eps, count[0], lambda: ev.objective(xk))
            res = minimize(ev.objective, v, jac=ev.objective_grad, method="SLSQP",
                           bounds=bounds if (n_aux or not samples) else None, constraints=cons, callback=callback,
                           options={"maxiter": maxiter, "ftol": ftol})
            nit += int(res.nit)
            status, success = str(res.message), bool(res.success)
            moved = not np.array_equal(res.x, v)
            v = np.asarray(res.x, dtype=float)
            z = v[:problem.n_z]
            viol = rows.max_violation(z)
            viol_t = trows.max_violation(z, sign_eps=eps) if trows is not None else -1.0
            torque_short = viol_t > 1e-8 and not use_t
            viol_t = max([viol_t] + [w.max_violation(z) for w in wrows])
            _log.debug("eps=%g stride=%d rows=%d+%d nit=%d f=%.6g viol=%.2e torque %.2e %s", eps, stride,
                       rows.n_rows, trows.n_rows if use_t else 0, res.nit, res.fun / ev.scale, viol, viol_t,
                       res.message)
            if torque_short:
                use_t, rounds = True, max(rounds, 1)  # the torques reached their bound: again, with their rows
                continue
            if not samples:
                if max(viol, viol_t) > 1e-8:
                    # SLSQP relaxed an infeasible QP (e.g. an unattainable criterion constraint), stopped
                    # early, or ended within its tolerance of a bound: scale the trajectory back inside
                    _repair_limits(problem, v, n_aux, form, ev)
                break
            if viol <= 1e-10 and viol_t <= 1e-8:
                break
            failed = not res.success and res.status != 9  # 9: iteration limit, worth another round
            if not moved or (max(viol, viol_t) > 0.05 and not res.success) or viol <= 1e-10:
                # SLSQP relaxed an infeasible QP (e.g. an unattainable criterion constraint) and left the
                # limits far behind, or is stuck: pull the trajectory back inside by scaling it; rows are
                # added only where the pulled-back trajectory touches its bounds (a far-out point would
                # bloat the active set)
                _repair_limits(problem, v, n_aux, form, ev)
                if failed or not moved or viol <= 1e-10:
                    break
            rows.add_near(v[:problem.n_z], 0.02)
        if samples:
            rows.add_near(v[:problem.n_z], 0.05)
        if keep is not None and ev.objective(v) > keep[1]:
            _log.debug("stage %d ended worse than it began (%.6g > %.6g): its start kept", n_stage,
                       ev.objective(v), keep[1])
            v = keep[0]
    # within the limits at every instant, not only on the fine grid (a margin of 1e-7 to 1e-5)
    _repair_limits(problem, v, n_aux, form, ev, certified=True)
    return {"v": v, "nit": nit, "nfev": ev.n_eval, "status": status, "success": success, "nonfinite": ev.nonfinite,
            "active_rows": int(rows.n_rows + (trows.n_rows if trows is not None else 0)
                               + sum(w.n_rows for w in wrows))}


#: torque rows join a stage once the largest torque exceeds this share of its bound
TORQUE_ON_DEMAND = 0.6

#: problems with at most this many free variables use sample rows for the kinematic limits by default
SAMPLE_ROWS_MAX_VARIABLES = 24


def resolve_limit_rows(limit_rows: str, problem: DesignProblem) -> str:
    """``"peaks"`` or ``"samples"`` for ``limit_rows`` in {"auto", "peaks", "samples"}.

    "auto": sample rows for small problems (``n_z <= 24``: SLSQP's QP is cheap and the active-set
    rounds land better optima of the multi-modal cond-type criteria -- the paper's F4 median
    cond 3.59 against 3.78 with peaks), peak constraints otherwise (a 7-joint design: 210 rows
    instead of thousands, one SLSQP run per stage).
    """
    if limit_rows == "auto":
        return "samples" if problem.n_z <= SAMPLE_ROWS_MAX_VARIABLES else "peaks"
    if limit_rows not in ("peaks", "samples"):
        raise InputError(f"expected limit_rows 'auto', 'peaks' or 'samples', got {limit_rows!r}")
    return limit_rows


def _repair_limits(problem: DesignProblem, v, n_aux: int, form, ev, *, certified: bool = False) -> None:
    """Scale ``z = v[:n_z]`` in place into the limits on the fine grid -- or, ``certified``, at every
    instant (:meth:`DesignProblem.certified_scale`; torques with the between-samples allowance) --
    and re-seat the auxiliary variables (the feasible set is star-shaped around ``z = 0``)."""
    z = v[:problem.n_z]
    s = feasible_scale(problem, z, certified=certified, upto=1.0)
    if s < 1.0:
        v[:problem.n_z] = z * s * (1.0 - 1e-12)
        if n_aux:
            v[problem.n_z:] = form.initial_aux(ev._at(v))
