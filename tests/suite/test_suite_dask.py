"""Suites on a Dask cluster give the same results as the local process pool (issue 15 §5).

A local cluster of 2 worker processes on loopback stands in for a real one: the client, the
scheduler protocol and the workers are the ones ``dynid compare --executor dask --scheduler``
talks to.
"""

import json

import pytest

from dynid_env.suite import SuiteSpec, run_suite

from test_suite import SMALL, _strip


def _same(records):
    return [{k: v for k, v in r.items() if k != "env"} for r in _strip(records)]


@pytest.fixture(scope="module")
def cluster():
    import distributed  # the test extra installs dask[distributed]

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address="127.0.0.1:0") as cl:
        yield cl


def test_a_dask_client_runs_the_suite_like_the_process_pool(cluster, tmp_path):
    from distributed import Client

    spec = SuiteSpec.from_dict(SMALL)
    local = run_suite(spec, tmp_path / "pool", jobs=2)
    with Client(cluster) as client:
        on_dask = run_suite(spec, tmp_path / "dask", executor=client, jobs=2)
    assert not on_dask.failed and len(on_dask.records) == spec.n_cells
    assert _same(on_dask.records) == _same(local.records)
    # the workers run the same code as here: one environment
    assert {r["env"] for r in on_dask.records} == {on_dask.environment_id}


def test_cli_executor_dask_with_a_scheduler_address(cluster, tmp_path, capsys):
    from dynid_env.cli import main

    suite = tmp_path / "s.toml"
    suite.write_text("""
name = "on-dask"
[trajectory]
harmonics = 3
period = 10.0
rate = 20.0
[[criteria]]
name = "cond"
[[estimators]]
name = "wls"
[data]
trials = 3
""")
    out = tmp_path / "out"
    assert main(["compare", str(suite), "-o", str(out), "--quiet", "--executor", "dask",
                 "--scheduler", cluster.scheduler_address]) == 0
    assert "4 cells (4 computed, 0 reused), 0 failed" in capsys.readouterr().out
    assert len((out / "results.jsonl").read_text().splitlines()) == 4
    assert json.loads((out / "summary.json").read_text())["failed"] == 0
    assert main(["compare", str(suite), "-o", str(tmp_path / "x"), "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--scheduler needs --executor dask" in capsys.readouterr().err


def test_cli_executor_dask_without_a_scheduler_starts_a_local_cluster(tmp_path, capsys):
    from dynid_env.cli import main

    suite = tmp_path / "s.toml"
    suite.write_text('[trajectory]\nharmonics = 3\nperiod = 10.0\nrate = 20.0\n[[criteria]]\nname = "cond"\n'
                     '[[estimators]]\nname = "wls"\n[data]\ntrials = 1\n')
    assert main(["compare", str(suite), "-o", str(tmp_path / "out"), "--quiet", "--executor", "dask", "-j", "1"]) == 0
    assert "2 cells (2 computed, 0 reused), 0 failed" in capsys.readouterr().out
