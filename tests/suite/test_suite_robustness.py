"""Suites survive what happens to long runs: torn lines, two runs in one folder, a killed parent,
absurd trial counts, NaN designs, estimators that write into their input (issue 14 §5)."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tracemalloc
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from dynid_env.suite import SuiteSpec, plan_suite, read_results, run_suite
from dynid_env.suite.lock import LOCK_NAME, SuiteLock, SuiteLockedError
from dynid_env.suite.results import repair_results

from test_suite import SMALL, _strip

TINY = dict(SMALL, estimators=[{"name": "wls"}], noise={"variances": [[5.0832, 0.0499]]}, data={"trials": 2})


def _spawn(code: str, *args, pipe: bool = True) -> subprocess.Popen:
    env = dict(os.environ, OMP_NUM_THREADS="1")
    # no pipes for a process whose children might outlive it: reading them would wait for those
    out = subprocess.PIPE if pipe else subprocess.DEVNULL
    return subprocess.Popen([sys.executable, "-c", textwrap.dedent(code), *map(str, args)], env=env,
                            stdout=out, stderr=out, text=True)


def test_a_torn_last_line_is_cut_before_appending(tmp_path):
    spec = SuiteSpec.from_dict(TINY)
    run_suite(spec, tmp_path, jobs=1, max_cells=2)
    res = tmp_path / "results.jsonl"
    whole = res.read_text()
    res.write_text(whole + '{"key": "estimate|cond|wls|noise=0|sigma=0|trial=1", "kind": "est')  # kill -9 mid-write
    notes = []
    run = run_suite(spec, tmp_path, jobs=1, resume=True, note=notes.append)
    assert any("torn last line" in n for n in notes) and run.notes == notes
    lines = res.read_text().splitlines()
    assert res.read_text().startswith(whole)
    recs = [json.loads(line) for line in lines]  # every line is a whole record: nothing glued on the fragment
    assert len(recs) == len(run.records) == spec.n_cells and all(r["status"] == "ok" for r in recs)
    # a complete record that only lacks its newline is kept
    res.write_text(lines[0] + "\n" + lines[1])
    assert "no newline" in repair_results(res) and list(read_results(res)) == [json.loads(x)["key"] for x in lines[:2]]


def test_a_second_run_is_refused_and_a_dead_runs_lock_is_taken_over(tmp_path):
    holder = _spawn("""
        import sys, time
        from dynid_env.suite.lock import SuiteLock
        SuiteLock(sys.argv[1]).acquire()
        print("locked", flush=True)
        time.sleep(120)
    """, tmp_path)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(SuiteLockedError, match=rf"PID {holder.pid} on host \S+"):
            run_suite(SuiteSpec.from_dict(TINY), tmp_path, jobs=1)
        assert not (tmp_path / "results.jsonl").exists()
    finally:
        holder.kill()  # kill -9: the lock file stays, naming a process that is gone
        holder.communicate()
    assert json.loads((tmp_path / LOCK_NAME).read_text())["pid"] == holder.pid
    run = run_suite(SuiteSpec.from_dict(TINY), tmp_path, jobs=1)
    assert any(f"stale lock {LOCK_NAME} of PID {holder.pid}" in n for n in run.notes)
    assert not run.failed and not (tmp_path / LOCK_NAME).exists()
    # in one process too: the OS lock is per open file
    with SuiteLock(tmp_path):
        with pytest.raises(SuiteLockedError, match=f"PID {os.getpid()}"):
            run_suite(SuiteSpec.from_dict(TINY), tmp_path, jobs=1, resume=True)


def _descendants(pid: int) -> set[int]:  # from /proc: this test runs on Linux
    children: dict = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            children.setdefault(ppid, []).append(int(entry.name))
    found, todo = set(), [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            if c not in found:
                found.add(c)
                todo.append(c)
    return found


def _running(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")  # a zombie has exited (nobody may reap it in a container)


def test_workers_exit_when_the_parent_is_killed(tmp_path):
    parent = _spawn("""
        import json, sys
        from dynid_env.suite import SuiteSpec, run_suite
        run_suite(SuiteSpec.from_dict(json.loads(sys.argv[2])), sys.argv[1], jobs=2)
    """, tmp_path, json.dumps(dict(TINY, data={"trials": 10**6})), pipe=False)
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:  # wait until the workers are computing estimates
            text = (tmp_path / "results.jsonl").read_text() if (tmp_path / "results.jsonl").exists() else ""
            if text.count("\n") > 3:
                break
            if parent.poll() is not None:
                pytest.fail(f"the suite ended early (status {parent.returncode})")
            time.sleep(0.1)
        workers = {p for p in _descendants(parent.pid) if _running(p)}
        assert len(workers) >= 2
    finally:
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline and any(_running(p) for p in workers):
        time.sleep(0.1)
    alive = [p for p in workers if _running(p)]
    for p in alive:  # do not leave them behind when this fails
        os.kill(p, signal.SIGKILL)
    assert not alive, f"pool workers {alive} outlived their parent"


def test_huge_trial_counts_are_counted_and_run_in_pieces_without_listing_cells(tmp_path, capsys):
    doc = dict(TINY, data={"trials": 10**8})
    spec = SuiteSpec.from_dict(doc)
    tracemalloc.start()
    try:
        assert spec.n_cells == 1 + 10**8
        assert plan_suite(spec, tmp_path)["to_compute"] == 1 + 10**8
        run = run_suite(spec, tmp_path, jobs=1, max_cells=7)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 50e6, f"peak {peak / 1e6:.0f} MB"
    assert run.computed == 7 and not run.complete and len(run.records) == 7
    assert plan_suite(spec, tmp_path) == {"cells": 1 + 10**8, "designs": 1, "estimates": 10**8, "done": 7,
                                          "to_compute": 10**8 - 6}
    from dynid_env.cli import main

    suite = tmp_path / "huge.toml"
    suite.write_text('[[criteria]]\nname = "cond"\n[[estimators]]\nname = "wls"\n[data]\ntrials = 100000000\n')
    assert main(["compare", str(suite), "-o", str(tmp_path / "cli"), "--dry-run"]) == 0
    assert "100000001 cells (1 designs, 100000000 estimates); 0 already in" in capsys.readouterr().out
    assert not (tmp_path / "cli").exists()


def test_a_design_with_a_non_finite_criterion_fails_and_nothing_runs_on_it(tmp_path, monkeypatch):
    import dynid_env.design.optimizer as optimizer

    real = optimizer.design_trajectory

    def nan_design(*args, **kwargs):
        res = real(*args, **kwargs)
        start = SimpleNamespace(index=0, feasible=True, value=float("nan"), status="ok")
        return SimpleNamespace(value=float("nan"), starts=[start], trajectory=res.trajectory, criteria=res.criteria)

    monkeypatch.setattr(optimizer, "design_trajectory", nan_design)
    run = run_suite(SuiteSpec.from_dict(TINY), tmp_path, jobs=1)
    design = next(r for r in run.records if r["kind"] == "design")
    assert design["status"] == "failed" and "non-finite value (nan)" in design["error"]
    estimates = [r for r in run.records if r["kind"] == "estimate"]
    assert len(estimates) == 2 and all(r["status"] == "failed" and "no trajectory" in r["error"] for r in estimates)
    assert all("theta" not in r for r in estimates)


def test_an_estimator_writing_into_its_input_fails_alone(tmp_path, monkeypatch):
    import dynid_env.plugins
    from dynid_env.plugins import PluginHost, hookimpl
    from dynid_env.plugins.estimator import Estimator

    class Writer(Estimator):
        name = "writer"

        def fit(self, data):
            data.tau[:] = 0.0  # would corrupt what the next estimator of the trial sees
            self.theta_ = np.zeros(data.W.shape[1])
            return self

    class Extra:
        @hookimpl
        def dynid_add_estimators(self):
            return [Writer]

    host = PluginHost()
    host.register(Extra(), name="test-writer")
    monkeypatch.setattr(dynid_env.plugins, "get_host", lambda: host)
    spec = SuiteSpec.from_dict(dict(SMALL, estimators=[{"name": "writer"}, {"name": "wls"}]))
    run = run_suite(spec, tmp_path, jobs=1)
    writer = [r for r in run.records if r.get("estimator") == "writer"]
    assert writer and all(r["status"] == "failed" and "read-only" in r["error"] for r in writer)
    # wls after it sees the untouched data: the same estimates as in a suite without the writer
    alone = run_suite(SuiteSpec.from_dict(dict(SMALL, estimators=[{"name": "wls"}])), tmp_path / "alone", jobs=1)
    mine = [r for r in _strip(run.records) if r.get("estimator") == "wls"]
    assert all(r["status"] == "ok" for r in mine) and len(mine) == 12
    assert [r["theta"] for r in mine] == [r["theta"] for r in _strip(alone.records) if r["kind"] == "estimate"]
