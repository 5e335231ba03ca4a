"""The plugin host: entry-point discovery and the building of the registries.

How it works (the pytest way, see ``docs/plugins.md``):

1. A :class:`PluginHost` owns one :class:`pluggy.PluginManager` for the project
   ``"dynid"`` with the hook specifications of :mod:`dynid_env.plugins.hookspecs`.
   Constructing it imports nothing.
2. On the first access of a registry (``host.criteria``, ``host.estimators``,
   ``host.backends``) it loads every entry point of the group ``dynid`` that
   :func:`importlib.metadata.entry_points` lists.  Each entry point is loaded
   on its own, inside ``try``; a failure becomes a :class:`PluginFailure` and
   the others keep working.
3. If the environment variable ``DYNID_DISABLE_PLUGIN_AUTOLOAD`` is set (to
   anything but ``""`` or ``"0"``) only the entry points of the distribution
   ``dynid-env`` itself -- the built-ins -- load; third-party ones are listed
   in :attr:`PluginHost.skipped`.
4. A registry is built by calling each implementation of its hook separately,
   so that the class each plugin contributes can be traced back to the entry
   point, distribution and version that provided it (:class:`PluginInfo`),
   and one plugin raising does not hide the others.

The registries it builds and their records are :mod:`dynid_env.plugins.registry`.
"""

from __future__ import annotations

import difflib
import importlib.metadata
import os
import threading
from collections.abc import Callable, Iterable
from typing import Any

import pluggy

from dynid_env.errors import DuplicatePluginError, InputError, PluginLoadError, UnknownPluginError
from dynid_env.plugins import hookspecs
from dynid_env.plugins.registry import (
    BUILTIN_DIST,
    DISABLE_AUTOLOAD_ENV,
    KINDS,
    PluginFailure,
    PluginInfo,
    Registry,
    SkippedPlugin,
    _canonical,
    _chained,
    _duplicate_message,
    get_host,
)

__all__ = ["PluginHost", "autoload_enabled", "get_host"]


def autoload_enabled(environ: dict[str, str] | None = None) -> bool:
    """Whether third-party plugins autoload, from ``DYNID_DISABLE_PLUGIN_AUTOLOAD``.

    Any non-empty value other than ``"0"`` disables autoload (like pytest's
    ``PYTEST_DISABLE_PLUGIN_AUTOLOAD``).
    """
    value = (os.environ if environ is None else environ).get(DISABLE_AUTOLOAD_ENV, "")
    return value.strip() in ("", "0")



class PluginHost:
    """Discovers plugins and builds the criterion, estimator and backend registries.

    Parameters
    ----------
    autoload : bool or None, optional
        Load third-party entry points.  ``None`` (default) reads
        ``DYNID_DISABLE_PLUGIN_AUTOLOAD`` when the host is created.  The
        built-ins (distribution ``dynid-env``) load either way.
    entry_points : iterable of importlib.metadata.EntryPoint, or callable, optional
        Entry points to consider instead of the installed group ``dynid``
        (a callable is called on first use, keeping discovery lazy).  Each
        needs ``name``, ``value``, ``load()`` and ideally ``dist``.

    Notes
    -----
    Nothing is imported when the host is created; entry points load when a
    registry (or :attr:`failures`, :attr:`skipped`) is first accessed.
    """

    def __init__(self, *, autoload: bool | None = None,
                 entry_points: Iterable[Any] | Callable[[], Iterable[Any]] | None = None) -> None:
        self.autoload: bool = autoload_enabled() if autoload is None else bool(autoload)
        self._entry_points = entry_points
        self._pm = pluggy.PluginManager(hookspecs.PROJECT_NAME)
        self._pm.add_hookspecs(hookspecs)
        self._lock = threading.RLock()
        self._loaded = False
        self._load_failures: list[PluginFailure] = []
        self._skipped: list[SkippedPlugin] = []
        # plugin name -> (dist, version)
        self._provenance: dict[str, tuple[str | None, str | None]] = {}
        self._registries: dict[str, Registry] = {}

    # public registries ---------------------------------------------------------
    @property
    def criteria(self) -> Registry:
        """Registry of criterion classes (hook ``dynid_add_criteria``)."""
        return self._registry("criteria")

    @property
    def estimators(self) -> Registry:
        """Registry of estimator classes (hook ``dynid_add_estimators``)."""
        return self._registry("estimators")

    @property
    def backends(self) -> Registry:
        """Registry of backend classes (hook ``dynid_add_backends``)."""
        return self._registry("backends")

    @property
    def workspace_constraints(self) -> Registry:
        """Registry of workspace-constraint classes (hook ``dynid_add_workspace_constraints``)."""
        return self._registry("workspace_constraints")

    def registry(self, kind: str) -> Registry:
        """Registry by attribute name: ``"criteria"``, ``"estimators"``, ``"backends"`` or
        ``"workspace_constraints"``."""
        if kind not in KINDS:
            raise InputError(f"expected one of {', '.join(KINDS)}, got {kind!r}")
        return self._registry(kind)

    @property
    def loaded(self) -> bool:
        """Whether the entry points have been loaded yet."""
        return self._loaded

    @property
    def plugin_manager(self) -> pluggy.PluginManager:
        """The underlying :class:`pluggy.PluginManager` (entry points not loaded by this)."""
        return self._pm

    @property
    def failures(self) -> list[PluginFailure]:
        """Every failure: entry points that did not load, hooks that raised, bad or
        duplicate contributions.  Builds all registries."""
        with self._lock:
            regs = [self._registry(kind) for kind in KINDS]
            out = list(self._load_failures)
            for reg in regs:
                out.extend(f for f in reg.failures if f.kind is not None)
            return out

    @property
    def skipped(self) -> list[SkippedPlugin]:
        """Third-party entry points not loaded because autoload is disabled."""
        self._ensure_loaded()
        return list(self._skipped)

    def distributions(self) -> list[tuple[str, str | None]]:
        """Sorted ``(distribution, version)`` of every loaded plugin (pytest's header line)."""
        self._ensure_loaded()
        return sorted({(d, v) for d, v in self._provenance.values() if d is not None},
                      key=lambda dv: (dv[0], dv[1] or ""))

    def check(self) -> None:
        """Raise :class:`PluginLoadError` (chained to the first one) if anything failed."""
        failures = self.failures
        if failures:
            raise _chained(
                PluginLoadError,
                f"{len(failures)} plugin failure(s): " + "; ".join(f.describe() for f in failures),
                failures[0].error,
            )

    # programmatic registration ------------------------------------------------------
    def register(self, plugin: object, name: str | None = None, *,
                 dist: str | None = None, version: str | None = None) -> str:
        """Register a plugin object or module (with ``@hookimpl`` functions) now.

        Meant for tests, notebooks and applications; installed packages use
        entry points.  Unlike entry points, a bad plugin here raises at once.

        Returns
        -------
        str
            The name the plugin is registered under.

        Raises
        ------
        PluginLoadError
            The name is taken, a hook implementation does not match its
            specification, or the plugin implements an unknown hook.
        """
        with self._lock:
            plugin_name = self._register(plugin, name, dist, version, strict=True)
            self._registries.clear()
            return plugin_name

    def unregister(self, name: str) -> None:
        """Remove a registered plugin by name."""
        with self._lock:
            plugin = self._pm.get_plugin(name)
            if plugin is None:
                raise UnknownPluginError(f"no plugin registered as {name!r}; registered: "
                                         f"{', '.join(sorted(n for n, _ in self._pm.list_name_plugin())) or 'none'}")
            self._pm.unregister(plugin, name=name)
            self._provenance.pop(name, None)
            self._registries.clear()

    # internals -----------------------------------------------------------------
    def _register(self, plugin, name, dist, version, *, strict: bool) -> str | None:
        try:
            plugin_name = self._pm.register(plugin, name=name)
        except (ValueError, pluggy.PluginValidationError) as exc:
            label = name or getattr(plugin, "__name__", repr(plugin))
            err = _chained(PluginLoadError, f"could not register plugin {label!r}: {exc}", exc)
            if strict:
                raise err from exc
            self._load_failures.append(PluginFailure(label, dist, version, err))
            return None
        if plugin_name is None:  # blocked via the plugin manager
            return None
        unknown = [c.name for c in self._pm.get_hookcallers(plugin) or [] if not c.has_spec()]
        if unknown:
            self._pm.unregister(plugin)
            hints = []
            for hook in unknown:
                close = difflib.get_close_matches(hook, [h for _, h in KINDS.values()], n=1)
                hints.append(f"{hook!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            err = PluginLoadError(f"plugin {plugin_name!r} implements "
                                  f"unknown hook(s) {', '.join(hints)}; known hooks: "
                                  f"{', '.join(h for _, h in KINDS.values())}")
            if strict:
                raise err
            self._load_failures.append(PluginFailure(plugin_name, dist, version, err))
            return None
        self._provenance[plugin_name] = (dist, version)
        return plugin_name

    def _ensure_loaded(self) -> None:
        with self._lock:
            if self._loaded:
                return
            # Mark first: a plugin that touches the host while importing must not recurse.
            self._loaded = True
            source = self._entry_points
            if source is None:
                eps = list(importlib.metadata.entry_points(group=hookspecs.ENTRY_POINT_GROUP))
            else:
                eps = list(source() if callable(source) else source)
            # Built-ins first, then third parties by distribution: a stable order
            # makes "first provider" in duplicate messages reproducible.
            eps.sort(key=lambda ep: (not _is_builtin(ep), _dist_name(ep) or "", ep.name))
            for ep in eps:
                self._load_entry_point(ep)

    def _load_entry_point(self, ep) -> None:
        dist, version = _dist_name(ep), _dist_version(ep)
        label = f"{dist}:{ep.name}" if dist else ep.name
        if not self.autoload and not _is_builtin(ep):
            self._skipped.append(SkippedPlugin(label, dist, version, ep.value,
                                               f"{DISABLE_AUTOLOAD_ENV} is set"))
            return
        try:
            plugin = ep.load()
        except Exception as exc:  # any import-time error of a plugin is isolated
            err = _chained(PluginLoadError,
                           f"could not import entry point {ep.name} = {ep.value!r}: "
                           f"{type(exc).__name__}: {exc}", exc)
            self._load_failures.append(PluginFailure(label, dist, version, err))
            return
        self._register(plugin, label, dist, version, strict=False)

    def _registry(self, attr: str) -> Registry:
        with self._lock:
            self._ensure_loaded()
            reg = self._registries.get(attr)
            if reg is None:
                reg = self._build(attr)
                self._registries[attr] = reg
            return reg

    def _build(self, attr: str) -> Registry:
        kind, hook_name = KINDS[attr]
        hook = getattr(self._pm.hook, hook_name)
        entries: dict[str, PluginInfo] = {}
        duplicates: dict[str, list[PluginInfo]] = {}
        failures: list[PluginFailure] = []

        def fail(plugin_name: str, message: str, cause: BaseException | None = None) -> None:
            dist, version = self._provenance.get(plugin_name, (None, None))
            err = PluginLoadError(message) if cause is None else _chained(PluginLoadError, message, cause)
            failures.append(PluginFailure(plugin_name, dist, version, err, kind))

        # Each implementation is called on its own (not via hook()) so that the
        # result is attributable to its plugin and one raising hides no other.
        # pluggy calls the last registered first; we keep registration order.
        for impl in hook.get_hookimpls():
            pname = impl.plugin_name
            if impl.hookwrapper or impl.wrapper:
                fail(pname, f"plugin {pname!r}: hook wrappers are not supported for {hook_name}")
                continue
            try:
                result = impl.function()
            except Exception as exc:
                fail(pname, f"plugin {pname!r}: {hook_name}() raised {type(exc).__name__}: {exc}", exc)
                continue
            if result is None:
                continue
            if not isinstance(result, (list, tuple)):
                fail(pname, f"plugin {pname!r}: {hook_name}() must return a list of classes, "
                            f"got {type(result).__name__}")
                continue
            dist, version = self._provenance.get(pname, (None, None))
            for item in result:
                if not isinstance(item, type):
                    fail(pname, f"plugin {pname!r}: {hook_name}() returned {item!r}, which is not a "
                                f"class; return the {kind} classes themselves, not instances")
                    continue
                name = getattr(item, "name", None)
                if not isinstance(name, str) or not name.strip() or name != name.strip():
                    fail(pname, f"plugin {pname!r}: {kind} class {item.__module__}.{item.__qualname__} "
                                f"needs a non-empty string class attribute `name` without surrounding "
                                f"spaces (the name users type), got {name!r}")
                    continue
                info = PluginInfo(name, item, kind, dist, version, item.__module__, pname)
                if name in duplicates:
                    if all(p.obj is not item for p in duplicates[name]):
                        duplicates[name].append(info)
                    continue
                first = entries.get(name)
                if first is None:
                    entries[name] = info
                elif first.obj is not item:  # the same class re-exported twice is harmless
                    duplicates[name] = [entries.pop(name), info]
        for name, providers in duplicates.items():
            last = providers[-1]
            failures.append(PluginFailure(last.plugin, last.dist, last.version,
                                          DuplicatePluginError(_duplicate_message(kind, name, providers)),
                                          kind))
        return Registry(kind, entries, duplicates=duplicates,
                        failures=list(self._load_failures) + failures, skipped=self._skipped)


def _dist(ep):
    return getattr(ep, "dist", None)


def _dist_name(ep) -> str | None:
    dist = _dist(ep)
    if dist is None:
        return None
    name = getattr(dist, "name", None)
    if name is None:
        metadata = getattr(dist, "metadata", None)
        name = metadata["Name"] if metadata is not None else None
    return name


def _dist_version(ep) -> str | None:
    dist = _dist(ep)
    return None if dist is None else getattr(dist, "version", None)


def _is_builtin(ep) -> bool:
    return _canonical(_dist_name(ep)) == BUILTIN_DIST

