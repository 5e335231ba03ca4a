"""Entry point ``workspace = "dynid_env.design._plugin"``: registers the built-in workspace constraints.

The floor plane and the minimum distances register through the same hook a third-party plugin uses.
"""

from __future__ import annotations

from dynid_env.plugins.hookspecs import hookimpl


@hookimpl
def dynid_add_workspace_constraints():
    from dynid_env.design.collision import MinDistance
    from dynid_env.design.workspace import Floor

    return [Floor, MinDistance]
