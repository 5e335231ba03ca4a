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

The log-det gains come from the Cholesky factor of :math:`F` updated by Givens rotations, in
compiled code when the regressor kernel is built (:mod:`dynid_env.envs.information`): each step's
gain equals the exact log det to 1e-9 and the episode's return telescopes.
"""

from __future__ import annotations

import math

import numpy as np

from dynid_env.envs.information import InformationTask
from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["TASKS", "make_task", "TrackingTask", "ReachingTask", "InformationTask"]

TASKS = ("none", "tracking", "information", "reaching")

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
    needs_rows = False  # information: the env calls add_state() for every control step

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
