"""Comparison suites: schema errors, determinism, resume, failures, any Executor."""

import json
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from dynid_env.errors import InputError
from dynid_env.suite import SuiteSpec, load_suite, read_results, run_suite, write_report

SMALL = {
    "name": "small", "robot": "planar2", "model": "paper", "seed": 3,
    "trajectory": {"harmonics": 3, "period": 10.0, "rate": 20.0},
    "design": {"starts": 1, "sigma": [5.0832, 0.0499]},
    "criteria": [{"name": "cond"}],
    "estimators": [{"name": "ols"}, {"name": "wls"}],
    "noise": {"levels": [[5.0832, 0.0499], [0.050832, 0.000499]]},
    "data": {"trials": 6, "periods": 15},
}


def _strip(records):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref")
    run = run_suite(SuiteSpec.from_dict(SMALL), out, jobs=1)
    return run


def test_reference_run_is_complete_and_sensible(reference):
    assert len(reference.records) == 1 + 2 * 2 * 6 and not reference.failed
    summary = write_report(reference)
    # WLS no worse than OLS on average where the joints' noise differs
    by = {(g["estimator"], g["noise_index"]): g["mean_rel_rmse_percent"] for g in summary["groups"]}
    # noise variances 100x smaller: errors about 10x smaller
    assert 5 < by[("wls", 0)] / by[("wls", 1)] < 20
    assert by[("wls", 0)] <= by[("ols", 0)] * 1.05
    assert summary["versions"]["plugins"]["estimators"]["wls"]["dist"] == "dynid-env"
    for name in ("designs.md", "estimates.csv", "accuracy.md", "report.md", "tradeoff.png", "estimates.png",
                 "error_vs_noise.png", "summary.json"):
        assert (reference.out_dir / name).exists(), name


def test_resume_after_a_crash_gives_identical_results(reference, tmp_path):
    lines = (reference.out_dir / "results.jsonl").read_text().splitlines()
    (tmp_path / "suite.json").write_text((reference.out_dir / "suite.json").read_text())
    # keep the design and 7 cells, then a torn line as a crash mid-write would leave
    (tmp_path / "results.jsonl").write_text("\n".join(lines[:8]) + "\n" + lines[8][:25])
    spec = SuiteSpec.from_dict(SMALL)
    with pytest.raises(InputError, match="--resume"):
        run_suite(spec, tmp_path, jobs=1)
    resumed = run_suite(spec, tmp_path, jobs=1, resume=True)
    assert resumed.reused == 8 and resumed.computed == len(reference.records) - 8
    assert _strip(resumed.records) == _strip(reference.records)


def test_a_different_suite_cannot_resume_in_the_same_folder(reference, tmp_path):
    for name in ("suite.json", "results.jsonl"):
        (tmp_path / name).write_text((reference.out_dir / name).read_text())
    other = dict(SMALL, seed=4)
    with pytest.raises(InputError, match="different suite"):
        run_suite(SuiteSpec.from_dict(other), tmp_path, jobs=1, resume=True)


def test_any_executor_gives_the_same_results(reference, tmp_path):
    with ThreadPoolExecutor(max_workers=2) as ex:
        run = run_suite(SuiteSpec.from_dict(SMALL), tmp_path, executor=ex, chunk=2)
    assert _strip(run.records) == _strip(reference.records)


@pytest.fixture
def broken_plugins(monkeypatch):
    """A plugin host with two estimators that fail at run time: one raises, one returns NaN."""
    import dynid_env.plugins
    from dynid_env.plugins import PluginHost, hookimpl
    from dynid_env.plugins.estimator import Estimator

    class Broken(Estimator):
        name = "broken"

        def fit(self, data):
            raise RuntimeError("deliberately broken")

    class NaNs(Estimator):
        name = "nans"

        def fit(self, data):
            self.theta_ = np.full(data.W.shape[1], np.nan)
            return self

    class Extra:
        @hookimpl
        def dynid_add_estimators(self):
            return [Broken, NaNs]

    host = PluginHost()
    host.register(Extra(), name="test-extra")
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: host)
    return host


def test_a_failing_plugin_is_recorded_and_the_rest_completes(tmp_path, broken_plugins):
    doc = dict(SMALL, estimators=[{"name": "wls"}, {"name": "broken"}, {"name": "nans"}], data={"trials": 2})
    run = run_suite(SuiteSpec.from_dict(doc), tmp_path, jobs=1)
    failed = {r["estimator"]: r["error"] for r in run.failed}
    assert set(failed) == {"broken", "nans"}
    assert "deliberately broken" in failed["broken"] and "non-finite" in failed["nans"]
    assert sum(r["status"] == "ok" for r in run.records if r.get("estimator") == "wls") == 4
    lines = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines()]
    assert len(lines) == len(run.records)


def test_cli_exit_status_and_resume(tmp_path, capsys, broken_plugins):
    from dynid_env.cli import main

    suite = tmp_path / "s.toml"
    suite.write_text("""
name = "cli"
[trajectory]
harmonics = 3
period = 10.0
rate = 20.0
[[criteria]]
name = "cond"
[[estimators]]
name = "wls"
[[estimators]]
name = "broken"
[data]
trials = 2
""")
    assert main(["compare", str(suite), "-o", str(tmp_path / "out"), "-j", "1", "--quiet"]) == 1
    captured = capsys.readouterr()
    assert "2 failed" in captured.out and "deliberately broken" in captured.err
    assert main(["compare", str(suite), "-o", str(tmp_path / "out"), "-j", "1", "--quiet", "--resume"]) == 1
    assert "0 computed" in capsys.readouterr().out


@pytest.mark.parametrize("change, match", [
    ({"estimators": [{"name": "wls"}, {"name": "no_such_estimator"}]},
     r"estimators\[1\] \(no_such_estimator\): unknown estimator 'no_such_estimator'"),
    ({"criteria": [{"name": "hadamrd"}]}, r"criteria\[0\] \(hadamrd\): unknown criterion 'hadamrd'; did you mean 'hadamard'"),
    ({"criteria": [{"name": "cond_dopt", "options": {"omega": -75}}]}, r"criteria\[0\] .*omega"),
    ({"noise": {"variances": [[1.0, 1.0, 1.0]]}}, r"noise.variances\[0\] has 3 variances; robot 'planar2' has 2 joints"),
])
def test_what_no_cell_could_run_is_refused_before_any_cell(tmp_path, change, match):
    with pytest.raises(InputError, match=match):
        run_suite(SuiteSpec.from_dict(dict(SMALL, **change)), tmp_path, jobs=1)
    assert not (tmp_path / "results.jsonl").exists()


@pytest.mark.parametrize("doc, match", [
    ({"name": "x", "criteria": [{"name": "cond"}], "estimators": [{"name": "ols"}], "nosie": {}}, "unknown key 'nosie'; did you mean 'noise'"),
    ({"criteria": [{"name": "cond"}], "estimators": [{"name": "ols"}], "noise": {"levels": [[1.0, -2.0]]}}, r"noise.levels\[0\]: expected variances > 0"),
    ({"criteria": [], "estimators": [{"name": "ols"}]}, "criteria: expected a non-empty array"),
    ({"criteria": [{"name": "cond"}], "estimators": [{"name": "ols"}], "data": {"trials": "ten"}}, "data.trials: expected int"),
    ({"criteria": [{"name": "cond"}, {"name": "cond"}], "estimators": [{"name": "ols"}]}, "appears twice"),
])
def test_schema_errors_name_the_key(doc, match):
    with pytest.raises(InputError, match=match):
        SuiteSpec.from_dict(doc)


def test_load_suite_reports_bad_toml(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = ")
    with pytest.raises(InputError, match="not valid TOML"):
        load_suite(bad)
    with pytest.raises(InputError, match="not found"):
        load_suite(tmp_path / "missing.toml")


def test_read_results_skips_a_torn_line(tmp_path):
    p = tmp_path / "r.jsonl"
    p.write_text('{"key": "a", "status": "ok"}\n{"key": "b", "sta')
    assert list(read_results(p)) == ["a"]


def test_parameters_whose_truth_is_zero_have_no_relative_error():
    from types import SimpleNamespace

    from dynid_env.suite.report import group_estimates

    spec = SimpleNamespace(levels=[[1.0]], assumed=["true"])
    truth = np.array([2.0, 0.0, 1e-17])  # the last is zero to rounding (a base-parameter combination)
    records = [{"kind": "estimate", "criterion": "c", "estimator": "e", "noise": 0, "assumed": 0, "status": "ok",
                "theta": [2.0 + d, 0.01, 0.02]} for d in (0.1, -0.1)]
    (g,) = group_estimates(spec, records, truth, ["a", "b", "c"])
    assert g["rel_rmse_percent"][1:] == [None, None]
    assert g["rel_rmse_percent"][0] == pytest.approx(5.0) and g["mean_rel_rmse_percent"] == pytest.approx(5.0)
