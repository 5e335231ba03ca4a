"""The base class of workspace constraints (the floor, distances between links, a plugin's own).

A workspace constraint sees joint positions and the robot's kinematic chain, never the
optimiser.  It says where the arm may go as *clearances*: per sample and signal, in metres,

.. math:: c_k(q) \\ge 0 \\quad \\text{is allowed, } c_k(q) < 0 \\text{ violates by } -c_k(q)

(the floor: a link origin's height above the plane; a pair of spheres: their surface distance
minus the minimum).  The design stage (:mod:`dynid_env.design.workspace`) does the rest for every
constraint alike: SLSQP rows at the local minima of each signal on the fine grid, re-located at
every evaluation, Jacobians by a complex step in ``q``, a between-samples allowance from second
differences, and the end point certified with it.  So :meth:`WorkspaceConstraint.clearance` must
be *complex-safe*: built from ``+ - * /``, ``sin``, ``cos``, ``sqrt`` of a sum of squares (not
``abs``, ``np.linalg.norm``, ``maximum`` or ``.real``), and sample ``i`` of the result may depend
on ``q[i]`` only.  :func:`dynid_env.plugins.checks_workspace.check_workspace_constraint` checks
that.

This module imports only the standard library; numpy is imported inside the methods that need it.
"""

from __future__ import annotations

from typing import Any, ClassVar

from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["WorkspaceConstraint", "check_number"]


class WorkspaceConstraint:
    """Base class: subclass, set ``name`` and ``defaults``, implement :meth:`bind` and :meth:`clearance`.

    Class attributes
    ----------------
    name : str
        The name users type (``"floor"``, ``"min_distance"``); unique among registered ones.
    aliases : tuple of str
        Other accepted names.
    defaults : dict
        Keyword-only options and their defaults; ``__init__`` accepts exactly these keys and
        stores them as attributes (an unknown key raises
        :class:`~dynid_env.errors.UnknownOptionError` naming the close match).
    summary : str
        One line for ``dynid plugins``.

    Life cycle
    ----------
    ``c = Cls(**options)`` checks the options; ``c.bind(model)`` is called once with the robot
    model (an object with the chain, e.g. :class:`~dynid_env.model.robot_model.RobotModel`) and
    checks what depends on it (link names), raising :class:`~dynid_env.errors.InputError`
    (the design binds an instance only if it is not bound yet); then ``c.clearance(q)`` is called many times, with real and complex ``q``.
    """

    name: ClassVar[str] = ""
    aliases: ClassVar[tuple] = ()
    defaults: ClassVar[dict] = {}
    summary: ClassVar[str] = ""
    #: the robot model after :meth:`bind` (None before)
    model = None

    def __init__(self, **options: Any) -> None:
        reject_unknown(options, f"workspace constraint {self.name!r}", self.defaults)
        self.options = {**self.defaults, **options}
        for key, value in self.options.items():
            setattr(self, key, value)
        self._validate()

    def _validate(self) -> None:
        """Check option values; subclasses raise :class:`InputError` here."""

    def bind(self, model) -> None:
        """Prepare for ``model``'s chain (resolve link names); called once before :meth:`clearance`."""
        self.model = model

    @property
    def labels(self) -> list[str]:  # pragma: no cover - abstract
        """One name per signal (column of :meth:`clearance`), for messages: ``"link 3 ('elbow')"``."""
        raise NotImplementedError(f"{type(self).__name__} must define labels")

    def clearance(self, q):  # pragma: no cover - abstract
        """Clearances (m) of every signal at every sample, shape (M, len(labels)); >= 0 allowed.

        ``q`` has shape (M, n_dof) and may be complex (complex step); keep it analytic.
        """
        raise NotImplementedError(f"{type(self).__name__} must implement clearance(q)")

    def home_message(self, k: int, value: float) -> str:
        """The error when signal ``k`` has clearance ``value < 0`` at the home posture."""
        return (f"{self.labels[k]} at the home posture violates the {self.name} constraint by {-value:.4g} m; "
                f"choose another home posture or relax the constraint")

    def describe(self) -> dict:
        """JSON-ready record for summary.json and trajectory metadata: the name and the options."""
        return {"name": self.name, **{k: _jsonable(v) for k, v in self.options.items()}}

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        return f"{type(self).__name__}({opts})"


def _jsonable(value):
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return value.tolist()
    if hasattr(value, "to_dict"):
        return value.to_dict()
    return repr(value)


def check_number(value, what: str, *, minimum: float | None = None) -> float:
    """``value`` as a finite float (``>= minimum``), else :class:`InputError` naming ``what``."""
    import math

    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"expected {what} as a number, got {value!r}") from None
    if not math.isfinite(x) or (minimum is not None and x < minimum):
        bound = "" if minimum is None else f" >= {minimum:g}"
        raise InputError(f"expected {what} as a finite number{bound}, got {value!r}")
    return x
