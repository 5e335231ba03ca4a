import numpy as np
import pybullet as p
import pytest


@pytest.fixture
def bullet():
    """A private PyBullet DIRECT client, closed after the test."""
    cid = p.connect(p.DIRECT)
    p.setGravity(0, 0, -9.81, physicsClientId=cid)
    yield cid
    p.disconnect(cid)


def pybullet_inverse_dynamics(cid, model, q, dq, ddq):
    """PyBullet's calculateInverseDynamics for each sample, in the model's joint order.

    Joints PyBullet has but the model does not (locked fingers) are held at 0.
    """
    body = p.loadURDF(model.urdf_path, useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    movable = [i for i in range(p.getNumJoints(body, physicsClientId=cid))
               if p.getJointInfo(body, i, physicsClientId=cid)[2] != p.JOINT_FIXED]
    names = [p.getJointInfo(body, i, physicsClientId=cid)[1].decode() for i in movable]
    idx = [names.index(n) for n in model.joint_names]
    out = np.empty_like(q)
    for k in range(q.shape[0]):
        Q, DQ, DDQ = (np.zeros(len(movable)) for _ in range(3))
        Q[idx], DQ[idx], DDQ[idx] = q[k], dq[k], ddq[k]
        out[k] = np.array(p.calculateInverseDynamics(body, Q.tolist(), DQ.tolist(), DDQ.tolist(), physicsClientId=cid))[idx]
    return out
