"""Conformance checks for backends: ``check_backend(factory)`` raises on the first violation.

Like scikit-learn's ``check_estimator`` or Gymnasium's ``check_env``, this is
public so that a third-party backend can run it in its own test suite::

    from dynid_env.plugins.checks_backend import check_backend
    check_backend(lambda: MyBackend(model=None))

``factory`` is a zero-argument callable returning a *fresh* backend; it is
called a few times (determinism is checked on two independent instances).
Only the standard library is imported.
"""

from __future__ import annotations

import math
from typing import Callable, Mapping

from dynid_env.plugins.backend import FACTS, Backend, BackendState, Status
from dynid_env.errors import DynIdError, InputError

__all__ = ["check_backend", "BackendCheckError"]


class BackendCheckError(AssertionError):
    """A backend violates the :class:`dynid_env.plugins.backend.Backend` contract (message says how)."""


def _fail(backend, msg: str) -> None:
    raise BackendCheckError(f"{type(backend).__name__}: {msg}")


def _vector(backend, state_field, value, n: int) -> list[float]:
    try:
        values = [float(v) for v in value]
    except TypeError:
        _fail(backend, f"state.{state_field} must be a sequence of {n} floats, got {type(value).__name__}")
    if len(values) != n:
        _fail(backend, f"state.{state_field} must have length n_dof={n}, got {len(values)}")
    if not all(math.isfinite(v) for v in values):
        _fail(backend, f"state.{state_field} must be finite, got {values}")
    return values


def _check_state(backend, state, n: int) -> None:
    if not isinstance(state, BackendState):
        _fail(backend, f"reset/step must return a BackendState, got {type(state).__name__}")
    if not isinstance(state.t, (int, float)) or not math.isfinite(state.t):
        _fail(backend, f"state.t must be a finite float, got {state.t!r}")
    _vector(backend, "q", state.q, n)
    if state.dq is not None:
        _vector(backend, "dq", state.dq, n)
    _vector(backend, "tau_measured", state.tau_measured, n)
    try:
        Status(state.status)
    except ValueError:
        _fail(backend, f"state.status must be a Status flag, got {state.status!r}")


def _snapshot(state) -> tuple:
    dq = None if state.dq is None else tuple(float(v) for v in state.dq)
    return (float(state.t), tuple(float(v) for v in state.q), dq,
            tuple(float(v) for v in state.tau_measured), int(state.status))


def _run(backend, q0, n_steps: int) -> list[tuple]:
    states = [_snapshot(backend.reset(q0, seed=7))]
    for k in range(n_steps):
        tau = [0.01 * (k + 1) * (-1) ** j for j in range(backend.n_dof)]
        states.append(_snapshot(backend.step(tau)))
    return states


_VECTOR_FACTS = ("torque_noise_std", "torque_bias", "position_noise_std", "coulomb_eps_per_joint")


def _check_contract_attributes(backend, n: int, dt: float) -> None:
    """``model``, ``effort_limits``, ``disable`` and every ``FACTS`` attribute have the documented types."""
    model = backend.model
    if model is not None and getattr(model, "n_dof", n) != n:
        _fail(backend, f"model has n_dof={model.n_dof}, the backend {n}")
    effort = backend.effort_limits
    if effort is not None:
        values = _vector_of(backend, "effort_limits", effort, n)
        if not all(v > 0 for v in values):
            _fail(backend, f"effort_limits must be > 0 (inf for unbounded), got {values}")
    for fact in FACTS:
        try:
            value = getattr(backend, fact)
        except Exception as exc:  # a fact must be readable whenever the backend is
            _fail(backend, f"reading the contract attribute {fact!r} raised {type(exc).__name__}: {exc}")
        if value is None:
            continue
        if fact in _VECTOR_FACTS:
            if not isinstance(value, (int, float)):
                _vector_of(backend, fact, value, n)
        elif fact in ("physics_dt", "encoder_counts", "coulomb_eps"):
            if not isinstance(value, (int, float)) or not value > 0:
                _fail(backend, f"{fact} must be None or a number > 0, got {value!r}")
            if fact == "physics_dt" and value > dt * (1 + 1e-9):
                _fail(backend, f"physics_dt={value} must not exceed control_dt={dt}")
        elif fact in ("velocity_source", "friction_update", "robot"):
            if not isinstance(value, str):
                _fail(backend, f"{fact} must be None or a str, got {value!r}")
        elif fact == "address":
            if not (isinstance(value, tuple) and len(value) == 2):
                _fail(backend, f"address must be None or a (host, port) tuple, got {value!r}")
        elif fact == "stats" and not isinstance(value, Mapping):
            _fail(backend, f"stats must be None or a mapping of counters, got {type(value).__name__}")
    offered = {f for f in FACTS if getattr(backend, f) is not None}
    facts = backend.facts()
    if not isinstance(facts, dict) or set(facts) != offered:
        _fail(backend, f"facts() must return a dict of exactly the FACTS that are not None ({sorted(offered)}), "
                       f"got {sorted(facts) if isinstance(facts, dict) else type(facts).__name__}")


def _vector_of(backend, name: str, value, n: int) -> list[float]:
    try:
        values = [float(v) for v in value]
    except (TypeError, ValueError):
        _fail(backend, f"{name} must be None or a sequence of {n} floats, got {value!r}")
    if len(values) != n:
        _fail(backend, f"{name} must have length n_dof={n}, got {len(values)}")
    return values


def check_backend(backend_factory: Callable[[], Backend], *, n_steps: int = 5) -> None:
    """Check that backends made by ``backend_factory`` follow the Backend contract.

    Checks: class attribute ``name``; ``n_dof`` > 0 and ``control_dt`` > 0;
    ``reset`` returns a :class:`BackendState` at ``t = 0`` with finite vectors
    of length ``n_dof`` and zero ``tau_measured``; each ``step`` advances ``t``
    by ``control_dt``; a NaN torque and a torque of the wrong length raise
    :class:`~dynid_env.errors.InputError`; ``step`` before ``reset`` raises a
    :class:`~dynid_env.errors.DynIdError`; a backend claiming
    ``deterministic`` reproduces the same states from the same seed on a second
    instance; ``close`` is idempotent and works as a context manager.  The
    attributes the contract names beyond the five calls have their documented
    types: ``model`` (None or of ``n_dof`` joints), ``effort_limits`` (None or
    ``n_dof`` values > 0), every name in :data:`~dynid_env.plugins.backend.FACTS`
    (readable; None or of the documented kind, per-joint ones of length
    ``n_dof``; ``physics_dt <= control_dt``), ``facts()``, and ``disable()``
    (returns None or a valid :class:`BackendState`).

    Raises
    ------
    BackendCheckError
        Naming the backend class and the broken rule.
    """
    backend = backend_factory()
    try:
        if not isinstance(backend, Backend):
            _fail(backend, "must subclass dynid_env.plugins.backend.Backend")
        if not isinstance(type(backend).name, str) or not type(backend).name:
            _fail(backend, "class attribute `name` must be a non-empty string")
        n = backend.n_dof
        if not isinstance(n, int) or n < 1:
            _fail(backend, f"n_dof must be a positive int, got {n!r}")
        dt = backend.control_dt
        if not isinstance(dt, (int, float)) or not dt > 0:
            _fail(backend, f"control_dt must be a positive float, got {dt!r}")
        if not isinstance(backend.deterministic, bool):
            _fail(backend, f"deterministic must be a bool, got {backend.deterministic!r}")
        _check_contract_attributes(backend, n, dt)

        try:
            backend.step([0.0] * n)
        except DynIdError:
            pass
        else:
            _fail(backend, "step() before reset() must raise a DynIdError (e.g. BackendError)")

        q0 = [0.0] * n
        state = backend.reset(q0, seed=7)
        _check_state(backend, state, n)
        if state.t != 0:
            _fail(backend, f"reset() must restart time at 0, got t={state.t}")
        if any(float(v) != 0.0 for v in state.tau_measured):
            _fail(backend, f"reset() must report tau_measured of zeros, got {list(state.tau_measured)}")

        t_prev = state.t
        for k in range(n_steps):
            state = backend.step([0.0] * n)
            _check_state(backend, state, n)
            if not math.isclose(state.t - t_prev, dt, rel_tol=1e-6, abs_tol=1e-12):
                _fail(backend, f"step {k} advanced t by {state.t - t_prev}, expected control_dt={dt}")
            t_prev = state.t

        for bad, why in (([float("nan")] * n, "a NaN torque"), ([0.0] * (n + 1), f"a torque of length {n + 1}")):
            try:
                backend.step(bad)
            except InputError:
                pass
            else:
                _fail(backend, f"step() with {why} must raise InputError")

        if backend.deterministic:
            first = _run(backend, q0, n_steps)
            other = backend_factory()
            try:
                second = _run(other, q0, n_steps)
            finally:
                other.close()
            if first != second:
                _fail(backend, "claims deterministic but two instances with the same seed gave different states")

        result = backend.disable()
        if result is not None:
            _check_state(backend, result, n)
    finally:
        backend.close()
    backend.close()  # idempotent
    with backend_factory() as b:
        b.reset([0.0] * b.n_dof)
