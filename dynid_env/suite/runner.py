"""Running a suite: cells through any Executor, each finished cell appended at once.

Files in the output folder:

* ``suite.lock`` -- held while a run works in the folder (:mod:`dynid_env.suite.lock`): a
  second run into the same folder is refused, a lock left by a killed run is taken over;
* ``suite.json`` -- the normalised suite, its fingerprint, and the environment (package
  versions, plugin code hashes, :mod:`dynid_env.suite.environment`) of every run that wrote
  results here; a resumed run must have the same suite, and the same environment unless forced;
* ``results.jsonl`` -- one JSON object per finished cell, flushed as it arrives, so a crash or
  Ctrl-C loses at most the tasks that were running (:mod:`dynid_env.suite.results`);
* the report (tables, plots, ``summary.json``) written by :mod:`dynid_env.suite.report`.

Cells are generated lazily: a suite of 10**8 trials is counted (:attr:`SuiteSpec.n_cells`),
planned (:func:`plan_suite`) and run in bounded pieces (``max_cells``) without a list of its
cells, and at most a few tasks per worker are in flight at any time.

Results do not depend on the order cells finish in, on ``jobs``, on the executor or on
resuming: every random draw is seeded from the cell's identity, and the report sorts cells by key.
"""

from __future__ import annotations

import json
import math
import os
import time
from concurrent.futures import FIRST_COMPLETED, Executor, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path

from dynid_env.errors import InputError
from dynid_env.files import check_writable, write_text
from dynid_env.suite.cells import cell_key, design_key, run_design, run_estimation
from dynid_env.suite.environment import environment, environment_changes, environment_id
from dynid_env.suite.lock import SuiteLock
from dynid_env.suite.results import RESULTS, read_results, repair_results
from dynid_env.suite.spec import SuiteSpec
from dynid_env.suite.workers import watch_parent

__all__ = ["RESULTS", "InlineExecutor", "SuiteRun", "read_results", "check_suite", "plan_suite", "run_suite"]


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
    """What a run did: the records (sorted by key), the counts and where the files are.

    ``complete`` is false when ``max_cells`` stopped the run early (``--resume`` continues it);
    ``notes`` holds one sentence per thing the run repaired or took over (a torn last line, a
    stale lock, a forced resume over other code); ``environments`` maps the ``env`` id that
    every record carries to the package versions and plugin code that computed it.
    """

    spec: SuiteSpec
    out_dir: Path
    records: list = field(default_factory=list)
    computed: int = 0
    reused: int = 0
    wall_time: float = 0.0
    complete: bool = True
    notes: list = field(default_factory=list)
    environment_id: str = ""
    environments: dict = field(default_factory=dict)

    @property
    def failed(self) -> list:
        return [r for r in self.records if r.get("status") != "ok"]


def _belongs(spec: SuiteSpec, key: str, crits: set, ests: set) -> bool:
    """Is ``key`` a cell of ``spec``? (parsed, so no list of the suite's cells is needed)"""
    if key.startswith("design|"):
        return key[len("design|"):] in crits
    parts = key.split("|")
    if len(parts) != 6 or parts[0] != "estimate" or parts[1] not in crits or parts[2] not in ests:
        return False
    try:
        level, assumed, trial = (int(p.split("=", 1)[1]) for p in parts[3:])
    except (IndexError, ValueError):
        return False
    return 0 <= level < len(spec.levels) and 0 <= assumed < len(spec.assumed) and 0 <= trial < spec.trials


def _own(spec: SuiteSpec, done: dict) -> dict:
    crits, ests = {c.key for c in spec.criteria}, {e.key for e in spec.estimators}
    return {k: r for k, r in done.items() if _belongs(spec, k, crits, ests)}


def plan_suite(spec: SuiteSpec, out_dir=None) -> dict:
    """Count, without running or listing them, the cells of ``spec`` and how many of them
    ``out_dir/results.jsonl`` already holds: ``{"cells", "designs", "estimates", "done", "to_compute"}``."""
    designs = len(spec.criteria)
    done = 0
    if out_dir is not None and (Path(out_dir) / RESULTS).exists():
        done = len(_own(spec, read_results(Path(out_dir) / RESULTS)))
    return {"cells": spec.n_cells, "designs": designs, "estimates": spec.n_cells - designs, "done": done,
            "to_compute": spec.n_cells - done}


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



def _read_meta(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return {}


def _check_resume(out_dir: Path, meta_old: dict, spec: SuiteSpec, done: dict, env_id: str, env: dict,
                  force: bool, note) -> None:
    """Refuse to resume a different suite, or (unless ``force``) results of other code."""
    if meta_old.get("fingerprint") != spec.fingerprint():
        raise InputError(f"{out_dir} holds results of a different suite (fingerprint {meta_old.get('fingerprint')} "
                         f"!= {spec.fingerprint()}); use another output folder")
    known = dict(meta_old.get("environments") or {})
    counts: dict = {}
    for rec in done.values():
        counts[rec.get("env")] = counts.get(rec.get("env"), 0) + 1
    foreign = {k: n for k, n in counts.items() if k != env_id}
    if not foreign:
        return
    lines = []
    for old_id, n in sorted(foreign.items(), key=lambda kv: str(kv[0])):
        if old_id is None or old_id not in known:
            lines.append(f"{n} cells record no known environment (written by an older dynid-env)")
            continue
        changes = environment_changes(known[old_id], env) or ["the environment id differs"]
        lines.append(f"{n} cells were computed with environment {old_id}: " + "; ".join(changes))
    what = "\n  ".join(lines)
    if not force:
        raise InputError(
            f"{out_dir}: --resume would reuse results computed with other code or versions than now "
            f"(environment {env_id}):\n  {what}\nUse another output folder to start afresh, or --resume --force "
            "to keep those cells and compute only the missing ones with the current code (the results will then "
            "be mixed; summary.json records which cells came from which versions).")
    note(f"--force: results will be mixed: {sum(foreign.values())} reused cells were computed with other code "
         f"than the {spec.n_cells - len(done)} computed now (environment {env_id}): {'; '.join(lines)}")


def _as_executor(executor):
    """A Dask ``distributed.Client`` is not itself a ``concurrent.futures.Executor``; its
    ``get_executor()`` is (futures that ``concurrent.futures.wait`` understands)."""
    if executor is not None and not isinstance(executor, Executor) and hasattr(executor, "get_executor"):
        return executor.get_executor(pure=False)
    return executor


def run_suite(spec: SuiteSpec, out_dir, *, executor=None, jobs: int | None = None, resume: bool = False,
              force: bool = False, progress=None, chunk: int | None = None, max_cells: int | None = None,
              note=None) -> SuiteRun:
    """Run every cell of ``spec`` not yet in ``out_dir/results.jsonl``.

    Parameters
    ----------
    executor : a :class:`concurrent.futures.Executor` (a thread pool, Ray's executor, ...) or a
        Dask ``distributed.Client``; default: a process pool with ``jobs`` workers (``jobs=1``:
        in this process) whose workers end when this process dies.
    jobs : worker processes of the default pool; with an ``executor``, its parallelism (how
        many tasks to keep in flight: about four per worker).
    resume : continue a run in ``out_dir``; without it the folder must hold no results.
    force : with ``resume``, reuse results computed by other package versions or plugin code
        (refused otherwise, naming what changed); the run's notes say the results are mixed.
    progress : callable(done, total, eta_seconds) called as cells finish.
    chunk : trials per estimation task (default: enough tasks to keep every worker busy, at most 10).
    max_cells : compute at most this many cells now (``complete`` is then false and a later
        ``resume`` goes on); cells are generated lazily, never listed.
    note : callable(str), told at once of what the run repaired or took over (also in ``notes``).
    """
    t_start = time.perf_counter()
    check_suite(spec)
    if max_cells is not None and max_cells < 0:
        raise InputError(f"max_cells: expected an integer >= 0, got {max_cells!r}")
    out_dir = Path(out_dir)
    check_writable(out_dir, what="suite output", folder=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    run = SuiteRun(spec, out_dir)

    def tell(text: str) -> None:
        run.notes.append(text)
        if note is not None:
            note(text)

    with SuiteLock(out_dir) as lock:
        if lock.taken_over:
            tell(lock.taken_over)
        _run_locked(run, spec, out_dir, _as_executor(executor), jobs, resume, force, progress, chunk, max_cells, tell)
    run.wall_time = time.perf_counter() - t_start
    return run


def _run_locked(run, spec, out_dir, executor, jobs, resume, force, progress, chunk, max_cells, tell) -> None:
    meta_path, res_path = out_dir / "suite.json", out_dir / RESULTS
    env = environment(spec)
    env_id = environment_id(env)
    meta_old = _read_meta(meta_path)
    if res_path.exists() and res_path.stat().st_size:
        if not resume:
            raise InputError(f"{out_dir} already holds results of a suite run; pass --resume to complete it "
                             "or choose another output folder")
        repaired = repair_results(res_path)
        if repaired:
            tell(repaired)
    skipped: list = []
    done = read_results(res_path, notes=skipped)
    for text in skipped[:3]:
        tell(text)
    if done:
        _check_resume(out_dir, meta_old, spec, done, env_id, env, force, tell)
    environments = dict(meta_old.get("environments") or {}) if done else {}
    environments[env_id] = env

    def save_meta():
        write_text(meta_path, json.dumps({"suite": spec.to_dict(), "fingerprint": spec.fingerprint(),
                                          "environment_id": env_id, "environment": env,
                                          "environments": environments}, indent=2))

    save_meta()
    own = _own(spec, done)
    total = spec.n_cells
    run.reused = len(own)
    budget = math.inf if max_cells is None else int(max_cells)
    jobs = jobs or os.cpu_count() or 1
    own_executor = executor is None
    if own_executor:
        executor = InlineExecutor() if jobs == 1 else ProcessPoolExecutor(
            max_workers=jobs, initializer=watch_parent, initargs=(os.getpid(),))
    spec_dict = spec.to_dict()
    state = {"finished": len(own), "computed": 0}
    t0 = time.perf_counter()
    new_env = False

    def record(fh, recs):
        nonlocal new_env
        for rec in recs:
            detail = rec.pop("env_detail", None)  # kept once in suite.json, not in every line
            if detail is not None and rec.get("env") not in environments:
                environments[rec["env"]] = detail
                new_env = True
            fh.write(json.dumps(rec) + "\n")
            done[rec["key"]] = rec
        fh.flush()
        os.fsync(fh.fileno())
        state["finished"] += len(recs)
        state["computed"] += len(recs)
        if progress is not None:
            rate = state["computed"] / max(time.perf_counter() - t0, 1e-9)
            progress(state["finished"], total, (total - state["finished"]) / rate if rate > 0 else math.inf)

    pending: set = set()
    max_inflight = 4 * jobs

    def collect(fh, block: bool):
        if not pending:
            return
        finished, _ = wait(pending, timeout=None if block else 0, return_when=FIRST_COMPLETED)
        for fut in finished:
            pending.discard(fut)
            res = fut.result()
            record(fh, res if isinstance(res, list) else [res])

    def submit(fh, fn, *args):
        while len(pending) >= max_inflight:
            collect(fh, True)
        pending.add(executor.submit(fn, *args))

    try:
        with res_path.open("a") as fh:
            if progress is not None:
                progress(state["finished"], total, math.inf)
            for i, c in enumerate(spec.criteria):
                if design_key(c.key) not in done and budget > 0:
                    budget -= 1
                    submit(fh, run_design, spec_dict, i, env_id)
            while pending:
                collect(fh, True)
            size = chunk or max(1, min(10, math.ceil(spec.trials * len(spec.levels) * len(spec.criteria)
                                                      / (4 * jobs))))
            for kind, payload in _estimation_work(spec, done, size):
                if budget <= 0:
                    break
                need = payload["need"][:budget] if budget < len(payload["need"]) else payload["need"]
                budget -= len(need)
                if kind == "failed":
                    record(fh, [dict(payload["record"], **_key_fields(spec, k), env=env_id) for k in need])
                    continue
                trials = sorted({_trial_of(k) for k in need})
                submit(fh, run_estimation, spec_dict, payload["criterion"], payload["trajectory"],
                       payload["level"], trials, need, env_id)
                collect(fh, False)
            while pending:
                collect(fh, True)
    except BaseException:
        # Ctrl-C or a crash: what is in results.jsonl stays; do not wait for running tasks.
        for fut in pending:
            fut.cancel()
        if own_executor:
            executor.shutdown(wait=False, cancel_futures=True)
        raise
    finally:
        if new_env:
            save_meta()
    if own_executor:
        executor.shutdown(wait=True)
    mine = _own(spec, done)
    run.records = [mine[k] for k in sorted(mine)]
    run.computed = state["computed"]
    run.complete = len(mine) == total
    run.environment_id, run.environments = env_id, environments


def _trial_of(key: str) -> int:
    return int(key.rsplit("|trial=", 1)[1])


def _key_fields(spec: SuiteSpec, key: str) -> dict:
    """The fields of an estimate record that its key determines."""
    _, crit, est, level, assumed, trial = key.split("|")
    return {"key": key, "criterion": crit, "estimator": est, "noise": int(level.split("=")[1]),
            "assumed": int(assumed.split("=")[1]), "trial": int(trial.split("=")[1])}


def _estimation_work(spec: SuiteSpec, done: dict, size: int):
    """Lazily, per (criterion, noise level, chunk of ``size`` trials): the cell keys still to do,
    as ``("task", ...)`` or, when the criterion's design failed, ``("failed", ...)``."""
    for c in spec.criteria:
        design = done.get(design_key(c.key))
        for level in range(len(spec.levels)):
            for s in range(0, spec.trials, size):
                need = [k for t in range(s, min(s + size, spec.trials)) for e in spec.estimators
                        for a in range(len(spec.assumed)) if (k := cell_key(c.key, e.key, level, a, t)) not in done]
                if not need:
                    continue
                if design is None or design.get("status") != "ok":
                    why = design.get("error", "design failed") if design else "no design"
                    yield "failed", {"need": need, "record": {
                        "kind": "estimate", "status": "failed", "error": f"no trajectory for criterion {c.key!r}: {why}"}}
                    continue
                yield "task", {"need": need, "criterion": c.key, "trajectory": design["trajectory"], "level": level}
