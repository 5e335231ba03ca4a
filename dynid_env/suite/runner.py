"""Running a suite: cells through any Executor, each finished cell appended at once.

Files in the output folder:

* ``suite.json`` -- the normalised suite and its fingerprint (a resumed run
  must have the same fingerprint);
* ``results.jsonl`` -- one JSON object per finished cell, flushed as it
  arrives, so a crash or Ctrl-C loses at most the tasks that were running;
* the report (tables, plots, ``summary.json``) written by
  :mod:`dynid_env.suite.report` once every cell is done.

Results do not depend on the order cells finish in, on ``jobs`` or on
resuming: every random draw is seeded from the cell's identity, and the report
sorts cells by key.
"""

from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import Executor, Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from dynid_env.errors import InputError
from dynid_env.suite.cells import cell_key, design_key, run_design, run_estimation
from dynid_env.suite.spec import SuiteSpec

__all__ = ["RESULTS", "InlineExecutor", "SuiteRun", "read_results", "check_suite", "run_suite"]

RESULTS = "results.jsonl"


class InlineExecutor(Executor):
    """Runs each submitted call at once in this process (``--jobs 1``; tests)."""

    def submit(self, fn, /, *args, **kwargs):
        fut = Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - delivered through the future
            fut.set_exception(exc)
        return fut


@dataclass
class SuiteRun:
    """What a run did: the records (sorted by key), the counts and where the files are."""

    spec: SuiteSpec
    out_dir: Path
    records: list = field(default_factory=list)
    computed: int = 0
    reused: int = 0
    wall_time: float = 0.0

    @property
    def failed(self) -> list:
        return [r for r in self.records if r.get("status") != "ok"]


def read_results(path: Path) -> dict:
    """Finished cells of a results file by key; a torn last line (crash mid-write) is ignored."""
    done = {}
    if not path.exists():
        return done
    with path.open() as fh:
        for line in fh:
            line = line.strip()
            if not line:
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            done[rec["key"]] = rec
    return done


def _all_cells(spec: SuiteSpec) -> list[str]:
    keys = [design_key(c.key) for c in spec.criteria]
    for c in spec.criteria:
        for level in range(len(spec.levels)):
            for trial in range(spec.trials):
                for e in spec.estimators:
                    for a in range(len(spec.assumed)):
                        keys.append(cell_key(c.key, e.key, level, a, trial))
    return keys


def check_suite(spec: SuiteSpec) -> None:
    """Refuse, before any cell runs, what no cell could do: an unknown criterion or estimator name
    or option (with the closest names), or noise variances that do not fit the robot's joints.
    A plugin that *fails* while running still fails only its own cells."""
    from dynid_env.plugins import get_host

    from dynid_env.design.optimizer import resolve_criterion
    from dynid_env.errors import DynIdError
    from dynid_env.suite.cells import _model

    host = get_host()
    for kind, choices in (("criteria", spec.criteria), ("estimators", spec.estimators)):
        for i, choice in enumerate(choices):
            try:
                if kind == "criteria":
                    resolve_criterion(choice.name, choice.options, host=host)
                else:
                    host.estimators.get(choice.name)(**choice.options)
            except DynIdError as exc:
                raise InputError(f"suite: {kind}[{i}] ({choice.key}): {exc}") from exc
    n_dof = _model(spec).n_dof
    for where, values in ([(f"noise.variances[{i}]", v) for i, v in enumerate(spec.levels)]
                          + [(f"noise.assumed[{i}]", v) for i, v in enumerate(spec.assumed) if v != "true"]
                          + [("design.sigma", spec.design_sigma)]):
        if len(values) != n_dof:
            raise InputError(f"suite: {where} has {len(values)} variances; robot {spec.robot!r} has {n_dof} joints "
                             "(one variance per joint)")


def run_suite(spec: SuiteSpec, out_dir, *, executor: Executor | None = None, jobs: int | None = None,
              resume: bool = False, progress=None, chunk: int | None = None) -> SuiteRun:
    """Run every cell of ``spec`` not yet in ``out_dir/results.jsonl``.

    Parameters
    ----------
    executor : any :class:`concurrent.futures.Executor` (e.g. a Dask
        ``distributed.Client`` or Ray's executor); default: a process pool with
        ``jobs`` workers (``jobs=1``: in this process).
    resume : continue a run in ``out_dir``; without it the folder must hold no results.
    progress : callable(done, total, eta_seconds) called as cells finish.
    chunk : trials per estimation task (default: enough tasks to keep every worker busy, at most 10).
    """
    t_start = time.perf_counter()
    check_suite(spec)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    meta_path, res_path = out_dir / "suite.json", out_dir / RESULTS
    meta = {"suite": spec.to_dict(), "fingerprint": spec.fingerprint()}
    if res_path.exists() and res_path.stat().st_size:
        if not resume:
            raise InputError(f"{out_dir} already holds results of a suite run; pass --resume to complete it "
                             "or choose another output folder")
        old = json.loads(meta_path.read_text()) if meta_path.exists() else {}
        if old.get("fingerprint") != meta["fingerprint"]:
            raise InputError(f"{out_dir} holds results of a different suite (fingerprint {old.get('fingerprint')} "
                             f"!= {meta['fingerprint']}); use another output folder")
    meta_path.write_text(json.dumps(meta, indent=2))
    done = read_results(res_path)
    all_keys = _all_cells(spec)
    wanted = [k for k in all_keys if k not in done]
    run = SuiteRun(spec, out_dir, reused=len(all_keys) - len(wanted))
    jobs = jobs or os.cpu_count() or 1
    own_executor = executor is None
    if own_executor:
        executor = InlineExecutor() if jobs == 1 else ProcessPoolExecutor(max_workers=jobs)
    spec_dict = spec.to_dict()
    total, finished = len(all_keys), len(all_keys) - len(wanted)
    t0 = time.perf_counter()
    computed_here = 0

    def record(fh, recs):
        nonlocal finished, computed_here
        for rec in recs:
            fh.write(json.dumps(rec) + "\n")
            done[rec["key"]] = rec
        fh.flush()
        os.fsync(fh.fileno())
        finished += len(recs)
        computed_here += len(recs)
        if progress is not None:
            rate = computed_here / max(time.perf_counter() - t0, 1e-9)
            progress(finished, total, (total - finished) / rate if rate > 0 else math.inf)

    wanted_set = set(wanted)
    try:
        with res_path.open("a") as fh:
            if progress is not None:
                progress(finished, total, math.inf)
            futures = [executor.submit(run_design, spec_dict, i) for i, c in enumerate(spec.criteria)
                       if design_key(c.key) in wanted_set]
            for fut in as_completed(futures):
                record(fh, [fut.result()])
            tasks = []
            n_workers = jobs
            for c in spec.criteria:
                design = done.get(design_key(c.key))
                for level in range(len(spec.levels)):
                    trials = [t for t in range(spec.trials)
                              if any(cell_key(c.key, e.key, level, a, t) in wanted_set
                                     for e in spec.estimators for a in range(len(spec.assumed)))]
                    if not trials:
                        continue
                    if design is None or design.get("status") != "ok":
                        why = design.get("error", "design failed") if design else "no design"
                        record(fh, [{"key": k, "kind": "estimate", "criterion": c.key, "noise": level,
                                     "status": "failed", "error": f"no trajectory for criterion {c.key!r}: {why}"}
                                    for k in all_keys if k.startswith(f"estimate|{c.key}|") and f"|noise={level}|" in k
                                    and k in wanted_set])
                        continue
                    size = chunk or max(1, min(10, math.ceil(spec.trials * len(spec.levels) * len(spec.criteria)
                                                              / (4 * n_workers))))
                    for s in range(0, len(trials), size):
                        part = trials[s:s + size]
                        need = [k for t in part for e in spec.estimators for a in range(len(spec.assumed))
                                if (k := cell_key(c.key, e.key, level, a, t)) in wanted_set]
                        tasks.append(executor.submit(run_estimation, spec_dict, c.key, design["trajectory"],
                                                     level, part, need))
            for fut in as_completed(tasks):
                record(fh, fut.result())
    except BaseException:
        # Ctrl-C or a crash: what is in results.jsonl stays; do not wait for running tasks.
        if own_executor:
            executor.shutdown(wait=False, cancel_futures=True)
        raise
    if own_executor:
        executor.shutdown(wait=True)
    run.records = [done[k] for k in sorted(done) if k in set(all_keys)]
    run.computed = computed_here
    run.wall_time = time.perf_counter() - t_start
    return run
