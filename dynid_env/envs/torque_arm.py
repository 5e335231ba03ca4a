r"""``TorqueArmEnv``: a Gymnasium environment over a torque-sensed arm backend.

One ``step(action)`` is one *control period* of the env: the action is held as joint torques for
``action_repeat`` backend steps (1 ms each by default; ``control_period=`` sets the same in
seconds), the backend moves the arm, and the observation reports what the sensors saw.

Spaces (:mod:`dynid_env.envs.spaces`)
-------------------------------------
``action``
    Joint torques in N*m, ``Box(-effort, effort)`` from the robot's URDF limits
    (``action_mode="torque"``, default), or the same scaled to ``[-1, 1]``
    (``action_mode="normalized"``, ``tau = action * effort``).  An action
    outside the box is **clipped** to it (``out_of_box="clip"``, default;
    ``info["action_clipped"]`` says so) or **rejected** with
    :class:`~dynid_env.errors.InputError` (``out_of_box="raise"``).  A NaN or
    infinite action always raises :class:`~dynid_env.errors.NonFiniteError`.
``observation``
    A flat vector (float64, or float32 with ``dtype="float32"``) ``[q, dq, tau_measured]``;
    with a reference also ``[q_ref, dq_ref, ddq_ref, sin(phase), cos(phase)]`` at the
    observation's time; for ``reward="reaching"`` also ``q_goal``.
    :attr:`TorqueArmEnv.observation_names` names each entry.  If the backend gives no velocity,
    ``dq`` is the backward difference of ``q``.  The episode **terminates** when ``q`` leaves
    the joint limits widened by 0.5 rad or ``|dq|`` exceeds twice the velocity limits, or the
    backend reports a fault or the end of its data (``info["termination_reason"]``); the
    observation bounds are exactly those termination bounds (a terminating step's observation
    is clipped into them).  It is **truncated** after ``max_episode_seconds`` (20 s).

Tasks and rewards (``reward=``, :mod:`dynid_env.envs.rewards`)
--------------------------------------------------------------
``"none"`` (identification experiments), ``"tracking"``, ``"reaching"``, ``"information"``;
their terms are in ``info["reward_terms"]``.

Randomisation (``randomize=``, :mod:`dynid_env.envs.randomisation`): start posture, reference
phase and trajectory, friction, inertial parameters and sensor noise per episode.

``info`` carries ``t``, ``status``, ``tau_commanded`` (after clipping), ``action_clipped`` and,
from a simulator with ``truth_in_info=True`` (default), ``truth`` (noise-free ``q``, ``dq``,
``ddq`` over the last backend step, ``tau_joint``, see the backend).

Seeding: ``reset(seed=s)`` seeds :attr:`np_random`, from which each reset draws the backend's
sensor-noise seed and every randomised quantity, so equal seeds give equal episodes.
"""

from __future__ import annotations

import math
from operator import le as _le
from typing import Any

import gymnasium as gym
import numpy as np

from dynid_env.envs import rewards as _rewards
from dynid_env.envs.backend_setup import make_backend, supervise, unchecked_step
from dynid_env.envs.randomisation import Randomization
from dynid_env.envs.references import ReferenceSet
from dynid_env.envs.spaces import build_spaces, check_consistent_inertia, robot_limits
from dynid_env.errors import InputError, NonFiniteError, SafetyStop, ShapeError
from dynid_env.input_checks import reject_unknown
from dynid_env.plugins.backend import Backend, Status

__all__ = ["TorqueArmEnv", "DEFAULT_EPISODE_SECONDS"]

REWARDS = _rewards.TASKS
#: default ``max_episode_seconds``: one 20 s period of the paper's excitation
DEFAULT_EPISODE_SECONDS = 20.0
_STOP_FLAGS = int(Status.FAULT | Status.END_OF_DATA | Status.DISABLED)


class TorqueArmEnv(gym.Env):
    """A torque-controlled arm with joint torque sensors (see the module docstring).

    Parameters (keyword-only)
    -------------------------
    robot : str
        Built-in robot name or URDF path (default ``"planar2"``); ``urdf=`` is a synonym.
    tip_link : str, optional
        Last link of the chain, for branching URDFs.
    backend : str or Backend
        Backend name looked up through the plugin host (``"pybullet"``, ``"fake"``, ``"replay"``,
        ...) or a ready instance.
    backend_options : dict
        Keyword options for the backend (noise, rates, ``recording=`` ...).
    reward : {"none", "tracking", "information", "reaching"}
    reward_options : dict
        Weights of the task's reward terms (:mod:`dynid_env.envs.rewards`).
    reference : trajectory or path of a trajectory JSON, optional
        The excitation trajectory to observe (and track, for ``"tracking"``).
    randomize : dict, optional
        Per-episode randomisation (:mod:`dynid_env.envs.randomisation`).
    action_repeat : int
        Backend steps per env step (default 1); or ``control_period`` in s (a whole multiple of
        the backend's control period).
    max_episode_seconds : float or None
        Simulated time after which an episode is truncated (default 20 s; ``None``: never).
    dtype : {"float64", "float32"}
        Dtype of both spaces and of the observations.
    truth_in_info : bool
        Put the simulator's ground truth in ``info["truth"]`` (default True).
    lean_info : bool
        ``step``'s info holds only events (``termination_reason``, ``observation_clipped``,
        ``action_clipped`` when True, ``safety_stop``), no routine keys and no reward terms:
        Gymnasium's vector envs merge every key of every env at every step (about 5 us each).
    action_mode : {"torque", "normalized"}
    out_of_box : {"clip", "raise"}
    q0 : array (n_dof,), optional
        Start configuration (default: the reference's ``q`` at the episode's phase, else zeros).
        ``reset(options={"q0": ..., "dq0": ...})`` overrides it per episode.
    sigma2, information_prior, information_model
        Torque-noise variances (N²m²), prior :math:`\\delta` and linear model of the information
        reward (default: the robot's numerical base parameters).
    render_mode : {None, "rgb_array"}
    render_size : (width, height) of rendered frames.
    safety : None, bool or dict
        Put a :class:`~dynid_env.experiment.safety.SafetySupervisor` between the env and the
        backend (a dict gives its options).  Default ``None``: on for nondeterministic (real,
        network) backends, off for simulators.  With a supervisor, a ``reference`` that violates
        the limits is refused when the env is built, and a safety stop ends the episode.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    _OPTIONS = ("robot", "urdf", "tip_link", "backend", "backend_options", "reward", "reward_options",
                "reference", "randomize", "action_repeat", "control_period", "max_episode_seconds", "dtype",
                "truth_in_info", "lean_info", "action_mode", "out_of_box", "q0", "sigma2", "information_prior",
                "information_model", "render_mode", "render_size", "safety")

    def __init__(self, **options: Any) -> None:
        reject_unknown(options, "TorqueArmEnv", self._OPTIONS)
        robot, urdf = options.get("robot"), options.get("urdf")
        if robot is not None and urdf is not None:
            raise InputError("give robot= or urdf=, not both")
        self._robot, self._tip_link = robot or urdf or "planar2", options.get("tip_link")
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
        dtype = options.get("dtype", "float64")
        if np.dtype(dtype) not in (np.float64, np.float32):
            raise InputError(f"dtype must be 'float64' or 'float32', got {dtype!r}")
        self._dtype = np.dtype(dtype)
        self._cast = self._dtype != np.float64  # checked per step: a dtype comparison costs ~0.1 us
        self.truth_in_info = bool(options.get("truth_in_info", True))
        self.lean_info = bool(options.get("lean_info", False))

        self._backend_spec = options.get("backend", "pybullet")
        self._backend_options = dict(options.get("backend_options") or {})
        self._safety = options.get("safety")
        self.backend = self._supervise(self._make_backend(self._backend_spec, dict(self._backend_options)), self._safety)
        self.model = self.backend.model
        self.nominal_model = self.model
        self._backend_step = unchecked_step(self.backend)
        n = self.n_dof = self.backend.n_dof
        self.randomization = Randomization(options.get("randomize"), n)
        if self.randomization.physics and isinstance(self._backend_spec, Backend):
            raise InputError("randomize= of friction, inertia or torque_noise_std builds a backend per episode: "
                             "give backend= by name (with backend_options), not an instance")
        if self.randomization.physics and self.model is None:
            raise InputError("randomize= of friction, inertia or torque_noise_std needs a backend with a robot model")
        self.backend_dt = float(self.backend.control_dt)
        self.action_repeat = self._action_repeat(options.get("action_repeat"), options.get("control_period"))
        self.dt = self.action_repeat * self.backend_dt
        seconds = options.get("max_episode_seconds", DEFAULT_EPISODE_SECONDS)
        if seconds is not None and not (float(seconds) > 0 and math.isfinite(float(seconds))):
            raise InputError(f"max_episode_seconds must be > 0 s or None, got {seconds!r}")
        self.max_episode_seconds = None if seconds is None else float(seconds)
        self.max_episode_steps = None if seconds is None else max(1, int(math.ceil(float(seconds) / self.dt - 1e-9)))

        refs = self.randomization.references
        first = options.get("reference")
        if refs is not None and first is not None:
            refs = [first, *refs]
        elif first is not None:
            refs = [first]
        self.references = None if refs is None else ReferenceSet(refs, self.backend_dt, n)
        self.reference = None if self.references is None else self.references.trajectory
        if self.reward_kind == "tracking" and self.reference is None:
            raise InputError("reward='tracking' needs reference= (a trajectory or its JSON file)")
        if self.reference is not None and self.supervised:
            for traj in self.references.trajectories:
                self.backend.check_trajectory(traj)  # refuse before any motion
        self.joint_lower, self.joint_upper, self.velocity_limits, _ = robot_limits(
            self.model, n, self.backend.effort_limits)
        if self.model is not None and hasattr(self.model, "mass_matrix"):
            check_consistent_inertia(self.model, triangle=False)
        self._q0 = self._default_q0(options.get("q0"))
        self.task = _rewards.make_task(self.reward_kind, options.get("reward_options"), env=self,
                                       steps_per_episode=self.max_episode_steps,
                                       information=self._information_args(options))
        self.information_model = getattr(self.task, "model", None)
        self._plain_obs = self.references is None and self.reward_kind != "reaching"  # [q, dq, tau]
        self._build_spaces()
        theta = getattr(self.model, "theta", None)
        self.episode_theta = None if theta is None else np.array(theta, float)
        self._viewer = None
        self._state = None
        self._k = 0
        self._steps = 0
        self._closed = False

    # -- construction -----------------------------------------------------------------------
    def _make_backend(self, backend, backend_options) -> Backend:
        return make_backend(backend, backend_options, self._robot, self._tip_link)

    def _supervise(self, backend: Backend, safety) -> Backend:
        backend, self.supervised = supervise(backend, safety)
        return backend

    def _action_repeat(self, repeat, period) -> int:
        if repeat is not None and period is not None:
            raise InputError("give action_repeat= or control_period=, not both")
        if period is not None:
            k = float(period) / self.backend_dt
            if not (k >= 1 - 1e-9 and abs(k - round(k)) <= 1e-9 * k):
                raise InputError(f"control_period={period!r} s must be a whole multiple of the backend's "
                                 f"control period {self.backend_dt:g} s")
            return int(round(k))
        if repeat is None:
            return 1
        if isinstance(repeat, bool) or int(repeat) != repeat or int(repeat) < 1:
            raise InputError(f"action_repeat must be a whole number >= 1, got {repeat!r}")
        return int(repeat)

    def _default_q0(self, q0):
        if q0 is None:
            return self.references.start()[0] if self.references is not None else np.zeros(self.n_dof)
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.n_dof,):
            raise ShapeError(f"expected q0 of shape ({self.n_dof},), got {q0.shape}")
        return q0

    def _information_args(self, options):
        if self.reward_kind != "information":
            return None
        model = options.get("information_model")
        if model is None:
            if self.model is None:
                raise InputError("reward='information' needs a backend with a robot model or information_model=")
            from dynid_env.model.base_parameters import compute_base_parameters

            model = compute_base_parameters(self.model, seed=0)
        return dict(model=model, n_dof=self.n_dof, sigma2=options.get("sigma2"),
                    prior=float(options.get("information_prior", 1e-6)), lower=self.joint_lower,
                    upper=self.joint_upper, velocity=self.velocity_limits)

    def _build_spaces(self) -> None:
        extremes = None if self.references is None else self.references.extremes
        facts = self.backend.facts()  # the Backend contract's FACTS (None-valued ones left out)
        noise = facts.get("torque_noise_std", 0.0)
        if self.randomization.noise is not None:  # the largest noise an episode may draw
            noise = self.randomization.noise[1]
        b = build_spaces(model=self.model, n_dof=self.n_dof, action_mode=self.action_mode, dtype=self._dtype,
                         torque_noise_std=noise, torque_bias=facts.get("torque_bias", 0.0),
                         reference_extremes=extremes,
                         observe_phase=True, goal=self.reward_kind == "reaching",
                         effort_backend=self.backend.effort_limits)
        self.action_space, self.observation_space, self.observation_names = b.action_space, b.observation_space, b.names
        self.effort = b.effort
        self._state_lo_l, self._state_hi_l = b.state_lo, b.state_hi
        self._obs_lo, self._obs_hi = b.obs_lo, b.obs_hi
        self._tau_hi_l = b.tau_hi
        self._low_l = self.action_space.low.astype(float).tolist()
        self._high_l = self.action_space.high.astype(float).tolist()
        self._effort_l = b.effort.tolist()

    # -- Gymnasium API ---------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        reject_unknown(options, "TorqueArmEnv.reset(options=...)", ["q0", "dq0"])
        rng = self.np_random
        backend_seed = int(rng.integers(0, 2**31 - 1))
        rnd = self.randomization
        if self.references is not None:
            index = int(rng.integers(len(self.references))) if len(self.references) > 1 else 0
            K = int(round(self.references.trajectories[index].period / self.backend_dt))
            self.references.select(index, int(rng.integers(K)) if rnd.phase else 0)
            self.reference = self.references.trajectory
        if rnd.physics:
            self._rebuild_backend(rnd.sample_theta(self.nominal_model, rng), rnd.sample_noise(rng))
        if "q0" in options:
            q0 = self._default_q0(options["q0"])
            dq0 = options.get("dq0")
        else:
            q0, dq0 = (self.references.start() if self.references is not None else (self._q0, None))
            if "dq0" in options:
                dq0 = options["dq0"]
            q0 = rnd.sample_q0(q0, self.joint_lower, self.joint_upper, rng)
        self._state = self.backend.reset(q0, dq0, seed=backend_seed)
        self._k = 0
        self._steps = 0
        self._q_prev = np.asarray(self._state.q, dtype=float)
        self._dq = self._velocity(self._state)
        if self.task is not None:
            self.task.reset(self, np.asarray(q0, float))
        info = self._info(self._state, None, False)
        if self.truth_in_info and self.episode_theta is not None and self._state.truth is not None:
            info["theta"] = self.episode_theta.copy()  # a simulator's truth, not a real arm's
        obs = np.clip(self._observation(self._state, self._dq), self._obs_lo, self._obs_hi)
        return obs.astype(self._dtype, copy=False), info

    def _rebuild_backend(self, theta, noise) -> None:
        options = dict(self._backend_options)
        options["model"] = self.nominal_model.with_theta(theta)
        if noise is not None:
            options["torque_noise_std"] = noise
        self.backend.close()
        self.backend = self._supervise(self._make_backend(self._backend_spec, options), self._safety)
        self.model = self.backend.model
        self._backend_step = unchecked_step(self.backend)
        self.episode_theta = np.array(theta, float)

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
            a, clipped = self._check_action(a)
        tau = [v * e for v, e in zip(a, self._effort_l)] if self.action_mode == "normalized" else a
        task = self.task
        rows = task is not None and task.needs_rows
        lo_l, hi_l = self._state_lo_l, self._state_hi_l
        for sub in range(self.action_repeat):
            prev, dq_prev = self._state, self._dq
            try:
                state = self._backend_step(tau)
            except SafetyStop as exc:
                return self._safety_stop(exc, tau, clipped)
            self._k += 1
            dq = state.dq if state.dq is not None else self._velocity(state)
            self._state, self._dq = state, dq
            if rows:
                task.add_state(prev.q, dq_prev, dq)
            if self.action_repeat > 1 and sub + 1 < self.action_repeat:
                x = [*state.q.tolist(), *dq.tolist()]
                if int(state.status) & _STOP_FLAGS or not (all(map(_le, lo_l, x)) and all(map(_le, x, hi_l))):
                    break  # the rest of the period would start outside the episode's region
        self._steps += 1
        # The common case (velocity measured, no reference) is written out here rather than
        # through _observation/_terminated/_info: each call costs ~2 % of a step.
        if self._plain_obs:
            obs = np.concatenate((state.q, dq, state.tau_measured))
        else:
            obs = self._observation(state, dq)
        status = int(state.status)
        x = obs.tolist()  # the bounds lists cover [q, dq]: zip/map stop there
        if status & _STOP_FLAGS or not (all(map(_le, lo_l, x)) and all(map(_le, x, hi_l))):
            terminated, reason = self._terminated(state, x)
        else:
            terminated, reason = False, None
        truncated = not terminated and self.max_episode_steps is not None and self._steps >= self.max_episode_steps
        if self.lean_info:
            info = {"action_clipped": True} if clipped else {}
        else:
            info = {"t": float(state.t), "status": status, "action_clipped": clipped, "tau_commanded": np.array(tau)}
        if task is not None:
            if rows:
                reward, terms = task.reward(x[:n], x[n:2 * n], terminated)
            else:
                target = x[3 * n:4 * n] if self.reward_kind == "tracking" else task.goal.tolist()
                reward, terms = task.reward(x[:n], target, terminated)
            if not self.lean_info:
                info["reward_terms"] = terms
        else:
            reward = 0.0
        if terminated or not all(map(_le, map(abs, x[2 * n:3 * n]), self._tau_hi_l)):
            clipped_obs = np.clip(obs, self._obs_lo, self._obs_hi)
            if not np.array_equal(clipped_obs, obs):
                obs, info["observation_clipped"] = clipped_obs, True
        if self.truth_in_info and state.truth is not None:
            info["truth"] = state.truth  # a fresh dict of fresh arrays from every backend step
        if reason:
            info["termination_reason"] = reason
        if self._cast:
            obs = obs.astype(self._dtype)
        return obs, reward, terminated, truncated, info

    def _check_action(self, a):
        n = self.n_dof
        if len(a) != n:
            raise ShapeError(f"expected an action of shape ({n},) (joint torques), got ({len(a)},)")
        clipped = False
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
        return a, clipped

    def _safety_stop(self, exc, tau, clipped):
        """A supervisor stop ends the episode: the last observation, no reward, the reason in info."""
        obs = self._observation(self._state, self._dq)
        info = {"t": float(self._state.t), "status": int(self._state.status), "action_clipped": clipped,
                "tau_commanded": np.array(tau), "termination_reason": f"safety stop ({exc.reason})",
                "safety_stop": str(exc)}
        self._state = None  # the supervisor refuses further steps until reset
        obs = np.clip(obs, self._obs_lo, self._obs_hi)
        return obs.astype(self._dtype, copy=False), 0.0, True, False, info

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

    # -- the reference, for controllers and adaptive control ---------------------------------------
    @property
    def episode_time(self) -> float:
        """Simulated time of the episode (s): backend steps taken times their period."""
        return self._k * self.backend_dt

    def reference_at(self, t=None):
        """``(q_ref, dq_ref, ddq_ref)`` of the episode's reference at episode time ``t`` (s).

        ``t`` defaults to :attr:`episode_time`; a scalar gives arrays of shape (n_dof,), an
        array of M times (M, n_dof).  The phase drawn at reset is included.
        """
        if self.references is None:
            raise InputError("this env has no reference; build it with reference=")
        return self.references.at(self.episode_time if t is None else t)

    # -- pieces ---------------------------------------------------------------------------------
    def _velocity(self, state) -> np.ndarray:
        if state.dq is not None:
            return state.dq
        q = np.asarray(state.q, dtype=float)
        prev, self._q_prev = self._q_prev, q
        return np.zeros(self.n_dof) if state.t == 0 or prev is None else (q - prev) / self.backend_dt

    def _observation(self, state, dq) -> np.ndarray:
        parts = [state.q, dq, state.tau_measured]
        if self.references is not None:
            parts.append(self.references.row(self._k))
        if self.reward_kind == "reaching":
            parts.append(self.task.goal)
        return np.concatenate(parts)

    def _terminated(self, state, x) -> tuple[bool, str | None]:
        if int(state.status) & _STOP_FLAGS:
            return True, f"backend status {Status(state.status)!r}"
        x = x[:2 * self.n_dof]
        if all(map(_le, self._state_lo_l, x)) and all(map(_le, x, self._state_hi_l)):
            return False, None
        for i, (v, lo, hi) in enumerate(zip(x, self._state_lo_l, self._state_hi_l)):
            if not lo <= v <= hi:
                return True, f"{self.observation_names[i]} = {v:.6g} left the observation bounds [{lo:.6g}, {hi:.6g}]"
        return True, "the state left the observation bounds"  # NaN: no comparison holds

    def _info(self, state, tau, clipped) -> dict:
        info = {"t": float(state.t), "status": int(state.status), "action_clipped": clipped,
                "tau_commanded": np.zeros(self.n_dof) if tau is None else np.array(tau)}
        if self.truth_in_info and state.truth is not None:
            info["truth"] = state.truth  # a fresh dict of fresh arrays from every backend step
        return info

    def __repr__(self) -> str:
        return f"<TorqueArmEnv {getattr(self.model, 'name', '?')} backend={self.backend.name!r} reward={self.reward_kind!r}>"
