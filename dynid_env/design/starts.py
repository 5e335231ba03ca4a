"""Feasible points of a design problem: scaling into the limits, random and screened starts.

The feasible set is star-shaped around ``z = 0`` (the arm resting at ``q_home``, strictly inside
the limits and, with torque limits, at a static torque within its bound): the kinematic limits
are linear in ``z`` (convex, a closed-form largest scale), the torques are not, so their largest
scale is found by bisection on the fine grid.
"""

from __future__ import annotations

import math

import numpy as np

from dynid_env.design.problem import DesignProblem
from dynid_env.errors import InfeasibleError

__all__ = ["feasible_scale", "random_direction", "random_start", "screened_starts", "check_identifiable",
           "grid_view", "formulation"]

#: weight of constraint violations in the merit used to rank candidate starts
SCREEN_PENALTY = 0.1


def formulation(crit, grid: DesignProblem):
    return crit.formulation(Sigma=grid.Sigma if crit.needs_sigma else None)


def grid_view(problem: DesignProblem, stride: int) -> DesignProblem:
    if stride > 1 and problem.Sigma is not None and problem.Sigma.ndim == 2:
        return problem  # a full covariance matrix cannot be sub-sampled
    return problem.view(min(int(stride), max(1, problem.n_samples * problem.n_dof // (4 * problem.n_params))))


def torque_ok(problem: DesignProblem, z, *, certified: bool) -> bool:
    """Torques of ``z`` within their bound on the fine grid (exact model) and
    the workspace constraints' clearances >= 0, if any; ``certified`` adds the between-samples
    allowances (:meth:`~dynid_env.design.torque.TorqueLimit.worst`, :meth:`ClearanceRows.worst`)."""
    for ws in problem.workspace:
        if ws.worst(z, between=certified) > (0.0 if certified else 1e-12):
            return False
    tl = problem.torque
    if tl is None or tl.joints.size == 0:
        return True
    worst = tl.worst(*problem.states(z, fine=True), between=certified)
    return worst <= (1.0 if certified else 1.0 + 1e-9)


def feasible_scale(problem: DesignProblem, z, *, certified: bool = False, upto: float = math.inf) -> float:
    """A scale ``s <= upto`` with ``s z`` within every limit: kinematic (fine grid, or at every instant
    when ``certified``) and torque.  The kinematic part is exact (the largest such ``s``); the
    torque part is the largest by bisection (20 halvings) from the kinematic one."""
    s = problem.certified_scale(z) if certified else problem.max_feasible_scale(z)
    s = min(s, upto)
    if not math.isfinite(s):
        return s
    if torque_ok(problem, z * s, certified=certified):
        return s
    lo, hi = 0.0, s
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        if torque_ok(problem, z * mid, certified=certified):
            lo = mid
        else:
            hi = mid
    return lo


def check_identifiable(problem: DesignProblem, rng, start_scale) -> None:
    """Fail early when W cannot have full column rank for any trajectory of this family."""
    W = problem.observation_matrix(random_start(problem, rng, start_scale), sign_eps=0.0)
    rank = int(np.linalg.matrix_rank(W))
    if rank < problem.n_params:
        raise InfeasibleError(
            f"the observation matrix has rank {rank} < {problem.n_params} parameters at a random trajectory: "
            f"too few harmonics (N = {problem.n_harmonics}) or samples (M = {problem.n_samples}) for the "
            f"parameters, or the model's parameters are not identifiable (use compute_base_parameters)")


def random_direction(problem: DesignProblem, rng, scale):
    """A seeded random direction ``d`` of z and ``scale(d)``, the largest feasible multiple of it."""
    for _ in range(20):
        d = rng.standard_normal(problem.n_z)
        s = scale(d)
        if math.isfinite(s) and s > 0:
            return d, s
    # every bound is > 0 (q_home strictly inside, static torque within its bound): only a degenerate
    # setting gets here; name the tightest limit
    j, kind, bound = _tightest(problem)
    raise InfeasibleError(f"no random trajectory fits the limits (every direction is blocked); the tightest is "
                          f"the {kind} limit of joint {j + 1} with {bound:g} of room around q_home = "
                          f"{problem.q_home[j]:g}")


def _tightest(problem: DesignProblem):
    kinds = ("position", "velocity", "acceleration")
    j, k, _, bnd = min(problem.limit_signals(), key=lambda sig: sig[3])
    return j, kinds[k], bnd


def random_start(problem: DesignProblem, rng, start_scale) -> np.ndarray:
    lo, hi = start_scale
    d, s = random_direction(problem, rng, problem.max_feasible_scale)
    z = d * s * rng.uniform(lo, hi)
    if (problem.torque is not None or problem.workspace) and not torque_ok(problem, z, certified=False):
        z = z * feasible_scale(problem, z, upto=1.0) * (1.0 - 1e-9)
    return z


def screened_starts(problem: DesignProblem, crit, rng, start_scale, screen: int, eps: float, stride: int,
                    keep: int):
    """The ``keep`` best of ``screen`` random feasible points by ``objective + 0.1 * sum(constraint violations)``.

    Screening costs one W evaluation per candidate on the search grid and lifts
    the median optimum a lot on multi-modal problems (cond-type criteria).
    """
    if screen <= 1:
        return [random_start(problem, rng, start_scale)]
    grid = grid_view(problem, stride)
    form = formulation(crit, grid)
    scored = []
    for k in range(int(screen)):
        z = random_start(problem, rng, start_scale)
        W = grid.observation_matrix(z, sign_eps=eps)
        aux = np.asarray(form.initial_aux(W), dtype=float)
        merit = form.objective(W, aux)
        c = np.asarray(form.constraints(W, aux), dtype=float)
        merit += SCREEN_PENALTY * float(np.sum(np.maximum(0.0, -c)))
        if math.isfinite(merit):
            scored.append((merit, k, z))
    scored.sort(key=lambda m: (m[0], m[1]))
    return [z for _, _, z in scored[:max(1, int(keep))]] or [random_start(problem, rng, start_scale)]
