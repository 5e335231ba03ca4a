r"""From env transitions to identification rows: online identification and adaptive control.

One env step taken from observation ``obs`` (the state at the step's start) to ``next_obs`` is
one sample of the inverse dynamic model, exactly as identification pairs them (the backend's
timing contract, ``docs/environment.md``):

.. math::

    \tau_k = Y(q_k, \bar q_k, \ddot q_k)\,\beta + \varepsilon_k, \qquad
    \bar q_k = (\dot q_k + \dot q_{k+1}) / 2, \qquad
    \ddot q_k = (\dot q_{k+1} - \dot q_k) / \Delta t,

with :math:`q_k, \dot q_k` from ``obs``, :math:`\dot q_{k+1}` and the torque reading
:math:`\tau_k` (measured while the action was held) from ``next_obs``.  The velocity is the step's
mean, the motion's velocity at :math:`t_k` to second order and the one the PyBullet backend's torque
sensor reads at (``docs/environment.md``: the state velocity trails the motion by half a step);
``velocity="start"`` takes :math:`\dot q_k` instead, the relation of the ``"fake"`` backend, which
integrates the model itself.  :class:`TransitionRows`
turns such a transition into an :class:`~dynid_env.plugins.estimator.IdentificationData` of one
sample (``n_dof`` rows) that ``RecursiveLeastSquares.partial_fit`` (``"rls"``) takes as it is::

    rows = TransitionRows(env, sigma2=SIGMA2)          # base parameters of the env's robot
    rls = RecursiveLeastSquares(theta0=rows.nominal_params())
    obs, _ = env.reset(seed=0)
    while ...:
        next_obs, *_ = env.step(policy(obs))
        rls.partial_fit(rows(obs, next_obs))
        obs = next_obs

``docs/examples/adaptive_control.py`` runs an adaptive computed-torque controller this way.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError, ShapeError
from dynid_env.plugins.estimator import IdentificationData

__all__ = ["TransitionRows"]


class TransitionRows:
    """Turns ``(obs, next_obs)`` of a :class:`~dynid_env.envs.torque_arm.TorqueArmEnv` into one
    identification sample.

    Parameters
    ----------
    env : TorqueArmEnv or a wrapper of one
        With ``action_repeat=1`` (a longer step holds the torque over several backend steps,
        and one reading no longer pairs with one mean acceleration).
    model : linear model, optional
        Whose regressor gives the rows (``regressor(q, dq, ddq)`` and ``param_names``); default:
        the env's information model or else the numerical base parameters of its robot.
    sigma2 : array (n_dof,), optional
        Torque-noise variances (N²m²) put in ``Sigma`` (``None``: unknown).
    velocity : {"mean", "start"}
        The velocity of a row: the step's mean ``(dq_k + dq_{k+1}) / 2`` (default, the PyBullet
        sensor's) or its start ``dq_k`` (the fake backend's).
    """

    def __init__(self, env, *, model=None, sigma2=None, velocity="mean") -> None:
        if velocity not in ("mean", "start"):
            raise InputError(f"velocity must be 'mean' or 'start', got {velocity!r}")
        self.velocity = velocity
        env = getattr(env, "unwrapped", env)
        if getattr(env, "action_repeat", 1) != 1:
            raise InputError(f"TransitionRows needs action_repeat=1, got action_repeat={env.action_repeat}: "
                             "with a longer step one torque reading no longer pairs with one acceleration")
        self.env = env
        self.n_dof = n = env.n_dof
        self.dt = float(env.dt)
        if model is None:
            model = getattr(env, "information_model", None)
        if model is None:
            robot = getattr(env, "nominal_model", None) or getattr(env, "model", None)
            if robot is None:
                raise InputError("TransitionRows needs model= for an env whose backend has no robot model")
            from dynid_env.model.base_parameters import compute_base_parameters

            model = compute_base_parameters(robot, seed=0)
        if getattr(model, "n_dof", n) != n:
            raise InputError(f"model has {model.n_dof} joints, the env {n}")
        self.model = model
        self.param_names = tuple(getattr(model, "param_names", ()))
        if sigma2 is None:
            self.Sigma = None
        else:
            s = np.asarray(sigma2, float) * np.ones(n)
            if s.shape != (n,) or np.any(~np.isfinite(s)) or np.any(s <= 0):
                raise InputError(f"sigma2 must hold {n} positive variances, got {sigma2!r}")
            self.Sigma = s

    def states(self, obs, next_obs):
        """``(q, dq, ddq, tau)`` of the transition, arrays of shape (n_dof,) (``dq`` as ``velocity`` says)."""
        n = self.n_dof
        obs, next_obs = np.asarray(obs, float), np.asarray(next_obs, float)
        if obs.ndim != 1 or obs.shape != next_obs.shape or obs.shape[0] < 3 * n:
            raise ShapeError(f"expected two observations of the same shape (>= {3 * n},), got "
                             f"{obs.shape} and {next_obs.shape}")
        q, dq, dq_next = obs[:n], obs[n:2 * n], next_obs[n:2 * n]
        ddq = (dq_next - dq) / self.dt
        if self.velocity == "mean":
            dq = 0.5 * (dq + dq_next)
        return q, dq, ddq, next_obs[2 * n:3 * n]

    def __call__(self, obs, next_obs) -> IdentificationData:
        """One sample: ``W`` (n_dof, N), ``tau`` (n_dof,), ``Sigma`` (n_dof,) or None."""
        q, dq, ddq, tau = self.states(obs, next_obs)
        W = self.model.regressor(q[None], dq[None], ddq[None])[0]
        return IdentificationData(W=W, tau=tau, Sigma=self.Sigma, param_names=self.param_names, n_dof=self.n_dof)

    def nominal_params(self) -> np.ndarray:
        """The model's parameters for the env's nominal robot (base parameters: ``beta``)."""
        return self._params(getattr(self.env, "nominal_model", None))

    def true_params(self) -> np.ndarray:
        """The parameters of the arm simulated in this episode (``env.episode_theta`` mapped)."""
        return self._params(getattr(self.env, "nominal_model", None), getattr(self.env, "episode_theta", None))

    def _params(self, robot, theta=None) -> np.ndarray:
        if hasattr(self.model, "from_standard"):
            return self.model.from_standard(robot.theta if theta is None else theta)
        if theta is not None and len(theta) == len(self.param_names):
            return np.asarray(theta, float)
        true = getattr(self.model, "true_params", None)
        if true is None:
            raise InputError(f"{type(self.model).__name__} cannot map the robot's parameters")
        return np.asarray(true() if callable(true) else true, float)
