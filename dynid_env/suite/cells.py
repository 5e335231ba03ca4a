"""The work units of a suite.  Top-level functions of plain arguments, so any
:class:`concurrent.futures.Executor` (processes, Dask, Ray) can run them.

* a **design cell** optimises the excitation trajectory of one criterion;
* an **estimation task** simulates one data set -- one criterion's trajectory,
  one noise level, one trial -- and runs every estimator under every assumed
  noise covariance on it, giving one cell each.  Every estimator sees the same
  data: the noise seed depends on (suite seed, criterion, noise level, trial)
  only, so comparisons are paired.

A cell never raises: an error (or a NaN estimate, or a design whose criterion value is not
finite) is recorded with ``status = "failed"`` and the message, and the suite goes on; nothing
downstream runs on a failed design.

Every record carries ``env``, the id of the environment (package versions, plugin code) of the
process that computed it (:mod:`dynid_env.suite.environment`); when that differs from the id
the caller expected (a Dask worker with other code, say) the record also carries the details.

Estimators do not share writable arrays: each gets its own :class:`IdentificationData`, whose
arrays are read-only, over data whose cached buffers are read-only at the source; an estimator
that writes into its input fails its own cell and changes nothing the next one sees.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
import traceback

import numpy as np

__all__ = ["stable_seed", "design_key", "cell_key", "run_design", "run_estimation"]

_CACHE: dict = {}  # per worker process: models and observation matrices, rebuilt when absent


def stable_seed(*parts) -> int:
    """A 63-bit seed from the text of ``parts`` (stable across processes and Python runs)."""
    return int.from_bytes(hashlib.sha256("|".join(map(str, parts)).encode()).digest()[:8], "little") >> 1


def design_key(crit_key: str) -> str:
    return f"design|{crit_key}"


def cell_key(crit_key: str, est_key: str, level: int, assumed: int, trial: int) -> str:
    return f"estimate|{crit_key}|{est_key}|noise={level}|sigma={assumed}|trial={trial}"


def _model(spec):
    key = ("model", spec.robot, spec.model)
    if key not in _CACHE:
        from dynid_env.identification.identify import resolve_model

        _CACHE[key] = resolve_model(spec.robot, spec.model)
    return _CACHE[key]


def _failure(exc: BaseException) -> dict:
    return {"status": "failed", "error": f"{type(exc).__name__}: {exc}",
            "traceback": "".join(traceback.format_exception_only(type(exc), exc)).strip()}


def _stamp(rec: dict, spec, expected_env: str | None) -> dict:
    from dynid_env.suite.environment import worker_environment_id

    env_id, env = worker_environment_id(spec)
    rec["env"] = env_id
    if expected_env is not None and env_id != expected_env:
        rec["env_detail"] = env
    return rec


class DesignFailure(Exception):
    """A design ran but gave nothing an estimate may run on (not a plugin exception)."""


def _check_design(choice, res) -> None:
    starts = list(res.starts)
    usable = [s for s in starts if s.feasible and math.isfinite(float(s.value))]
    if not math.isfinite(float(res.value)):
        raise DesignFailure(f"criterion {choice.key!r} returned a non-finite value ({float(res.value)!r}) at the "
                            f"chosen design ({len(usable)} of {len(starts)} starts usable); no estimate runs on it")
    if not usable:
        why = "; ".join(f"start {s.index}: {'feasible' if s.feasible else 'infeasible'}, value {float(s.value)!r}, "
                        f"{s.status}" for s in starts[:5])
        raise DesignFailure(f"criterion {choice.key!r}: all {len(starts)} starts failed ({why})")


def run_design(spec_dict: dict, crit_index: int, expected_env: str | None = None) -> dict:
    """Optimise the trajectory of criterion ``crit_index``; returns the design record."""
    from dynid_env.design.optimizer import design_trajectory
    from dynid_env.suite.spec import SuiteSpec

    spec = SuiteSpec.from_normalized(spec_dict)
    choice = spec.criteria[crit_index]
    rec = {"key": design_key(choice.key), "kind": "design", "criterion": choice.key}
    t0 = time.perf_counter()
    try:
        model = _model(spec)
        res = design_trajectory(model, choice.name, options=choice.options, n_harmonics=spec.harmonics,
                                period=spec.period, rate=spec.rate, Sigma=list(spec.design_sigma),
                                starts=spec.starts, seed=spec.seed)
        _check_design(choice, res)
        rec.update(status="ok", trajectory=res.trajectory.to_dict(), criteria=_clean(res.criteria),
                   starts=[_clean(s.criteria) for s in res.starts], feasible=[bool(s.feasible) for s in res.starts])
    except Exception as exc:  # noqa: BLE001 - a failing plugin is recorded, not fatal
        rec.update(_failure(exc))
    rec["seconds"] = time.perf_counter() - t0
    return _stamp(rec, spec, expected_env)


def _clean(d: dict) -> dict:
    return {k: (float(v) if v is not None and math.isfinite(float(v)) else None) for k, v in d.items()}


def _simulate(spec, model, trajectory_dict: dict, crit_key: str, level: int, trial: int):
    """One data set: (IdentificationData without Sigma, truth) for the suite's data source."""
    from dynid_env.plugins.estimator import IdentificationData

    from dynid_env.trajectory.fourier import FourierTrajectory, time_grid

    truth = model.theta
    variances = np.asarray(spec.levels[level], dtype=float)
    if variances.shape != (model.n_dof,):
        raise ValueError(f"noise.variances[{level}] has {variances.size} variances, the robot {model.n_dof} joints")
    rng = np.random.default_rng(stable_seed(spec.seed, crit_key, level, trial))
    cache_key = ("W", crit_key, spec.robot, spec.model, repr(sorted(trajectory_dict.items())))
    if spec.source == "model":
        if cache_key not in _CACHE:
            traj = FourierTrajectory.from_dict(trajectory_dict)
            t = time_grid(spec.period, spec.rate)
            q, dq, ddq = traj.sample(t)
            W = model.regressor(q, dq, ddq).reshape(-1, model.n_params)
            cached = (t, q, dq, ddq, W, W @ truth)
            for x in cached:  # shared by every later cell of this worker: nobody may write into them
                x.flags.writeable = False
            _CACHE[cache_key] = cached
        t, q, dq, ddq, W, tau0 = _CACHE[cache_key]
        # the mean of P periods of white noise of variance s2 has variance s2 / P
        noise = rng.standard_normal((t.size, model.n_dof)) * np.sqrt(variances / spec.periods)
        tau = tau0 + noise.reshape(-1)
        tau.flags.writeable = False  # one data set, every estimator of the trial
        data = IdentificationData(W=W, tau=tau, param_names=tuple(model.param_names), n_dof=model.n_dof,
                                  model=model, t=t, q=q, dq=dq, ddq=ddq, tau_samples=tau.reshape(-1, model.n_dof))
        return data
    # PyBullet: run the designed trajectory on the simulated arm, then the paper's processing
    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.experiment.runner import run_experiment
    from dynid_env.identification.identify import build_data
    from dynid_env.processing.pipeline import ProcessingSettings, process_recording
    from dynid_env.model.robots import load_robot

    robot = load_robot(spec.robot)
    backend = PyBulletBackend(model=robot, torque_noise_std=np.sqrt(variances))
    try:
        rec = run_experiment(backend, FourierTrajectory.from_dict(trajectory_dict), periods=spec.periods,
                             log_rate=spec.rate, seed=int(rng.integers(2**31)), model=robot)
    finally:
        backend.close()
    processed = process_recording(rec, ProcessingSettings.paper(spec.period))
    return build_data(model, processed)


def run_estimation(spec_dict: dict, crit_key: str, trajectory_dict: dict, level: int, trials: list[int],
                   wanted: list[str] | None = None, expected_env: str | None = None) -> list[dict]:
    """Cells for ``trials`` of one (criterion, noise level): every estimator x assumed Sigma."""
    from dynid_env.plugins import get_host

    from dynid_env.suite.spec import SuiteSpec

    spec = SuiteSpec.from_normalized(spec_dict)
    host = get_host()
    wanted_set = set(wanted) if wanted is not None else None
    out = []
    model = _model(spec)
    for trial in trials:
        keys = [(e, a) for e in range(len(spec.estimators)) for a in range(len(spec.assumed))]
        keys = [(e, a) for e, a in keys
                if wanted_set is None or cell_key(crit_key, spec.estimators[e].key, level, a, trial) in wanted_set]
        if not keys:
            continue
        t0 = time.perf_counter()
        try:
            data = _simulate(spec, model, trajectory_dict, crit_key, level, trial)
            sim_error = None
        except Exception as exc:  # noqa: BLE001
            data, sim_error = None, exc
        sim_seconds = time.perf_counter() - t0
        for e, a in keys:
            choice = spec.estimators[e]
            rec = {"key": cell_key(crit_key, choice.key, level, a, trial), "kind": "estimate",
                   "criterion": crit_key, "estimator": choice.key, "noise": level, "assumed": a, "trial": trial}
            t1 = time.perf_counter()
            try:
                if sim_error is not None:
                    raise sim_error
                assumed = spec.assumed[a]
                s2 = np.asarray(spec.levels[level] if assumed == "true" else assumed, dtype=float) / spec.periods
                n_rows = data.W.shape[0]
                # a data object of its own (every field kept, read-only views), with this Sigma
                fit_data = dataclasses.replace(data, Sigma=np.tile(s2, n_rows // model.n_dof), meta=dict(data.meta))
                est = host.estimators.get(choice.name)(**choice.options).fit(fit_data)
                theta = np.asarray(est.theta_, dtype=float)
                if theta.shape != (model.n_params,) or not np.all(np.isfinite(theta)):
                    raise ValueError(f"estimator {choice.name!r} returned a non-finite or mis-shaped estimate {theta.tolist()}")
                cov = getattr(est, "cov_", None)
                std = np.sqrt(np.clip(np.diag(cov), 0, None)).tolist() if cov is not None else None
                rec.update(status="ok", theta=theta.tolist(), std=std)
            except Exception as exc:  # noqa: BLE001
                rec.update(_failure(exc))
            rec["seconds"] = time.perf_counter() - t1 + sim_seconds / len(keys)
            out.append(_stamp(rec, spec, expected_env))
    return out
