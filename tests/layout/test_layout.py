"""The package layout is the pipeline: one import root, stages as subpackages, data flowing one way.

These tests read the source tree (``ast``), so they check lazy imports inside functions too.
"""

from __future__ import annotations

import ast
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# package -> folder, as pyproject.toml's package-dir maps them
FOLDERS = {"dynid_env": ROOT / "dynid_env", "dynid_env.plugins": ROOT / "plugins",
           "dynid_env.criteria": ROOT / "criteria", "dynid_env.estimators": ROOT / "estimators"}

#: the order of the pipeline; a module may import only from its own rank or lower ones
RANKS = [
    ("dynid_env.errors", "dynid_env.paper_setup"),
    ("dynid_env.input_checks", "dynid_env.json_safe", "dynid_env.figures", "dynid_env.files"),
    ("dynid_env.plugins",),
    ("dynid_env.criteria", "dynid_env.estimators"),
    ("dynid_env.model",),
    ("dynid_env.trajectory",),
    ("dynid_env.design",),
    ("dynid_env.experiment",),
    ("dynid_env.backends",),
    ("dynid_env.envs",),
    ("dynid_env.processing",),
    ("dynid_env.identification",),
    ("dynid_env.validation",),
    ("dynid_env.paper", "dynid_env.suite"),
    ("dynid_env.cli",),
]


def _rank(module: str) -> int | None:
    best = None
    for i, group in enumerate(RANKS):
        for prefix in group:
            if module == prefix or module.startswith(prefix + "."):
                best = i
    return best


def _modules():
    """(dotted name, path) of every Python module of the distribution."""
    seen = {}
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            rel = path.relative_to(folder)
            if rel.parts[0] in ("examples", "build") or "__pycache__" in rel.parts:
                continue
            parts = [package, *rel.with_suffix("").parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            name = ".".join(parts)
            if name.startswith("dynid_env.plugins") and package == "dynid_env":
                continue
            seen[name] = path
    return seen


def _imports(name: str, path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            yield node.lineno, mod
            for alias in node.names:  # ``from dynid_env import model`` imports a subpackage
                yield node.lineno, f"{mod}.{alias.name}"


MODULES = _modules()


def test_every_package_is_listed_in_pyproject():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    on_disk = {name for name, path in MODULES.items() if path.name == "__init__.py"}
    on_disk.add("dynid_env.data")  # package data only (the built-in URDFs)
    assert on_disk == listed, f"missing from pyproject: {sorted(on_disk - listed)}; stale: {sorted(listed - on_disk)}"


def test_one_import_root():
    bad = [f"{MODULES[name].relative_to(ROOT)}:{line}: {mod}" for name in MODULES
           for line, mod in _imports(name, MODULES[name])
           if mod.split(".")[0] in ("plugins", "criteria", "estimators")]
    assert not bad, "top-level imports of the folders; use dynid_env.plugins / .criteria / .estimators:\n" + "\n".join(bad)


def test_no_stage_imports_a_later_one():
    bad = []
    for name, path in MODULES.items():
        if name == "dynid_env":  # the lazy public API names every stage on purpose
            continue
        own = _rank(name)
        assert own is not None, f"{name} belongs to no stage of RANKS; add it to the pipeline order"
        for line, mod in _imports(name, path):
            if not mod.startswith("dynid_env"):
                continue
            other = _rank(mod)
            if other is not None and other > own:
                bad.append(f"{path.relative_to(ROOT)}:{line}: {name} (stage {own}) imports {mod} (stage {other})")
    assert not bad, "imports against the pipeline (docs/architecture.md):\n" + "\n".join(sorted(set(bad)))


def test_the_top_level_is_small_and_modules_are_short():
    top = [p.name for p in FOLDERS["dynid_env"].glob("*.py")]
    assert len(top) <= 8, f"dynid_env/ has {len(top)} top-level modules: {sorted(top)}"
    long = []
    for name, path in MODULES.items():
        lines = path.read_text().splitlines()
        if len(lines) > 500 and not any("longer than 500 lines" in line.lower() for line in lines[:15]):
            long.append(f"{path.relative_to(ROOT)}: {len(lines)} lines")
    assert not long, "modules over 500 lines without a reason at the top ('Longer than 500 lines because ...'):\n" + "\n".join(long)


@pytest.mark.parametrize("command", [
    [sys.executable, "-c", "import dynid_env.plugins, dynid_env.criteria, dynid_env.estimators; print('ok')"],
    [sys.executable, "-m", "dynid_env.cli", "plugins"],
])
def test_a_folder_with_its_own_plugins_package_does_not_shadow_ours(tmp_path, command):
    for own in ("plugins", "criteria", "estimators"):
        (tmp_path / own).mkdir()
        (tmp_path / own / "__init__.py").write_text("raise ImportError('the user folder was imported')\n")
    out = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "ok" in out.stdout or "cond" in out.stdout


def test_the_public_api_is_lazy_and_complete():
    code = ("import sys, dynid_env; before = set(sys.modules); "
            "names = [n for n in dynid_env.__all__ if getattr(dynid_env, n, None) is None]; "
            "print(sorted(m for m in ('numpy', 'gymnasium', 'pybullet', 'scipy') if m in before), names)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[] []"
