"""Side-by-side comparison suites: criteria x estimators x noise x trials.

>>> from dynid_env.suite import load_suite, run_suite, write_report   # doctest: +SKIP
>>> spec = load_suite("suite.toml")
>>> run = run_suite(spec, "runs/my-suite", jobs=2)
>>> write_report(run)
"""

from dynid_env.suite.report import write_report
from dynid_env.suite.runner import InlineExecutor, SuiteRun, plan_suite, read_results, run_suite
from dynid_env.suite.spec import PluginChoice, SuiteSpec, load_suite

__all__ = ["InlineExecutor", "PluginChoice", "SuiteRun", "SuiteSpec", "load_suite", "plan_suite", "read_results", "run_suite",
           "write_report"]
