"""`dynid paper` writes the whole report: every table, figure and the index."""

import json

from dynid_env.cli import main


def test_dynid_paper_quick_from_the_model(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--quick", "--starts", "1", "--source", "model", "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "design medians over starts" in printed and "validation RMS per joint" in printed
    for rel in ("README.md", "summary.json", "design/table2.md", "design/table3.csv", "design/figure5_cond_vs_points.png",
                "design/figure6_f4_trajectory.png", "identification/table4.md", "identification/table5.csv",
                "identification/table6.md", "identification/figure4.png", "identification/figure7.png",
                "identification/figure8.png"):
        assert (out / rel).exists(), rel
    index = (out / "README.md").read_text()
    assert "Table 2" in index and "Table 4" in index and "Table 6" in index and "paper" in index
    summary = json.loads((out / "summary.json").read_text())
    # F4 keeps its embedded D-optimality constraint and each criterion's estimate is near the truth
    assert summary["design"]["medians"]["F4 dopt (every start)"] <= -75.0 + 1e-6
    assert max(abs(z) for v in summary["identification"]["table4"].values() for z in v["z"]) < 4.5
