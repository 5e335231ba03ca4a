"""Conformance checks every workspace constraint must pass.

>>> from dynid_env.plugins.checks_workspace import check_workspace_constraint
>>> from dynid_env.design.workspace import Floor
>>> from dynid_env.model.robots import load_robot
>>> check_workspace_constraint(Floor(height=-1.0), load_robot("planar2"))   # raises listing the failures

The checks bind the constraint to a robot model the caller gives and use seeded random postures
within its position limits:

``name``            ``name`` is a non-empty string
``unknown option``  constructing with an unknown keyword raises :class:`~dynid_env.errors.UnknownOptionError`
``shape``           ``clearance(q)`` has shape ``(M, len(labels))``, is real and finite for real ``q``
                    and ``labels`` are strings
``samples``         sample ``i`` depends on ``q[i]`` only (rows permuted alike; one row alone the same)
``complex step``    the complex-step derivative in every joint matches central finite differences to
                    a relative tolerance ``rtol`` (default 1e-5) -- the optimiser's Jacobians are
                    complex steps, and ``abs``, ``np.linalg.norm``, ``maximum`` or ``.real`` inside
                    ``clearance`` break them silently
``sign``            given ``allowed`` / ``violating`` postures: clearances >= 0 at every allowed one
                    and < 0 somewhere at every violating one (>= 0 means allowed, in metres)
``describe``        ``describe()`` is a JSON-serialisable dict whose ``name`` is the constraint's

Imports only the standard library at import time (numpy inside the functions).
"""

from __future__ import annotations

from dynid_env.errors import DynIdError, UnknownOptionError

__all__ = ["check_workspace_constraint", "WorkspaceConstraintCheckError"]


class WorkspaceConstraintCheckError(DynIdError, AssertionError):
    """A workspace constraint failed a conformance check; the message names the check(s)."""


def check_workspace_constraint(constraint, model, *, seed: int = 0, samples: int = 8, rtol: float = 1e-5,
                               allowed=None, violating=None) -> None:
    """Run every check on a workspace-constraint class (built with its defaults) or instance.

    Parameters
    ----------
    constraint : WorkspaceConstraint subclass or instance
    model : robot model the constraint is bound to (``bind(model)``), with ``limits``
    allowed, violating : arrays (K, n_dof) or None
        Postures known to be allowed / to violate the constraint, for the ``sign`` check.

    Raises
    ------
    WorkspaceConstraintCheckError
        Listing every failed check.
    """
    import json

    import numpy as np

    cls = constraint if isinstance(constraint, type) else type(constraint)
    inst = cls() if isinstance(constraint, type) else constraint
    where = f"workspace constraint {getattr(cls, 'name', '') or cls.__name__!r}"
    failures = []

    def fail(check, msg):
        failures.append(f"{where} [{check}]: {msg}")

    if not isinstance(getattr(cls, "name", None), str) or not cls.name.strip():
        fail("name", "class attribute `name` must be a non-empty string")
    try:
        cls(**{"no_such_option_xyz": 1})
        fail("unknown option", "an unknown keyword was accepted")
    except UnknownOptionError:
        pass
    except Exception as exc:  # noqa: BLE001 - the check reports what came instead
        fail("unknown option", f"an unknown keyword must raise UnknownOptionError, got {type(exc).__name__}: {exc}")
    inst.bind(model)
    rng = np.random.default_rng(seed)
    lim = model.limits
    lo = np.where(np.isfinite(lim.lower), lim.lower, -np.pi)
    hi = np.where(np.isfinite(lim.upper), lim.upper, np.pi)
    q = rng.uniform(lo, hi, size=(samples, len(lo)))
    labels = list(inst.labels)
    c = np.asarray(inst.clearance(q))
    if c.shape != (samples, len(labels)) or not all(isinstance(x, str) for x in labels):
        fail("shape", f"expected clearance(q) of shape ({samples}, {len(labels)}) and string labels, got {c.shape}")
    elif np.iscomplexobj(c) or not np.all(np.isfinite(c)):
        fail("shape", "clearance(q) of a real q must be real and finite")
    else:
        perm = rng.permutation(samples)
        if not np.allclose(np.asarray(inst.clearance(q[perm])), c[perm], rtol=0, atol=1e-12) or not np.allclose(
                np.asarray(inst.clearance(q[:1])), c[:1], rtol=0, atol=1e-12):
            fail("samples", "sample i of clearance(q) depends on other rows than q[i]")
        h, step = 1e-6, 1e-30
        for j in range(q.shape[1]):
            qc = q.astype(complex)
            qc[:, j] += 1j * step
            cs = np.asarray(inst.clearance(qc)).imag / step
            up, down = q.copy(), q.copy()
            up[:, j] += h
            down[:, j] -= h
            fd = (np.asarray(inst.clearance(up)) - np.asarray(inst.clearance(down))) / (2 * h)
            err = float(np.max(np.abs(cs - fd)))
            if not err <= rtol * max(1.0, float(np.max(np.abs(fd)))):
                fail("complex step", f"d clearance / d q_{j + 1} by a complex step differs from finite differences "
                                     f"by {err:.3g}; keep clearance(q) analytic (no abs, norm, maximum, .real)")
                break
    for what, postures, ok in (("allowed", allowed, lambda v: v.min() >= 0),
                               ("violating", violating, lambda v: v.min() < 0)):
        for k, qk in enumerate(() if postures is None else np.atleast_2d(postures)):
            v = np.asarray(inst.clearance(qk[None, :]))
            if not ok(v):
                fail("sign", f"{what} posture {k + 1} gives clearances {np.round(v[0], 6).tolist()} (>= 0 must "
                             f"mean allowed, < 0 violated)")
    try:
        record = inst.describe()
        json.dumps(record)
        if not isinstance(record, dict) or record.get("name") != cls.name:
            fail("describe", f"describe() must be a dict with 'name': {cls.name!r}, got {record!r}")
    except (TypeError, ValueError) as exc:
        fail("describe", f"describe() is not JSON-serialisable: {exc}")
    if failures:
        raise WorkspaceConstraintCheckError(f"{len(failures)} check(s) failed:\n" + "\n".join(failures))
