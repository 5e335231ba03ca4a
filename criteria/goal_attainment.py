"""F3: goal attainment between cond(W) and D-optimality (Miguel et al.; MATLAB fgoalattain)."""

from __future__ import annotations

import math

import numpy as np

from plugins.criterion import Criterion, Formulation, check_option

from ._linalg import as_w, cond_and_grad, neg_logdet_and_grad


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
    constraints, exactly as written above.
    """

    name = "goal_attainment"
    aliases = ("F3", "goal")
    defaults = {"goal_cond": 8.0, "goal_dopt": -75.0, "weight_cond": None, "weight_dopt": None}
    needs_sigma = True
    summary = "min gamma s.t. F1 - w1 gamma <= F1*, F2 - w2 gamma <= F2* (F3, goal attainment)"

    def _validate(self) -> None:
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


class _GoalFormulation(Formulation):
    n_aux = 1
    aux_names = ("gamma",)
    constraint_names = ("F1 - w1 gamma <= F1*", "F2 - w2 gamma <= F2*")

    def initial_aux(self, W):
        return np.array([self.criterion.evaluate(W, Sigma=self.Sigma)])

    def objective(self, W, aux) -> float:
        return float(aux[0])

    def objective_gradient(self, W, aux):
        return np.zeros_like(W), np.ones(1)

    def constraints(self, W, aux):
        cr = self.criterion
        f, _, _ = cr._values(W, self.Sigma, False)
        return cr.goals + cr.weights * aux[0] - f

    def constraints_jacobian(self, W, aux):
        cr = self.criterion
        _, gc, gd = cr._values(W, self.Sigma, True)
        return -np.stack([gc, gd]), cr.weights[:, None].copy()
