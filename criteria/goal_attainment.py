"""F3: goal attainment between cond(W) and D-optimality (Miguel et al.; MATLAB fgoalattain)."""

from __future__ import annotations

import math

import numpy as np

from dynid_env.plugins.criterion import Criterion, Formulation, check_option

from dynid_env.plugins.criterion import RankOneRows

from dynid_env.criteria._linalg import as_w, cond_and_grad, neg_logdet_and_grad
from dynid_env.criteria.condition import CondEpigraph

__all__ = ["GoalAttainment"]


class GoalAttainment(Criterion):
    r"""Goal attainment on ``F1 = cond(W)`` and ``F2 = -log det(W^T Sigma^-1 W)`` (Table 1 row 7).

    .. math::

        \min_{x,\gamma} \gamma \quad\text{s.t.}\quad
        F_1(W) - w_1\gamma \le F_1^*,\;\; F_2(W) - w_2\gamma \le F_2^*

    so the value of a trajectory is the attainment factor

    .. math:: \gamma(W) = \max\big((F_1 - F_1^*)/w_1,\; (F_2 - F_2^*)/w_2\big)

    (lower is better; ``gamma <= 0`` means both goals are met).  Hyperparameters:
    the goals ``goal_cond`` (default 8) and ``goal_dopt`` (default -75) -- the
    paper's "omega1, omega2" of Tables 2-3 are these goals -- and the weights
    ``weight_cond``, ``weight_dopt`` (default ``None`` = ``|goal|``, the usual
    relative attainment of ``fgoalattain``), which must be > 0.
    :meth:`formulation` adds gamma as an auxiliary variable and the two goal
    constraints; the cond goal is posed smoothly through the eigenvalue
    epigraph of :class:`~dynid_env.criteria.condition.CondEpigraph`:
    ``beta <= log lambda_i(W^T W) <= alpha`` and
    ``2 log(F1* + w1 gamma) >= alpha - beta`` (so ``cond <= F1* + w1 gamma``).
    """

    name = "goal_attainment"
    aliases = ("F3", "goal")
    defaults = {"goal_cond": 8.0, "goal_dopt": -75.0, "weight_cond": None, "weight_dopt": None}
    needs_sigma = True
    summary = "min gamma s.t. F1 - w1 gamma <= F1*, F2 - w2 gamma <= F2* (F3, goal attainment)"

    def _validate(self) -> None:
        check_option(isinstance(self.options["goal_cond"], (int, float)) and self.options["goal_cond"] >= 1,
                     f"expected goal_cond >= 1 (cond(W) >= 1 always), got {self.options['goal_cond']!r}")
        for key in ("goal_cond", "goal_dopt"):
            v = self.options[key]
            check_option(isinstance(v, (int, float)) and math.isfinite(v),
                         f"expected a finite number for {key} of criterion {self.name!r}, got {v!r}")
        w = []
        for key, goal in (("weight_cond", "goal_cond"), ("weight_dopt", "goal_dopt")):
            v = self.options[key]
            if v is None:
                v = abs(self.options[goal]) or 1.0
            check_option(isinstance(v, (int, float)) and math.isfinite(v) and v > 0,
                         f"expected {key} > 0 (or None for |goal|), got {v!r}")
            w.append(float(v))
        self.weights = np.array(w)
        self.goals = np.array([self.goal_cond, self.goal_dopt], dtype=float)

    def _values(self, W, Sigma, want_grad):
        c, gc = cond_and_grad(W, want_grad)
        d, gd = neg_logdet_and_grad(W, Sigma, want_grad)
        return np.array([c, d]), gc, gd

    def evaluate(self, W, *, Sigma=None) -> float:
        f, _, _ = self._values(as_w(W), Sigma, False)
        return float(np.max((f - self.goals) / self.weights))

    def gradient(self, W, *, Sigma=None):
        f, gc, gd = self._values(as_w(W), Sigma, True)
        k = int(np.argmax((f - self.goals) / self.weights))
        return (gc if k == 0 else gd) / self.weights[k]

    def formulation(self, *, Sigma=None) -> Formulation:
        return _GoalFormulation(self, Sigma=Sigma)


class _GoalFormulation(CondEpigraph):
    """aux = (alpha, beta, gamma); rows: 2 N_b eigenvalue bounds, the cond goal, the F2 goal."""

    n_aux = 3
    aux_names = ("alpha", "beta", "gamma")

    def initial_aux(self, W):
        a, b = super().initial_aux(W)
        cr = self.criterion
        f, _, _ = cr._values(W, self.Sigma, False)
        gamma = float(np.max((f - cr.goals) / cr.weights)) + 1e-9
        return np.array([a, b, gamma])

    def aux_bounds(self):
        cr = self.criterion
        # keep F1* + w1 gamma > 0 so that its log exists
        return [(None, None), (None, None), (-cr.goals[0] / cr.weights[0] * (1 - 1e-9), None)]

    def objective(self, W, aux) -> float:
        return float(aux[2])

    def objective_gradient(self, W, aux):
        return np.zeros_like(W), np.array([0.0, 0.0, 1.0])

    def constraints(self, W, aux):
        cr = self.criterion
        target = cr.goals[0] + cr.weights[0] * aux[2]
        cond_goal = 2.0 * np.log(target) - (aux[0] - aux[1]) if target > 0 else -1e20
        f2 = neg_logdet_and_grad(W, self.Sigma, False)[0]
        return np.concatenate([super().constraints(W, aux), [cond_goal, cr.goals[1] + cr.weights[1] * aux[2] - f2]])

    def constraints_jacobian(self, W, aux):
        cr = self.criterion
        rank1, Ja = super().constraints_jacobian(W, aux)
        target = cr.goals[0] + cr.weights[0] * aux[2]
        g = neg_logdet_and_grad(W, self.Sigma, True)[1]
        zero = RankOneRows(np.zeros((1, W.shape[0])), np.zeros((1, W.shape[1])))
        extra = np.array([[-1.0, 1.0, 2.0 * cr.weights[0] / target], [0.0, 0.0, cr.weights[1]]])
        return [rank1, zero, -g[None]], np.vstack([Ja, extra])

    def report(self, W, aux) -> dict:
        # goal attainment has no hard constraint: gamma absorbs any miss (its value is the criterion)
        return {}
