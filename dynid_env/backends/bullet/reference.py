"""PyBullet's inverse dynamics as an independent reference for a model.

Used by ``dynid model --check`` and by the tests: the regressor times the
rigid-body parameters must equal ``pybullet.calculateInverseDynamics`` (which
has no friction) sample by sample.
"""

from __future__ import annotations

import numpy as np

from dynid_env.backends.bullet.urdf_loading import load_urdf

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
    held at 0.  The URDF is loaded with ``URDF_USE_INERTIA_FROM_FILE``.
    """
    import pybullet as p

    own = client is None
    cid = p.connect(p.DIRECT) if own else client
    try:
        body = load_urdf(p.loadURDF, model.urdf_path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE,
                         physicsClientId=cid)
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


def compare_with_pybullet(model, *, n_samples: int = 100, seed: int = 0) -> dict:
    """Max absolute and relative difference between ``Y @ theta`` and PyBullet on random states."""
    from dynid_env.model.base_parameters import random_states

    q, dq, ddq = random_states(model, n_samples, np.random.default_rng(seed))
    ours = model.regressor(q, dq, ddq) @ rigid_body_theta(model)
    ref = pybullet_inverse_dynamics(model, q, dq, ddq)
    err = float(np.abs(ours - ref).max())
    scale = float(np.abs(ref).max())
    return {"n_samples": n_samples, "max_abs_error": err, "max_abs_torque": scale, "relative_error": err / scale if scale else err}
