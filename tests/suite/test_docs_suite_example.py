"""The documented example suite parses and runs (with fewer trials)."""

import tomllib
from pathlib import Path

from dynid_env.suite import SuiteSpec, load_suite, run_suite

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "compare_suite.toml"


def test_example_suite_is_valid():
    spec = load_suite(EXAMPLE)
    assert [c.name for c in spec.criteria] == ["cond", "dopt", "goal_attainment", "cond_dopt"]
    assert len(spec.levels) == 3 and spec.trials == 100


def test_example_suite_runs_reduced(tmp_path):
    doc = tomllib.loads(EXAMPLE.read_text())
    # one criterion on a coarse grid keeps the design short; the rest is the documented suite
    doc["criteria"] = doc["criteria"][:1]
    doc["trajectory"].update(harmonics=3, period=10.0, rate=20.0)
    doc["data"]["trials"] = 2
    run = run_suite(SuiteSpec.from_dict(doc), tmp_path, jobs=1)
    assert not run.failed
    assert len(run.records) == 1 + 3 * 3 * 2
