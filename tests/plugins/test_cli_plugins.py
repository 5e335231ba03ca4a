"""``dynid plugins`` over an injected host (fake installed distributions)."""

from __future__ import annotations

import json

import pytest

import dynid_env.plugins
from dynid_env.cli import main
from dynid_env.plugins import PluginHost


@pytest.fixture
def host(fake_dist, unique, plugin_source, monkeypatch):
    good, bad, builtin = unique("cli_good"), unique("cli_bad"), unique("cli_builtin")
    eps = fake_dist("dynid-env", "0.1.0", {"criteria": builtin}, {builtin: plugin_source("cond")})
    eps += fake_dist("acme-dynid", "0.3.1", {"acme": good},
                     {good: plugin_source("aopt", estimators=("irls",))})
    eps += fake_dist("acme-broken", "0.2", {"broken": bad}, {bad: "raise ImportError('needs libfoo')\n"})
    made = PluginHost(entry_points=eps, autoload=True)
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: made)
    return made


def test_lists_each_plugin_with_its_provider_and_the_failures(host, capsys):
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "plugins: acme-dynid-0.3.1, dynid-env-0.1.0" in out
    lines = out.splitlines()
    aopt = next(line for line in lines if line.strip().startswith("aopt "))
    assert "acme-dynid 0.3.1" in aopt and ".C_aopt" in aopt
    cond = next(line for line in lines if line.strip().startswith("cond "))
    assert "dynid-env 0.1.0" in cond
    assert "estimators (1):" in out and "irls" in out
    assert "backends (0):" in out and "(none)" in out
    assert "failed (1):" in out
    assert "acme-broken:broken (acme-broken 0.2)" in out and "needs libfoo" in out
    assert "Traceback" not in out


def test_strict_exit_status(host, capsys, monkeypatch):
    assert main(["plugins", "--strict"]) == 1
    clean = PluginHost(entry_points=[])
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: clean)
    assert main(["plugins", "--strict"]) == 0
    assert "criteria (0):" in capsys.readouterr().out


def test_json_output(host, capsys):
    assert main(["plugins", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["group"] == "dynid" and report["autoload"] is True
    assert [c["name"] for c in report["criteria"]] == ["aopt", "cond"]
    aopt = report["criteria"][0]
    assert (aopt["dist"], aopt["version"], aopt["plugin"], aopt["builtin"]) == (
        "acme-dynid", "0.3.1", "acme-dynid:acme", False)
    assert report["criteria"][1]["builtin"] is True
    (failure,) = report["failures"]
    assert failure["plugin"] == "acme-broken:broken" and failure["kind"] is None
    assert failure["cause"] == "ImportError: needs libfoo"
    assert report["distributions"] == [{"name": "acme-dynid", "version": "0.3.1"},
                                       {"name": "dynid-env", "version": "0.1.0"}]


def test_verbose_shows_the_chained_traceback(host, capsys):
    assert main(["plugins", "--verbose"]) == 0
    out = capsys.readouterr().out
    assert "tracebacks:" in out and "ImportError: needs libfoo" in out
    assert "The above exception was the direct cause" in out


def test_skipped_third_party_plugins_are_listed(fake_dist, unique, plugin_source, monkeypatch, capsys):
    mod = unique("cli_skip")
    eps = fake_dist("acme-dynid", "0.3.1", {"acme": mod}, {mod: plugin_source("aopt")})
    monkeypatch.setenv("DYNID_DISABLE_PLUGIN_AUTOLOAD", "1")
    made = PluginHost(entry_points=eps)
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: made)
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "third-party autoload off" in out
    assert "skipped (1)" in out and f"acme-dynid:acme (acme-dynid 0.3.1) = {mod}" in out
    assert main(["plugins", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["autoload"] is False and report["skipped"][0]["dist"] == "acme-dynid"


def test_the_listing_shows_aliases_summaries_and_alias_clashes(monkeypatch, capsys):
    from dynid_env.plugins import hookimpl

    class Mine:
        name, aliases, summary = "mine", ("F1",), "a criterion that also wants to be F1"

    class Plugin:
        @hookimpl
        def dynid_add_criteria(self):
            return [Mine]

    made = PluginHost()
    made.register(Plugin(), name="acme")
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: made)
    assert main(["plugins"]) == 0
    out = capsys.readouterr().out
    assert "cond_dopt (F4, embedded)" in out
    assert "min cond(W) s.t. -log det(W^T Sigma^-1 W) <= omega2" in out
    assert "criteria alias 'f1' claimed by cond, mine" in out
    assert main(["plugins", "--json"]) == 0
    report = __import__("json").loads(capsys.readouterr().out)
    assert report["alias_clashes"] == [{"kind": "criteria", "alias": "f1", "claimed_by": ["cond", "mine"]}]
    assert next(r for r in report["criteria"] if r["name"] == "cond")["aliases"] == ["F1", "condition"]
