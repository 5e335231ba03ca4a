"""Reports that answer "which is best?": ranking with CIs, paired differences, calibration,
failure reasons, readable plots (issue 15 §4)."""

import numpy as np
import pytest

from dynid_env.errors import InputError
from dynid_env.suite import SuiteSpec, run_suite, write_report
from dynid_env.suite.stats import bootstrap

from test_suite import SMALL


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    import dynid_env.plugins
    from dynid_env.plugins import PluginHost, get_host, hookimpl

    wls = get_host().estimators.get("wls")

    class Overconfident(wls):
        """WLS whose reported std is 10x too small: the same estimates, a false precision."""

        name = "overconfident"

        def fit(self, data):
            super().fit(data)
            self.cov_ = self.cov_ / 100.0
            return self

    class Broken(wls):
        name = "broken"

        def fit(self, data):
            raise RuntimeError("deliberately broken")

    class Extra:
        @hookimpl
        def dynid_add_estimators(self):
            return [Overconfident, Broken]

    host = PluginHost()
    host.register(Extra(), name="test-report")
    mp = pytest.MonkeyPatch()
    mp.setattr(dynid_env.plugins, "get_host", lambda: host)
    try:
        doc = dict(SMALL, estimators=[{"name": "ols"}, {"name": "overconfident"}, {"name": "wls"}, {"name": "broken"}],
                   data={"trials": 12, "periods": 15}, report={"baseline": "cond+wls"})
        run = run_suite(SuiteSpec.from_dict(doc), tmp_path_factory.mktemp("report"), jobs=1)
        yield run, write_report(run)
    finally:
        mp.undo()


def test_ranking_per_noise_level_with_cis_and_paired_differences(report):
    run, summary = report
    assert [t["noise_index"] for t in summary["ranking"]] == [0, 1]
    for table in summary["ranking"]:
        rows = {r["estimator"]: r for r in table["rows"]}
        assert table["baseline"] == "cond+wls" and rows["wls"]["verdict"] == "baseline"
        values = [r["value"] for r in table["rows"] if r["value"] is not None]
        assert values == sorted(values) and [r["rank"] for r in table["rows"]][:3] == [1, 2, 3]
        assert rows["broken"]["rank"] is None and rows["broken"]["n_failed"] == 12
        for r in table["rows"][:3]:
            assert r["ci"][0] <= r["value"] <= r["ci"][1]
        # the same estimates as WLS: a paired difference of exactly zero, not distinguishable
        assert rows["overconfident"]["diff"] == 0 and rows["overconfident"]["verdict"] == "not distinguishable"
    # joint noise variances differing 100x: OLS is measurably worse than WLS at the first level
    first = {r["estimator"]: r for r in summary["ranking"][0]["rows"]}
    assert first["ols"]["diff"] > 0 and first["ols"]["diff_ci"][0] <= first["ols"]["diff"] <= first["ols"]["diff_ci"][1]
    text = (run.out_dir / "ranking.md").read_text()
    assert "Which is best?" in text and "| baseline |" in text


def test_calibration_exposes_a_std_ten_times_too_small(report):
    _, summary = report
    by = {(g["estimator"], g["noise_index"]): g for g in summary["groups"]}
    for level in (0, 1):
        assert 0.6 < by[("wls", level)]["std_ratio"] < 1.6 and by[("wls", level)]["coverage95"] > 80
        assert 0.06 < by[("overconfident", level)]["std_ratio"] < 0.16
        assert by[("overconfident", level)]["coverage95"] < 40
        # the error tables alone cannot tell them apart
        assert by[("overconfident", level)]["mean_rel_rmse_percent"] == by[("wls", level)]["mean_rel_rmse_percent"]


def test_failure_reasons_are_listed_with_counts(report):
    run, summary = report
    assert summary["failures"] == [{"kind": "estimate", "criterion": "cond", "estimator": "broken",
                                    "reason": "RuntimeError: deliberately broken", "count": 24}]
    assert "| estimate | cond | broken | 24 | RuntimeError: deliberately broken |" in (run.out_dir / "failures.md").read_text()
    for name in ("ranking.csv", "failures.csv", "error_vs_noise.png", "estimates.png", "tradeoff.png"):
        assert (run.out_dir / name).stat().st_size > 0


def test_bootstrap_is_seeded_and_pairs_trials():
    rng = np.random.default_rng(0)
    common = rng.normal(0, 0.1, (40, 3))  # trial-to-trial variation both groups share
    table = {"a": common, "b": common * 1.02}
    one, two = bootstrap(table, "a", seed=5), bootstrap(table, "a", seed=5)
    assert one == two
    lo, hi = one["b"]["diff_ci"]
    # paired: the shared variation cancels, the 2 % difference is resolved
    assert 0 < lo <= one["b"]["diff"] <= hi and hi - lo < 0.5 * (one["b"]["ci"][1] - one["b"]["ci"][0])


def test_an_unknown_baseline_is_refused_with_a_suggestion():
    with pytest.raises(InputError, match=r"report.baseline: expected 'CRITERION\+ESTIMATOR'.*did you mean 'cond\+wls'"):
        SuiteSpec.from_dict(dict(SMALL, report={"baseline": "cond+wlss"}))
