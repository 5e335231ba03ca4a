r"""The tasks of :class:`~dynid_env.envs.torque_arm.TorqueArmEnv`: their rewards and what pays.

Every task reports its terms in ``info["reward_terms"]`` (they sum to the reward).  Options go in
``TorqueArmEnv(reward_options={...})``; ``K`` below is the number of env steps of an episode
(``max_episode_seconds / control_period``).

``"tracking"`` (needs ``reference``)
    .. math:: r_k = b + w\,\exp(-\lVert q_k - q_{ref,k}\rVert^2 / s^2) \quad(- P \text{ on the terminating step})

    ``alive_bonus`` :math:`b` = 1, ``tracking_weight`` :math:`w` = 1, ``tracking_scale``
    :math:`s` = 0.1 rad, ``termination_penalty`` :math:`P` = ``"auto"`` = :math:`w K`.
    *Why surviving beats crashing*: every surviving step earns at least :math:`b > 0`, so a
    policy that survives the whole episode earns at least :math:`bK`; one that terminates at
    step :math:`k < K`, however well it tracked, earns at most :math:`k(b + w) - P \le (K-1)(b+w)
    - wK < bK`.  (The former reward :math:`-\lVert e\rVert^2` was never positive: ending the
    episode at once was its best policy, and PPO learnt that.)  *Optimal policy*: stay alive and
    keep :math:`q` on the reference -- computed-torque control with a good model earns about
    :math:`b + w` per step.

``"reaching"``
    The same form with a goal posture :math:`q_g` instead of the reference:
    :math:`r_k = b + w \exp(-\lVert q_k - q_g\rVert^2/s^2)` (``reach_scale`` :math:`s` = 0.2 rad),
    :math:`-P` on termination.  The goal is ``reward_options["goal"]`` or, by default, drawn per
    episode uniformly within the joint limits shrunk by 0.1 rad (observed as ``q_goal``).  The
    same arithmetic makes surviving beat crashing.  *Optimal policy*: move to the goal as fast
    as the torque limits allow without leaving the limits, and hold it there.

``"information"``
    .. math::

        r_k = \frac{1}{N_b}\Big[\log\det F_k - \log\det F_{k-1}
              - (\log\det F^{0}_k - \log\det F^{0}_{k-1})\Big]
              - c \sum_j \Big[\big(\tfrac{d^q_j}{0.5}\big)^2 + \big(\tfrac{d^{\dot q}_j}{\dot q_{max,j}}\big)^2\Big]
              \quad(- P \text{ on the terminating step})

    with :math:`F_k = \delta I + \sum_{i \le k} Y_i^T \Sigma^{-1} Y_i` over the base-parameter
    regressor rows of every control step (state at its start, acceleration measured over it),
    and :math:`F^0_k` the same for an arm *held still at the episode's start posture* (rows
    :math:`Y(q_0, 0, 0)`, computed in closed form from the eigenvalues of one row).  The sum
    telescopes: an episode earns :math:`[\log\det F_K - \log\det F^0_K] / N_b` (nats per base
    parameter gained over holding still) minus its penalties, so **holding still earns exactly
    nothing** (the former reward paid about 75 per episode for it).  :math:`d^q_j`,
    :math:`d^{\dot q}_j` are how far :math:`q_j` is beyond its joint limits and :math:`|\dot q_j|`
    beyond its velocity limit (0 inside); the episode terminates 0.5 rad / one velocity limit
    further.  The rows' Coulomb column is :math:`\tanh(\dot q / \epsilon)` with ``sign_eps``
    :math:`\epsilon` = 1e-3 rad/s (0: the identification model's exact sign), so that the
    rounding-level velocities (1e-15 rad/s) of an arm held still do not count as friction
    information.  Options: ``limit_penalty`` :math:`c` = 1, ``termination_penalty`` :math:`P` = 1,
    ``baseline`` = ``"hold"`` (or ``None``: no :math:`F^0` term), ``normalize`` = True (divide by
    :math:`N_b`); ``sigma2``, ``information_prior`` (:math:`\delta`, 1e-6) and
    ``information_model`` are env options.  *Optimal policy*: a D-optimal excitation within the
    limits -- the motion whose regressor rows spread information over every base parameter.

The log-det gains use the matrix determinant lemma with :math:`F^{-1}` kept by Woodbury updates
(re-synchronised with an exact ``slogdet`` every :data:`RESYNC_STEPS` rows, so the episode's
return telescopes exactly at those points and within ~1e-9 between them).
"""

from __future__ import annotations

import math

import numpy as np

from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["TASKS", "RESYNC_STEPS", "make_task", "TrackingTask", "ReachingTask", "InformationTask"]

TASKS = ("none", "tracking", "information", "reaching")
#: Woodbury updates of F^-1 between two exact re-computations
RESYNC_STEPS = 64

_EXP = math.exp


def _auto_penalty(value, weight: float, steps_per_episode):
    if value == "auto":
        return weight * (steps_per_episode if steps_per_episode else 1000)
    value = float(value)
    if not (value >= 0 and math.isfinite(value)):
        raise InputError(f"reward_options['termination_penalty'] must be 'auto' or a number >= 0, got {value!r}")
    return value


def _positive(options, key, default):
    v = float(options.get(key, default))
    if not (v > 0 and math.isfinite(v)):
        raise InputError(f"reward_options[{key!r}] must be > 0, got {options.get(key)!r}")
    return v


def _nonnegative(options, key, default):
    v = float(options.get(key, default))
    if not (v >= 0 and math.isfinite(v)):
        raise InputError(f"reward_options[{key!r}] must be >= 0, got {options.get(key)!r}")
    return v


class _Task:
    kind = "none"
    needs_rows = False  # information: the env calls add_row() for every control step

    def reset(self, env, q0) -> None:  # pragma: no cover - trivial
        pass


class TrackingTask(_Task):
    """``reward="tracking"`` (see the module docstring)."""

    kind = "tracking"
    OPTIONS = ("alive_bonus", "tracking_weight", "tracking_scale", "termination_penalty")

    def __init__(self, options: dict, steps_per_episode) -> None:
        reject_unknown(options, f"reward_options for reward={self.kind!r}", self.OPTIONS)
        self.alive = _nonnegative(options, "alive_bonus", 1.0)
        self.weight = _nonnegative(options, "tracking_weight", 1.0)
        scale = _positive(options, "tracking_scale", 0.1)
        self._inv_s2 = 1.0 / (scale * scale)
        self.termination_penalty = _auto_penalty(options.get("termination_penalty", "auto"), self.weight,
                                                 steps_per_episode)

    def reward(self, q, target, terminated: bool):
        """``q``, ``target``: lists of floats.  Returns ``(reward, terms)``."""
        e2 = sum((a - b) * (a - b) for a, b in zip(q, target))
        track = self.weight * _EXP(-e2 * self._inv_s2)
        terms = {"alive": self.alive, self.kind: track, "squared_error": e2}
        r = self.alive + track
        if terminated:
            terms["termination"] = -self.termination_penalty
            r -= self.termination_penalty
        return r, terms


class ReachingTask(TrackingTask):
    """``reward="reaching"``: tracking a goal posture drawn per episode."""

    kind = "reaching"
    OPTIONS = ("alive_bonus", "reach_weight", "reach_scale", "termination_penalty", "goal")

    def __init__(self, options: dict, steps_per_episode, n_dof: int) -> None:
        reject_unknown(options, "reward_options for reward='reaching'", self.OPTIONS)
        self.alive = _nonnegative(options, "alive_bonus", 1.0)
        self.weight = _nonnegative(options, "reach_weight", 1.0)
        scale = _positive(options, "reach_scale", 0.2)
        self._inv_s2 = 1.0 / (scale * scale)
        self.termination_penalty = _auto_penalty(options.get("termination_penalty", "auto"), self.weight,
                                                 steps_per_episode)
        goal = options.get("goal")
        self.fixed_goal = None if goal is None else np.asarray(goal, float)
        if self.fixed_goal is not None and self.fixed_goal.shape != (n_dof,):
            raise InputError(f"reward_options['goal'] must have shape ({n_dof},), got {self.fixed_goal.shape}")
        self.goal = None

    def reset(self, env, q0) -> None:
        if self.fixed_goal is not None:
            self.goal = self.fixed_goal.copy()
            return
        lower, upper = env.joint_lower, env.joint_upper
        lo = np.where(np.isfinite(lower), lower + 0.1, -np.pi)
        hi = np.where(np.isfinite(upper), upper - 0.1, np.pi)
        self.goal = env.np_random.uniform(lo, hi)


class InformationTask(_Task):
    """``reward="information"`` (see the module docstring)."""

    kind = "information"
    needs_rows = True
    OPTIONS = ("limit_penalty", "termination_penalty", "baseline", "normalize", "sign_eps")

    def __init__(self, options: dict, *, model, n_dof: int, sigma2, prior: float, lower, upper, velocity) -> None:
        reject_unknown(options, "reward_options for reward='information'", self.OPTIONS)
        if not prior > 0:
            raise InputError(f"information_prior must be > 0, got {prior}")
        if getattr(model, "n_dof", None) != n_dof or not callable(getattr(model, "regressor", None)):
            raise InputError(f"information_model must be a linear model of the arm's {n_dof} joints "
                             f"(with regressor() and n_params), got {model!r}")
        self.model = model
        sigma2 = np.ones(n_dof) if sigma2 is None else np.asarray(sigma2, dtype=float) * np.ones(n_dof)
        if np.any(~np.isfinite(sigma2)) or np.any(sigma2 <= 0):
            raise InputError(f"sigma2 must hold positive variances, got {sigma2.tolist()}")
        self._inv_sigma2 = 1.0 / sigma2
        self._sqrt_w = np.sqrt(self._inv_sigma2)[:, None]
        self.prior = prior
        self.n_dof = n = n_dof
        self.n_b = nb = model.n_params
        self.limit_penalty = _nonnegative(options, "limit_penalty", 1.0)
        self.termination_penalty = _nonnegative(options, "termination_penalty", 1.0)
        baseline = options.get("baseline", "hold")
        if baseline not in ("hold", None):
            raise InputError(f"reward_options['baseline'] must be 'hold' or None, got {baseline!r}")
        self.baseline = baseline
        self.scale = 1.0 / nb if options.get("normalize", True) else 1.0
        self._lower_l, self._upper_l = list(map(float, lower)), list(map(float, upper))
        self._vel_l = [float(v) for v in velocity]
        self._inv_margin = 1.0 / 0.5
        self.sign_eps = _nonnegative(options, "sign_eps", 1e-3)
        self._rows = _row_function(model, n, self.sign_eps)
        self._eye_n = np.eye(n)
        self._inv_sigma2_l = self._inv_sigma2.tolist()
        self._s01 = math.sqrt(self._inv_sigma2_l[0] * self._inv_sigma2_l[-1])
        self._w_block = np.tile(self._inv_sigma2, RESYNC_STEPS)[:, None]  # row weights of a block

    # -- per episode ----------------------------------------------------------------------------
    def reset(self, env, q0) -> None:
        nb = self.n_b
        self.F = self.prior * np.eye(nb)
        self.Finv = np.eye(nb) / self.prior
        self.logdet = nb * math.log(self.prior)      # exact at the last resync, plus lemma gains
        self._block = []  # rows since the last exact re-computation (added to F there)
        self._count = 0
        self._mu = []
        if self.baseline == "hold":
            A0 = self._sqrt_w * self._rows(list(q0), [0.0] * self.n_dof, [0.0] * self.n_dof).copy()
            mu = np.linalg.eigvalsh(A0 @ A0.T)  # the nonzero eigenvalues of A0^T A0 (rank <= n)
            self._mu = [float(v) for v in mu if v > 1e-12 * max(1.0, float(mu.max()))]
        self._gain = 0.0  # of the current env step, over its control steps

    def add_row(self, q, dq, ddq) -> None:
        """One control step's regressor row (state at its start, mean acceleration over it)."""
        Y = self._rows(q, dq, ddq)
        self._block.append(Y)
        if len(self._block) >= RESYNC_STEPS:
            W = np.concatenate(self._block)
            self._block = []
            self.F += W.T @ (self._w_block * W)
            logdet = float(np.linalg.slogdet(self.F)[1])
            self.Finv = np.linalg.inv(self.F)
        else:
            # lemma with A = S Y (S = Sigma^-1/2): G = I + S (Y F^-1 Y^T) S, and
            # F^-1 -= (Y F^-1)^T (S G^-1 S) (Y F^-1) -- S applied on floats, not as an array op
            C = Y @ self.Finv
            H = C @ Y.T
            if self.n_dof == 2:  # the 2 x 2 algebra on floats: several numpy calls cheaper
                (h00, h01), (h10, h11) = H.tolist()
                w0, w1 = self._inv_sigma2_l
                s01 = self._s01
                g00, g01, g10, g11 = 1.0 + w0 * h00, s01 * h01, s01 * h10, 1.0 + w1 * h11
                det = g00 * g11 - g01 * g10
                Gi = np.array(((w0 * g11 / det, -s01 * g01 / det), (-s01 * g10 / det, w1 * g00 / det)))
                lemma = math.log(det)
            else:
                S = self._sqrt_w
                G = self._eye_n + S * H * S.T
                Gi = S * np.linalg.inv(G) * S.T
                lemma = float(np.linalg.slogdet(G)[1])
            self.Finv -= C.T @ (Gi @ C)
            logdet = self.logdet + lemma
        gain = logdet - self.logdet
        self.logdet = logdet
        k = self._count = self._count + 1
        if self._mu:
            d, km = self.prior, k - 1
            gain -= sum(math.log((d + k * m) / (d + km * m)) for m in self._mu)
        self._gain += gain

    def reward(self, q, dq, terminated: bool):
        info = self._gain * self.scale
        self._gain = 0.0
        pen = 0.0
        if self.limit_penalty:
            im = self._inv_margin
            for v, w, lo, hi, vm in zip(q, dq, self._lower_l, self._upper_l, self._vel_l):
                if v > hi:
                    pen += ((v - hi) * im) ** 2
                elif v < lo:
                    pen += ((lo - v) * im) ** 2
                a = abs(w)
                if a > vm:
                    pen += ((a - vm) / vm) ** 2
            pen *= self.limit_penalty
        terms = {"information": info, "limits": -pen}
        r = info - pen
        if terminated:
            terms["termination"] = -self.termination_penalty
            r -= self.termination_penalty
        return r, terms


def _row_function(model, n: int, sign_eps: float):
    """``rows(q, dq, ddq) -> (n, N_b)`` for one state given as lists: the compiled regressor
    kernel on a base-parameter model of a robot when it is built, ``model.regressor`` otherwise."""
    from dynid_env.model import compiled_regressor

    robot, index = getattr(model, "model", None), getattr(model, "index", None)
    if (compiled_regressor.enabled() and index is not None and hasattr(robot, "n_per_joint")
            and not getattr(robot, "rotor_inertia", False) and not getattr(robot, "coulomb_offset", False)):
        buf = np.zeros((3, 1, n))
        q_a, dq_a, ddq_a = buf[0], buf[1], buf[2]
        flat = buf.reshape(-1)
        index = np.asarray(index)
        run = compiled_regressor.compiled_regressor

        def rows(q, dq, ddq):
            flat[:] = [*q, *dq, *ddq]
            return run(robot, q_a, dq_a, ddq_a, sign_eps=sign_eps)[0].take(index, axis=1)

        return rows

    def rows(q, dq, ddq):
        return model.regressor(np.array([q], float), np.array([dq], float), np.array([ddq], float),
                               sign_eps=sign_eps)[0]

    return rows


def make_task(kind: str, options: dict | None, *, env, steps_per_episode, information=None):
    """The task object of ``reward=kind``, or ``None`` for ``"none"``."""
    if kind not in TASKS:
        raise InputError(f"reward must be one of {TASKS}, got {kind!r}")
    options = dict(options or {})
    if kind == "none":
        if options:
            raise InputError(f"reward_options apply to a reward, not to reward='none' (got {sorted(options)})")
        return None
    if kind == "tracking":
        return TrackingTask(options, steps_per_episode)
    if kind == "reaching":
        return ReachingTask(options, steps_per_episode, env.n_dof)
    return InformationTask(options, **information)
