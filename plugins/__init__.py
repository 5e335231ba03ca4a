"""Plugin host of dynid-env: hook specifications, discovery and registries.

Criteria, estimators and backends -- built-in or third-party -- are
contributed through pluggy hooks (:mod:`dynid_env.plugins.hookspecs`) by modules named
in the entry-point group ``dynid``.  A :class:`PluginHost` loads that group on
first use, never on ``import``::

    from dynid_env.plugins import get_host
    host = get_host()
    Cond = host.criteria.get("cond")
    host.criteria.info("cond").dist      # "dynid-env"

Discovery is :mod:`dynid_env.plugins.host`, the registries and their records
:mod:`dynid_env.plugins.registry`.  Importing this package needs only the standard
library and pluggy.  See
``docs/plugins.md``.
"""

from dynid_env.errors import (
    DuplicatePluginError,
    DynIdError,
    PluginError,
    PluginLoadError,
    UnknownPluginError,
)
from dynid_env.plugins.hookspecs import ENTRY_POINT_GROUP, PROJECT_NAME, hookimpl, hookspec
from dynid_env.plugins.host import PluginHost, autoload_enabled
from dynid_env.plugins.registry import (
    BUILTIN_DIST,
    DISABLE_AUTOLOAD_ENV,
    PluginFailure,
    PluginInfo,
    Registry,
    SkippedPlugin,
    get_host,
)

__all__ = [
    "BUILTIN_DIST",
    "DISABLE_AUTOLOAD_ENV",
    "ENTRY_POINT_GROUP",
    "PROJECT_NAME",
    "DuplicatePluginError",
    "DynIdError",
    "PluginError",
    "PluginFailure",
    "PluginHost",
    "PluginInfo",
    "PluginLoadError",
    "Registry",
    "SkippedPlugin",
    "UnknownPluginError",
    "autoload_enabled",
    "get_host",
    "hookimpl",
    "hookspec",
]
