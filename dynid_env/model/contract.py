r"""The written contract of a model that is linear in its dynamic parameters.

Every stage after the model (design, experiment, identification, validation) talks to a model
through :class:`LinearModel` only.  Three classes implement it:

* :class:`~dynid_env.model.robot_model.RobotModel` -- the standard parameters of any serial
  chain (from a URDF, :func:`~dynid_env.model.robots.load_robot`);
* :class:`~dynid_env.model.base_parameters.BaseParameterModel` -- its numerical base parameters;
* :class:`~dynid_env.model.planar2_paper.Planar2PaperModel` -- the paper's 9 parameters of the
  planar 2-DOF arm.

All three have the same members with the same signatures (a test compares them with
:func:`inspect.signature`).  The model is

.. math:: \tau = Y(q, \dot q, \ddot q)\,\theta, \qquad
          \tau \in \mathbb{R}^{M \times n},\; Y \in \mathbb{R}^{M \times n \times N},\;
          \theta \in \mathbb{R}^{N}

with ``M`` samples, ``n = n_dof`` joints and ``N = n_params`` parameters.

How a model was made is data, not something attached later: :class:`ModelSpec` (robot, kind,
tip link) is the declared ``spec`` attribute of each class, set by
:func:`~dynid_env.identification.identify.resolve_model` and written into results as a dict.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from dynid_env.errors import InputError

__all__ = ["LinearModel", "ModelSpec", "MODEL_KINDS"]

#: the kinds of model :func:`~dynid_env.identification.identify.resolve_model` builds
MODEL_KINDS = ("paper", "base", "standard")


@dataclass(frozen=True)
class ModelSpec:
    """How a linear model was resolved, enough to build it again.

    Attributes
    ----------
    robot : str
        Built-in robot name or URDF path, as given to ``resolve_model``.
    kind : str
        One of :data:`MODEL_KINDS`: ``"paper"`` (the paper's 9 parameters), ``"base"``
        (numerical base parameters) or ``"standard"`` (all standard parameters).
    tip_link : str or None
        Last link of the chain, as given (None: the robot's default).
    beyond_tip : str or None
        ``"merge"`` or ``"drop"``: what was done with links beyond ``tip_link``.
    payload : dict or None
        The payload attached to the tip (``load_robot``'s ``payload``).
    """

    robot: str
    kind: str
    tip_link: str | None = None
    beyond_tip: str | None = None
    payload: dict | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.robot, str) or not self.robot:
            raise InputError(f"ModelSpec.robot must be a non-empty string, got {self.robot!r}")
        if self.kind not in MODEL_KINDS:
            raise InputError(f"ModelSpec.kind must be one of {MODEL_KINDS}, got {self.kind!r}")
        if self.tip_link is not None and not isinstance(self.tip_link, str):
            raise InputError(f"ModelSpec.tip_link must be a string or None, got {self.tip_link!r}")

    def to_dict(self) -> dict:
        """``{"robot": ..., "kind": ..., "tip_link": ...}`` (the ``model`` entry of a result JSON), with
        ``beyond_tip`` and ``payload`` when they are set."""
        out = {"robot": self.robot, "kind": self.kind, "tip_link": self.tip_link}
        if self.beyond_tip is not None:
            out["beyond_tip"] = self.beyond_tip
        if self.payload is not None:
            out["payload"] = dict(self.payload)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "ModelSpec":
        """Inverse of :meth:`to_dict`; ``kind`` defaults to ``"paper"`` as in old result files."""
        if not isinstance(d, dict) or "robot" not in d:
            raise InputError(f"expected a model spec dict with a 'robot' key, got {d!r}")
        return cls(robot=str(d["robot"]), kind=d.get("kind", "paper"), tip_link=d.get("tip_link"),
                   beyond_tip=d.get("beyond_tip"), payload=d.get("payload"))


@runtime_checkable
class LinearModel(Protocol):
    r"""A robot model linear in its parameters, as every stage uses it.

    Attributes
    ----------
    name : str
        Robot name (the built-in name or the URDF's robot name).
    n_dof : int
        Number of joints ``n``.
    n_params : int
        Number of parameters ``N``.
    param_names : list of str
        The ``N`` parameter names, in vector order.
    limits : :class:`~dynid_env.model.robot_model.JointLimits`
        Per-joint limits, arrays of shape (n,).
    theta : ndarray, shape (N,)
        The model's own parameter vector: the nominal values of the robot it was built from
        (its URDF's numbers mapped to this parameter set) -- the truth in simulation.
    spec : ModelSpec or None
        How the model was resolved (None when built by hand).
    """

    name: str
    n_dof: int
    n_params: int
    param_names: list[str]
    limits: object
    theta: np.ndarray
    spec: ModelSpec | None

    def regressor(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Regressor ``Y`` of shape (M, n, N) at M states.

        Parameters
        ----------
        q, dq, ddq : array_like, shape (M, n) (a single (n,) state is promoted to M = 1)
        sign_eps : float
            If > 0, ``sign(dq)`` in the Coulomb columns becomes ``tanh(dq / sign_eps)`` (smooth,
            and complex input is then accepted for complex-step differentiation).
        """
        ...

    def observation_matrix(self, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
        """Stacked observation matrix ``W`` of shape (M * n, N), sample-major (rows of sample 0 first)."""
        ...

    def inverse_dynamics(self, q, dq, ddq, theta=None) -> np.ndarray:
        """Joint torques ``Y @ theta`` of shape (M, n); ``theta`` (N,) defaults to :attr:`theta`."""
        ...

    def regressor_state_derivatives(self, q, dq, ddq, *, sign_eps: float) -> tuple[np.ndarray, np.ndarray]:
        """``Y`` (M, n, N) and its state derivatives ``D`` (3n, M, n, N), ``sign_eps > 0``.

        ``D[k*n + j]`` is the derivative with respect to state ``k`` (0 q, 1 dq, 2 ddq) of joint
        ``j`` (see :mod:`dynid_env.model.regressor_derivatives`); used by the trajectory design.
        """
        ...
