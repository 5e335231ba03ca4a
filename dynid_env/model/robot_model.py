"""Robot models that are linear in their dynamic parameters.

The standard parameter vector
-----------------------------
For a chain of ``n_dof`` movable joints, joint ``j`` (1-based) moving link
``j``, the standard parameters are, link after link::

    XXj XYj XZj YYj YZj ZZj   inertia tensor about the origin of frame j, in frame j
    MXj MYj MZj               first moments m_j * c_j (c_j: centre of mass in frame j)
    Mj                        mass
    FVj FCj                   viscous and Coulomb friction of joint j
    [IAj]                     rotor (armature) inertia, if ``rotor_inertia=True``
    [OFFj]                    Coulomb offset, if ``coulomb_offset=True``

i.e. the paper's 12 per link (Khalil's order for the inertia: XX, XY, XZ, YY,
YZ, ZZ; pinocchio orders it XX, XY, YY, XZ, YZ, ZZ -- convert when exchanging
vectors).  :attr:`RobotModel.param_names` exposes this order at run time.

Friction torque of joint j: ``FVj * dq_j + FCj * sign(dq_j) [+ OFFj]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import ClassVar

import numpy as np

from dynid_env.errors import InputError, ShapeError
from dynid_env.input_checks import as_float_array, check_finite, check_limit_values, check_states
from dynid_env.model import compiled_regressor
from dynid_env.model.contract import ModelSpec
from dynid_env.model.regressor import SMALL_BATCH, small_batch_regressor, standard_regressor
from dynid_env.model.regressor_derivatives import generic_state_derivatives
from dynid_env.model.urdf import ChainJoint

__all__ = ["RobotModel", "JointLimits", "INERTIAL_NAMES", "GRAVITY"]

INERTIAL_NAMES = ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")
GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits, arrays of shape (n_dof,); ``inf`` means no limit.

    Units: rad (or m) for ``lower``/``upper``, rad/s, rad/s², N·m (or N).
    """

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    effort: np.ndarray

    FIELDS: ClassVar[tuple[str, ...]] = ("lower", "upper", "velocity", "acceleration", "effort")

    def replaced(self, **overrides) -> "JointLimits":
        """A copy with some fields replaced; scalars are broadcast to every joint."""
        n = self.lower.shape[0]
        new = {}
        for key, value in overrides.items():
            if key not in self.FIELDS:
                raise InputError(f"unknown limit {key!r}; expected one of {', '.join(self.FIELDS)}")
            arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy() if np.ndim(value) == 0 else as_float_array(value, f"limits.{key}", shape=(n,))
            new[key] = arr
        out = replace(self, **new)
        check_limit_values({k: getattr(out, k) for k in self.FIELDS},
                           positive=[k for k in new if k not in ("lower", "upper")])
        return out

    def to_dict(self) -> dict:
        return {k: [None if not np.isfinite(v) else float(v) for v in getattr(self, k)] for k in self.FIELDS}


@dataclass
class RobotModel:
    """A fixed-base serial chain, linear in its standard parameters.

    Build one with :func:`dynid_env.model.robots.load_robot` (a built-in name or a
    URDF path) rather than by hand.

    Attributes
    ----------
    name : robot name.
    joints : the movable joints (:class:`~dynid_env.model.urdf.ChainJoint`), base to tip.
    limits : :class:`JointLimits`.
    theta : nominal standard parameter vector, shape (n_params,), in the
        order of :attr:`param_names` (from the URDF's inertials and
        ``<dynamics damping friction>``).
    gravity : gravity vector in the base frame, m/s².
    urdf_path : the file the model was read from (for simulators).
    gear_ratio : per-joint reduction ratio, or ``None``.
    spec : :class:`~dynid_env.model.contract.ModelSpec` when made by
        :func:`~dynid_env.identification.identify.resolve_model` (kind ``"standard"``), else None.

    It implements :class:`~dynid_env.model.contract.LinearModel`.
    """

    name: str
    joints: list[ChainJoint]
    limits: JointLimits
    gravity: np.ndarray = field(default_factory=lambda: GRAVITY.copy())
    urdf_path: str | None = None
    gear_ratio: np.ndarray | None = None
    rotor_inertia: bool = False
    coulomb_offset: bool = False
    tip_link: str | None = None
    description: str = ""
    metadata: dict = field(default_factory=dict)
    spec: ModelSpec | None = None
    theta: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.gravity = as_float_array(self.gravity, "gravity", shape=(3,))
        self.theta = self._nominal_theta()
        self._prepare()

    # -- names and sizes -------------------------------------------------------
    @property
    def n_dof(self) -> int:
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def link_names(self) -> list[str]:
        return [j.link_name for j in self.joints]

    @property
    def per_joint_names(self) -> tuple[str, ...]:
        return INERTIAL_NAMES + ("FV", "FC") + (("IA",) if self.rotor_inertia else ()) + (("OFF",) if self.coulomb_offset else ())

    @property
    def n_per_joint(self) -> int:
        return len(self.per_joint_names)

    @property
    def param_names(self) -> list[str]:
        """Names of the standard parameters, in vector order (``XX1 ... FC1 XX2 ...``)."""
        return [f"{p}{j + 1}" for j in range(self.n_dof) for p in self.per_joint_names]

    @property
    def n_params(self) -> int:
        return self.n_dof * self.n_per_joint

    @property
    def friction_viscous(self) -> np.ndarray:
        return self.theta[self._col("FV")].copy()

    @property
    def friction_coulomb(self) -> np.ndarray:
        return self.theta[self._col("FC")].copy()

    def _col(self, pname: str) -> np.ndarray:
        k = self.per_joint_names.index(pname)
        return k + self.n_per_joint * np.arange(self.n_dof)

    def inertial_columns(self) -> np.ndarray:
        """Indices of the rigid-body (non-friction, non-actuator) parameters."""
        return np.concatenate([np.arange(10) + self.n_per_joint * j for j in range(self.n_dof)])

    # -- parameters ------------------------------------------------------------
    def _nominal_theta(self) -> np.ndarray:
        theta = np.zeros(self.n_params)
        for j, joint in enumerate(self.joints):
            I = joint.body.inertia_origin()
            mc = joint.body.mass * joint.body.com
            k = j * self.n_per_joint
            theta[k:k + 10] = [I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2], *mc, joint.body.mass]
            theta[k + 10] = joint.damping
            theta[k + 11] = joint.friction
        return theta

    def with_theta(self, theta) -> "RobotModel":
        """A copy whose nominal parameters are ``theta`` (e.g. identified ones)."""
        theta = check_finite(as_float_array(theta, "theta", shape=(self.n_params,)), "theta")
        new = replace(self)
        new.theta = theta.copy()
        return new

    def check_theta(self, theta) -> np.ndarray:
        theta = as_float_array(theta, "theta", shape=(self.n_params,))
        return check_finite(theta, "theta", self.param_names)

    # -- dynamics --------------------------------------------------------------
    def _prepare(self) -> None:
        """Constant per-joint matrices used by the vectorised regressor."""
        self._R0 = np.stack([j.origin_R for j in self.joints])
        self._p0 = np.stack([j.origin_p for j in self.joints])
        K = []
        for j in self.joints:
            a = j.axis
            K.append(np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]]))
        K = np.stack(K)
        self._R0K = self._R0 @ K
        self._R0K2 = self._R0 @ K @ K
        self._axis = np.stack([j.axis for j in self.joints])
        self._prismatic = np.array([j.kind == "prismatic" for j in self.joints])

    def regressor(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        r"""Regressor of the standard parameters, ``Y`` of shape (M, n_dof, n_params).

        .. math:: \tau = Y(q, \dot q, \ddot q)\,\theta

        Parameters
        ----------
        q, dq, ddq : arrays of shape (M, n_dof) (a single (n_dof,) state is
            promoted to M = 1).  Complex input is accepted (complex-step
            differentiation) when ``sign_eps > 0``.
        sign_eps : if > 0, the Coulomb column uses ``tanh(dq / sign_eps)``
            instead of ``sign(dq)`` (a smooth surrogate for optimisation).
        """
        q, dq, ddq = check_states(q, dq, ddq, self.n_dof, allow_complex=sign_eps > 0)
        real = not (np.iscomplexobj(q) or np.iscomplexobj(dq) or np.iscomplexobj(ddq))
        # the compiled kernel if it was built (complex input: complex-step sized imaginary parts only)
        if compiled_regressor.enabled() and (real or compiled_regressor.in_complex_step_regime(q, dq, ddq)):
            return compiled_regressor.compiled_regressor(self, q, dq, ddq, sign_eps=sign_eps)
        if real and q.shape[0] <= SMALL_BATCH:
            return small_batch_regressor(self, q, dq, ddq, sign_eps=sign_eps)
        return standard_regressor(self, q, dq, ddq, sign_eps=sign_eps)

    def inverse_dynamics(self, q, dq, ddq, theta=None) -> np.ndarray:
        """Joint torques ``Y @ theta`` of shape (M, n_dof), friction included.

        ``theta`` (n_params,) defaults to the model's nominal :attr:`theta`.
        """
        theta = self.theta if theta is None else self.check_theta(theta)
        return self.regressor(q, dq, ddq) @ theta

    def regressor_state_derivatives(self, q, dq, ddq, *, sign_eps: float) -> tuple[np.ndarray, np.ndarray]:
        """``Y`` (M, n_dof, n_params) and ``D`` (3 n_dof, M, n_dof, n_params) by complex step
        (:func:`~dynid_env.model.regressor_derivatives.generic_state_derivatives`)."""
        q, dq, ddq = check_states(q, dq, ddq, self.n_dof)
        return generic_state_derivatives(self, q, dq, ddq, sign_eps=sign_eps)

    def observation_matrix(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Stacked observation matrix ``W`` of shape (M * n_dof, n_params), sample-major."""
        Y = self.regressor(q, dq, ddq, sign_eps=sign_eps)
        return Y.reshape(-1, Y.shape[-1])

    def mass_matrix(self, q, theta=None) -> np.ndarray:
        """Joint-space inertia matrix M(q), shape (M, n_dof, n_dof), from the regressor."""
        theta = self.theta if theta is None else self.check_theta(theta)
        q = np.atleast_2d(as_float_array(q, "q"))
        if q.shape[-1] != self.n_dof:
            raise ShapeError(f"expected q of shape (M, {self.n_dof}), got {q.shape}")
        m, n = q.shape[0], self.n_dof
        # Y is linear in ddq at fixed (q, dq): column k of M(q) is tau(q, 0, e_k) - tau(q, 0, 0);
        # the difference removes gravity and any constant (offset) term.
        Qn = np.repeat(q, n, axis=0)
        E = np.tile(np.eye(n), (m, 1))
        zero = np.zeros_like(Qn)
        Y = self.regressor(Qn, zero, E) - self.regressor(Qn, zero, zero)
        return (Y @ theta).reshape(m, n, n).transpose(0, 2, 1)

    def forward_dynamics(self, q, dq, tau, theta=None) -> np.ndarray:
        """Joint accelerations solving ``M(q) ddq + h(q, dq) = tau``, shape (M, n_dof)."""
        theta = self.theta if theta is None else self.check_theta(theta)
        q, dq, tau = check_states(q, dq, tau, self.n_dof)
        h = self.regressor(q, dq, np.zeros_like(q)) @ theta
        return np.linalg.solve(self.mass_matrix(q, theta), (tau - h)[..., None])[..., 0]

    def summary(self) -> str:
        """A human-readable table of joints and nominal parameters."""
        lines = [f"robot {self.name!r}: {self.n_dof} joints, {self.n_params} standard parameters"]
        lim = self.limits
        for j, joint in enumerate(self.joints):
            lines.append(
                f"  joint {j + 1} {joint.name!r} ({joint.kind}) -> link {joint.link_name!r}: "
                f"q in [{lim.lower[j]:.3g}, {lim.upper[j]:.3g}], |dq| <= {lim.velocity[j]:.3g}, "
                f"|ddq| <= {lim.acceleration[j]:.3g}, |tau| <= {lim.effort[j]:.3g}"
            )
        return "\n".join(lines)
