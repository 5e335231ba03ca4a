"""Any serial arm: random URDF chains, both regressor codes against PyBullet.

Hypothesis draws chains of 1-6 revolute, continuous and prismatic joints with
fixed joints between them (merged on load), tilted joint frames, arbitrary
axes and physically consistent but otherwise arbitrary inertials, and states
with large velocities.  The examples are derandomized (tests/conftest.py).
"""

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import event, given, settings
from hypothesis import strategies as st

from dynid_env.model import compiled_regressor
from dynid_env.backends.bullet.reference import pybullet_inverse_dynamics, rigid_body_theta
from dynid_env.model.regressor import standard_regressor
from dynid_env.model.robots import load_robot

coord = st.floats(-0.4, 0.4, allow_nan=False)
angle = st.floats(-np.pi, np.pi, allow_nan=False)


@st.composite
def inertial(draw):
    """A rigid body with the triangle inequality satisfied: principal moments of a box, rotated."""
    mass = draw(st.floats(0.1, 5.0))
    a, b, c = (draw(st.floats(0.02, 0.5)) for _ in range(3))
    xyz = " ".join(f"{draw(coord):.4f}" for _ in range(3))
    rpy = " ".join(f"{draw(angle):.4f}" for _ in range(3))
    ixx, iyy, izz = mass * (b * b + c * c) / 12, mass * (a * a + c * c) / 12, mass * (a * a + b * b) / 12
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass:.4f}"/>'
            f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/></inertial>')


@st.composite
def chain_urdf(draw):
    n_dof = draw(st.sampled_from([1, 2, 3, 4, 5, 6]))
    kinds = [draw(st.sampled_from(["revolute", "continuous", "prismatic"])) for _ in range(n_dof)]
    parts = ['<robot name="random">', f'<link name="base">{draw(inertial())}</link>']
    parent, k = "base", 0
    for i, kind in enumerate(kinds):
        if draw(st.booleans()):  # a fixed joint to a rigid extension, merged into the previous link
            k += 1
            parts.append(f'<joint name="fixed{k}" type="fixed"><parent link="{parent}"/><child link="ext{k}"/>'
                         f'<origin xyz="{draw(coord):.3f} {draw(coord):.3f} {draw(coord):.3f}" rpy="{draw(angle):.3f} 0 0"/></joint>')
            parts.append(f'<link name="ext{k}">{draw(inertial())}</link>')
            parent = f"ext{k}"
        axis = np.array([draw(st.floats(-1, 1)) for _ in range(3)])
        if np.linalg.norm(axis) < 0.3:
            axis = np.array([0.0, 0.0, 1.0])
        axis /= np.linalg.norm(axis)
        limit = ('<limit lower="-0.5" upper="0.5" velocity="1" effort="100"/>' if kind == "prismatic" else
                 '<limit lower="-3" upper="3" velocity="5" effort="100"/>' if kind == "revolute" else "")
        xyz = " ".join(f"{draw(coord):.3f}" for _ in range(3))
        rpy = " ".join(f"{draw(angle):.3f}" for _ in range(3))
        parts.append(f'<joint name="j{i}" type="{kind}"><parent link="{parent}"/><child link="l{i}"/>'
                     f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{float(axis[0])!r} {float(axis[1])!r} {float(axis[2])!r}"/>'
                     f'{limit}</joint>')
        parts.append(f'<link name="l{i}">{draw(inertial())}</link>')
        parent = f"l{i}"
    parts.append("</robot>")
    return "\n".join(parts), len(kinds)


@settings(max_examples=40, deadline=None)
@given(chain_urdf(), st.integers(0, 2**32 - 1))
def test_random_chains_match_pybullet_with_both_codes(chain, seed):
    text, n_dof = chain
    event(f"{n_dof} joints")
    for kind in ("prismatic", "continuous", "fixed"):
        if f'type="{kind}"' in text:
            event(f"has a {kind} joint")
    if 'rpy="0.0000 0.0000 0.0000"/><mass' not in text.split("</link>")[0]:
        event("base inertial rotated")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "random.urdf"
        path.write_text(text)
        model = load_robot(path)
        assert model.n_dof == n_dof
        rng = np.random.default_rng(seed)
        m = 12
        q = rng.uniform(-0.5, 0.5, (m, n_dof))
        dq = rng.uniform(-4, 4, (m, n_dof))
        ddq = rng.uniform(-10, 10, (m, n_dof))
        ref = pybullet_inverse_dynamics(model, q, dq, ddq)
    theta = rigid_body_theta(model)
    scale = max(np.abs(ref).max(), 1e-3)
    numpy_tau = standard_regressor(model, q, dq, ddq) @ theta
    assert np.abs(numpy_tau - ref).max() <= 1e-8 * scale
    if compiled_regressor.built():  # its absence is reported by test_compiled_kernel.py
        compiled_tau = compiled_regressor.compiled_regressor(model, q, dq, ddq) @ theta
        assert np.abs(compiled_tau - ref).max() <= 1e-8 * scale


@settings(max_examples=25, deadline=None)
@given(chain_urdf(), st.integers(0, 2**32 - 1))
def test_the_pybullet_reference_agrees_with_pybullets_own_simulation(chain, seed):
    # The reference's gravity correction (pybullet_reference.inverse_dynamics_gravity) checked
    # without our model: PyBullet's forward simulation, driven by the reference's torques,
    # must produce the accelerations asked for.
    import pybullet as p

    text, n_dof = chain
    rng = np.random.default_rng(seed)
    q = rng.uniform(-0.5, 0.5, n_dof)
    dq = rng.uniform(-2, 2, n_dof)
    ddq = rng.uniform(-5, 5, n_dof)
    dt = 1e-4
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "random.urdf"
        path.write_text(text)
        model = load_robot(path)
        tau = pybullet_inverse_dynamics(model, q[None], dq[None], ddq[None])[0]
        cid = p.connect(p.DIRECT)
        try:
            p.setGravity(*model.gravity, physicsClientId=cid)
            p.setTimeStep(dt, physicsClientId=cid)
            body = p.loadURDF(str(path), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
            joints = [i for i in range(p.getNumJoints(body, physicsClientId=cid))
                      if p.getJointInfo(body, i, physicsClientId=cid)[2] != p.JOINT_FIXED]
            for link in [-1, *range(p.getNumJoints(body, physicsClientId=cid))]:
                p.changeDynamics(body, link, linearDamping=0, angularDamping=0, jointDamping=0, physicsClientId=cid)
            for k, j in enumerate(joints):
                p.resetJointState(body, j, q[k], dq[k], physicsClientId=cid)
            p.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL, forces=[0.0] * n_dof, physicsClientId=cid)
            p.setJointMotorControlArray(body, joints, p.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
            dq_next = np.array([s[1] for s in p.getJointStates(body, joints, physicsClientId=cid)])
        finally:
            p.disconnect(cid)
    np.testing.assert_allclose((dq_next - dq) / dt, ddq, rtol=0, atol=1e-6 * max(1.0, np.abs(ddq).max()))
