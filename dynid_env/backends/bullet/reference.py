"""PyBullet's inverse dynamics as an independent reference for a model.

Used by ``dynid model --check`` and by the tests: the regressor times the
rigid-body parameters must equal ``pybullet.calculateInverseDynamics`` (which
has no friction) sample by sample.
"""

from __future__ import annotations

import numpy as np

from dynid_env.backends.bullet.urdf_loading import load_urdf, zero_massless_links

__all__ = ["inverse_dynamics_gravity", "pybullet_inverse_dynamics", "rigid_body_theta", "compare_with_pybullet"]


def inverse_dynamics_gravity(p, body: int, gravity, cid: int) -> np.ndarray:
    """The gravity to give PyBullet so that ``calculateInverseDynamics`` sees the true one.

    PyBullet places a fixed base by its URDF link frame, and its simulation is
    right, but ``calculateInverseDynamics`` (pybullet 3.2.7) takes the base as
    oriented like the base link's *inertial* frame: a URDF whose base
    ``<inertial>`` has a non-zero ``rpy`` gets its gravity torques from a tilted
    arm.  Gravity rotated by the inverse of that orientation cancels the tilt
    (tested against PyBullet's own forward simulation, tests/model/test_random_chains.py).
    """
    orientation = p.getDynamicsInfo(body, -1, physicsClientId=cid)[4]
    R = np.asarray(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    return R.T @ np.asarray(gravity, dtype=float)


def pybullet_inverse_dynamics(model, q, dq, ddq, *, client: int | None = None) -> np.ndarray:
    """PyBullet's joint torques (M, n_dof) for the model's URDF, in the model's joint order.

    Joints PyBullet has but the model does not (locked off-chain joints) are
    held at 0.  The URDF is loaded with ``URDF_USE_INERTIA_FROM_FILE``, and links without
    ``<inertial>`` get mass 0 as in the model (PyBullet's own default is 1 kg).
    """
    import pybullet as p

    own = client is None
    cid = p.connect(p.DIRECT) if own else client
    try:
        body = load_urdf(p.loadURDF, model.urdf_path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                         physicsClientId=cid)
        zero_massless_links(p, body, model.urdf_path, cid)
        p.setGravity(*inverse_dynamics_gravity(p, body, model.gravity, cid), physicsClientId=cid)
        movable = [i for i in range(p.getNumJoints(body, physicsClientId=cid))
                   if p.getJointInfo(body, i, physicsClientId=cid)[2] != p.JOINT_FIXED]
        names = [p.getJointInfo(body, i, physicsClientId=cid)[1].decode() for i in movable]
        idx = [names.index(n) for n in model.joint_names]
        out = np.empty((q.shape[0], model.n_dof))
        Q, DQ, DDQ = (np.zeros(len(movable)) for _ in range(3))
        for k in range(q.shape[0]):
            Q[idx], DQ[idx], DDQ[idx] = q[k], dq[k], ddq[k]
            tau = p.calculateInverseDynamics(body, Q.tolist(), DQ.tolist(), DDQ.tolist(), physicsClientId=cid)
            out[k] = np.asarray(tau)[idx]
        return out
    finally:
        if own:
            p.disconnect(cid)


def rigid_body_theta(model) -> np.ndarray:
    """The model's nominal parameters with friction (and actuator terms) set to zero."""
    theta = np.zeros_like(model.theta)
    cols = model.inertial_columns()
    theta[cols] = model.theta[cols]
    return theta


#: relative agreement (max |error| / max |tau|) that ``dynid model --check`` calls a pass
CHECK_TOLERANCE = 1e-6


def like_pybullet_theta(model) -> tuple[np.ndarray, list[str]]:
    """:func:`rigid_body_theta` with the convention PyBullet applies on load: a link whose inertia
    tensor breaks the triangle inequality (or is not positive) gets a zero central inertia.
    Returns the parameters and the names of the links so changed."""
    theta = rigid_body_theta(model)
    changed = []
    for i, joint in enumerate(model.joints):
        if joint.body.is_physically_consistent():
            continue
        k = {n: model.param_names.index(f"{n}{i + 1}") for n in ("XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M")}
        m = theta[k["M"]]
        c = np.array([theta[k["MX"]], theta[k["MY"]], theta[k["MZ"]]]) / m if m > 0 else np.zeros(3)
        I = m * (c @ c * np.eye(3) - np.outer(c, c))  # about the link origin, zero about the CoM
        for name, (a, b) in (("XX", (0, 0)), ("XY", (0, 1)), ("XZ", (0, 2)), ("YY", (1, 1)), ("YZ", (1, 2)),
                             ("ZZ", (2, 2))):
            theta[k[name]] = I[a, b]
        changed.append(joint.link_name)
    return theta, changed


def compare_with_pybullet(model, *, n_samples: int = 100, seed: int = 0, tolerance: float = CHECK_TOLERANCE) -> dict:
    """Compare ``Y @ theta`` with PyBullet's inverse dynamics on random states, like with like.

    Both sides use the same conventions: links without ``<inertial>`` are massless in PyBullet as
    in the model, and links whose inertia PyBullet zeroes on load (triangle inequality broken)
    are compared with that inertia zeroed on our side too (listed in ``notes``).  ``passed`` is
    ``relative_error <= tolerance``.
    """
    from dynid_env.model.base_parameters import random_states

    q, dq, ddq = random_states(model, n_samples, np.random.default_rng(seed))
    theta, zeroed = like_pybullet_theta(model)
    ours = model.regressor(q, dq, ddq) @ theta
    ref = pybullet_inverse_dynamics(model, q, dq, ddq)
    err = float(np.abs(ours - ref).max())
    scale = float(np.abs(ref).max())
    rel = err / scale if scale else err
    notes = [f"PyBullet replaces the inertia tensors of {', '.join(zeroed)} (triangle inequality broken) by "
             f"zero on load; compared with those zeroed in the model too"] if zeroed else []
    return {"n_samples": n_samples, "max_abs_error": err, "max_abs_torque": scale, "relative_error": rel,
            "tolerance": tolerance, "passed": bool(rel <= tolerance), "notes": notes}
