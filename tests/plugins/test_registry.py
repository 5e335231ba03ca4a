"""Plugin host: lazy discovery, provenance, failure isolation, env var, duplicates, typos.

Every test makes its own PluginHost over temporary distributions (see
conftest.py), so nothing here depends on the built-in plugins.
"""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys

import pytest

import dynid_env.plugins
from dynid_env.plugins import (
    DuplicatePluginError,
    PluginHost,
    PluginLoadError,
    UnknownPluginError,
    hookimpl,
)
from dynid_env.errors import InputError
from dynid_env.plugins.registry import autoload_enabled


class Cond:
    name = "cond"


class LogDet:
    name = "logdet"


class Hadamard:
    name = "hadamard"


class Wls:
    name = "wls"


class TwoCriteria:
    """A plugin object (not a module) contributing two criteria and one estimator."""

    @hookimpl
    def dynid_add_criteria(self):
        return [LogDet, Cond]

    @hookimpl
    def dynid_add_estimators(self):
        return [Wls]


# -- laziness ------------------------------------------------------------------------
def test_import_of_plugins_is_light(tmp_path):
    # from a folder with its own plugins/ and criteria/ packages (a user's project): the import
    # root is dynid_env, so those folders are neither imported nor in the way
    for own in ("plugins", "criteria"):
        (tmp_path / own).mkdir()
        (tmp_path / own / "__init__.py").write_text("raise ImportError('the user folder was imported')\n")
    code = ("import sys, dynid_env.plugins; "
            "heavy = [m for m in ('numpy', 'scipy', 'pybullet', 'gymnasium', 'plugins', 'criteria', "
            "'dynid_env.criteria', 'dynid_env.estimators', 'dynid_env.model') if m in sys.modules]; print(heavy)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path)
    assert out.stdout.strip() == "[]"


def test_nothing_loads_until_a_registry_is_used(fake_dist, unique, plugin_source):
    mod = unique("lazy")
    eps = fake_dist("acme-dynid", "0.3.1", {"acme": mod}, {mod: plugin_source("cond")})
    host = PluginHost(entry_points=eps, autoload=True)
    assert not host.loaded and mod not in sys.modules
    assert host.criteria.names() == ["cond"]
    assert host.loaded and mod in sys.modules


def test_entry_points_callable_is_called_lazily():
    calls = []

    def source():
        calls.append(1)
        return []

    host = PluginHost(entry_points=source)
    assert calls == []
    host.backends
    host.criteria
    assert calls == [1]


def test_default_discovery_reads_installed_entry_points(fake_dist, unique, plugin_source):
    mod = unique("installed")
    fake_dist("acme-installed", "1.0", {"acme": mod}, {mod: plugin_source("installed_crit")})
    host = PluginHost(autoload=True)  # entry_points=None: importlib.metadata on sys.path
    info = host.criteria.info("installed_crit")
    assert (info.dist, info.version, info.plugin) == ("acme-installed", "1.0", "acme-installed:acme")


# -- registration, lookups, provenance --------------------------------------------------
def test_programmatic_registration_and_lookups():
    host = PluginHost(entry_points=[])
    assert host.register(TwoCriteria(), name="two") == "two"
    reg = host.criteria
    assert reg.get("cond") is Cond and reg.get("logdet") is LogDet
    assert reg.names() == ["cond", "logdet"]  # sorted, not in contribution order
    assert list(reg) == ["cond", "logdet"]
    assert reg.items() == [("cond", Cond), ("logdet", LogDet)]
    assert "cond" in reg and "nope" not in reg and len(reg) == 2
    assert host.estimators.names() == ["wls"]
    assert host.backends.names() == []
    info = reg.info("cond")
    assert (info.kind, info.dist, info.version, info.plugin, info.module) == (
        "criterion", None, None, "two", __name__)
    assert not info.builtin
    assert host.failures == []


def test_register_accepts_a_module_and_provenance_kwargs(fake_dist, unique, plugin_source):
    mod = unique("regmod")
    fake_dist("unused", "0", {}, {mod: plugin_source("zz", estimators=("ee",))})
    module = importlib.import_module(mod)
    host = PluginHost(entry_points=[])
    host.register(module, dist="my-lab", version="2.0")
    info = host.estimators.info("ee")
    assert (info.dist, info.version, info.module, info.plugin) == ("my-lab", "2.0", mod, mod)
    assert host.distributions() == [("my-lab", "2.0")]


def test_register_after_use_rebuilds_registries():
    host = PluginHost(entry_points=[])
    assert host.criteria.names() == []

    class Late:
        @hookimpl
        def dynid_add_criteria(self):
            return [Hadamard]

    host.register(Late(), name="late")
    assert host.criteria.names() == ["hadamard"]
    host.unregister("late")
    assert host.criteria.names() == []
    with pytest.raises(UnknownPluginError, match="no plugin registered as 'late'"):
        host.unregister("late")


def test_register_rejects_taken_name_and_unknown_hooks():
    host = PluginHost(entry_points=[])
    host.register(TwoCriteria(), name="two")
    with pytest.raises(PluginLoadError, match="could not register plugin 'two'"):
        host.register(TwoCriteria(), name="two")

    class Typo:
        @hookimpl
        def dynid_add_criterion(self):
            return [Hadamard]

    with pytest.raises(PluginLoadError, match="did you mean 'dynid_add_criteria'"):
        host.register(Typo(), name="typo")
    assert "hadamard" not in host.criteria


def test_provenance_from_a_distribution(fake_dist, unique, plugin_source):
    mod = unique("prov")
    eps = fake_dist("acme-dynid", "0.3.1", {"acme": mod}, {mod: plugin_source("aopt", estimators=("irls",))})
    host = PluginHost(entry_points=eps, autoload=True)
    info = host.criteria.info("aopt")
    assert (info.name, info.kind, info.dist, info.version, info.module, info.plugin) == (
        "aopt", "criterion", "acme-dynid", "0.3.1", mod, "acme-dynid:acme")
    assert info.provider == f"acme-dynid 0.3.1 ({mod})"
    assert host.estimators.info("irls").dist == "acme-dynid"
    assert host.distributions() == [("acme-dynid", "0.3.1")]


def test_builtins_are_recognised_by_normalised_dist_name(fake_dist, unique, plugin_source):
    mod = unique("builtin")
    eps = fake_dist("dynid_env", "0.1.0", {"criteria": mod}, {mod: plugin_source("cond")})
    info = PluginHost(entry_points=eps).criteria.info("cond")
    assert info.builtin and info.dist == "dynid_env"


# -- failures ---------------------------------------------------------------------------
def test_failing_import_is_isolated_and_chained(fake_dist, unique, plugin_source):
    good, bad = unique("good"), unique("bad")
    eps = fake_dist("acme-good", "1.0", {"good": good}, {good: plugin_source("cond")})
    eps += fake_dist("acme-broken", "0.2", {"broken": bad},
                     {bad: "import _dynid_no_such_module_xyz\n"})
    host = PluginHost(entry_points=eps, autoload=True)
    assert host.criteria.get("cond").name == "cond"  # the good one still works
    (failure,) = host.failures
    assert (failure.name, failure.dist, failure.version, failure.kind) == (
        "acme-broken:broken", "acme-broken", "0.2", None)
    assert isinstance(failure.error, PluginLoadError)
    assert isinstance(failure.error.__cause__, ModuleNotFoundError)
    assert "_dynid_no_such_module_xyz" in failure.describe()
    assert "ModuleNotFoundError" in failure.format_traceback()
    # Asking for something that is missing names the failed plugin and chains its error.
    with pytest.raises(UnknownPluginError, match="acme-broken:broken") as excinfo:
        host.criteria.get("aopt")
    assert excinfo.value.__cause__ is failure.error
    with pytest.raises(PluginLoadError, match="1 plugin failure"):
        host.check()


def test_entry_point_pointing_to_missing_attribute(fake_dist, unique):
    mod = unique("attr")
    eps = fake_dist("acme-attr", "1.0", {"x": f"{mod}:missing"}, {mod: "VALUE = 1\n"})
    (failure,) = PluginHost(entry_points=eps, autoload=True).failures
    assert isinstance(failure.error.__cause__, AttributeError)


def test_hook_that_raises_spares_the_plugins_other_hooks(fake_dist, unique):
    mod = unique("raises")
    src = """
        from dynid_env.plugins import hookimpl

        class Est:
            name = "est"

        @hookimpl
        def dynid_add_criteria():
            raise RuntimeError("criteria table corrupt")

        @hookimpl
        def dynid_add_estimators():
            return [Est]
    """
    eps = fake_dist("acme-half", "1.0", {"half": mod}, {mod: src})
    host = PluginHost(entry_points=eps, autoload=True)
    assert host.estimators.names() == ["est"]
    assert host.criteria.names() == []
    (failure,) = host.failures
    assert failure.kind == "criterion" and failure.dist == "acme-half"
    assert isinstance(failure.error.__cause__, RuntimeError)
    assert "criteria table corrupt" in str(failure.error)


def test_bad_contributions_are_reported_and_good_ones_kept(fake_dist, unique):
    mod = unique("badcontrib")
    src = """
        from dynid_env.plugins import hookimpl

        class Good:
            name = "good"

        class NoName:
            pass

        class Blank:
            name = ""

        @hookimpl
        def dynid_add_criteria():
            return [Good, Good(), NoName, Blank]

        @hookimpl
        def dynid_add_backends():
            return "not a list"
    """
    eps = fake_dist("acme-bad", "1.0", {"bad": mod}, {mod: src})
    host = PluginHost(entry_points=eps, autoload=True)
    assert host.criteria.names() == ["good"]
    messages = [str(f.error) for f in host.failures]
    assert len(messages) == 4
    assert all("acme-bad:bad" in m for m in messages)
    assert any("not a class" in m for m in messages)
    assert any("NoName" in m and "`name`" in m for m in messages)
    assert any("Blank" in m for m in messages)
    assert any("must return a list" in m for m in messages)


def test_unknown_hook_or_bad_signature_from_entry_point_is_a_failure(fake_dist, unique):
    typo, sig = unique("typo"), unique("sig")
    eps = fake_dist("acme-typo", "1.0", {"t": typo}, {typo: """
        from dynid_env.plugins import hookimpl
        @hookimpl
        def dynid_add_estimator():
            return []
    """})
    eps += fake_dist("acme-sig", "1.0", {"s": sig}, {sig: """
        from dynid_env.plugins import hookimpl
        @hookimpl
        def dynid_add_backends(robot):
            return []
    """})
    host = PluginHost(entry_points=eps, autoload=True)
    failures = {f.name: f for f in host.failures}
    assert set(failures) == {"acme-typo:t", "acme-sig:s"}
    assert "did you mean 'dynid_add_estimators'" in str(failures["acme-typo:t"].error)
    assert "robot" in str(failures["acme-sig:s"].error)
    assert host.estimators.names() == []


# -- environment variable ------------------------------------------------------------------
@pytest.mark.parametrize(("value", "enabled"), [("", True), ("0", True), ("1", False),
                                                 ("yes", False), (" 0 ", True)])
def test_autoload_enabled_parses_env_var(value, enabled):
    assert autoload_enabled({"DYNID_DISABLE_PLUGIN_AUTOLOAD": value}) is enabled
    assert autoload_enabled({}) is True


def test_env_var_skips_third_party_but_loads_builtins(fake_dist, unique, plugin_source, monkeypatch):
    builtin, third = unique("bi"), unique("third")
    eps = fake_dist("dynid-env", "0.1.0", {"criteria": builtin}, {builtin: plugin_source("cond")})
    eps += fake_dist("acme-dynid", "0.3", {"acme": third}, {third: plugin_source("aopt")})
    monkeypatch.setenv("DYNID_DISABLE_PLUGIN_AUTOLOAD", "1")
    host = PluginHost(entry_points=eps)
    assert host.autoload is False
    assert host.criteria.names() == ["cond"]
    assert third not in sys.modules  # skipped entry points are not even imported
    (skipped,) = host.skipped
    assert (skipped.name, skipped.dist, skipped.version) == ("acme-dynid:acme", "acme-dynid", "0.3")
    with pytest.raises(UnknownPluginError, match="autoload is disabled by DYNID_DISABLE_PLUGIN_AUTOLOAD"):
        host.criteria.get("aopt")
    # Explicit argument wins over the environment.
    assert PluginHost(entry_points=eps, autoload=True).criteria.names() == ["aopt", "cond"]
    monkeypatch.setenv("DYNID_DISABLE_PLUGIN_AUTOLOAD", "0")
    assert PluginHost(entry_points=eps).autoload is True


# -- duplicates ---------------------------------------------------------------------------
def test_duplicate_names_are_rejected_naming_both_providers(fake_dist, unique, plugin_source):
    first, second = unique("dup1"), unique("dup2")
    eps = fake_dist("acme-one", "1.0", {"one": first}, {first: plugin_source("cond", "aopt")})
    eps += fake_dist("acme-two", "2.0", {"two": second}, {second: plugin_source("cond")})
    host = PluginHost(entry_points=eps, autoload=True)
    reg = host.criteria
    assert reg.names() == ["aopt"]  # the clashing name is unusable, the rest works
    assert "cond" not in reg
    with pytest.raises(DuplicatePluginError) as excinfo:
        reg.get("cond")
    msg = str(excinfo.value)
    for part in ("acme-one 1.0", first, "acme-two 2.0", second, "'cond'"):
        assert part in msg
    (failure,) = host.failures
    assert isinstance(failure.error, DuplicatePluginError) and failure.dist == "acme-two"


def test_same_class_contributed_twice_is_not_a_duplicate():
    host = PluginHost(entry_points=[])

    class Again:
        @hookimpl
        def dynid_add_criteria(self):
            return [Cond]

    host.register(TwoCriteria(), name="two")
    host.register(Again(), name="again")
    assert host.criteria.get("cond") is Cond
    assert host.criteria.info("cond").plugin == "two"  # first registration wins provenance
    assert host.failures == []


# -- unknown names --------------------------------------------------------------------------
def test_typo_gets_a_suggestion_and_the_list():
    host = PluginHost(entry_points=[])
    host.register(TwoCriteria())
    with pytest.raises(UnknownPluginError) as excinfo:
        host.criteria.get("cnod")
    msg = str(excinfo.value)
    assert "unknown criterion 'cnod'; did you mean 'cond'?" in msg
    assert "Available: cond, logdet." in msg
    assert isinstance(excinfo.value, LookupError)
    with pytest.raises(UnknownPluginError, match="did you mean 'logdet'"):
        host.criteria.get("LOGDET")
    with pytest.raises(UnknownPluginError, match="No backend plugins are registered"):
        host.backends.get("pybullet")
    with pytest.raises(UnknownPluginError) as excinfo:
        host.criteria.get("zzzzzz")
    assert "did you mean" not in str(excinfo.value)
    with pytest.raises(InputError, match="expected a criterion name"):
        host.criteria.get(3)


def test_registry_by_kind_name():
    host = PluginHost(entry_points=[])
    assert host.registry("estimators") is host.estimators
    with pytest.raises(InputError, match="criteria, estimators, backends"):
        host.registry("criterion")


# -- default host ----------------------------------------------------------------------------
def test_get_host_is_process_wide_and_lazy(monkeypatch):
    monkeypatch.setattr(dynid_env.plugins.registry, "_default_host", None)
    host = dynid_env.plugins.get_host()
    assert isinstance(host, PluginHost) and dynid_env.plugins.get_host() is host
    assert not host.loaded


def test_installed_entry_points_are_the_declared_builtins():
    # The distribution itself declares its built-ins through the same group
    # (whether their modules exist yet is other tests' business).
    eps = {ep.name: ep.value for ep in importlib.metadata.entry_points(group="dynid")
           if ep.dist is not None and ep.dist.name == "dynid-env"}
    assert eps == {"criteria": "dynid_env.criteria._plugin", "estimators": "dynid_env.estimators._plugin",
                   "backends": "dynid_env.backends._plugin", "workspace": "dynid_env.design._plugin"}


# -- aliases --------------------------------------------------------------------------------
def _criterion(name, aliases=(), summary=""):
    return type(name.title(), (), {"name": name, "aliases": aliases, "summary": summary})


class _Aliased:
    def __init__(self, *classes):
        self.classes = classes

    @hookimpl
    def dynid_add_criteria(self):
        return list(self.classes)


def test_aliases_are_resolved_by_the_registry_case_insensitively():
    host = PluginHost(entry_points=[])
    host.register(_Aliased(_criterion("cond", ("F1", "condition"))), name="acme")
    reg = host.criteria
    assert reg.get("F1") is reg.get("cond") is reg.get("f1") is reg.get("Condition")
    assert reg.resolve("F1") == "cond" and "F1" in reg and "F9" not in reg
    assert reg.info("cond").aliases == ("F1", "condition")


def test_the_builtin_paper_aliases_are_found_by_the_default_host():
    host = PluginHost()
    assert [host.criteria.resolve(a) for a in ("F1", "F2", "F3", "F4")] == ["cond", "dopt", "goal_attainment", "cond_dopt"]


def test_an_alias_claimed_by_two_plugins_is_refused_at_lookup_and_listed():
    host = PluginHost(entry_points=[])
    host.register(_Aliased(_criterion("eopt", ("E",)), _criterion("emin", ("e",))), name="acme")
    with pytest.raises(DuplicatePluginError, match=r"alias 'E' is ambiguous: claimed by 'emin' .* and 'eopt'"):
        host.criteria.get("E")
    assert list(host.criteria.alias_clashes) == ["e"]
    assert host.criteria.get("eopt").name == "eopt"  # the names themselves stay usable


def test_an_alias_equal_to_another_plugins_name_is_a_clash_and_the_name_wins():
    host = PluginHost(entry_points=[])
    host.register(_Aliased(_criterion("dopt"), _criterion("mine", ("dopt",))), name="acme")
    assert host.criteria.get("dopt").__name__ == "Dopt"
    assert "dopt" in host.criteria.alias_clashes


def test_a_typo_of_an_alias_is_suggested():
    host = PluginHost(entry_points=[])
    host.register(_Aliased(_criterion("cond_dopt", ("F4", "embedded"))), name="acme")
    with pytest.raises(UnknownPluginError, match=r"did you mean 'embedded'\?"):
        host.criteria.get("embeded")
