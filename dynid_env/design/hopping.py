"""Basin hopping inside a start: perturb the end point, re-polish, keep it if it is better (opt-in).

From a start's certified end point ``z`` each hop draws a perturbation of the free Fourier
coefficients and scales it back into the limits the way starts are made feasible
(:func:`~dynid_env.design.starts.feasible_scale`):

* ``kind="noise"``: Gaussian noise with a standard deviation of ``scale`` times each coefficient's
  magnitude plus ``scale`` times the joint's RMS coefficient (so that zero coefficients move too);
* ``kind="shift"``: each joint's trajectory shifted in time by ``scale * period * N(0, 1)`` (every
  harmonic's phase rotated, amplitudes kept), projected back onto the boundary conditions.

The perturbed point is polished for at most ``iterations`` SLSQP steps per stage, with the whole
continuation schedule (``schedule="full"``: the search grid, then the full grid) or with the last
stage only (``"last"``).  The stage's own repair certifies it; it replaces the incumbent only when
it meets the criterion's constraints, the torque and workspace bounds (certified) and its exact
criterion value (eps = 0) is lower, so a hop never makes a start worse.  A fixed number of hops,
not a clock: a seed's result is reproducible.  Hops draw from their own generator
(``default_rng([seed, start, 1])``), so the screening of a start is the same with and without.

Measured on kuka_iiwa before the ridge relaxation (docs/design.md, "Reliability"): one hop of scale
0.25 lifted the median of 8 starts from -532.8 to -534.7 for about 1.2 s more CPU per start; it did
not bring the median to the best (-538.8), so the default is no hops.  The relaxation did
(``relax="auto"``, median -539.1).
"""

from __future__ import annotations

import math

import numpy as np

from dynid_env.design.starts import feasible_scale, torque_ok
from dynid_env.errors import InputError

__all__ = ["hop", "exact_merit", "resolve_hops", "HOP_DEFAULTS"]

#: the settings of ``design_trajectory(hops=n)``; ``hops={...}`` overrides some of them
HOP_DEFAULTS = {"hops": 0, "scale": 0.25, "iterations": 60, "schedule": "full", "kind": "noise"}


def resolve_hops(hops) -> dict:
    """``hops`` (an int, or a dict of some of :data:`HOP_DEFAULTS`'s keys) as a complete settings dict."""
    spec = dict(HOP_DEFAULTS)
    if isinstance(hops, dict):
        unknown = set(hops) - set(spec)
        if unknown:
            raise InputError(f"unknown hop settings {sorted(unknown)}; expected some of {sorted(spec)}")
        spec.update(hops)
    else:
        spec["hops"] = hops
    n = spec["hops"]
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise InputError(f"expected hops to be a non-negative integer, got {n!r}")
    if not (float(spec["scale"]) > 0 and int(spec["iterations"]) >= 1):
        raise InputError(f"expected a hop scale > 0 and iterations >= 1, got {spec['scale']!r}, {spec['iterations']!r}")
    if spec["schedule"] not in ("full", "last") or spec["kind"] not in ("noise", "shift"):
        raise InputError(f"expected a hop schedule 'full' or 'last' and kind 'noise' or 'shift', got "
                         f"{spec['schedule']!r}, {spec['kind']!r}")
    spec["hops"] = int(n)
    return spec


def exact_merit(problem, crit, form, v) -> float:
    """The exact criterion value (full grid, eps = 0) at ``v`` = (z, aux), or inf when the point breaks
    a criterion constraint, a kinematic, torque or workspace bound (certified) or is not finite."""
    z, aux = v[:problem.n_z], v[problem.n_z:]
    W = problem.observation_matrix(z, sign_eps=0.0)
    value = float(crit.evaluate(W, Sigma=problem.Sigma if crit.needs_sigma else None))
    if not math.isfinite(value):
        return math.inf
    tol = float(getattr(crit, "tol", 1e-6))
    if any(c < -tol for c in form.report(W, aux).values()):
        return math.inf
    if problem.certified_scale(z) < 1.0 - 1e-9 or not torque_ok(problem, z, certified=True):
        return math.inf
    return value


def perturb(problem, z, rng, *, scale: float, kind: str = "noise") -> np.ndarray:
    """A perturbation of ``z`` (see the module docstring), not yet scaled into the limits."""
    zj = z.reshape(problem.n_dof, problem.nz_joint)
    if kind == "shift":
        return _shifted(problem, z, scale * problem.period * rng.standard_normal(problem.n_dof))
    rms = np.sqrt(np.mean(zj ** 2, axis=1, keepdims=True))
    return (zj + scale * (np.abs(zj) + rms) * rng.standard_normal(zj.shape)).reshape(-1)


def hop(problem, crit, run, rng, optimize, *, hops: int, scale: float, iterations: int, schedule: str = "full",
        kind: str = "noise", sign_eps, ftol: float, tick=None, search_stride: int = 4, **kwargs):
    """``hops`` perturb-and-repolish steps from ``run`` (a dict of ``optimize``, i.e.
    :func:`~dynid_env.design.optimizer._optimize`); returns the best run (``run`` itself when no hop
    improved it) with ``nit``/``nfev`` counting every hop and ``hops_accepted``."""
    form = crit.formulation(Sigma=problem.Sigma if crit.needs_sigma else None)
    best, best_value = run, exact_merit(problem, crit, form, run["v"])
    nit, nfev, accepted = run["nit"], run["nfev"], 0
    eps = tuple(sign_eps) if schedule == "full" else tuple(sign_eps)[-1:]
    for h in range(int(hops)):
        zp = perturb(problem, best["v"][:problem.n_z], rng, scale=scale, kind=kind)
        s = feasible_scale(problem, zp, upto=1.0)
        if not (math.isfinite(s) and s > 0):
            continue
        hop_tick = None
        if tick is not None:
            def hop_tick(stage, e, iteration, value_fn, h=h):
                tick(stage, e, iteration, value_fn, phase=f"hop {h + 1}/{hops}")
        r = optimize(problem, crit, zp * s * (1.0 - 1e-9), sign_eps=eps, maxiter=int(iterations), ftol=ftol,
                     tick=hop_tick, nit0=nit, search_stride=search_stride, **kwargs)
        nit += r["nit"]
        nfev += r["nfev"]
        value = exact_merit(problem, crit, form, r["v"])
        if value < best_value and r.get("nonfinite") is None:
            best, best_value, accepted = r, value, accepted + 1
    out = dict(best)
    out.update(nit=nit, nfev=nfev, hops_accepted=accepted)
    return out


def _shifted(problem, z, tau):
    """``z`` with joint j's trajectory shifted in time by ``tau[j]`` (each harmonic's (a_k, b_k) rotated by
    k w tau_j), projected back onto the boundary conditions (q = q_home, dq = ddq = 0 at t0)."""
    n = problem.n_harmonics
    c = (problem.coefficients(z) - problem.x_home).reshape(problem.n_dof, 2 * n + 1).copy()
    ang = 2.0 * np.pi / problem.period * np.outer(tau, np.arange(1, n + 1))
    a, b = c[:, :n].copy(), c[:, n:2 * n].copy()
    c[:, :n] = a * np.cos(ang) - b * np.sin(ang)
    c[:, n:2 * n] = a * np.sin(ang) + b * np.cos(ang)
    return np.concatenate([np.linalg.lstsq(problem.Z[j], c[j], rcond=None)[0] for j in range(problem.n_dof)])
