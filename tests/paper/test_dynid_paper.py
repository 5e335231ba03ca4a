"""`dynid paper` writes the whole report: every table, figure and the index."""

import importlib.util
import json
from pathlib import Path

import numpy as np

from dynid_env import paper_setup
from dynid_env.cli import main


def test_dynid_paper_quick_from_the_model(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--quick", "--starts", "1", "--source", "model", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    for line in ("design medians over starts", "the estimator's", "the paper's recipe", "coverage, 4 re-simulations",
                 "validation RMS per joint (N m), raw", "validation RMS per joint (N m), processed", "abstract:"):
        assert line in printed, line
    for rel in ("README.md", "summary.json", "design/table2.md", "design/table3.csv", "design/figure5_cond_vs_points.png",
                "design/figure6_f4_trajectory.png", "design/traj_F3.json", "design/traj_F3_own_optima.json",
                "identification/table4.md", "identification/table4.csv", "identification/table4_coverage.md",
                "identification/table5.csv", "identification/table6.md", "identification/abstract.md",
                "identification/figure4.png", "identification/figure7.png", "identification/figure8.png"):
        assert (out / rel).exists(), rel
    index = (out / "README.md").read_text()
    assert "Table 2" in index and "Table 4" in index and "Table 6" in index and "paper" in index
    assert "Why Table 4 has two standard deviations" in index and "Table 6 like for like" in index
    summary = json.loads((out / "summary.json").read_text())
    # F4 keeps its embedded D-optimality constraint and each criterion's estimate is near the truth
    assert summary["design"]["medians"]["F4 dopt (every start)"] <= -75.0 + 1e-6
    ident = summary["identification"]
    assert set(ident["table4"]) == {"F1", "F2", "F3", "F4", "F3 own optima"}
    assert max(abs(z) for v in ident["table4"].values() for z in v["z"]) < 4.5
    # the recipe counts the averaging twice: its std is about sqrt(g / K) of the estimator's
    t4, t6 = ident["table4"]["F4"], ident["table6"]
    shrink = np.sqrt(t6["filter_noise_gain"] / t4["periods_averaged"])
    assert 0.5 * shrink < t4["mean_rel_std_recipe"] / t4["mean_rel_std"] < 2.0 * shrink
    # and the estimates obey the estimator's std, not the recipe's
    c = ident["coverage"]
    assert c["runs"] == 4 and c["honest"] >= 0.8 and c["recipe"] < 0.6 and c["rms_z_recipe"] > 2 * c["rms_z_honest"]
    # raw validation RMS = the sensor noise; processed = sqrt(g sigma^2 / K) up to the sampling spread of one period
    np.testing.assert_allclose(t6["noise_only_raw"], np.sqrt(paper_setup.SIGMA2))
    np.testing.assert_allclose(t6["validation_raw"], t6["noise_only_raw"], rtol=0.05)
    assert all(abs(r - 1) < 4 * t6["processed_rms_relative_spread"]
               for r in t6["validation_processed_over_noise_only_with_estimate"])
    # table4.csv: one row per parameter and criterion, the paper's values beside those it has
    import csv

    from dynid_env.paper.identification_study import PAPER_TABLE4

    with open(out / "identification" / "table4.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 5 * 9
    for label in ("F1", "F4"):
        assert [float(r["paper_estimate"]) for r in rows if r["criterion"] == label] == PAPER_TABLE4[label][0]
    assert all(r["paper_estimate"] == "" for r in rows if r["criterion"] == "F3 own optima")
    # F3 of Table 2 uses the paper's goals; the variant the run's own optima
    table2 = (out / "design" / "table2.md").read_text()
    assert "F3 own optima" in table2 and str(paper_setup.F3_GOALS) in table2
    ab = ident["abstract"]["figures"]
    assert abs(ab["paper"]["mean_rms_validation_minus_F4"] - 0.038) < 1e-9
    assert set(ab) == {"honest std, processed RMS", "recipe std, processed RMS", "honest std, raw RMS", "paper"}
    # benchmarks/paper_figures.py turns such summaries into the ranges the docs quote
    bench = _load_benchmark()
    figs = bench.figures_of(summary)
    assert figs["mean rel std F4 honest (%)"] == t4["mean_rel_std"]
    assert figs["validation RMS processed joint2"] == t6["validation_processed"][1]
    rng = bench.ranges({0: figs, 1: {**figs, "largest abs(z)": figs["largest abs(z)"] + 1.0}})
    assert rng["largest abs(z)"]["max"] == rng["largest abs(z)"]["min"] + 1.0 and rng["F4 cond (median)"]["values"] == [
        figs["F4 cond (median)"]] * 2
    md = bench.markdown(rng, [0, 1], quick=True, source="model")
    assert "F4 cond (median)" in md and "0.038" in md


def _load_benchmark():
    path = Path(__file__).resolve().parents[2] / "benchmarks" / "paper_figures.py"
    spec = importlib.util.spec_from_file_location("paper_figures", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_dynid_paper_refuses_a_negative_coverage_count(tmp_path, capsys):
    assert main(["paper", "--quick", "--coverage-runs", "-1", "--source", "model", "-o", str(tmp_path / "p")]) != 0
    assert "coverage_runs" in capsys.readouterr().err
    assert not (tmp_path / "p" / "design").exists()  # refused before any work
