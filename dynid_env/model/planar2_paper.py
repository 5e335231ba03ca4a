r"""The paper's closed-form 9-parameter model of the planar 2-DOF arm.

Base parameters (section 4.1 of the paper)::

    p1 = (m1 + m2) d1^2 + m2 d2^2     p2 = m2 d1 d2      p3 = m2 d2^2
    p4 = (m1 + m2) g d1               p5 = m2 g d2
    p6 = Fv1   p7 = Fc1   p8 = Fv2   p9 = Fc2

The regressor is derived here from the Lagrangian of the arm (the printed
matrix is garbled: row 1, column 3 is ``ddq2``, and the Coriolis term is
``-s2 (2 dq1 dq2 + dq2^2)``), so that

.. math::

    M_{11} = p_1 + 2 p_2 c_2,\quad M_{12} = p_3 + p_2 c_2,\quad M_{22} = p_3,

    \tau_1 = p_1 \ddot q_1 + p_2 [c_2 (2\ddot q_1 + \ddot q_2) - s_2 (2\dot q_1 \dot q_2 + \dot q_2^2)]
             + p_3 \ddot q_2 + p_4 s_1 + p_5 s_{12} + p_6 \dot q_1 + p_7\,\mathrm{sgn}\,\dot q_1

    \tau_2 = p_2 (c_2 \ddot q_1 + s_2 \dot q_1^2) + p_3 (\ddot q_1 + \ddot q_2) + p_5 s_{12}
             + p_8 \dot q_2 + p_9\,\mathrm{sgn}\,\dot q_2

For a rigid-body arm whose centres of mass lie on the link axes (``MY1 =
MY2 = 0`` in the standard parameters of :mod:`dynid_env.model.robot_model`), the map from
the standard parameters is, with ``L1`` the distance between the joints,

    p1 = ZZ1 + ZZ2 + M2 L1^2,  p2 = L1 MX2,  p3 = ZZ2,
    p4 = g (MX1 + M2 L1),      p5 = g MX2

(:meth:`Planar2PaperModel.from_standard`).  The paper's set treats ``p2`` and
``p5`` as separate unknowns although both are multiples of ``MX2``; the
numerical base set of :mod:`dynid_env.model.base_parameters` has 10 columns instead
(``MY1``, ``MY2`` included).
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError
from dynid_env.input_checks import as_float_array, check_finite, check_states
from dynid_env.model.contract import ModelSpec
from dynid_env.model.regressor_derivatives import planar2_paper_state_derivatives
from dynid_env.paper_setup import ROBOT as PAPER_ROBOT

__all__ = ["Planar2PaperModel", "PARAM_NAMES", "PARAM_EXPRESSIONS"]

PARAM_NAMES = ["p1", "p2", "p3", "p4", "p5", "p6", "p7", "p8", "p9"]
PARAM_EXPRESSIONS = [
    "(m1+m2)*d1^2 + m2*d2^2", "m2*d1*d2", "m2*d2^2", "(m1+m2)*g*d1", "m2*g*d2", "Fv1", "Fc1", "Fv2", "Fc2",
]


class Planar2PaperModel:
    """The paper's p_b model: ``tau = F(q, dq, ddq) @ p``, 9 parameters.

    It implements :class:`~dynid_env.model.contract.LinearModel`.

    Parameters
    ----------
    g : gravity acceleration used in ``p4``/``p5``, m/s².
    link1_length : distance L1 between joint 1 and joint 2, m (for
        :meth:`from_standard`; 0.30 for the built-in planar2).
    limits : :class:`~dynid_env.model.robot_model.JointLimits` of the arm; None means
        those of the built-in ``planar2`` (loaded when first read).
    theta : p, shape (9,), the model's own parameters; None means those of the built-in
        ``planar2`` (:attr:`theta`, computed when first read).
    name : robot name (:meth:`for_robot` uses the robot's).
    spec : :class:`~dynid_env.model.contract.ModelSpec` when made by
        :func:`~dynid_env.identification.identify.resolve_model`, else None.
    """

    n_dof = 2
    param_names = list(PARAM_NAMES)
    n_params = 9
    expressions = list(PARAM_EXPRESSIONS)

    def __init__(self, *, g: float = 9.81, link1_length: float = 0.30, limits=None, theta=None,
                 name: str = PAPER_ROBOT, spec: ModelSpec | None = None) -> None:
        self.g = float(g)
        self.link1_length = float(link1_length)
        self.name = str(name)
        self.spec = spec
        self._limits = limits
        self._theta = None if theta is None else self._check_theta(theta)

    @property
    def limits(self):
        """:class:`~dynid_env.model.robot_model.JointLimits` of the arm (used by trajectory design)."""
        if self._limits is None:
            from dynid_env.model.robots import load_robot

            self._limits = load_robot(PAPER_ROBOT).limits
        return self._limits

    @limits.setter
    def limits(self, value) -> None:
        self._limits = value

    @property
    def theta(self) -> np.ndarray:
        """p, shape (9,): the arm's own parameters (the built-in planar2's unless given)."""
        if self._theta is None:
            from dynid_env.model.robots import load_robot

            self._theta = Planar2PaperModel.for_robot(load_robot(PAPER_ROBOT)).theta
        return self._theta.copy()

    @staticmethod
    def _check_theta(theta) -> np.ndarray:
        return check_finite(as_float_array(theta, "theta", shape=(9,)), "theta", PARAM_NAMES)

    def regressor(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """``Y`` of shape (M, 2, 9); ``sign_eps > 0`` smooths sgn(dq) as tanh(dq/sign_eps)."""
        q, dq, ddq = check_states(q, dq, ddq, 2, allow_complex=sign_eps > 0)
        q1, q2 = q[:, 0], q[:, 1]
        dq1, dq2 = dq[:, 0], dq[:, 1]
        ddq1, ddq2 = ddq[:, 0], ddq[:, 1]
        s1, s2, c2, s12 = np.sin(q1), np.sin(q2), np.cos(q2), np.sin(q1 + q2)
        sgn = (lambda v: np.tanh(v / sign_eps)) if sign_eps > 0 else np.sign
        Y = np.zeros((q.shape[0], 2, 9), dtype=np.result_type(q, dq, ddq, float))
        Y[:, 0, 0] = ddq1
        Y[:, 0, 1] = c2 * (2 * ddq1 + ddq2) - s2 * (2 * dq1 * dq2 + dq2 ** 2)
        Y[:, 0, 2] = ddq2
        Y[:, 0, 3] = s1
        Y[:, 0, 4] = s12
        Y[:, 0, 5] = dq1
        Y[:, 0, 6] = sgn(dq1)
        Y[:, 1, 1] = c2 * ddq1 + s2 * dq1 ** 2
        Y[:, 1, 2] = ddq1 + ddq2
        Y[:, 1, 4] = s12
        Y[:, 1, 7] = dq2
        Y[:, 1, 8] = sgn(dq2)
        return Y

    def inverse_dynamics(self, q, dq, ddq, theta=None) -> np.ndarray:
        """Torques (M, 2) for parameters ``theta`` = p (9,), default :attr:`theta`."""
        theta = self.theta if theta is None else self._check_theta(theta)
        return self.regressor(q, dq, ddq) @ theta

    def observation_matrix(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Stacked ``W`` of shape (2 M, 9), sample-major."""
        return self.regressor(q, dq, ddq, sign_eps=sign_eps).reshape(-1, 9)

    def regressor_state_derivatives(self, q, dq, ddq, *, sign_eps: float) -> tuple[np.ndarray, np.ndarray]:
        """``Y`` (M, 2, 9) and ``D`` (6, M, 2, 9) in closed form
        (:func:`~dynid_env.model.regressor_derivatives.planar2_paper_state_derivatives`)."""
        q, dq, ddq = check_states(q, dq, ddq, 2)
        return planar2_paper_state_derivatives(q, dq, ddq, sign_eps=sign_eps)

    def from_standard(self, theta, *, param_names=None, atol: float = 1e-12) -> np.ndarray:
        """Map standard parameters of a planar 2R model to p (9,).

        ``theta`` is in the order of :attr:`dynid_env.model.robot_model.RobotModel.param_names`
        (``param_names`` defaults to the 2-joint order without IA/OFF).
        Raises :class:`InputError` if the paper's assumption (centres of mass
        on the link axes: MY1 = MY2 = 0) does not hold.
        """
        if param_names is None:
            param_names = [f"{p}{j}" for j in (1, 2) for p in
                           ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "FV", "FC")]
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (len(param_names),):
            raise InputError(f"expected theta of shape ({len(param_names)},), got {theta.shape}")
        v = dict(zip(param_names, theta))
        if abs(v["MY1"]) > atol or abs(v["MY2"]) > atol:
            raise InputError(
                f"the paper's model assumes centres of mass on the link axes (MY1 = MY2 = 0), "
                f"got MY1={v['MY1']:.3g}, MY2={v['MY2']:.3g}; use the numerical base parameters instead"
            )
        L1, g = self.link1_length, self.g
        return np.array([
            v["ZZ1"] + v["ZZ2"] + v["M2"] * L1 ** 2,
            L1 * v["MX2"],
            v["ZZ2"],
            g * (v["MX1"] + v["M2"] * L1),
            g * v["MX2"],
            v["FV1"], v["FC1"], v["FV2"], v["FC2"],
        ])

    @classmethod
    def for_robot(cls, model, *, spec: ModelSpec | None = None) -> "Planar2PaperModel":
        """The paper model matching a 2-joint :class:`RobotModel`: its L1, gravity, limits, name,
        and its nominal parameters mapped to p as :attr:`theta`.

        Raises :class:`InputError` for other than 2 joints or for centres of mass off the link
        axes (see :meth:`from_standard`)."""
        if model.n_dof != 2:
            raise InputError(f"the paper's model is for 2-joint arms, got {model.n_dof} joints")
        pm = cls(g=float(np.linalg.norm(model.gravity)), link1_length=float(np.linalg.norm(model.joints[1].origin_p[:2])),
                 limits=model.limits, name=model.name, spec=spec)
        pm._theta = pm.from_standard(model.theta, param_names=model.param_names)
        return pm

    @property
    def true_params(self) -> np.ndarray:
        """The same as :attr:`theta` (the older name)."""
        return self.theta
