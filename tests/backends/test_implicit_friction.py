"""The implicit (backward-Euler) friction update of the PyBullet backend (issue 17 section 6).

Checked against what does not depend on it: PyBullet's own step (semi-implicit Euler with its mass
matrix and bias torques), the closed-form motion of a rotor with viscous friction, and the
sensor relation identification relies on (the model's torque at the state a reading belongs to).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from scipy.optimize import brentq

from dynid_env.backends.bullet.friction import backward_euler_velocity
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.model.robots import load_robot

XARM7 = str(Path(__file__).resolve().parents[1] / "data" / "xarm7_like.urdf")


@pytest.fixture(scope="module")
def xarm7():
    return load_robot(XARM7)


def rotor_urdf(tmp_path, *, inertia, damping, friction, name="rotor"):
    """One link turning about the vertical axis (no gravity torque), ``inertia`` about it."""
    path = tmp_path / f"{name}.urdf"
    path.write_text(f"""<?xml version="1.0"?>
<robot name="{name}">
  <link name="base"><inertial><mass value="1"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="rotor"><inertial><origin xyz="0 0 0"/><mass value="0.2"/>
    <inertia ixx="{inertia}" ixy="0" ixz="0" iyy="{inertia}" iyz="0" izz="{inertia}"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="rotor"/><axis xyz="0 0 1"/>
    <limit effort="100" lower="-1000" upper="1000" velocity="100"/>
    <dynamics damping="{damping}" friction="{friction}"/></joint>
</robot>
""")
    return str(path)


def test_pybullet_steps_by_semi_implicit_euler_with_its_mass_matrix_and_bias(xarm7):
    """The premise of the implicit update: a PyBullet step is dq+ = dq + dt M^-1 (tau - h), q+ = q + dt dq+."""
    with PyBulletBackend(model=xarm7, friction_update="explicit", physics_dt=1e-4, control_dt=1e-4) as b:
        body, cid, idx = b._body, b._cid, b._idx
        rng = np.random.default_rng(0)
        for _ in range(5):
            q, dq, tau = rng.uniform(-1, 1, 7), rng.uniform(-2, 2, 7), rng.uniform(-3, 3, 7)
            b.reset(q, dq)
            M = np.array(p.calculateMassMatrix(body, q.tolist(), physicsClientId=cid))
            h = np.array(p.calculateInverseDynamics(body, q.tolist(), dq.tolist(), [0.0] * 7, physicsClientId=cid))
            p.setJointMotorControlArray(body, idx, p.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=cid)
            p.stepSimulation(physicsClientId=cid)
            st = p.getJointStates(body, idx, physicsClientId=cid)
            v = np.array([s[1] for s in st])
            np.testing.assert_allclose(v, dq + 1e-4 * np.linalg.solve(M, tau - h), rtol=0, atol=1e-12)
            np.testing.assert_allclose([s[0] for s in st], q + 1e-4 * v, rtol=0, atol=1e-14)


def test_backward_euler_velocity_solves_its_equation_from_any_start():
    rng = np.random.default_rng(1)
    for trial in range(200):
        n = int(rng.integers(1, 8))
        L = rng.normal(size=(n, n))
        M = L @ L.T * 10.0 ** rng.uniform(-4, 0) + np.diag(10.0 ** rng.uniform(-5, 0, n))
        cv = 1e-3 * rng.uniform(0, 3, n) * (rng.random(n) < 0.8)
        cc = 1e-3 * rng.uniform(0, 2, n) * (rng.random(n) < 0.8)
        eps = 10.0 ** rng.uniform(-5, -1, n)
        b = rng.normal(size=n) * 10.0 ** rng.uniform(-6, -1)
        v0 = rng.normal(size=n) * 10.0 ** rng.uniform(-4, 1)
        v = backward_euler_velocity(M, b, cv, cc, eps, v0)
        residual = (M + np.diag(cv)) @ v + cc * np.tanh(v / eps) - b
        assert np.abs(residual).max() <= 1e-9 * (np.abs(b).max() + cc.max() + 1e-12), trial
        # unique: another start gives the same velocity
        np.testing.assert_allclose(backward_euler_velocity(M, b, cv, cc, eps, -v0), v, rtol=1e-6,
                                   atol=1e-9 * eps.min())
    # without Coulomb friction it is the linear backward-Euler step, in closed form for one joint
    m, fv, dt, dq, tau = 1.4e-4, 2.0, 1e-3, 0.3, 0.5
    v = backward_euler_velocity(np.array([[m]]), np.array([m * dq + dt * tau]), np.array([dt * fv]),
                                np.zeros(1), np.array([3e-3]), np.array([dq]))
    assert v[0] == pytest.approx((m * dq + dt * tau) / (m + dt * fv), rel=1e-14)


@pytest.mark.parametrize("inertia, damping", [(1.4e-4, 2.0), (0.05, 0.5)])
def test_a_rotor_with_viscous_friction_follows_the_closed_form(tmp_path, inertia, damping):
    """I ddq + Fv dq = tau: dq = tau/Fv + (dq0 - tau/Fv) exp(-t Fv/I), and q its integral.

    The light rotor (xArm7's wrist: I/Fv = 70 us, 14 times shorter than the 1 ms step) is stable
    and lands on the closed-form position; the heavy one (I/Fv = 0.1 s) follows the transient to
    backward Euler's first-order error.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_robot(rotor_urdf(tmp_path, inertia=inertia, damping=damping, friction=0.0))
    tau, dq0 = 0.5, -1.0
    with PyBulletBackend(model=model) as b:
        assert b.friction_update == ("implicit" if inertia < 1e-3 else "explicit")
    with PyBulletBackend(model=model, friction_update="implicit") as b:
        assert b.physics_dt == pytest.approx(1e-3)
        b.reset([0.0], [dq0])
        states = [b.step([tau]) for _ in range(500)]
    t = np.array([s.t for s in states])
    q = np.array([s.truth["q"][0] for s in states])
    dq = np.array([s.truth["dq"][0] for s in states])
    rate, v_inf = damping / inertia, tau / damping
    dq_exact = v_inf + (dq0 - v_inf) * np.exp(-rate * t)
    q_exact = v_inf * t + (dq0 - v_inf) * (1.0 - np.exp(-rate * t)) / rate
    if inertia < 1e-3:
        np.testing.assert_allclose(dq[10:], v_inf, rtol=1e-9)  # settled within a few steps, no ringing
        assert np.all(np.diff(dq) >= 0)  # monotone, as the exact solution
        np.testing.assert_allclose(q, q_exact, rtol=0, atol=2e-5)
    else:
        tc = 1.0 / rate
        np.testing.assert_allclose(dq, dq_exact, rtol=0, atol=1e-3 / (2 * tc) * abs(dq0 - v_inf) * 1.2)
        np.testing.assert_allclose(q, q_exact, rtol=0, atol=1e-3 * abs(dq0 - v_inf) * 1.2)
    # the friction reported is the one applied, at each step's end velocity
    f = np.array([s.truth["tau_friction"][0] for s in states])
    np.testing.assert_allclose(f, damping * dq, rtol=1e-9, atol=1e-12)


def test_coulomb_friction_holds_a_light_link_without_chatter(tmp_path):
    """Below Fc the link comes to rest (creeping at eps atanh(tau/Fc), the regularisation); above Fc it
    reaches (tau - Fc)/Fv.  No sign flips, with the floor eps = 0.003 rad/s kept as it is."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_robot(rotor_urdf(tmp_path, inertia=1.4e-4, damping=2.0, friction=1.0))
    with PyBulletBackend(model=model) as b:
        assert b.friction_update == "implicit"
        np.testing.assert_array_equal(b.coulomb_eps_per_joint, [3e-3])
        b.reset([0.0], [0.5])
        dq = np.array([b.step([0.6]).truth["dq"][0] for _ in range(300)])
        assert np.all(dq > 0)  # never reverses
        creep = brentq(lambda v: 2.0 * v + 1.0 * np.tanh(v / 3e-3) - 0.6, 0.0, 1.0, xtol=1e-15)
        assert creep < 3e-3
        np.testing.assert_allclose(dq[-100:], creep, rtol=1e-6)
        b.reset([0.0], [0.0])
        dq = np.array([b.step([1.5]).truth["dq"][0] for _ in range(300)])
        np.testing.assert_allclose(dq[-100:], (1.5 - 1.0) / 2.0, rtol=1e-6)
        b.reset([0.0], [0.2])
        dq = np.array([b.step([0.0]).truth["dq"][0] for _ in range(300)])
        assert np.abs(dq[-100:]).max() < 1e-9 and (np.diff(np.sign(dq)) != 0).sum() <= 1


def test_sensor_reads_the_models_torque_at_the_state_it_belongs_to(xarm7):
    """As with the explicit update: the link torque (applied minus friction, what PyBullet's inverse
    dynamics gives for the motion) is the reading's motion part, and the reading is PyBullet's inverse
    dynamics at the step's start position, mean velocity and mean acceleration plus the model's
    friction (sgn) at that mean velocity."""
    fv, fc = xarm7.friction_viscous, xarm7.friction_coulomb
    with PyBulletBackend(model=xarm7) as b:
        assert b.friction_update == "implicit" and b.physics_dt == pytest.approx(1e-3)
        eps, cid = b.coulomb_eps_per_joint, b._cid
        state = b.reset(np.full(7, 0.3), np.linspace(-1, 1, 7))
        hold = xarm7.inverse_dynamics(np.full((1, 7), 0.3), np.zeros((1, 7)), np.zeros((1, 7)))[0]
        for k in range(300):
            tau = hold + 0.8 * np.sin(0.02 * k + np.arange(7))
            new = b.step(tau)
            link = new.truth["tau_applied"] - new.truth["tau_friction"]
            ref = p.calculateInverseDynamics(b._body, list(state.truth["q"]), list(state.truth["dq"]),
                                             list(new.truth["ddq"]), physicsClientId=cid)
            np.testing.assert_allclose(link, ref, atol=1e-9)
            dq, dq_end = state.truth["dq"], new.truth["dq"]
            mid = 0.5 * (dq + dq_end)
            ref_mid = p.calculateInverseDynamics(b._body, list(state.truth["q"]), list(mid), list(new.truth["ddq"]),
                                                 physicsClientId=cid)
            np.testing.assert_allclose(new.tau_measured, np.asarray(ref_mid) + fv * mid + fc * np.sign(mid),
                                       atol=1e-9)
            # the friction applied is the friction at the step's end velocity (backward Euler)
            np.testing.assert_allclose(new.truth["tau_friction"], fv * dq_end + fc * np.tanh(dq_end / eps), atol=1e-9)
            state = new


def test_auto_keeps_the_explicit_update_where_it_is_stable_as_it_is(planar2, kuka):
    """planar2 and kuka_iiwa keep the cheap explicit update (one 1 ms step, eps as before); a light
    wrist with large friction gets the implicit one."""
    with PyBulletBackend(model=planar2) as b:
        assert b.friction_update == "explicit" and b.physics_dt == pytest.approx(1e-3)
        np.testing.assert_allclose(b.coulomb_eps_per_joint, [0.0051, 0.0083], atol=2e-4)
    with PyBulletBackend(model=kuka) as b:
        assert b.friction_update == "explicit" and b.physics_dt == pytest.approx(1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        xarm6 = load_robot("xarm6")
    for model in (xarm6, load_robot(XARM7)):
        with PyBulletBackend(model=model) as b:
            assert b.friction_update == "implicit" and b.physics_dt == pytest.approx(1e-3)
            np.testing.assert_array_equal(b.coulomb_eps_per_joint, 3e-3)
            # the update in use is a backend fact, so a recording says how its arm was simulated
            from dynid_env.experiment.runner import _backend_metadata

            assert _backend_metadata(b)["friction_update"] == "implicit"


def test_implicit_update_with_locked_joints_off_the_chain():
    """xarm6 with its gripper merged into link 6: the six gripper joints are locked (held at 0 by
    PyBullet motors), so the mass matrix and bias torques PyBullet gives have 12 degrees of freedom,
    of which the update takes the chain's block.  The locked joints' motors act through PyBullet's
    constraint solver, outside that prediction, so the sensor relation is approximate here with
    either update (the explicit one is further off)."""
    import os

    import pybullet_data

    path = os.path.join(pybullet_data.getDataPath(), "xarm", "xarm6_with_gripper.urdf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_robot(path, tip_link="link6", beyond_tip="merge")
    q0 = np.full(6, 0.3)
    hold = model.inverse_dynamics(q0[None], np.zeros((1, 6)), np.zeros((1, 6)))[0]
    worst = {}
    for update in ("implicit", "explicit"):
        with PyBulletBackend(model=model, friction_update=update) as b:
            assert len(b._locked) == 6 and b.friction_update == update
            state = b.reset(q0)
            err = 0.0
            for k in range(200):
                new = b.step(hold + 0.5 * np.sin(0.02 * k + np.arange(6)))
                mid = 0.5 * (state.truth["dq"] + new.truth["dq"])  # the velocity the reading belongs to
                tau = model.inverse_dynamics(state.truth["q"][None], mid[None], new.truth["ddq"][None])[0]
                err = max(err, float(np.abs(new.tau_measured - tau).max()))
                state = new
            assert np.all(np.isfinite(state.truth["dq"])) and np.abs(state.truth["dq"]).max() < 1.0
            worst[update] = err
    assert worst["implicit"] < worst["explicit"], worst


def test_implicit_update_on_a_base_with_a_tilted_inertial(tmp_path):
    """PyBullet's inverse dynamics takes a fixed base as oriented like its inertial frame
    (bullet/reference.py); the update corrects the gravity it passes, so the predicted step is the
    step PyBullet takes: the friction applied is the friction at the end velocity, to rounding."""
    path = tmp_path / "tilted.urdf"
    path.write_text("""<?xml version="1.0"?>
<robot name="tilted">
  <link name="base"><inertial><origin xyz="0 0 0" rpy="0.4 0.3 0.2"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.025"/></inertial></link>
  <link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="0.3"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 1 0"/>
    <limit effort="100" lower="-1000" upper="1000" velocity="100"/>
    <dynamics damping="2.0" friction="0.5"/></joint>
</robot>
""")
    model = load_robot(str(path))
    with PyBulletBackend(model=model, friction_update="implicit") as b:
        assert b._id_gravity is not None  # the tilt is there and corrected
        state = b.reset([0.3], [0.0])
        for _ in range(200):
            new = b.step([0.1])
            dq = new.truth["dq"]
            np.testing.assert_allclose(new.truth["tau_friction"], 2.0 * dq + 0.5 * np.tanh(dq / 3e-3), atol=1e-9)
            mid = 0.5 * (state.truth["dq"] + dq)  # the step's mean velocity: the reading's
            tau = model.inverse_dynamics(state.truth["q"][None], mid[None], new.truth["ddq"][None])[0]
            np.testing.assert_allclose(new.tau_measured, tau, atol=1e-9)
            state = new
