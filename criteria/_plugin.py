"""Entry point ``criteria = "dynid_env.criteria._plugin"``: registers the built-in criteria.

The built-ins register through the same hook a third-party plugin uses.
"""

from __future__ import annotations

from dynid_env.plugins.hookspecs import hookimpl


@hookimpl
def dynid_add_criteria():
    from dynid_env.criteria import BUILTIN_CRITERIA

    return list(BUILTIN_CRITERIA)
