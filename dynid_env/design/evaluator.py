"""Objective and criterion constraints of a design problem as SLSQP sees them, with gradients.

The criterion's formulation works on ``W``; this class evaluates it at ``v = [z, aux]`` and chains
its gradient through ``dW/dz`` (:meth:`~dynid_env.design.problem.DesignProblem.linearize` and
``pullback``), caching ``W`` and the state derivatives per iterate.
"""

from __future__ import annotations

import math

import numpy as np

from dynid_env.design.problem import DesignProblem

__all__ = ["Evaluator"]


class Evaluator:
    """Caches W(z) and its state derivatives for the current iterate (on ``problem``, possibly a grid view)."""

    def __init__(self, problem: DesignProblem, form, n_aux: int, *, needs_D: bool = True):
        self.problem, self.form, self.n_aux = problem, form, n_aux
        self.eps = None
        self._key = None
        self.n_eval = 0
        self._needs_D = bool(needs_D)
        #: factor on the objective SLSQP sees (1; values reported are unscaled)
        self.scale = 1.0
        #: the first NaN the criterion returned (value, gradient or constraint), as a sentence;
        #: a start with one is a failed start, whatever SLSQP says
        self.nonfinite: str | None = None

    def _flag(self, what: str) -> None:
        if self.nonfinite is None:
            self.nonfinite = f"the criterion returned NaN in its {what} (evaluation {self.n_eval})"

    def set_grid(self, problem: DesignProblem, form, eps: float) -> None:
        self.problem, self.form, self.eps, self._key = problem, form, eps, None

    @property
    def form_needs_D(self) -> bool:
        """Whether the formulation has W-dependent constraints (their Jacobian uses D)."""
        return self._needs_D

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
        if f != f:
            self._flag("value")
        # rank-deficient W (+inf): a large finite value keeps SLSQP's line search working
        return float(f) * self.scale if math.isfinite(f) else 1e20

    def objective_grad(self, v) -> np.ndarray:
        # the state derivatives D only if the constraints need them anyway (or are already there)
        W = self._at(v, derivatives=self.form_needs_D)
        aux = v[self.problem.n_z:]
        if not math.isfinite(self.form.objective(W, aux)):
            return np.zeros_like(v)
        gw = self.form.objective_gradient(W, aux)
        if gw is None:
            return self.scale * self._fd_gradient(v, lambda u: self.form.objective(self._at(u), u[self.problem.n_z:]))
        gW, ga = gw
        if np.isnan(np.asarray(gW, dtype=float)).any() or np.isnan(np.asarray(ga, dtype=float)).any():
            self._flag("gradient")
            return np.zeros_like(v)
        if not np.any(gW):
            gz = np.zeros(self.problem.n_z)  # epigraph objectives depend on aux only
        elif self.D is not None:
            gz = self.problem.pullback(gW, self.D)
        else:
            gz = self.problem.gradient(gW, v[:self.problem.n_z], sign_eps=self.eps)
        return np.concatenate([gz, np.asarray(ga, dtype=float)]) * self.scale

    def constraints(self, v):
        W = self._at(v)
        c = np.asarray(self.form.constraints(W, v[self.problem.n_z:]), dtype=float)
        if np.isnan(c).any():
            self._flag("constraints")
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
