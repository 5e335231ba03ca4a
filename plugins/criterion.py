"""The base class of excitation-design criteria, and the formulation hook.

A criterion sees matrices, never robots: the stacked observation matrix ``W``
(shape ``(M*n_dof, N_b)``, rows sample-major) and optionally the noise
covariance ``Sigma`` (1-D per-row variances of length ``W.shape[0]`` or a 2-D
``(rows, rows)`` matrix).  **Lower is better** for every criterion.

An optimizer does not call :meth:`Criterion.evaluate` directly during the
search; it asks for :meth:`Criterion.formulation`, a :class:`Formulation`
holding an objective, optional auxiliary variables and optional constraints
``g(W, aux) >= 0``.  The default formulation minimises ``evaluate`` with no
extras; F4 (min cond s.t. F2 <= omega2) adds a constraint and F3 (goal
attainment) adds the auxiliary variable gamma.  The optimizer therefore needs
no special case for any criterion.

This module imports only the standard library; numpy is imported inside the
methods that need it.
"""

from __future__ import annotations

from typing import Any, ClassVar

from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["Criterion", "Formulation", "RankOneRows", "check_option"]


class Criterion:
    """Base class: subclass, set ``name``, ``defaults`` and implement :meth:`evaluate`.

    Class attributes
    ----------------
    name : str
        The name users type (``"cond"``).  Unique among registered criteria.
    aliases : tuple of str
        Other accepted names (``("F1",)``).
    defaults : dict
        Keyword-only hyperparameters and their default values.  ``__init__``
        accepts exactly these keys; an unknown key raises
        :class:`~dynid_env.errors.UnknownOptionError` naming the close match.
    needs_sigma : bool
        ``True`` when the value depends on ``Sigma`` (statistical criteria).
        When ``Sigma`` is ``None`` such criteria use the identity.

    Rules every subclass follows
    ----------------------------
    * ``evaluate(W, Sigma=...)`` returns a Python float, lower is better.
    * It never returns NaN: a rank-deficient ``W`` (``sigma_min <= 1e-14 sigma_max``
      or a non-positive-definite information matrix) gives ``+inf``; bad input
      (wrong shape, NaN in ``W``) raises :class:`~dynid_env.errors.InputError`.
    * ``gradient`` returns ``dF/dW`` with ``W``'s shape, or ``None`` when no
      analytic gradient exists (the optimizer then uses finite differences).
    """

    name: ClassVar[str] = ""
    aliases: ClassVar[tuple] = ()
    defaults: ClassVar[dict] = {}
    needs_sigma: ClassVar[bool] = False
    summary: ClassVar[str] = ""

    def __init__(self, **options: Any) -> None:
        reject_unknown(options, f"criterion {self.name!r}", self.defaults)
        self.options = {**self.defaults, **options}
        for key, value in self.options.items():
            setattr(self, key, value)
        self._validate()

    def _validate(self) -> None:
        """Check hyperparameter values; subclasses raise :class:`InputError` here."""

    def evaluate(self, W, *, Sigma=None) -> float:  # pragma: no cover - abstract
        raise NotImplementedError(f"{type(self).__name__} must implement evaluate(W, *, Sigma=None)")

    def gradient(self, W, *, Sigma=None):
        """``dF/dW`` (same shape as ``W``) or ``None`` when not available."""
        return None

    def relaxation(self) -> "Criterion | None":
        """An easier criterion for the first search stage of an excitation design, or None (default).

        :func:`~dynid_env.design.optimizer.design_trajectory` (``relax="auto"``) screens its
        random candidates with it, runs the first continuation stage on it and finishes with
        this criterion; it must pose a problem of the same shape (the same number of auxiliary
        variables and constraints).  :class:`~dynid_env.criteria.d_optimality.DOptimality`
        returns a ridge-relaxed F2 (docs/design.md).
        """
        return None

    def formulation(self, *, Sigma=None) -> "Formulation":
        """The optimisation problem this criterion poses (default: minimise :meth:`evaluate`)."""
        return Formulation(self, Sigma=Sigma)

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in self.options.items())
        return f"{type(self).__name__}({opts})"


class RankOneRows:
    """A stack of rank-one matrices ``J[i] = coef[i] * outer(left[index[i]], right[index[i]])``.

    ``left`` has shape ``(n_unique, rows)``, ``right`` ``(n_unique, N_b)``;
    ``index`` (default ``range(n_unique)``) and ``coef`` (default 1) let several
    output rows share one direction (the upper and lower eigenvalue bounds of
    an epigraph differ only in sign).  A formulation may return it instead of a
    dense ``(n, rows, N_b)`` Jacobian; the optimizer then chains it through
    dW/dz once per unique direction, without forming the dense array.
    """

    def __init__(self, left, right, *, index=None, coef=None) -> None:
        import numpy as np

        self.left, self.right = np.asarray(left, dtype=float), np.asarray(right, dtype=float)
        n = self.left.shape[0]
        self.index = np.arange(n) if index is None else np.asarray(index, dtype=int)
        self.coef = np.ones(self.index.shape[0]) if coef is None else np.asarray(coef, dtype=float)

    def dense(self):
        import numpy as np

        unique = np.einsum("ir,ic->irc", self.left, self.right)
        return unique[self.index] * self.coef[:, None, None]

    def __len__(self) -> int:
        return int(self.index.shape[0])


class Formulation:
    """What an optimizer minimises for a criterion, over ``(W(x), aux)``.

    The decision vector of the optimizer is ``[x, aux]``: ``x`` parametrises
    the trajectory (hence ``W``), ``aux`` are this formulation's auxiliary
    variables (``n_aux`` of them, e.g. gamma of goal attainment).

    * ``objective(W, aux) -> float`` and ``objective_gradient(W, aux) ->
      (dF/dW, dF/daux)`` (or ``None``),
    * ``constraints(W, aux) -> array (n_constraints,)``, feasible when every
      entry is ``>= 0``, and ``constraints_jacobian(W, aux) -> (dg/dW of shape
      (n_constraints, *W.shape) -- or a :class:`RankOneRows`, or a list of such
      blocks stacked in order -- , dg/daux of shape (n_constraints, n_aux))``.

    The base implementation wraps a plain criterion: objective =
    ``criterion.evaluate``, no auxiliary variables, no constraints.
    """

    n_aux: int = 0
    aux_names: tuple = ()
    constraint_names: tuple = ()

    def __init__(self, criterion: Criterion, *, Sigma=None) -> None:
        self.criterion = criterion
        self.Sigma = Sigma

    @property
    def n_constraints(self) -> int:
        return len(self.constraint_names)

    def initial_aux(self, W):
        """Starting values of the auxiliary variables for a starting ``W`` (shape (n_aux,))."""
        import numpy as np

        return np.zeros(self.n_aux)

    def aux_bounds(self):
        """``(lower, upper)`` per auxiliary variable (``None`` = unbounded)."""
        return [(None, None)] * self.n_aux

    def objective(self, W, aux) -> float:
        return self.criterion.evaluate(W, Sigma=self.Sigma)

    def objective_gradient(self, W, aux):
        import numpy as np

        g = self.criterion.gradient(W, Sigma=self.Sigma)
        if g is None or g is NotImplemented:
            return None
        return g, np.zeros(self.n_aux)

    def constraints(self, W, aux):
        import numpy as np

        return np.zeros(0)

    def constraints_jacobian(self, W, aux):
        import numpy as np

        return np.zeros((0,) + tuple(np.shape(W))), np.zeros((0, self.n_aux))

    def report(self, W, aux) -> dict:
        """The user-facing constraints at ``(W, aux)`` by name (``>= 0`` means met).

        Rows that only exist because of a reformulation (e.g. eigenvalue bounds
        of an epigraph) are left out; the optimizer declares a start feasible
        when every reported value is ``>= -tol``.
        """
        vals = self.constraints(W, aux)
        return {name: float(v) for name, v in zip(self.constraint_names, vals)}


def check_option(cond: bool, message: str) -> None:
    """Raise :class:`InputError` with ``message`` unless ``cond`` holds (for ``_validate``)."""
    if not cond:
        raise InputError(message)
