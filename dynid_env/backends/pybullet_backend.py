r"""The ``"pybullet"`` backend: a simulated torque-sensed arm.

Longer than 500 lines because the physics and sensor model is documented here in full and the
per-step hot path is written out on Python floats (see :meth:`PyBulletBackend.step_floats`).

Physics
-------
The arm (any fixed-base URDF, ``planar2`` by default) is loaded with
``URDF_USE_INERTIA_FROM_FILE`` into a private :class:`~dynid_env.backends.bullet.client.PrivateBulletClient`
(so several backends coexist in one process).  PyBullet's default velocity
motors are disabled (``VELOCITY_CONTROL`` with ``force=0``) and every link and
joint damping is zeroed, so the only dissipation is the friction we add (the model's ``FV``/``FC``
parameters: a URDF's ``<dynamics damping friction>``).  At every physics step (default 1 kHz)
the link receives

.. math::

    \tau_{link} = \operatorname{sat}(\tau_{cmd}) - \bigl(F_v\,\dot q^* + F_c \tanh(\dot q^* / \varepsilon)\bigr)

with :math:`\dot q^*` chosen by ``friction_update`` (:attr:`PyBulletBackend.friction_update`):

* ``"explicit"``: :math:`\dot q^* = \dot q`, the velocity at the step's start.  Stable only while
  the linearised update :math:`\dot q^+ = (I - \Delta t\,M^{-1}\operatorname{diag}(F_v + F_c/\varepsilon))\,\dot q`
  has gain below 2: the physics is sub-stepped until the viscous part is at most
  ``FRICTION_GAIN_LIMIT / 2`` (:meth:`_stable_substeps`) and the Coulomb velocity scale
  ``coulomb_eps`` (default 0.003 rad/s, a floor) is raised per joint until the whole gain is at
  most :attr:`PyBulletBackend.FRICTION_GAIN_LIMIT` (1.5) over 64 sampled configurations
  (:meth:`_stable_eps`; planar2: :math:`\varepsilon = (0.0051, 0.0083)` rad/s).
* ``"implicit"``: :math:`\dot q^* = \dot q^+`, the velocity at the step's end (backward Euler):
  PyBullet's mass matrix and bias torques at the current state give the step PyBullet will take,
  :math:`\dot q^+ = \dot q + \Delta t\,M^{-1}(\tau_{link} - h)`, and
  :func:`~dynid_env.backends.bullet.friction.backward_euler_velocity` solves it with the friction
  at :math:`\dot q^+` -- unconditionally stable, one physics step per millisecond and
  :math:`\varepsilon` at its floor whatever the link's inertia.
* ``"auto"`` (default): explicit where that is stable and accurate as it is (viscous gain at
  most ``FRICTION_GAIN_LIMIT / 2`` at the physics period, no :math:`\varepsilon` raised beyond
  ``AUTO_EPS_RATIO`` (10) times the floor: planar2, kuka_iiwa), implicit otherwise (light links
  with large friction: xarm6's and an xArm7's wrists, whose :math:`I/F_v` of ~70 us is far below
  the 1 ms step).

The Coulomb term is smoothed by ``tanh`` because a discontinuous :math:`\operatorname{sgn}`
cannot be integrated.  The sensor model below makes the smoothing and the choice of update
invisible to identification.

The simulated arm follows the model: ``PyBulletBackend(model=robot.with_theta(theta))``
simulates the masses, centres of mass and full inertia tensors of ``theta`` (a temporary
URDF written by :func:`dynid_env.model.urdf_export.write_urdf` is loaded), not only its
friction; a changed link that is not physically consistent is refused.

Torques beyond the URDF effort limits are saturated before being applied.
URDF joint position limits act as PyBullet hard stops.  A link without
``<inertial>`` is massless, as in the model (the URDF convention), although
PyBullet's importer gives it 1 kg: the backend sets its mass to zero.

Sensors
-------
* **Torque.**  The sensor sits at the joint output, between the actuator
  (motor + drive) and the joint bearing whose friction the model identifies,
  and reads the torque that the identification model
  :math:`\tau = Y(q,\dot q,\ddot q)\,\theta` (friction included, with
  :math:`\operatorname{sgn}`) predicts for the simulated motion, evaluated where the step's
  position, velocity and acceleration are consistent to second order in :math:`\Delta t`: at the
  step's start position :math:`q`, its mean velocity :math:`\bar q = (\dot q + \dot q^+)/2` and
  its mean acceleration :math:`\ddot q = (\dot q^+ - \dot q)/\Delta t`:

  .. math:: \tau_{sensor} = \operatorname{sat}(\tau_{cmd})
            - \bigl(F_v\,\dot q^* + F_c \tanh(\dot q^*/\varepsilon)\bigr)
            + \bigl(h(q,\bar q) - h(q,\dot q)\bigr)
            + \bigl(F_v\,\bar q + F_c \operatorname{sgn}\bar q\bigr)

  i.e. the torque that moved the links (:math:`\operatorname{sat}(\tau_{cmd})` minus the
  simulator's friction: :math:`M(q)\ddot q + h(q,\dot q)`, PyBullet's inverse dynamics of the
  step), its velocity products :math:`h` (Coriolis and centrifugal; PyBullet's own, two
  inverse-dynamics calls per physics step, :meth:`PyBulletBackend._velocity_shift`) moved from the
  start velocity to the mean one, plus the model's friction at the mean velocity.  Why: PyBullet's
  semi-implicit Euler step takes the friction and :math:`h` at the start velocity
  :math:`\dot q`, which trails the motion by half a step (:math:`\dot q_k \approx \dot q(t_k -
  \Delta t/2)` while :math:`q_k` and :math:`\ddot q_k` belong to :math:`t_k`); read there, the
  sensor carried a torque error of about :math:`(\Delta t/2)(F_v + \partial h/\partial\dot q)\,\ddot q`
  that identification from the continuous-time motion (the reference's derivatives, or the
  filtered position's) took into the inertial parameters: a noise-free 7-joint identification sat
  a Mahalanobis distance of 7-23 from the truth at 1 ms, 2-6 at 0.5 ms, 0.8-5.6 now at 1 ms
  (``benchmarks/simulation_bias.py``, ``docs/environment.md``).  With ideal sensors
  :math:`\tau_{sensor} = Y(q_k, \dot q_k + \tfrac{\Delta t}{2}\ddot q_k, \ddot q_k)\,\theta` to
  rounding (``tests/backends/test_pybullet_consistency.py``); the recorded :math:`\dot q_k` stays
  the simulator's state velocity (what an observation and a real arm's velocity are).
  The ``tanh`` regularisation is a numerical device of the simulator, not a
  property of the arm: it perturbs the motion slightly near velocity reversals but never the
  torque-motion relation that identification relies on.  The reading therefore differs from the
  saturated command by the half-step shift (of order :math:`10^{-4}` N m on planar2) and, within
  :math:`|\dot q| \lesssim 3\varepsilon`, the Coulomb smoothing.  Then seeded Gaussian noise
  (``torque_noise_std``, N*m, per joint) and a constant ``torque_bias`` are added.  Over a control
  step with several physics steps the reading is the mean of the physics steps' readings.
* **Position.**  An incremental encoder on the motor: ``encoder_counts`` counts
  per motor revolution behind a reduction ``gear_ratio`` give a joint
  resolution of :math:`2\pi / (\text{counts} \cdot \text{ratio})` rad; the
  reading is rounded to it, then ``position_noise_std`` (rad) Gaussian noise
  is added.  ``encoder_counts="model"`` takes the robot's
  ``metadata["encoder_counts_per_rev"]`` (planar2: 4096 counts behind 1:80).
  Like every sensor imperfection, quantisation is off by default (ideal sensors).
* **Velocity.**  ``velocity="simulator"`` (default) reports PyBullet's joint
  velocity, ``"encoder"`` the backward difference of the encoder reading,
  ``"none"`` no velocity (``state.dq is None``).

Ground truth (``state.truth``)
------------------------------
``q``, ``dq``: noise-free state at ``state.t``; ``ddq``: mean acceleration
over the step just taken, :math:`(\dot q_{k+1} - \dot q_k)/\Delta t` (belongs,
like ``tau_measured``, to the state the step started from); ``tau_joint``:
the noise-free sensor torque; ``tau_applied``: the saturated actuator torque;
``tau_friction``: the mean friction torque the simulator applied over the step.
With ideal sensors (the default) a reading and its truth are the same array
object.  Treat both as read-only.
"""

from __future__ import annotations

import functools
import math
import os
from operator import le as _le, lt as _lt

import numpy as np

from dynid_env.plugins.backend import Backend, BackendState, Status

from dynid_env.backends.bullet.urdf_loading import load_urdf, zero_massless_links
from dynid_env.model.urdf_export import model_urdf
from dynid_env.errors import BackendError, InputError, ShapeError
from dynid_env.input_checks import per_joint, reject_unknown

__all__ = ["PyBulletBackend", "resolve_model"]

_VELOCITY_SOURCES = ("simulator", "encoder", "none")
_FRICTION_UPDATES = ("auto", "explicit", "implicit")
# Status flags built once: constructing an IntFlag per step costs about a microsecond.
_STATUS = {v: Status(v) for v in range(8)}


def _per_joint(value, n: int, name: str, *, nonnegative: bool = True) -> np.ndarray:
    arr = per_joint(value, n, name)
    if not np.all(np.isfinite(arr)) or (nonnegative and np.any(arr < 0)):
        raise InputError(f"{name} must be finite{' and >= 0' if nonnegative else ''}, got {arr.tolist()}")
    return arr


def resolve_model(model=None, urdf=None, tip_link=None):
    """The robot model a backend simulates: ``model`` if given, else ``load_robot(urdf or "planar2")``."""
    if model is not None:
        if urdf is not None:
            raise InputError("give either model= or urdf=, not both")
        return model
    from dynid_env.model.robots import load_robot

    return load_robot("planar2" if urdf is None else urdf, tip_link=tip_link)


class PyBulletBackend(Backend):
    """Simulated torque-sensed arm in PyBullet (see the module docstring for the physics and sensors).

    Parameters (keyword-only)
    -------------------------
    model : RobotModel, optional
        The arm to simulate (its URDF, friction, limits, gear ratio) with its parameters
        ``model.theta``: inertial parameters changed from the URDF's (``with_theta``) are
        simulated exactly, through a temporary URDF
        (:func:`dynid_env.model.urdf_export.model_urdf`); a changed link
        that is not physically consistent is refused, naming the link.  Default:
        ``load_robot(urdf)`` or ``load_robot("planar2")``.
    urdf, tip_link : str, optional
        A URDF path or built-in robot name, used when ``model`` is not given.
    gui : bool
        Open PyBullet's GUI instead of DIRECT (only one GUI per process).
    physics_dt, control_dt : float
        Physics and control periods in s (defaults: ``control_dt`` 1e-3; ``physics_dt``
        ``control_dt / k`` with the fewest sub-steps ``k`` that make it at most 1 ms and,
        with the explicit friction update, keep it stable, see :meth:`_stable_substeps`);
        ``control_dt`` must be a whole multiple of ``physics_dt``.
    torque_noise_std, torque_bias : float or array of shape (n_dof,)
        Torque-sensor noise standard deviation and constant bias (N*m).
    encoder_counts : int, "model" or None
        Motor-encoder counts per revolution; ``"model"``: the robot's own;
        ``None`` (default): no quantisation.
    gear_ratio : float or array (n_dof,), optional
        Overrides ``model.gear_ratio`` (1 if the model has none).
    position_noise_std : float or array (n_dof,)
        Encoder noise (rad), added after quantisation.
    velocity : {"simulator", "encoder", "none"}
        Source of ``state.dq``.
    coulomb_eps : float
        Smallest velocity scale (rad/s) of the ``tanh`` Coulomb friction; the
        scale used per joint is :attr:`coulomb_eps_per_joint`.
    friction_update : {"auto", "explicit", "implicit"}
        How each physics step's friction is computed (see the module docstring);
        :attr:`friction_update` holds the one in use.
    seed : int, optional
        Seed of the sensor-noise generator (``reset(seed=...)`` re-seeds it).
    """

    name = "pybullet"
    _client = None  # so that close()/__del__ work on a half-constructed instance

    _OPTIONS = ("model", "urdf", "tip_link", "gui", "physics_dt", "control_dt", "torque_noise_std",
                "torque_bias", "encoder_counts", "gear_ratio", "position_noise_std", "velocity",
                "coulomb_eps", "friction_update", "seed")

    def __init__(self, **options) -> None:
        reject_unknown(options, "PyBulletBackend", self._OPTIONS)
        import pybullet as p
        from dynid_env.backends.bullet.client import PrivateBulletClient

        self._client = None
        self.model = model = resolve_model(options.get("model"), options.get("urdf"), options.get("tip_link"))
        n = self._n = model.n_dof
        self._control_dt = float(options.get("control_dt", 1e-3))
        # default physics period: 1 ms or the next shorter divisor of control_dt (maybe shortened
        # further for stability, _stable_substeps)
        default_dt = self._control_dt / max(1, math.ceil(self._control_dt / 1e-3 - 1e-9)) if self._control_dt > 0 else 1e-3
        self._physics_dt = float(options.get("physics_dt", default_dt))
        if not (self._physics_dt > 0 and self._control_dt > 0):
            raise InputError(f"physics_dt and control_dt must be > 0, got {self._physics_dt}, {self._control_dt}")
        ratio = self._control_dt / self._physics_dt
        self._n_sub = int(round(ratio))
        if self._n_sub < 1 or abs(ratio - self._n_sub) > 1e-9 * ratio:
            raise InputError(f"control_dt={self._control_dt} must be a whole multiple of physics_dt={self._physics_dt}")
        self.gui = bool(options.get("gui", False))
        self.torque_noise_std = _per_joint(options.get("torque_noise_std", 0.0), n, "torque_noise_std")
        self.torque_bias = _per_joint(options.get("torque_bias", 0.0), n, "torque_bias", nonnegative=False)
        self.position_noise_std = _per_joint(options.get("position_noise_std", 0.0), n, "position_noise_std")
        self.velocity_source = options.get("velocity", "simulator")
        if self.velocity_source not in _VELOCITY_SOURCES:
            raise InputError(f"velocity must be one of {_VELOCITY_SOURCES}, got {self.velocity_source!r}")
        self.coulomb_eps = float(options.get("coulomb_eps", 3e-3))
        if not self.coulomb_eps > 0:
            raise InputError(f"coulomb_eps must be > 0 rad/s, got {self.coulomb_eps}")
        gear = options.get("gear_ratio")
        if gear is None:
            gear = model.gear_ratio if getattr(model, "gear_ratio", None) is not None else 1.0
        self.gear_ratio = _per_joint(gear, n, "gear_ratio")
        counts = options.get("encoder_counts")
        if counts == "model":
            counts = (getattr(model, "metadata", None) or {}).get("encoder_counts_per_rev")
        if counts is not None and not (float(counts) > 0):
            raise InputError(f"encoder_counts must be > 0 counts per revolution or None, got {counts!r}")
        self.encoder_counts = None if counts is None else float(counts)
        self._resolution = None if counts is None else 2.0 * np.pi / (self.encoder_counts * self.gear_ratio)
        self._effort = np.asarray(model.limits.effort, dtype=float).copy()
        self._lower = np.asarray(model.limits.lower, dtype=float)
        self._upper = np.asarray(model.limits.upper, dtype=float)
        self._vmax = np.asarray(model.limits.velocity, dtype=float)
        self._fv = np.asarray(model.friction_viscous, dtype=float).copy()
        self._fc = np.asarray(model.friction_coulomb, dtype=float).copy()
        update = options.get("friction_update", "auto")
        if update not in _FRICTION_UPDATES:
            raise InputError(f"friction_update must be one of {_FRICTION_UPDATES}, got {update!r}")
        if update == "auto":
            update = self._auto_update()
        #: "explicit" or "implicit": how the friction torque of each physics step is computed
        self.friction_update = update
        if update == "explicit":
            self._stable_substeps(user_dt="physics_dt" in options)
            self.coulomb_eps_per_joint = self._stable_eps(self.coulomb_eps)
        else:
            self.coulomb_eps_per_joint = np.full(n, self.coulomb_eps)
        self._seed = options.get("seed")
        self._rng = np.random.default_rng(self._seed)
        self._noisy_tau = bool(np.any(self.torque_noise_std > 0))
        self._noisy_q = bool(np.any(self.position_noise_std > 0))
        self._has_bias = bool(np.any(self.torque_bias != 0))
        self._ideal = (not (self._noisy_tau or self._noisy_q or self._has_bias) and self._resolution is None
                       and self.velocity_source == "simulator")
        # list copies for the per-step hot path (see step())
        self._effort_l = self._effort.tolist()
        self._lower_l, self._upper_l, self._vmax_l = self._lower.tolist(), self._upper.tolist(), self._vmax.tolist()
        self._state_lo = tuple(self._lower_l + (-self._vmax).tolist())
        self._state_hi = tuple(self._upper_l + self._vmax_l)
        self._fv_l, self._fc_l = self._fv.tolist(), self._fc.tolist()
        self._eps_l = self.coulomb_eps_per_joint.tolist()
        if self._resolution is not None:
            self._resolution_l, self._inv_resolution_l = self._resolution.tolist(), (1.0 / self._resolution).tolist()

        self._urdf_path, temporary = model_urdf(model, who="PyBulletBackend")
        try:
            self._client = PrivateBulletClient(p.GUI if self.gui else p.DIRECT)
            self._cid = cid = self._client.client_id
            try:
                self._body = load_urdf(self._client.loadURDF, self._urdf_path, useFixedBase=True,
                                       flags=p.URDF_USE_INERTIA_FROM_FILE)
            except BackendError:
                self.close()
                raise
            self._setup_joints(p)
            self._setup_inverse_dynamics(p)
            if self.friction_update == "implicit":
                self._setup_implicit(p)
        finally:
            if temporary:
                os.unlink(self._urdf_path)
        g = np.asarray(getattr(model, "gravity", (0.0, 0.0, -9.81)), dtype=float)
        self._client.setGravity(*g.tolist())
        self._client.setTimeStep(self._physics_dt)
        # Bound calls with the client id baked in: BulletClient.__getattr__ builds a
        # new functools.partial on every attribute access, which costs ~1 us a call.
        self._set_torques = functools.partial(p.setJointMotorControlArray, self._body, self._idx,
                                              p.TORQUE_CONTROL, physicsClientId=cid)
        self._step_sim = functools.partial(p.stepSimulation, physicsClientId=cid)
        self._get_states = functools.partial(p.getJointStates, self._body, self._idx, physicsClientId=cid)
        self._reset_joint = functools.partial(p.resetJointState, self._body, physicsClientId=cid)
        self._q_l = (0.0,) * n
        self._dq_l = (0.0,) * n
        self._q_meas_prev = None
        self._t_steps = None  # None until reset

    # -- set-up ---------------------------------------------------------------------
    #: largest eigenvalue allowed for the linearised explicit friction update (2 is the
    #: stability limit of ``dq+ = (I - dt M^-1 diag(Fv + Fc/eps)) dq``; 1.5 decays in a few steps)
    FRICTION_GAIN_LIMIT = 1.5
    #: ``friction_update="auto"`` is explicit only if the viscous part of that gain is within half
    #: the limit at the default physics period (no extra sub-steps) and no Coulomb scale has to
    #: be raised beyond this multiple of ``coulomb_eps``; implicit otherwise
    AUTO_EPS_RATIO = 10.0

    def _sampled_inverse_mass(self):
        """M(q)^-1 at q = 0 and 63 seeded configurations within the limits (None without a mass matrix)."""
        if getattr(self, "_m_inv", None) is None:
            mass_matrix = getattr(self.model, "mass_matrix", None)
            if mass_matrix is None:
                return None
            n = self._n
            lo = np.where(np.isfinite(self._lower), self._lower, -np.pi)
            hi = np.where(np.isfinite(self._upper), self._upper, np.pi)
            q = np.vstack([np.zeros(n), np.random.default_rng(0).uniform(lo, hi, size=(63, n))])
            self._m_inv = np.linalg.inv(mass_matrix(q))
        return self._m_inv

    def _gain(self, d2) -> np.ndarray:
        """Largest eigenvalue of ``diag(sqrt(d2)) M^-1 diag(sqrt(d2))`` per sampled configuration."""
        d = np.sqrt(d2)
        return np.linalg.eigvalsh(d[:, None] * self._sampled_inverse_mass() * d[None, :])[:, -1]

    def _auto_update(self) -> str:
        """``"explicit"`` where the explicit friction update is stable and accurate at the physics
        period as it is, ``"implicit"`` where it would need sub-steps or a Coulomb smoothing scale
        above ``AUTO_EPS_RATIO * coulomb_eps`` (a light link with large friction, xarm6's wrist)."""
        if self._sampled_inverse_mass() is None or not np.any((self._fv > 0) | (self._fc > 0)):
            return "explicit"
        if self._physics_dt * float(self._gain(self._fv).max()) > 0.5 * self.FRICTION_GAIN_LIMIT:
            return "implicit"
        eps = self._stable_eps(self.coulomb_eps)
        return "implicit" if float(eps.max()) > self.AUTO_EPS_RATIO * self.coulomb_eps else "explicit"

    def _stable_substeps(self, *, user_dt: bool) -> None:
        """Physics sub-steps that keep the explicit viscous-friction update stable (explicit update only).

        The friction torque ``Fv dq`` is applied explicitly: ``dq+ = (I - dt M^-1 Fv) dq`` grows when
        its largest eigenvalue exceeds 2 -- a light wrist link with a large ``Fv`` (xarm6's link 6:
        0.11 kg) needs ``dt`` far below 1 ms.  Without a ``physics_dt`` option the physics period is
        ``control_dt / k`` with the smallest ``k`` keeping the viscous gain within half of
        ``FRICTION_GAIN_LIMIT`` (the other half is the Coulomb term's, :meth:`_stable_eps`); an
        explicit ``physics_dt`` beyond the stability limit is refused with the one that works.
        """
        m_inv = self._sampled_inverse_mass()
        if m_inv is None or not np.any(self._fv > 0):
            return
        rate = float(self._gain(self._fv).max())  # gain per second of dt
        if user_dt:
            if rate * self._physics_dt > 2.0:
                raise InputError(f"physics_dt={self._physics_dt:g} s is too long for this arm's viscous friction "
                                 f"(the explicit update diverges); use physics_dt <= "
                                 f"{0.5 * self.FRICTION_GAIN_LIMIT / rate:.3g} s, friction_update='implicit', or "
                                 f"leave both out to have them chosen")
            return
        k = math.ceil(rate * self._control_dt / (0.5 * self.FRICTION_GAIN_LIMIT))
        if k > self._n_sub:
            self._physics_dt, self._n_sub = self._control_dt / k, k

    def _stable_eps(self, eps: float) -> np.ndarray:
        """Per-joint tanh scale: ``eps``, raised where needed so that the explicit friction update
        near zero velocity, viscous and Coulomb together, decays instead of chattering (see the
        module docstring)."""
        n = self._n
        eps_j = np.full(n, eps)
        m_inv = self._sampled_inverse_mass()
        if not np.any(self._fc > 0) or m_inv is None:
            return eps_j
        for _ in range(200):  # raise the offending joints' scale until the gain is within the limit
            d = np.sqrt(self._physics_dt * (self._fv + self._fc / eps_j))
            gain = np.linalg.eigvalsh(d[:, None] * m_inv * d[None, :])[:, -1]
            worst = int(np.argmax(gain))
            if gain[worst] <= self.FRICTION_GAIN_LIMIT * (1 + 1e-9):
                break
            # the Coulomb joint contributing most to the worst eigenvector gets a larger scale
            vec = np.linalg.eigh(d[:, None] * m_inv[worst] * d[None, :])[1][:, -1]
            share = vec ** 2 * (self._fc > 0)
            if not share.max() > 0:  # the worst mode is viscous only: no Coulomb scale can help
                break
            eps_j = eps_j * (1.0 + share / share.max() * (gain[worst] / self.FRICTION_GAIN_LIMIT - 1.0))
        return eps_j

    def _setup_inverse_dynamics(self, p) -> None:
        """PyBullet's inverse dynamics over all movable joints (the locked ones held at 0), which the
        sensor's velocity-product correction (:meth:`_velocity_shift`) and the implicit update use."""
        c, body, cid = self._client, self._body, self._cid
        dofs = [j for j in range(c.getNumJoints(body)) if c.getJointInfo(body, j)[2] in (p.JOINT_REVOLUTE,
                                                                                           p.JOINT_PRISMATIC)]
        self._n_full = len(dofs)
        self._chain_pos = [dofs.index(j) for j in self._idx]
        self._whole = self._chain_pos == list(range(self._n)) and self._n_full == self._n  # no locked joints
        self._bias_pb = functools.partial(p.calculateInverseDynamics, body, physicsClientId=cid)
        self._zeros_full = [0.0] * self._n_full
        # the chain first, then locked joints only: pad them with zeros
        self._prefix = [0.0] * (self._n_full - self._n) if self._chain_pos == list(range(self._n)) else None

    def _setup_implicit(self, p) -> None:
        """What the implicit friction update needs each physics step: PyBullet's mass matrix and
        bias torques at the current state (all movable joints; the locked ones held at 0)."""
        body, cid = self._body, self._cid
        self._mass_matrix_pb = functools.partial(p.calculateMassMatrix, body, physicsClientId=cid)
        from dynid_env.backends.bullet.reference import inverse_dynamics_gravity

        g = np.asarray(getattr(self.model, "gravity", (0.0, 0.0, -9.81)), dtype=float)
        g_id = inverse_dynamics_gravity(p, body, g, cid)  # see reference.py: a tilted base inertial
        self._id_gravity = None if np.allclose(g_id, g, rtol=0, atol=1e-12) else (g_id.tolist(), g.tolist())
        self._cv = self._physics_dt * self._fv
        self._cc = self._physics_dt * self._fc
        self._eps_a = self.coulomb_eps_per_joint.copy()

    def _setup_joints(self, p) -> None:
        c, body = self._client, self._body
        by_name = {}
        for j in range(c.getNumJoints(body)):
            info = c.getJointInfo(body, j)
            by_name[info[1].decode()] = (j, info[2])
        missing = [name for name in self.model.joint_names if name not in by_name]
        if missing:
            self.close()
            raise BackendError(f"joints {missing} of the model are not in PyBullet's view of {self.model.urdf_path!r} "
                               f"(it has {sorted(by_name)})")
        self._idx = [by_name[name][0] for name in self.model.joint_names]
        for link in [-1] + list(range(c.getNumJoints(body))):
            c.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0)
        self._zero_massless_links()
        movable = [j for j, kind in by_name.values() if kind in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC)]
        self._locked = [j for j in movable if j not in self._idx]
        # Joints off the model's chain are locked at 0, as the model treats them
        # (merged rigidly); a stiff position motor is the closest PyBullet offers.
        for j in self._locked:
            c.resetJointState(body, j, 0.0, 0.0)
            c.setJointMotorControl2(body, j, p.POSITION_CONTROL, targetPosition=0.0, force=1e6)
        c.setJointMotorControlArray(body, self._idx, p.VELOCITY_CONTROL, forces=[0.0] * self._n)

    def _zero_massless_links(self) -> None:
        """Links without ``<inertial>`` are massless, as in the model (PyBullet would give them 1 kg)."""
        import pybullet

        zero_massless_links(pybullet, self._body, self._urdf_path, self._cid)

    # -- Backend interface ---------------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return self._n

    @property
    def control_dt(self) -> float:
        return self._control_dt

    @property
    def physics_dt(self) -> float:
        return self._physics_dt

    @property
    def effort_limits(self) -> np.ndarray:
        """Torque saturation limits (N*m), shape (n_dof,)."""
        return self._effort.copy()

    def reset(self, q0, dq0=None, *, seed=None) -> BackendState:
        if self._client is None:
            raise BackendError("the PyBullet backend is closed; make a new one")
        q0 = self._vector(q0, "q0")
        dq0 = np.zeros(self._n) if dq0 is None else self._vector(dq0, "dq0")
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        for j, qj, dqj in zip(self._idx, q0.tolist(), dq0.tolist()):
            self._reset_joint(j, qj, dqj)
        for j in self._locked:  # episodes must not inherit the locked joints' small drift
            self._reset_joint(j, 0.0, 0.0)
        self._read()
        self._t_steps = 0
        self._q_meas_prev = None
        zeros = [0.0] * self._n
        state = self._state(zeros, zeros, zeros, self._dq_l, 0)
        state.truth = {"q": state.truth["q"], "dq": state.truth["dq"]}
        state.tau_measured = np.zeros(self._n)  # nothing applied yet: no sensor noise either
        return state

    def step(self, tau) -> BackendState:
        return self.step_floats(self._floats(tau, "tau"))

    def step_floats(self, tau: list[float]) -> BackendState:
        """:meth:`step` without input checks, for callers holding a list of ``n_dof`` finite floats.

        :class:`~dynid_env.envs.torque_arm.TorqueArmEnv` validates actions itself and calls this
        (when a backend offers it) to avoid checking twice per step.
        """
        # The hot path works on Python floats: for a handful of joints, list
        # arithmetic is several times faster than numpy ufuncs on tiny arrays
        # (env.step() must stay within a small factor of a raw PyBullet loop).
        if self._t_steps is None:
            raise BackendError("step() called before reset(); call reset(q0) first")
        effort = self._effort_l
        sat = [e if x > e else (-e if x < -e else x) for x, e in zip(tau, effort)]
        status = 1 if sat != tau else 0  # Status.TORQUE_SATURATED
        fv, fc, eps = self._fv_l, self._fc_l, self._eps_l
        tanh = math.tanh
        q_start, dq_start = self._q_l, self._dq_l
        if self.friction_update == "implicit":
            f_mean, sensor = self._implicit_steps(sat)
        elif self._n_sub == 1:
            f_mean = [a * v + c * tanh(v / e) for a, c, e, v in zip(fv, fc, eps, dq_start)]
            link = [s - x for s, x in zip(sat, f_mean)]  # the torque that moves the links
            self._set_torques(forces=link)
            self._step_sim()
            self._q_l, self._dq_l, _, _ = zip(*self._get_states())  # = self._read(), inlined
            # the reading: link torque moved to the step's mean velocity, plus the model's friction
            # (sgn) there, see the module docstring
            mid = [0.5 * (a + b) for a, b in zip(dq_start, self._dq_l)]
            if self._whole:  # _velocity_shift() inlined: h(q, mid) - h(q, dq)
                h_mid = self._bias_pb(q_start, mid, self._zeros_full)
                h_start = self._bias_pb(q_start, dq_start, self._zeros_full)
            else:
                h_mid, h_start = self._velocity_shift(q_start, dq_start, mid), self._zeros_full
            sensor = [x + u - w + a * v + (c if v > 0.0 else -c if v < 0.0 else 0.0)
                      for x, u, w, a, c, v in zip(link, h_mid, h_start, fv, fc, mid)]
        else:
            f_sum = [0.0] * self._n
            corr = [0.0] * self._n
            for _ in range(self._n_sub):
                q, dq = self._q_l, self._dq_l
                f = [a * v + c * tanh(v / e) for a, c, e, v in zip(fv, fc, eps, dq)]
                self._set_torques(forces=[s - x for s, x in zip(sat, f)])
                self._step_sim()
                self._read()
                mid = [0.5 * (a + b) for a, b in zip(dq, self._dq_l)]
                shift = self._velocity_shift(q, dq, mid)
                f_sum = [x + y for x, y in zip(f_sum, f)]
                # this physics step's reading less sat: -f + shift + the model's friction at mid
                corr = [x - y + d + a * v + (c if v > 0.0 else -c if v < 0.0 else 0.0)
                        for x, y, d, a, c, v in zip(corr, f, shift, fv, fc, mid)]
            f_mean = [x / self._n_sub for x in f_sum]
            sensor = [s + x / self._n_sub for s, x in zip(sat, corr)]
        self._t_steps += 1
        return self._state(sensor, sat, f_mean, dq_start, status)

    def _implicit_steps(self, sat):
        """The physics steps of one control step with the backward-Euler friction
        (:mod:`dynid_env.backends.bullet.friction`); returns the mean friction applied and the
        noise-free sensor reading (link torque moved to each step's mean velocity plus the model's
        friction there, as in :meth:`step_floats`)."""
        from dynid_env.backends.bullet.friction import backward_euler_velocity

        dt, n = self._physics_dt, self._n
        sat_a = np.array(sat)
        f_sum = np.zeros(n)
        model_sum = np.zeros(n)
        zeros = [0.0] * self._n_full
        for _ in range(self._n_sub):
            q, dq = self._q_l, np.array(self._dq_l)
            if self._whole:
                q_full, dq_full = list(self._q_l), list(self._dq_l)
            else:
                q_full, dq_full = list(zeros), list(zeros)
                for k, pos in enumerate(self._chain_pos):
                    q_full[pos], dq_full[pos] = self._q_l[k], self._dq_l[k]
            M = np.array(self._mass_matrix_pb(q_full))
            if self._id_gravity is not None:  # PyBullet's inverse dynamics takes a tilted base inertial
                self._client.setGravity(*self._id_gravity[0])
            h = np.array(self._bias_pb(q_full, dq_full, zeros))
            if self._id_gravity is not None:
                self._client.setGravity(*self._id_gravity[1])
            if not self._whole:
                M, h = M[np.ix_(self._chain_pos, self._chain_pos)], h[self._chain_pos]
            v = backward_euler_velocity(M, M @ dq + dt * (sat_a - h), self._cv, self._cc, self._eps_a, dq)
            f = self._fv * v + self._fc * np.tanh(v / self._eps_a)
            self._set_torques(forces=(sat_a - f).tolist())
            self._step_sim()
            self._read()
            f_sum += f
            mid = 0.5 * (dq + np.array(self._dq_l))
            model_sum += self._fv * mid + self._fc * np.sign(mid) + self._velocity_shift(q, dq.tolist(), mid.tolist())
        f_mean = f_sum / self._n_sub
        return f_mean.tolist(), (sat_a - f_mean + model_sum / self._n_sub).tolist()

    def _velocity_shift(self, q, dq, mid) -> list[float]:
        """``h(q, mid) - h(q, dq)``: PyBullet's Coriolis and centrifugal torques at the physics step's
        mean velocity ``mid`` less those at its start velocity ``dq`` (the step PyBullet took used
        the latter), two inverse-dynamics calls at zero acceleration (gravity cancels)."""
        bias = self._bias_pb
        zeros = self._zeros_full
        if self._whole:
            return [a - b for a, b in zip(bias(q, mid, zeros), bias(q, dq, zeros))]
        if self._prefix is not None:  # locked joints after the chain (Franka's fingers): padded with zeros
            tail = self._prefix
            q_full = [*q, *tail]
            h_mid, h_start = bias(q_full, [*mid, *tail], zeros), bias(q_full, [*dq, *tail], zeros)
            return [a - b for a, b in zip(h_mid[:self._n], h_start[:self._n])]
        q_full, dq_full, mid_full = list(self._zeros_full), list(self._zeros_full), list(self._zeros_full)
        for k, pos in enumerate(self._chain_pos):
            q_full[pos], dq_full[pos], mid_full[pos] = q[k], dq[k], mid[k]
        h_mid, h_start = bias(q_full, mid_full, self._zeros_full), bias(q_full, dq_full, self._zeros_full)
        return [h_mid[pos] - h_start[pos] for pos in self._chain_pos]

    def _state(self, sensor, applied, f_mean, dq_start, status) -> BackendState:
        """Sensor readings and truth from the current simulator state, in one numpy allocation.

        ``sensor``: noise-free sensor torque; ``applied``: saturated actuator torque;
        ``f_mean``: friction the simulator applied; ``dq_start``: velocity at the step's start.
        """
        q_l, dq_l = self._q_l, self._dq_l
        inv_dt = 1.0 / self._control_dt
        n = self._n
        ddq = [(b - a) * inv_dt for a, b in zip(dq_start, dq_l)]
        x = q_l + dq_l  # the common case of _limit_status(), inlined: all within limits
        if all(map(_lt, self._state_lo, x)) and all(map(_le, x, self._state_hi)):
            limits = _STATUS[status]
        else:
            limits = _STATUS[status | self._limit_status()]
        t = self._t_steps * self._control_dt
        if self._ideal:
            # Ideal sensors read the truth: one array serves as both
            # (layout tau_measured | q | dq | ddq | friction | applied).
            buf = np.array([*sensor, *q_l, *dq_l, *ddq, *f_mean, *applied])
            tau_meas, q, dq = buf[:n], buf[n:2 * n], buf[2 * n:3 * n]
            return BackendState(t, q, dq, tau_meas, limits, {
                "tau_joint": tau_meas, "q": q, "dq": dq, "ddq": buf[3 * n:4 * n],
                "tau_friction": buf[4 * n:5 * n], "tau_applied": buf[5 * n:]})
        # layout: tau_measured | q_measured | dq_measured | tau_joint | q | dq | ddq | friction | applied
        if self._resolution is not None:
            q_enc = [round(v * k) * r for v, k, r in zip(q_l, self._inv_resolution_l, self._resolution_l)]
        else:
            q_enc = q_l
        buf = np.array([*sensor, *q_enc, *dq_l, *sensor, *q_l, *dq_l, *ddq, *f_mean, *applied])
        tau_meas, q_meas, dq_meas = buf[:n], buf[n:2 * n], buf[2 * n:3 * n]
        if self._has_bias:
            tau_meas += self.torque_bias
        if self._noisy_tau:
            tau_meas += self.torque_noise_std * self._rng.standard_normal(n)
        if self._noisy_q:
            q_meas += self.position_noise_std * self._rng.standard_normal(n)
        if self.velocity_source != "simulator":
            dq_meas = self._measure_dq(q_meas)
        return BackendState(t, q_meas, dq_meas, tau_meas, limits, {
            "tau_joint": buf[3 * n:4 * n], "q": buf[4 * n:5 * n], "dq": buf[5 * n:6 * n],
            "ddq": buf[6 * n:7 * n], "tau_friction": buf[7 * n:8 * n], "tau_applied": buf[8 * n:]})

    def close(self) -> None:
        client, self._client = self._client, None
        if client is not None:
            try:
                client.disconnect()
            except Exception:  # already disconnected (e.g. the GUI window was closed)
                pass

    def __del__(self) -> None:
        self.close()

    # -- helpers ---------------------------------------------------------------------------
    def _vector(self, x, name: str) -> np.ndarray:
        return np.array(self._floats(x, name))

    def _floats(self, x, name: str) -> list[float]:
        try:
            values = x.tolist() if isinstance(x, np.ndarray) else list(x)
            total = sum(values)  # one finiteness check: NaN and inf propagate through the sum
        except TypeError as exc:
            raise ShapeError(f"expected {name} as {self._n} numbers, got {x!r}") from exc
        if len(values) != self._n:
            raise ShapeError(f"expected {name} of shape ({self._n},), got {np.shape(x)}")
        if not math.isfinite(total):
            for j, v in enumerate(values):
                if not math.isfinite(v):
                    raise InputError(f"{name} must be finite; joint {j + 1} is {v!r}")
        return values

    def _read(self) -> None:
        # tuples straight from zip: no list copies (this runs every physics step)
        self._q_l, self._dq_l, _, _ = zip(*self._get_states())

    def _measure_dq(self, q_meas):
        if self.velocity_source == "none":
            return None
        prev, self._q_meas_prev = self._q_meas_prev, q_meas
        return np.zeros(self._n) if prev is None else (q_meas - prev) / self._control_dt

    def _limit_status(self) -> int:
        q, dq = self._q_l, self._dq_l
        # One pass over (q, dq) against stacked bounds, the comparisons in C (this runs every step);
        # only a breach pays for telling position from velocity.
        x = q + dq
        if all(map(_lt, self._state_lo, x)) and all(map(_le, x, self._state_hi)):
            return 0
        status = 0 if all(map(_lt, self._lower_l, q)) and all(map(_lt, q, self._upper_l)) else 2  # POSITION_LIMIT
        if not all(map(_le, map(abs, dq), self._vmax_l)):
            status |= 4  # Status.VELOCITY_LIMIT
        return status

    def __repr__(self) -> str:
        return (f"<PyBulletBackend {self.model.name!r} n_dof={self._n} physics_dt={self._physics_dt:g} "
                f"control_dt={self._control_dt:g} {'GUI' if self.gui else 'DIRECT'}>")

