"""The robot backend interface: the one small contract between the environment and an arm.

A backend is to :class:`dynid_env.envs.torque_arm.TorqueArmEnv` what a
transport is to an httpx client: it knows how to move *one* arm (simulated,
real, or a recorded log) and nothing about rewards, controllers or files.
Everything a backend must do is five calls::

    state = backend.reset(q0, dq0, seed=0)   # put the arm at rest in q0
    state = backend.step(tau)                # hold joint torques tau for control_dt
    backend.close()                          # release the simulator / socket

plus three read-only properties, :attr:`Backend.n_dof`,
:attr:`Backend.control_dt` and :attr:`Backend.deterministic`.

Everything else that code driving a backend reads from it is named here too,
with a default in :class:`Backend` (so nobody needs ``getattr(..., None)``):
:attr:`Backend.model`, :attr:`Backend.effort_limits`, :meth:`Backend.disable`,
and the read-only facts in :data:`Backend.FACTS` (sensor noise, encoder
resolution, link statistics, ...), which the experiment runner records in a
recording's metadata and a wrapping backend
(:class:`~dynid_env.experiment.safety.SafetySupervisor`) passes through.

Timing contract (read this before pairing torques with states)
---------------------------------------------------------------
``step(tau_k)`` applies ``tau_k`` as a zero-order hold over the interval
``[t_k, t_k + control_dt)`` and returns the state at ``t_{k+1}``:

* ``t, q, dq`` are the encoder readings at ``t_{k+1}``;
* ``tau_measured`` is the joint-torque sensor reading over the interval just
  finished, i.e. the torque under which the arm moved from state ``k`` to
  state ``k + 1``.  It therefore belongs to the state the step *started* from,
  and identification pairs ``(q_k, dq_k, ddq_k)`` with the ``tau_measured``
  returned by ``step(tau_k)`` (this is what
  :func:`dynid_env.experiment.runner.run_experiment` records).

``reset`` returns ``tau_measured`` of zeros: no torque has been applied yet.

This module imports only the standard library, so a third-party backend (or
the network shim of a real robot) can depend on it without numpy.
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass
from typing import Any, ClassVar, Mapping, Sequence

__all__ = ["Backend", "BackendState", "Status", "FACTS", "RECORDED_FACTS", "forward_facts"]


class Status(enum.IntFlag):
    """Status word of a :class:`BackendState` (bit flags, 0 means all is well).

    The same bits travel in the network protocol's status word, so a real
    controller and a simulator report problems the same way.
    """

    OK = 0
    #: at least one commanded torque exceeded the effort limit and was clipped
    TORQUE_SATURATED = 1
    #: a joint position reached or passed its limit
    POSITION_LIMIT = 2
    #: a joint velocity exceeded its limit
    VELOCITY_LIMIT = 4
    #: the backend detected a fault (simulator error, drive fault, lost data)
    FAULT = 8
    #: the data are stale (no fresh sample arrived in time)
    STALE = 16
    #: the drives are disabled (torque off)
    DISABLED = 32
    #: a replayed log has no more samples
    END_OF_DATA = 64


@dataclass(slots=True, eq=False)
class BackendState:
    """What the arm's sensors say at time ``t``.

    Attributes
    ----------
    t : float
        Time in seconds since the last :meth:`Backend.reset`.
    q : array of shape (n_dof,)
        Joint positions as the encoders give them (rad or m), quantised and
        noisy if the backend models that.
    dq : array of shape (n_dof,) or None
        Joint velocities (rad/s), or ``None`` if the backend gives none.
    tau_measured : array of shape (n_dof,)
        Joint-torque sensor reading over the control step that ended at ``t``
        (see the module's timing contract), in N*m.
    status : Status
        Bit flags; :attr:`Status.OK` (0) when nothing is wrong.
    truth : mapping or None
        Ground truth a simulator knows and a real robot does not (noise-free
        state, applied torque, acceleration over the last step, ...); ``None``
        for real robots.  Each backend documents its keys.

    Treat a state as read-only.  (It is not a frozen dataclass because
    backends build one per control step and a frozen ``__init__`` costs a few
    microseconds more; it compares by identity since its fields are arrays.)
    """

    t: float
    q: Sequence[float]
    dq: Sequence[float] | None
    tau_measured: Sequence[float]
    status: Status = Status.OK
    truth: Mapping[str, Any] | None = None


#: Read-only facts a backend may offer (``None`` when it has no such thing), each a
#: documented attribute of :class:`Backend`.  Wrappers forward exactly these.
FACTS: tuple[str, ...] = ("physics_dt", "torque_noise_std", "torque_bias", "position_noise_std", "encoder_counts",
                          "coulomb_eps", "coulomb_eps_per_joint", "velocity_source", "friction_update", "robot", "address",
                          "stats")
#: The facts :func:`~dynid_env.experiment.runner.run_experiment` writes into a recording's metadata.
RECORDED_FACTS: tuple[str, ...] = ("physics_dt", "torque_noise_std", "torque_bias", "position_noise_std",
                                   "encoder_counts", "coulomb_eps_per_joint", "velocity_source", "friction_update")


class Backend(abc.ABC):
    """Base class of every backend (simulated, real or replayed arm).

    Subclasses set the class attribute :attr:`name` (the name users type,
    e.g. ``"pybullet"``), take keyword-only constructor options and implement
    :meth:`reset`, :meth:`step`, :attr:`n_dof` and :attr:`control_dt`.
    Constructors accept a ``model=`` keyword (a robot model, may be ignored)
    so the environment can build any backend the same way.

    A backend is a context manager: ``with make() as backend: ...`` closes it.
    :meth:`close` may be called more than once.
    """

    #: unique name used to select the backend, e.g. ``TorqueArmEnv(backend="pybullet")``
    name: ClassVar[str] = ""

    #: The robot model the backend simulates or was built for (``None``: unknown).  Read
    #: by the environment (limits, spaces), the runner (default controller, metadata) and
    #: the supervisor (limits, holding).
    model: Any = None

    # -- facts (see FACTS); None = the backend has no such thing -----------------------
    #: Simulation time step (s) inside one control period (simulators only).
    physics_dt: Any = None
    #: Standard deviation (N*m) of the simulated torque-sensor noise, scalar or (n_dof,).
    torque_noise_std: Any = None
    #: Constant torque-sensor offset (N*m), scalar or (n_dof,).
    torque_bias: Any = None
    #: Standard deviation (rad) of the simulated encoder noise, scalar or (n_dof,).
    position_noise_std: Any = None
    #: Encoder counts per revolution of the quantised positions.
    encoder_counts: Any = None
    #: Velocity scale (rad/s) of the smoothed Coulomb friction ``tanh(dq / eps)``.
    coulomb_eps: Any = None
    #: The same per joint, shape (n_dof,), as applied (controllers reuse it, see the runner).
    coulomb_eps_per_joint: Any = None
    #: Where ``state.dq`` comes from (``"simulator"``, ``"difference"``, ``"none"``, ...).
    velocity_source: Any = None
    #: How a simulator integrates the joint friction (``"explicit"`` or ``"implicit"``, PyBullet backend).
    friction_update: Any = None
    #: Name of the robot the controller reports (network bridge).
    robot: Any = None
    #: ``(host, port)`` of the controller (network bridge).
    address: Any = None
    #: Counters of the link (datagrams sent, lost, rejected, round-trip times; network bridge).
    stats: Any = None

    FACTS: ClassVar[tuple[str, ...]] = FACTS
    RECORDED_FACTS: ClassVar[tuple[str, ...]] = RECORDED_FACTS

    @property
    @abc.abstractmethod
    def n_dof(self) -> int:
        """Number of actuated joints."""

    @property
    @abc.abstractmethod
    def control_dt(self) -> float:
        """Duration (s) of one :meth:`step`, the control period."""

    @property
    def deterministic(self) -> bool:
        """True if the same seed, start state and torques always give the same states.

        Simulators are; real robots and network bridges are not (Gymnasium's
        ``spec.nondeterministic`` is derived from this).
        """
        return True

    @property
    def effort_limits(self) -> Sequence[float] | None:
        """Torque limits (N*m) the backend saturates commands to, shape (n_dof,); ``None`` if unknown.

        The supervisor clamps to the smaller of these and the model's limits.
        """
        return None

    def disable(self) -> BackendState | None:
        """Switch the drives off (the arm's safe stop); :meth:`reset` re-enables them.

        Returns the state after disabling, or ``None`` for a backend without drives (the
        default, which does nothing).  The supervisor calls it after every stop action.
        """
        return None

    def facts(self) -> dict[str, Any]:
        """The :data:`FACTS` this backend offers (those not ``None``), by name."""
        out = {}
        for fact in FACTS:
            value = getattr(self, fact)
            if value is not None:
                out[fact] = value
        return out

    @abc.abstractmethod
    def reset(self, q0: Sequence[float], dq0: Sequence[float] | None = None, *,
              seed: int | None = None) -> BackendState:
        """Put the arm in state ``(q0, dq0)`` (``dq0`` defaults to zeros), restart time at 0.

        Parameters
        ----------
        q0 : array of shape (n_dof,)
            Joint positions to start from.
        dq0 : array of shape (n_dof,), optional
            Joint velocities to start from (zeros if omitted).
        seed : int, optional
            Re-seeds the sensor-noise generator; ``None`` keeps the current stream.

        Returns
        -------
        BackendState
            The state at ``t = 0`` with ``tau_measured`` of zeros.
        """

    @abc.abstractmethod
    def step(self, tau: Sequence[float]) -> BackendState:
        """Hold joint torques ``tau`` (shape (n_dof,), N*m) for one control period.

        Torques beyond the effort limits are saturated (and flagged with
        :attr:`Status.TORQUE_SATURATED`); a non-finite torque raises
        :class:`~dynid_env.errors.InputError`.  Returns the state one
        :attr:`control_dt` later, see the module's timing contract.
        """

    def close(self) -> None:
        """Release resources (simulator connection, socket).  Idempotent."""

    def __enter__(self) -> "Backend":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        try:
            return f"<{type(self).__name__} name={self.name!r} n_dof={self.n_dof} control_dt={self.control_dt:g}>"
        except Exception:  # a half-constructed backend must still print
            return f"<{type(self).__name__} name={self.name!r}>"


class _Forwarded:
    """A fact of :data:`FACTS` read from the wrapped backend ``obj.backend`` (see :func:`forward_facts`)."""

    def __init__(self, fact: str) -> None:
        self.fact = fact
        self.__doc__ = f"``{fact}`` of the wrapped backend (read-only)."

    def __get__(self, obj, owner=None):
        if obj is None:
            return self
        return getattr(obj.backend, self.fact)

    def __set__(self, obj, value) -> None:
        raise AttributeError(f"{self.fact} is a fact of the wrapped backend; set it there")


def forward_facts(cls: type) -> type:
    """Class decorator for a backend that wraps another in ``self.backend``: every :data:`FACTS` reads through.

    Nothing else is forwarded (never methods such as ``step_reference``, which would
    bypass the wrapper).
    """
    if not (isinstance(cls, type) and issubclass(cls, Backend)):
        raise TypeError(f"forward_facts decorates a Backend subclass, got {cls!r}")
    for fact in FACTS:
        setattr(cls, fact, _Forwarded(fact))
    return cls
