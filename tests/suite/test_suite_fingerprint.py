"""--resume knows which code computed the results it reuses (issue 15 §1)."""

import importlib.util
import json
import textwrap

import pytest

from dynid_env.errors import InputError
from dynid_env.suite import SuiteSpec, run_suite, write_report
from dynid_env.suite.environment import environment_changes

from test_suite import SMALL

SOURCE = '''
import numpy as np
from dynid_env.plugins import hookimpl
from dynid_env.plugins.estimator import Estimator


class Mine(Estimator):
    """Ordinary least squares, as a third-party plugin would ship it."""

    name = "mine"

    def fit(self, data):
        self.theta_ = np.linalg.lstsq(data.W, data.tau, rcond=None)[0]
        return self


class Plugin:
    @hookimpl
    def dynid_add_estimators(self):
        return [Mine]
'''


def _host(tmp_path, monkeypatch, version: str, extra: str = ""):
    """A plugin host whose 'mine' estimator comes from a module file (as installed plugins do)."""
    import dynid_env.plugins
    from dynid_env.plugins import PluginHost

    path = tmp_path / f"mine_{version.replace('.', '_')}.py"
    path.write_text(textwrap.dedent(SOURCE) + extra)
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    host = PluginHost()
    host.register(module.Plugin(), name="mine-plugin", dist="mine-dist", version=version)
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: host)
    return host


def test_resume_refuses_other_plugin_code_unless_forced_and_the_summary_says_who_computed_what(tmp_path, monkeypatch):
    doc = dict(SMALL, estimators=[{"name": "mine"}, {"name": "wls"}], noise={"variances": [[5.0832, 0.0499]]},
               data={"trials": 2})
    spec = SuiteSpec.from_dict(doc)
    out = tmp_path / "out"
    _host(tmp_path, monkeypatch, "1.0")
    first = run_suite(spec, out, jobs=1, max_cells=3)
    assert first.computed == 3 and not first.complete
    # the estimator changes and its version is bumped: its results are no longer those of this code
    _host(tmp_path, monkeypatch, "1.1", extra="\n# a changed line\n")
    with pytest.raises(InputError, match=r"estimator 'mine': version 1\.0 -> 1\.1, code changed \(.*mine_1_1\.py\)"
                                         r"[\s\S]*--resume --force") as err:
        run_suite(spec, out, jobs=1, resume=True)
    assert "3 cells were computed with environment" in str(err.value)
    notes = []
    forced = run_suite(spec, out, jobs=1, resume=True, force=True, note=notes.append)
    assert forced.computed == 2 and forced.reused == 3 and forced.complete
    assert any(n.startswith("--force: results will be mixed") for n in notes)
    summary = write_report(forced)
    assert summary["mixed_environments"]
    versions = sorted((e["cells"], e["plugins"]["estimators"]["mine"]["version"]) for e in summary["environments"].values())
    assert versions == [(2, "1.1"), (3, "1.0")]
    # each record names the environment that computed it
    recs = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert {r["env"] for r in recs} == set(summary["environments"])
    assert "Mixed results" in (out / "report.md").read_text()
    # unchanged code resumes without --force
    again = run_suite(spec, out, jobs=1, resume=True, force=True)
    assert again.computed == 0


def test_environment_changes_name_packages_and_plugins():
    old = {"packages": {"numpy": "2.0.0", "scipy": "1.13"},
           "plugins": {"criteria": {"cond": {"dist": "dynid-env", "version": "0.1", "code": "a"}}, "estimators": {}}}
    new = {"packages": {"numpy": "2.1.0", "scipy": "1.13"},
           "plugins": {"criteria": {"cond": {"dist": "dynid-env", "version": "0.1", "code": "b", "source": "c.py"}},
                       "estimators": {}}}
    assert environment_changes(old, new) == ["package numpy: 2.0.0 -> 2.1.0", "criterion 'cond': code changed (c.py)"]
    assert environment_changes(new, new) == []


def test_cli_force_needs_resume(tmp_path, capsys):
    from dynid_env.cli import main

    suite = tmp_path / "s.toml"
    suite.write_text('[[criteria]]\nname = "cond"\n[[estimators]]\nname = "wls"\n')
    assert main(["compare", str(suite), "-o", str(tmp_path / "o"), "--force"]) == 2
    assert "--force only applies with --resume" in capsys.readouterr().err
