"""Fixtures for plugin-host tests: real (temporary) installed distributions.

``fake_dist`` writes a ``*.dist-info`` folder (METADATA + entry_points.txt) and
plugin modules into ``tmp_path``, puts it on ``sys.path``, and returns the
``importlib.metadata.EntryPoint`` objects of group ``dynid`` -- the very
objects (with ``.dist``) that ``importlib.metadata.entry_points()`` yields for
an installed package.  Module names are made unique per test and removed from
``sys.modules`` afterwards, so tests do not leak into each other.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import itertools
import sys
import textwrap

import pytest

_counter = itertools.count()


@pytest.fixture
def unique():
    """Return a function making a module name unique to this test."""
    tag = next(_counter)
    made: list[str] = []

    def make(stem: str) -> str:
        name = f"_dynid_test_{stem}_{tag}"
        made.append(name)
        return name

    yield make
    for name in made:
        sys.modules.pop(name, None)


@pytest.fixture
def fake_dist(tmp_path, monkeypatch):
    """Factory: ``fake_dist(dist_name, version, {ep_name: module}, {module: source})``."""
    monkeypatch.syspath_prepend(str(tmp_path))

    def make(dist_name: str, version: str, entry_points: dict[str, str], modules: dict[str, str]):
        root = tmp_path / f"site_{dist_name.replace('-', '_')}_{version}"
        root.mkdir()
        for module, source in modules.items():
            (tmp_path / f"{module}.py").write_text(textwrap.dedent(source))
        info = root / f"{dist_name.replace('-', '_')}-{version}.dist-info"
        info.mkdir()
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist_name}\nVersion: {version}\n")
        lines = ["[dynid]"] + [f"{k} = {v}" for k, v in entry_points.items()]
        (info / "entry_points.txt").write_text("\n".join(lines) + "\n")
        monkeypatch.syspath_prepend(str(root))
        importlib.invalidate_caches()
        (dist,) = importlib.metadata.distributions(path=[str(root)])
        return [ep for ep in dist.entry_points if ep.group == "dynid"]

    return make


def _plugin_source(*names: str, estimators: tuple[str, ...] = ()) -> str:
    src = ["from plugins import hookimpl", ""]
    for n in names + estimators:
        src += [f"class C_{n}:", f"    name = {n!r}", ""]
    src += ["@hookimpl", "def dynid_add_criteria():",
            f"    return [{', '.join(f'C_{n}' for n in names)}]", ""]
    if estimators:
        src += ["@hookimpl", "def dynid_add_estimators():",
                f"    return [{', '.join(f'C_{n}' for n in estimators)}]", ""]
    return "\n".join(src)


@pytest.fixture
def plugin_source():
    """Function returning the source of a plugin module contributing criterion
    classes named ``*names`` (and estimator classes ``estimators=``)."""
    return _plugin_source
