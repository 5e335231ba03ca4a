"""What produced a result besides the suite: package versions and the code of every plugin used.

:func:`environment` describes the running process: the versions of ``dynid-env``, numpy,
scipy and pybullet, and for each criterion and estimator the suite uses, its distribution,
version, module and a SHA-256 of the source file that defines its class
(:func:`inspect.getsourcefile`), so that editing an estimator changes the fingerprint even
when nobody bumps its version.  :func:`environment_id` hashes it; every cell record carries the
id of the environment that computed it, and ``suite.json`` keeps the details of every id, so a
report can say which results came from which code.
"""

from __future__ import annotations

import hashlib
import inspect
import json
from importlib.metadata import PackageNotFoundError, version

__all__ = ["PACKAGES", "environment", "environment_id", "environment_changes", "worker_environment_id"]

#: the packages whose versions are part of a run's fingerprint
PACKAGES = ("dynid-env", "numpy", "scipy", "pybullet")

_WORKER: dict = {}  # per process: (spec fingerprint, id(host)) -> (host, id, environment)


def _package_version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def _code_hash(cls) -> tuple[str | None, str | None]:
    try:
        path = inspect.getsourcefile(cls)
    except TypeError:  # a C class, or a module not in sys.modules (loaded by hand)
        path = None
    if not path:  # the file its methods were compiled from
        codes = [v.__code__ for v in vars(cls).values() if hasattr(v, "__code__")]
        path = codes[0].co_filename if codes else None
    if not path:
        return None, None
    try:
        with open(path, "rb") as fh:
            return path, hashlib.sha256(fh.read()).hexdigest()[:16]
    except OSError:
        return path, None


def environment(spec, host=None) -> dict:
    """Package versions and, per used criterion / estimator, ``dist``, ``version``, ``module``
    and ``code`` (hash of its defining source file)."""
    if host is None:
        from dynid_env.plugins import get_host

        host = get_host()
    plugins: dict = {"criteria": {}, "estimators": {}}
    for kind, choices in (("criteria", spec.criteria), ("estimators", spec.estimators)):
        reg = getattr(host, kind)
        for choice in choices:
            if choice.name in plugins[kind]:
                continue
            try:
                info = reg.info(choice.name)
            except Exception as exc:  # noqa: BLE001 - an unknown plugin fails its cells; say so here
                plugins[kind][choice.name] = {"error": f"{type(exc).__name__}: {exc}"}
                continue
            path, code = _code_hash(info.obj)
            plugins[kind][choice.name] = {"dist": info.dist, "version": info.version,
                                          "module": info.obj.__module__, "source": path, "code": code}
    return {"packages": {name: _package_version(name) for name in PACKAGES}, "plugins": plugins}


def environment_id(env: dict) -> str:
    """A short stable hash of :func:`environment` (the source paths are left out: moving a
    checkout does not change the code)."""
    slim = {"packages": env["packages"],
            "plugins": {kind: {name: {k: v for k, v in d.items() if k != "source"} for name, d in items.items()}
                        for kind, items in env["plugins"].items()}}
    return hashlib.sha256(json.dumps(slim, sort_keys=True).encode()).hexdigest()[:12]


def worker_environment_id(spec) -> tuple[str, dict]:
    """``(id, environment)`` of this process for ``spec`` (computed once per process)."""
    from dynid_env.plugins import get_host

    host = get_host()
    key = (spec.fingerprint(), id(host))
    hit = _WORKER.get(key)
    if hit is None or hit[0] is not host:  # a new host (a test's) may reuse an old id
        env = environment(spec, host)
        hit = _WORKER[key] = (host, environment_id(env), env)
    return hit[1], hit[2]


def environment_changes(old: dict, new: dict) -> list[str]:
    """One phrase per difference between two environments, e.g.
    ``"estimator 'wls': version 0.1.0 -> 0.2.0, code changed (.../weighted_least_squares.py)"``."""
    changes = []
    for name in sorted(set(old.get("packages", {})) | set(new.get("packages", {}))):
        a, b = old.get("packages", {}).get(name), new.get("packages", {}).get(name)
        if a != b:
            changes.append(f"package {name}: {a} -> {b}")
    for kind, word in (("criteria", "criterion"), ("estimators", "estimator")):
        oa, na = old.get("plugins", {}).get(kind, {}), new.get("plugins", {}).get(kind, {})
        for name in sorted(set(oa) | set(na)):
            a, b = oa.get(name, {}), na.get(name, {})
            parts = []
            if a.get("dist") != b.get("dist"):
                parts.append(f"distribution {a.get('dist')} -> {b.get('dist')}")
            if a.get("version") != b.get("version"):
                parts.append(f"version {a.get('version')} -> {b.get('version')}")
            if a.get("code") != b.get("code"):
                parts.append(f"code changed ({b.get('source') or a.get('source') or b.get('module')})")
            if parts:
                changes.append(f"{word} {name!r}: " + ", ".join(parts))
    return changes
