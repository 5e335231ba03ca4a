"""Plugin registries: what the plugin host found, by name, with provenance and failures.

This module holds the records and the lookup side -- :class:`Registry` (one per kind: criteria,
estimators, backends, workspace constraints), :class:`PluginInfo`, :class:`PluginFailure`, :class:`SkippedPlugin`, the
"did you mean" and duplicate messages -- and the process-wide default host (:func:`get_host`).
Discovery (entry points, autoload, pluggy) is :mod:`dynid_env.plugins.host`; its public names
(:class:`~dynid_env.plugins.host.PluginHost`, :func:`~dynid_env.plugins.host.autoload_enabled`)
stay importable from here too.

Duplicate names: when two plugins contribute *different* classes under one
name, that name is ambiguous.  It is removed from the registry, recorded as a
failure, and asking for it raises :class:`DuplicatePluginError` naming both
providers; every other name keeps working.  (pytest refuses a second plugin
of the same name too; we only refuse the clashing name, not the whole
registry, so that one bad third-party package cannot break the built-ins.)
"""

from __future__ import annotations

import difflib
import re
import threading
import traceback
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

from dynid_env.errors import DuplicatePluginError, InputError, UnknownPluginError

if TYPE_CHECKING:
    from dynid_env.plugins.host import PluginHost

__all__ = [
    "BUILTIN_DIST", "DISABLE_AUTOLOAD_ENV", "KINDS", "PluginFailure", "PluginHost", "PluginInfo", "Registry",
    "SkippedPlugin", "autoload_enabled", "get_host",
]

#: Environment variable that turns third-party autoload off (built-ins still load).
DISABLE_AUTOLOAD_ENV = "DYNID_DISABLE_PLUGIN_AUTOLOAD"

#: The distribution whose entry points are the built-ins.
BUILTIN_DIST = "dynid-env"

#: registry attribute -> (kind as written in messages, hook name)
KINDS: dict[str, tuple[str, str]] = {
    "criteria": ("criterion", "dynid_add_criteria"),
    "estimators": ("estimator", "dynid_add_estimators"),
    "backends": ("backend", "dynid_add_backends"),
    "workspace_constraints": ("workspace constraint", "dynid_add_workspace_constraints"),
}

#: names defined in :mod:`dynid_env.plugins.host`, importable from here as before the split
_HOST_NAMES = ("PluginHost", "autoload_enabled")


def __getattr__(name: str):
    # Lazy, because host imports this module: an eager import at the top would be circular.
    if name in _HOST_NAMES:
        from dynid_env.plugins import host

        return getattr(host, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _canonical(dist_name: str | None) -> str | None:
    # PEP 503 normalisation, so "dynid_env" and "Dynid-Env" both mean the built-ins.
    return None if dist_name is None else re.sub(r"[-_.]+", "-", dist_name).lower()



# -- records --------------------------------------------------------------------------
@dataclass(frozen=True)
class PluginInfo:
    """Where one registered class comes from.

    Attributes
    ----------
    name : str
        The name users type (the class attribute ``name``).
    obj : type
        The class itself.
    kind : str
        ``"criterion"``, ``"estimator"`` or ``"backend"``.
    dist, version : str or None
        Distribution and version that provide it (``"dynid-env"`` for the
        built-ins); ``None`` for plugins registered at run time without them.
    module : str
        Module that defines the class.
    plugin : str
        Name of the registered plugin (``"<dist>:<entry point>"`` for entry
        points, or the name given to :meth:`PluginHost.register`).
    """

    name: str
    obj: type
    kind: str
    dist: str | None
    version: str | None
    module: str
    plugin: str

    @property
    def builtin(self) -> bool:
        """True if the class comes from dynid-env itself."""
        return _canonical(self.dist) == BUILTIN_DIST

    @property
    def provider(self) -> str:
        """Human-readable provider, e.g. ``"acme-dynid 0.3 (acme.plugin)"``."""
        return f"{_dist_label(self.dist, self.version)} ({self.module})"

    @property
    def aliases(self) -> tuple[str, ...]:
        """Other names the class answers to (its class attribute ``aliases``, e.g. ``("F1",)``)."""
        raw = getattr(self.obj, "aliases", ()) or ()
        return tuple(a for a in ((raw,) if isinstance(raw, str) else raw) if isinstance(a, str) and a)

    @property
    def summary(self) -> str:
        """One line about the class: its ``summary`` attribute, else the first docstring line."""
        text = getattr(self.obj, "summary", None)
        if not (isinstance(text, str) and text.strip()):
            text = (self.obj.__doc__ or "").strip().splitlines()[0] if (self.obj.__doc__ or "").strip() else ""
        return text.strip()


@dataclass(frozen=True)
class PluginFailure:
    """A plugin (or one of its contributions) that could not be used.

    Attributes
    ----------
    name : str
        Plugin name (``"<dist>:<entry point>"`` or the registered name).
    dist, version : str or None
        Providing distribution, if known.
    error : PluginLoadError or DuplicatePluginError
        What went wrong; for import and hook errors the original exception is
        chained as ``error.__cause__``.
    kind : str or None
        The registry concerned (``"criterion"``, ...) or ``None`` when the
        plugin did not load at all (so it may have provided anything).
    """

    name: str
    dist: str | None
    version: str | None
    error: BaseException
    kind: str | None = None

    def describe(self) -> str:
        """One line: plugin, provider and error."""
        return f"{self.name} ({_dist_label(self.dist, self.version)}): {self.error}"

    def format_traceback(self) -> str:
        """The full chained traceback, for ``dynid plugins --verbose``."""
        return "".join(traceback.format_exception(self.error))


@dataclass(frozen=True)
class SkippedPlugin:
    """A third-party entry point not loaded because autoload is disabled."""

    name: str
    dist: str | None
    version: str | None
    value: str
    reason: str


def _dist_label(dist: str | None, version: str | None) -> str:
    if dist is None:
        return "registered at run time"
    return f"{dist} {version}" if version else dist


def _chained(error_cls: type[Exception], message: str, cause: BaseException) -> Exception:
    err = error_cls(message)
    err.__cause__ = cause
    return err



# -- registry --------------------------------------------------------------------------
class Registry:
    """The classes of one kind (criteria, estimators or backends), by name.

    A snapshot built by :class:`PluginHost`; it does not change afterwards
    (:meth:`PluginHost.register` makes the host build a new one).

    Iterating yields names in sorted order; ``name in registry`` tests them.
    """

    def __init__(self, kind: str, entries: dict[str, PluginInfo], *,
                 duplicates: dict[str, list[PluginInfo]] | None = None,
                 failures: Iterable[PluginFailure] = (),
                 skipped: Iterable[SkippedPlugin] = ()) -> None:
        self.kind = kind
        self._entries = dict(sorted(entries.items()))
        self._duplicates = dict(duplicates or {})
        # Aliases, matched case-insensitively ("f1" finds F1).  Names win over aliases; an alias
        # claimed by two classes, or equal to another class's name, is a clash: reported by
        # `dynid plugins`, and refused at lookup when it is not also a name.
        claims: dict[str, list[PluginInfo]] = {}
        for info in self._entries.values():
            for alias in info.aliases:
                if alias != info.name:
                    claims.setdefault(alias.lower(), []).append(info)
        names_lower = {n.lower(): n for n in self._entries}
        self._aliases: dict[str, PluginInfo] = {}
        #: alias (lower case) -> the records that claim it, for every alias that is not unique
        self.alias_clashes: dict[str, list[PluginInfo]] = {}
        for alias, infos in sorted(claims.items()):
            owner = names_lower.get(alias)
            if len({id(i.obj) for i in infos}) > 1 or (owner is not None and all(i.name != owner for i in infos)):
                self.alias_clashes[alias] = infos + ([self._entries[owner]] if owner is not None else [])
            else:
                self._aliases[alias] = infos[0]
        #: Failures that concern this registry (its hook, or plugins that did not load).
        self.failures: list[PluginFailure] = list(failures)
        self._skipped = list(skipped)

    # lookups -----------------------------------------------------------------
    def get(self, name: str) -> type:
        """Return the class registered as ``name``.

        Raises
        ------
        UnknownPluginError
            No such name; the message suggests close names, lists all of them
            and mentions plugins that failed to load.
        DuplicatePluginError
            Two plugins provide different classes under ``name``.
        """
        return self.info(name).obj

    def info(self, name: str) -> PluginInfo:
        """Return the :class:`PluginInfo` (class and provenance) of ``name``."""
        if not isinstance(name, str):
            raise InputError(f"expected a {self.kind} name (str), got {type(name).__name__} {name!r}")
        entry = self._entries.get(name)
        if entry is not None:
            return entry
        if name in self._duplicates:
            raise self._duplicate_error(name)
        entry = self._aliases.get(name.lower())
        if entry is not None:
            return entry
        if name.lower() in self.alias_clashes:
            raise DuplicatePluginError(_alias_clash_message(self.kind, name, self.alias_clashes[name.lower()]))
        raise self._unknown_error(name)

    def resolve(self, name: str) -> str:
        """The registered name that ``name`` (a name or an alias) stands for."""
        return self.info(name).name

    def names(self) -> list[str]:
        """Sorted names of the usable classes (ambiguous duplicates excluded)."""
        return list(self._entries)

    def items(self) -> list[tuple[str, type]]:
        """Sorted ``(name, class)`` pairs."""
        return [(name, info.obj) for name, info in self._entries.items()]

    def infos(self) -> list[PluginInfo]:
        """Sorted :class:`PluginInfo` records."""
        return list(self._entries.values())

    def __contains__(self, name: object) -> bool:
        return name in self._entries or (isinstance(name, str) and name.lower() in self._aliases)

    def __iter__(self) -> Iterator[str]:
        return iter(list(self._entries))

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"<Registry of {len(self)} {self.kind} plugin(s): {', '.join(self._entries) or 'none'}>"

    # messages ----------------------------------------------------------------
    def _duplicate_error(self, name: str) -> DuplicatePluginError:
        return DuplicatePluginError(_duplicate_message(self.kind, name, self._duplicates[name]))

    def _unknown_error(self, name: str) -> UnknownPluginError:
        known = list(self._entries) + list(self._duplicates)
        first = f"unknown {self.kind} {name!r}"
        spelled = {a.lower(): a for i in self._aliases.values() for a in i.aliases}
        suggestion = _closest(name, known + [spelled[a] for a in self._aliases])
        first += f"; did you mean {suggestion!r}?" if suggestion else "."
        parts = [first]
        if known:
            parts.append(f"Available: {', '.join(sorted(known))}.")
        else:
            parts.append(f"No {self.kind} plugins are registered.")
        relevant = [f for f in self.failures if f.kind in (None, self.kind)]
        if relevant:
            parts.append(
                f"{len(relevant)} plugin(s) failed and may have provided it: "
                + "; ".join(f.describe() for f in relevant)
                + " (run `dynid plugins --verbose` for tracebacks)."
            )
        if self._skipped:
            parts.append(
                f"Third-party autoload is disabled by {DISABLE_AUTOLOAD_ENV}; not loaded: "
                + ", ".join(f"{s.name} ({_dist_label(s.dist, s.version)})" for s in self._skipped)
                + "."
            )
        err = UnknownPluginError(" ".join(parts))
        if len(relevant) == 1:
            # One candidate culprit: chain it so the traceback shows its cause.
            err.__cause__ = relevant[0].error
        return err


def _closest(name: str, known: list[str]) -> str | None:
    lowered = {k.lower(): k for k in known}
    if name.lower() in lowered:
        return lowered[name.lower()]
    matches = difflib.get_close_matches(name.lower(), list(lowered), n=1, cutoff=0.6)
    return lowered[matches[0]] if matches else None


def _alias_clash_message(kind: str, alias: str, providers: list[PluginInfo]) -> str:
    listed = " and ".join(f"{p.name!r} ({p.obj.__qualname__} from {p.provider})" for p in providers)
    return (f"{kind} alias {alias!r} is ambiguous: claimed by {listed}; use the plugin's own name "
            f"instead of the alias")


def _duplicate_message(kind: str, name: str, providers: list[PluginInfo]) -> str:
    listed = " and ".join(f"{p.obj.__qualname__} from {p.provider} [plugin {p.plugin}]" for p in providers)
    return (f"{kind} name {name!r} is provided by more than one plugin: {listed}; "
            f"uninstall one of them or ask its author to rename it")


# -- the default host -------------------------------------------------------------------
# Kept here, not in host.py: ``registry._default_host`` is what tests (and applications) patch.
_default_host: PluginHost | None = None
_default_lock = threading.Lock()


def get_host() -> PluginHost:
    """The process-wide default :class:`PluginHost`, created on first call.

    Library code looks plugins up through it (``get_host().criteria.get("cond")``);
    tests make their own :class:`PluginHost` or monkeypatch this function.
    """
    from dynid_env.plugins.host import PluginHost

    global _default_host
    with _default_lock:
        if _default_host is None:
            _default_host = PluginHost()
        return _default_host

