"""Hook specifications of dynid-env (pluggy project name ``"dynid"``).

A plugin is any module or object with functions marked ``@hookimpl`` that is
named by an entry point of the group ``dynid`` in its distribution::

    [project.entry-points.dynid]
    my_plugin = "my_package.dynid_plugin"

Every hook takes no arguments and returns a list; the host collects the lists.
"""

from __future__ import annotations

import pluggy

__all__ = ["PROJECT_NAME", "ENTRY_POINT_GROUP", "hookspec", "hookimpl", "dynid_add_criteria",
    "dynid_add_estimators", "dynid_add_backends", "dynid_add_workspace_constraints"]

PROJECT_NAME = "dynid"
ENTRY_POINT_GROUP = "dynid"

hookspec = pluggy.HookspecMarker(PROJECT_NAME)
hookimpl = pluggy.HookimplMarker(PROJECT_NAME)


@hookspec
def dynid_add_criteria() -> list:
    """Return excitation-design criterion classes to register.

    Each class has a unique string attribute ``name`` (the name users type,
    e.g. ``"cond"``) and follows :class:`dynid_env.plugins.criterion.Criterion`.
    """


@hookspec
def dynid_add_estimators() -> list:
    """Return parameter-estimator classes to register.

    Each class has a unique string attribute ``name`` (e.g. ``"wls"``) and
    follows :class:`dynid_env.plugins.estimator.Estimator` (scikit-learn style).
    """


@hookspec
def dynid_add_backends() -> list:
    """Return robot backend classes (simulated, real or replay) to register.

    Each class has a unique string attribute ``name`` (e.g. ``"pybullet"``)
    and follows :class:`dynid_env.plugins.backend.Backend`.
    """


@hookspec
def dynid_add_workspace_constraints() -> list:
    """Return workspace-constraint classes for the excitation design to register.

    Each class has a unique string attribute ``name`` (e.g. ``"floor"``, the name after
    ``dynid design --constraint``) and follows
    :class:`dynid_env.plugins.workspace.WorkspaceConstraint`: clearances in metres, >= 0 allowed,
    complex-safe in ``q``.
    """
