r"""``TorqueArmEnv``: a Gymnasium environment over a torque-sensed arm backend.

One ``step(action)`` is one control period of the backend (1 ms by default):
the action is held as joint torques, the backend moves the arm, and the
observation reports what the sensors saw.

Spaces
------
``action``
    Joint torques in N*m, ``Box(-effort, effort)`` from the robot's URDF limits
    (``action_mode="torque"``, default), or the same scaled to ``[-1, 1]``
    (``action_mode="normalized"``, ``tau = action * effort``).  An action
    outside the box is **clipped** to it (``out_of_box="clip"``, default;
    ``info["action_clipped"]`` says so) or **rejected** with
    :class:`~dynid_env.errors.InputError` (``out_of_box="raise"``).  A NaN or
    infinite action always raises :class:`~dynid_env.errors.NonFiniteError`.
``observation``
    A flat float64 vector ``[q (n), dq (n), tau_measured (n)]`` and, when a
    reference is tracked, ``[q_ref (n), dq_ref (n)]`` at the observation's time;
    :attr:`TorqueArmEnv.observation_names` names each entry.  If the backend
    gives no velocity, ``dq`` is the backward difference of ``q``.  The episode
    **terminates** when ``q`` leaves the joint limits widened by 0.5 rad or
    ``dq`` exceeds twice the velocity limits, or the backend reports a fault or
    the end of its data (``info["termination_reason"]``).  The observation
    space is wider by what one step can add (from a bound on the acceleration
    under full torque), so even a terminating step's observation lies in it.

Rewards (``reward=``)
---------------------
``"none"``
    0 (identification experiments: the data matter, not the return).
``"tracking"``
    :math:`-\lVert q - q_{ref}\rVert^2` (rad²) at the new state; needs ``reference``.
``"information"``
    The gain in D-optimality from this step's regressor rows,
    :math:`\log\det F_k - \log\det F_{k-1}` with
    :math:`F_k = \delta I + \sum_{i \le k} Y_i^T \Sigma^{-1} Y_i`, where
    :math:`Y_i` (n_dof x N_b) is the base-parameter regressor at the state the
    step started from with the acceleration measured over it,
    :math:`\Sigma` = ``diag(sigma2)`` (per-joint torque-noise variances,
    default ones) and :math:`\delta` = ``information_prior`` (1e-6).
    The sum telescopes: the return of an episode is
    :math:`\log\det F_K - \log\det(\delta I)`.

``info`` carries ``t``, ``status``, ``tau_commanded`` (after clipping),
``action_clipped`` and, from a simulator, ``truth`` (noise-free ``q``, ``dq``,
``ddq`` over the step, ``tau_joint``, see the backend).

Seeding: ``reset(seed=s)`` seeds :attr:`np_random`, from which each reset
draws the backend's sensor-noise seed, so equal seeds give equal episodes.
"""

from __future__ import annotations

import math
from operator import le as _le
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from dynid_env.plugins.backend import Backend, Status

from dynid_env.errors import InputError, NonFiniteError, SafetyStop, ShapeError
from dynid_env.input_checks import reject_unknown

__all__ = ["TorqueArmEnv"]

REWARDS = ("none", "tracking", "information")
_STOP_FLAGS = int(Status.FAULT | Status.END_OF_DATA | Status.DISABLED)


def _unchecked_step(backend):
    """``backend.step_floats`` (no input checks) where it is safe, else ``backend.step``.

    The env validates actions itself, so a backend's unchecked fast path avoids checking twice.
    It is used only if the class that defines the backend's ``step`` also defines
    ``step_floats``: a subclass or wrapper (a safety supervisor) that overrides ``step`` -- or
    forwards attributes to an inner backend -- is never bypassed.
    """
    for klass in type(backend).__mro__:
        if "step" in vars(klass):
            return backend.step_floats if "step_floats" in vars(klass) else backend.step
    return backend.step


def _load_reference(reference):
    if reference is None or hasattr(reference, "period"):
        return reference
    from dynid_env.trajectory.fourier import FourierTrajectory

    return FourierTrajectory.load_json(reference)


class TorqueArmEnv(gym.Env):
    """A torque-controlled arm with joint torque sensors (see the module docstring).

    Parameters (keyword-only)
    -------------------------
    robot : str
        Built-in robot name or URDF path (default ``"planar2"``); ``urdf=`` is a synonym.
    tip_link : str, optional
        Last link of the chain, for branching URDFs.
    backend : str or Backend
        Backend name looked up through the plugin host (``"pybullet"``,
        ``"fake"``, ``"replay"``, ...) or a ready instance.
    backend_options : dict
        Keyword options for the backend (noise, rates, ``recording=`` ...).
    reward : {"none", "tracking", "information"}
    reference : trajectory or path of a trajectory JSON, optional
        The excitation trajectory to observe (and track, for ``"tracking"``).
    action_mode : {"torque", "normalized"}
    out_of_box : {"clip", "raise"}
    q0 : array (n_dof,), optional
        Start configuration (default: the reference's ``q(0)``, else zeros).
        ``reset(options={"q0": ..., "dq0": ...})`` overrides it per episode.
    sigma2 : array (n_dof,), optional
        Torque-noise variances for the information reward (N²m²).
    information_model : linear model, optional
        Model whose regressor rows feed the information reward (default: the
        robot's numerical base parameters; e.g. ``Planar2PaperModel()`` for the
        paper's 9 parameters, which is also about 10 times faster per step).
    information_prior : float
        :math:`\\delta` of the information reward.
    render_mode : {None, "rgb_array"}
    render_size : (width, height) of rendered frames.
    safety : None, bool or dict
        Put a :class:`~dynid_env.experiment.safety.SafetySupervisor` between the env and
        the backend (a dict gives its options, e.g. ``{"on_stop": "hold"}``).
        Default ``None``: on for nondeterministic (real, network) backends, off
        for simulators.  With a supervisor, a ``reference`` that violates the
        limits is refused when the env is built, and a safety stop ends the
        episode (``terminated=True``, ``info["termination_reason"]``).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    _OPTIONS = ("robot", "urdf", "tip_link", "backend", "backend_options", "reward", "reference",
                "action_mode", "out_of_box", "q0", "sigma2", "information_prior", "information_model",
                "render_mode", "render_size", "safety")

    def __init__(self, **options: Any) -> None:
        reject_unknown(options, "TorqueArmEnv", self._OPTIONS)
        robot = options.get("robot")
        urdf = options.get("urdf")
        if robot is not None and urdf is not None:
            raise InputError("give robot= or urdf=, not both")
        robot = robot or urdf or "planar2"
        self.render_mode = options.get("render_mode")
        if self.render_mode not in (None, *self.metadata["render_modes"]):
            raise InputError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {self.render_mode!r}")
        self.render_size = tuple(int(v) for v in options.get("render_size", (320, 240)))
        self.reward_kind = options.get("reward", "none")
        if self.reward_kind not in REWARDS:
            raise InputError(f"reward must be one of {REWARDS}, got {self.reward_kind!r}")
        self.action_mode = options.get("action_mode", "torque")
        if self.action_mode not in ("torque", "normalized"):
            raise InputError(f"action_mode must be 'torque' or 'normalized', got {self.action_mode!r}")
        self.out_of_box = options.get("out_of_box", "clip")
        if self.out_of_box not in ("clip", "raise"):
            raise InputError(f"out_of_box must be 'clip' or 'raise', got {self.out_of_box!r}")
        self.reference = _load_reference(options.get("reference"))
        if self.reward_kind == "tracking" and self.reference is None:
            raise InputError("reward='tracking' needs reference= (a trajectory or its JSON file)")

        self.backend = self._make_backend(options.get("backend", "pybullet"), robot, options.get("tip_link"),
                                          dict(options.get("backend_options") or {}))
        self.backend = self._supervise(self.backend, options.get("safety"))
        self.model = self.backend.model
        self._backend_step = _unchecked_step(self.backend)
        n = self.n_dof = self.backend.n_dof
        self.dt = self.backend.control_dt
        if self.reference is not None:
            self._plan_reference()
            if self.supervised:
                self.backend.check_trajectory(self.reference)  # refuse before any motion
        self._q0 = self._default_q0(options.get("q0"))
        self._build_spaces()
        self._setup_information(options.get("sigma2"), float(options.get("information_prior", 1e-6)),
                                options.get("information_model"))
        self._viewer = None
        self._state = None
        self._k = 0
        self._closed = False

    # -- construction -----------------------------------------------------------------------
    def _make_backend(self, backend, robot, tip_link, backend_options) -> Backend:
        if isinstance(backend, Backend):
            if backend_options:
                raise InputError("backend_options apply only when backend is given by name")
            return backend
        from dynid_env.backends import get_backend_class

        cls = get_backend_class(backend)
        if "model" not in backend_options:
            # the Backend contract: constructors take model= (a simulator needs it, others check joints)
            from dynid_env.model.robots import load_robot

            backend_options["model"] = load_robot(robot, tip_link=tip_link)
        return cls(**backend_options)

    def _supervise(self, backend: Backend, safety) -> Backend:
        from dynid_env.experiment.safety import SafetySupervisor

        if isinstance(backend, SafetySupervisor):
            self.supervised = True
            return backend
        if safety is None:
            safety = not backend.deterministic
        if safety is False:
            self.supervised = False
            return backend
        if safety is not True and not isinstance(safety, dict):
            raise InputError(f"safety must be None, True, False or a dict of SafetySupervisor options, got {safety!r}")
        self.supervised = True
        return SafetySupervisor(backend, **(safety if isinstance(safety, dict) else {}))

    def _plan_reference(self) -> None:
        from dynid_env.experiment.runner import reference_grid

        k = self.reference.period / self.dt
        if abs(k - round(k)) > 1e-9 * k:
            raise InputError(f"reference period {self.reference.period:g} s is not a whole number of control "
                             f"steps of {self.dt:g} s")
        self._K = int(round(k))
        self._q_ref, self._dq_ref, self._ddq_ref = reference_grid(self.reference, np.arange(self._K) * self.dt)
        if self._q_ref.shape[1] != self.n_dof:
            raise InputError(f"the reference has {self._q_ref.shape[1]} joints, the arm {self.n_dof}")

    def _default_q0(self, q0):
        if q0 is None:
            return self._q_ref[0].copy() if self.reference is not None else np.zeros(self.n_dof)
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.n_dof,):
            raise ShapeError(f"expected q0 of shape ({self.n_dof},), got {q0.shape}")
        return q0

    def _limits(self):
        n = self.n_dof
        lim = getattr(self.model, "limits", None)
        if lim is None:  # backends without a model (fake double integrator, replay)
            effort = self.backend.effort_limits
            effort = np.full(n, 100.0) if effort is None or not np.all(np.isfinite(effort)) else np.asarray(effort)
            return np.full(n, -np.inf), np.full(n, np.inf), np.full(n, np.inf), effort
        return (np.asarray(lim.lower, float), np.asarray(lim.upper, float), np.asarray(lim.velocity, float),
                np.asarray(lim.effort, float))

    def _build_spaces(self) -> None:
        n = self.n_dof
        lower, upper, vel, effort = self._limits()
        self.effort = effort.copy()
        if self.action_mode == "torque":
            self.action_space = spaces.Box(-effort, effort, dtype=np.float64)
        else:
            self.action_space = spaces.Box(-np.ones(n), np.ones(n), dtype=np.float64)
        # Termination bounds: joint limits widened by 0.5 rad, twice the velocity limits.
        q_lo = np.where(np.isfinite(lower), lower - 0.5, -1e4)
        q_hi = np.where(np.isfinite(upper), upper + 0.5, 1e4)
        dq_hi = np.where(np.isfinite(vel), 2.0 * vel, 100.0)
        # Observation bounds add what one step can move beyond them, so that even the observation
        # of a terminating step lies in the space.
        ddq_max = self._acceleration_bound(effort)
        dq_obs = dq_hi + self.dt * ddq_max
        q_obs_lo, q_obs_hi = q_lo - self.dt * dq_obs, q_hi + self.dt * dq_obs
        facts = self.backend.facts()  # the Backend contract's FACTS (None-valued ones left out)
        noise = np.asarray(facts.get("torque_noise_std", 0.0)) * np.ones(n)
        bias = np.abs(np.asarray(facts.get("torque_bias", 0.0))) * np.ones(n)
        tau_hi = 2.0 * effort + bias + 10.0 * noise
        lo = [q_obs_lo, -dq_obs, -tau_hi]
        hi = [q_obs_hi, dq_obs, tau_hi]
        names = ([f"q{j + 1}" for j in range(n)] + [f"dq{j + 1}" for j in range(n)]
                 + [f"tau_measured{j + 1}" for j in range(n)])
        if self.reference is not None:
            lo += [q_obs_lo, -dq_obs]
            hi += [q_obs_hi, dq_obs]
            names += [f"q_ref{j + 1}" for j in range(n)] + [f"dq_ref{j + 1}" for j in range(n)]
        self.observation_space = spaces.Box(np.concatenate(lo), np.concatenate(hi), dtype=np.float64)
        self.observation_names = names
        # list copies for the per-step hot path
        self._state_lo_l = np.concatenate([q_lo, -dq_hi]).tolist()
        self._state_hi_l = np.concatenate([q_hi, dq_hi]).tolist()
        self._n_state = 2 * n
        self._low_l = self.action_space.low.tolist()
        self._high_l = self.action_space.high.tolist()
        self._effort_l = effort.tolist()

    def _acceleration_bound(self, effort) -> np.ndarray:
        """A generous bound on |ddq| (rad/s², per joint): 10 x max ||M(q)^-1|| ||effort|| over sampled q.

        The factor 10 covers gravity, Coriolis at the termination speed and configurations not
        sampled; without a model, 1000 rad/s².
        """
        n = self.n_dof
        mass_matrix = getattr(self.model, "mass_matrix", None)
        if mass_matrix is None:
            return np.full(n, 1e3)
        lower, upper, _, _ = self._limits()
        lo, hi = np.where(np.isfinite(lower), lower, -np.pi), np.where(np.isfinite(upper), upper, np.pi)
        q = np.vstack([np.zeros(n), np.random.default_rng(0).uniform(lo, hi, size=(15, n))])
        inv_norm = 1.0 / np.linalg.eigvalsh(mass_matrix(q)).min()
        return np.full(n, 10.0 * inv_norm * float(np.linalg.norm(effort)))

    def _setup_information(self, sigma2, prior: float, model) -> None:
        if self.reward_kind != "information":
            return
        if not prior > 0:
            raise InputError(f"information_prior must be > 0, got {prior}")
        if model is None:
            if self.model is None:
                raise InputError("reward='information' needs a backend with a robot model or information_model=")
            from dynid_env.model.base_parameters import compute_base_parameters

            model = compute_base_parameters(self.model, seed=0)
        if getattr(model, "n_dof", None) != self.n_dof or not callable(getattr(model, "regressor", None)):
            raise InputError(f"information_model must be a linear model of the arm's {self.n_dof} joints "
                             f"(with regressor() and n_params), got {model!r}")
        self.information_model = model
        sigma2 = np.ones(self.n_dof) if sigma2 is None else np.asarray(sigma2, dtype=float) * np.ones(self.n_dof)
        if np.any(~np.isfinite(sigma2)) or np.any(sigma2 <= 0):
            raise InputError(f"sigma2 must hold positive variances, got {sigma2.tolist()}")
        self._inv_sigma2 = 1.0 / sigma2
        self._prior = prior

    # -- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        reject_unknown(options, "TorqueArmEnv.reset(options=...)", ["q0", "dq0"])
        q0 = self._default_q0(options["q0"]) if "q0" in options else self._q0
        dq0 = options.get("dq0")
        if dq0 is None and self.reference is not None and "q0" not in options:
            dq0 = self._dq_ref[0]
        backend_seed = int(self.np_random.integers(0, 2**31 - 1))
        self._state = self.backend.reset(q0, dq0, seed=backend_seed)
        self._k = 0
        self._q_prev = np.asarray(self._state.q, dtype=float)
        self._dq = self._velocity(self._state)
        if self.reward_kind == "information":
            n_b = self.information_model.n_params
            self._F = self._prior * np.eye(n_b)
            self._logdet = n_b * math.log(self._prior)
        return self._observation(self._state, self._dq), self._info(self._state, None, False)

    def step(self, action):
        if self._state is None:
            raise InputError("step() called before reset(); call env.reset() first")
        # Validation on Python floats: for a few joints this is much cheaper than numpy ufuncs
        # (see benchmarks/env_speed.py).  NaN fails every comparison and inf the finite bounds,
        # so an action inside the box is finite; anything else takes the careful path.
        n = self.n_dof
        try:
            a = action.tolist() if isinstance(action, np.ndarray) else [float(v) for v in action]
            inside = len(a) == n and all(map(_le, self._low_l, a)) and all(map(_le, a, self._high_l))
        except (TypeError, ValueError) as exc:  # nested or non-numeric
            raise ShapeError(f"expected an action of shape ({n},) (joint torques), "
                             f"got {np.shape(action) if isinstance(action, np.ndarray) else action!r}") from exc
        clipped = False
        if not inside:
            if len(a) != n:
                raise ShapeError(f"expected an action of shape ({n},) (joint torques), got {np.shape(action)}")
            for j, v in enumerate(a):
                if not math.isfinite(v):
                    raise NonFiniteError(f"action[{j}] (joint {j + 1}) is {v!r}; actions must be finite torques")
            for j, (v, lo, hi) in enumerate(zip(a, self._low_l, self._high_l)):
                if v < lo or v > hi:
                    if self.out_of_box == "raise":
                        raise InputError(f"action[{j}] = {v:g} is outside the action space [{lo:g}, {hi:g}] "
                                         f"(joint {j + 1}); clip it or use out_of_box='clip'")
                    clipped = True
                    a[j] = lo if v < lo else hi
        tau = [v * e for v, e in zip(a, self._effort_l)] if self.action_mode == "normalized" else a
        prev = self._state
        dq_prev = self._dq
        try:
            state = self._backend_step(tau)
        except SafetyStop as exc:
            return self._safety_stop(exc, tau, clipped)
        self._k += 1
        # The common case (velocity measured, no reference) is written out here rather than
        # through _velocity/_observation/_terminated/_info: each call costs ~2 % of a step.
        dq = state.dq if state.dq is not None else self._velocity(state)
        self._state, self._dq = state, dq
        if self.reference is None:
            obs = np.concatenate((state.q, dq, state.tau_measured))
        else:
            obs = self._observation(state, dq)
        reward = self._reward(prev, dq_prev, state, dq, obs) if self.reward_kind != "none" else 0.0
        status = int(state.status)
        x = obs.tolist()  # the bounds lists cover [q, dq]: zip/map stop there
        if status & _STOP_FLAGS or not (all(map(_le, self._state_lo_l, x)) and all(map(_le, x, self._state_hi_l))):
            terminated, reason = self._terminated(state, obs)
        else:
            terminated, reason = False, None
        info = {"t": float(state.t), "status": status, "action_clipped": clipped, "tau_commanded": np.array(tau)}
        if state.truth is not None:
            info["truth"] = state.truth  # a fresh dict of fresh arrays from every backend step
        if reason:
            info["termination_reason"] = reason
        return obs, reward, terminated, False, info

    def _safety_stop(self, exc, tau, clipped):
        """A supervisor stop ends the episode: the last observation, no reward, the reason in info."""
        state, dq = self._state, self._dq
        obs = np.concatenate((state.q, dq, state.tau_measured)) if self.reference is None else self._observation(state, dq)
        info = {"t": float(state.t), "status": int(state.status), "action_clipped": clipped,
                "tau_commanded": np.array(tau), "termination_reason": f"safety stop ({exc.reason})",
                "safety_stop": str(exc)}
        self._state = None  # the supervisor refuses further steps until reset
        return obs, 0.0, True, False, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._viewer is None:
            from dynid_env.envs.rendering import ArmViewer

            self._viewer = ArmViewer(self.model.urdf_path if self.model is not None else None,
                                     self.model.joint_names if self.model is not None else None,
                                     *self.render_size)
        q = np.zeros(self.n_dof) if self._state is None else self._state.q
        if self._state is not None and self._state.truth is not None and "q" in self._state.truth:
            q = self._state.truth["q"]
        return self._viewer.render(q)

    def close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if not self._closed:
            self.backend.close()
            self._closed = True

    # -- pieces ---------------------------------------------------------------------------------
    def _velocity(self, state) -> np.ndarray:
        if state.dq is not None:
            return state.dq
        q = np.asarray(state.q, dtype=float)
        prev, self._q_prev = self._q_prev, q
        return np.zeros(self.n_dof) if state.t == 0 or prev is None else (q - prev) / self.dt

    def _observation(self, state, dq) -> np.ndarray:
        if self.reference is None:
            return np.concatenate((state.q, dq, state.tau_measured))
        k = self._k % self._K
        return np.concatenate((state.q, dq, state.tau_measured, self._q_ref[k], self._dq_ref[k]))

    def _reward(self, prev, dq_prev, state, dq, obs) -> float:
        kind = self.reward_kind
        if kind == "none":
            return 0.0
        n = self.n_dof
        if kind == "tracking":
            e = obs[:n] - obs[3 * n:4 * n]
            return -float(e @ e)
        ddq = (dq - dq_prev) / self.dt
        Y = self.information_model.regressor(np.asarray(prev.q, float), dq_prev, ddq)[0]
        self._F = self._F + Y.T @ (self._inv_sigma2[:, None] * Y)
        sign, logdet = np.linalg.slogdet(self._F)
        gain = logdet - self._logdet
        self._logdet = logdet
        return float(gain)

    def _terminated(self, state, obs) -> tuple[bool, str | None]:
        if int(state.status) & _STOP_FLAGS:
            return True, f"backend status {Status(state.status)!r}"
        x = obs[:2 * self.n_dof].tolist()
        if all(map(_le, self._state_lo_l, x)) and all(map(_le, x, self._state_hi_l)):
            return False, None
        for i, (v, lo, hi) in enumerate(zip(x, self._state_lo_l, self._state_hi_l)):
            if not lo <= v <= hi:
                return True, f"{self.observation_names[i]} = {v:.6g} left the observation bounds [{lo:.6g}, {hi:.6g}]"
        return True, "the state left the observation bounds"  # NaN: no comparison holds

    def _info(self, state, tau, clipped) -> dict:
        info = {"t": float(state.t), "status": int(state.status), "action_clipped": clipped,
                "tau_commanded": np.zeros(self.n_dof) if tau is None else np.array(tau)}
        if state.truth is not None:
            info["truth"] = state.truth  # a fresh dict of fresh arrays from every backend step
        return info

    def __repr__(self) -> str:
        return f"<TorqueArmEnv {getattr(self.model, 'name', '?')} backend={self.backend.name!r} reward={self.reward_kind!r}>"
