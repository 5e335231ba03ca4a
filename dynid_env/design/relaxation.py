"""The relaxation a design searches with first: which criterion, and the screening it gets.

A criterion may name an easier criterion of the same shape (:meth:`Criterion.relaxation
<dynid_env.plugins.criterion.Criterion.relaxation>`; F2's is the ridge-relaxed
:class:`~dynid_env.criteria.d_optimality.RidgeDOptimality`).  With one, each start screens
:data:`RELAXED_SCREEN` candidates with it, converges the :data:`RELAXED_FINALISTS` best shortlisted
points through the first continuation stage with it, and the criterion itself finishes the
better one (:func:`~dynid_env.design.optimizer.design_trajectory`, docs/design.md).
"""

from __future__ import annotations

from dynid_env.design.results import resolve_criterion
from dynid_env.errors import InputError

__all__ = ["resolve_relaxation", "relaxed_phase", "DEFAULT_SCREEN", "RELAXED_SCREEN", "RELAXED_FINALISTS"]

#: random candidates each start screens, without and with a relaxation (see design_trajectory)
DEFAULT_SCREEN, RELAXED_SCREEN = 32, 64
#: shortlisted points converged on the first stage, with a relaxation
RELAXED_FINALISTS = 2


def resolve_relaxation(relax, crit, form, Sigma, *, host=None):
    """The criterion of the search's first stage (:func:`design_trajectory`'s ``relax``), or None.

    It must pose a problem of ``crit``'s shape: the same auxiliary variables and constraints."""
    if relax is None:
        return None
    if isinstance(relax, str) and relax == "auto":
        relaxed = crit.relaxation()
        if relaxed is None:
            return None
    elif isinstance(relax, bool):
        raise InputError(f"expected relax 'auto', None or a criterion (a name, class or instance), got {relax!r}")
    else:
        relaxed = resolve_criterion(relax, None, host=host)
    rform = relaxed.formulation(Sigma=Sigma if relaxed.needs_sigma else None)
    if int(rform.n_aux) != int(form.n_aux):
        raise InputError(f"the relaxation {relaxed.name!r} of criterion {crit.name!r} has {rform.n_aux} auxiliary "
                         f"variables, the criterion {form.n_aux}; a relaxation must pose a problem of the same shape")
    return relaxed


def relaxed_phase(relaxed) -> str:
    """The ``phase`` of a :class:`~dynid_env.design.results.DesignProgress` while the search runs on the
    relaxation (its objective is the relaxation's value, not the criterion's)."""
    return f"relaxed ({relaxed.name})"
