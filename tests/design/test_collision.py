"""Minimum distances between links (self-collision by spheres): sphere centres against PyBullet's
forward kinematics, a design that keeps a pair apart (checked with PyBullet), the home-posture
error naming the pair, the rows' Jacobian against finite differences, the sphere file."""

import numpy as np
import pybullet as p
import pytest

from dynid_env.design.collision import MinDistance, Sphere, read_spheres
from dynid_env.design.optimizer import build_problem, design_trajectory
from dynid_env.design.workspace import ClearanceRows
from dynid_env.errors import InfeasibleError, InputError
from dynid_env.model.base_parameters import compute_base_parameters, random_states
from dynid_env.model.robots import load_robot


def _pybullet_frames(robot, q, links):
    """World position and rotation of each named link frame at each posture, by PyBullet."""
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(robot.urdf_path, useFixedBase=True, physicsClientId=cid)
        info = [p.getJointInfo(body, i, physicsClientId=cid) for i in range(p.getNumJoints(body, physicsClientId=cid))]
        joint = {i[1].decode(): i[0] for i in info}
        link = {i[12].decode(): i[0] for i in info}
        out = []
        for row in q:
            for name, value in zip(robot.joint_names, row):
                p.resetJointState(body, joint[name], float(value), physicsClientId=cid)
            frames = []
            for name in links:
                state = p.getLinkState(body, link[name], computeForwardKinematics=True, physicsClientId=cid)
                R = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                frames.append((np.array(state[4]), R))
            out.append(frames)
        return out
    finally:
        p.disconnect(cid)


@pytest.mark.parametrize("name", ["kuka_iiwa", "franka_panda"])
def test_sphere_centres_are_pybullets_link_frames(name):
    robot = load_robot(name)   # franka: tip panda_hand after a fixed joint
    links = robot.link_names[1::2] + ([robot.tip_link] if robot.tip_link and robot.tip_link not in robot.link_names else [])
    centres = [(0.05 * k, -0.03, 0.1 + 0.02 * k) for k in range(len(links))]
    spheres = [Sphere(f"s{k}", link, c, 0.01) for k, (link, c) in enumerate(zip(links, centres))]
    c = MinDistance(spheres=spheres, pairs=[(f"s{k}", "base", 0.0) for k in range(len(links))])
    c.bind(robot)
    q = random_states(robot, 4, np.random.default_rng(1))[0]
    ours = c.centres(q)[0]                                   # (M, n_pairs, 3), side a
    theirs = _pybullet_frames(robot, q, links)
    expected = np.array([[pos + R @ np.array(cen) for (pos, R), cen in zip(row, centres)] for row in theirs])
    # positions alone agree to 1e-9 (test_workspace_plot); through PyBullet's orientation quaternions
    # the offset centres differ by up to 8e-8 m (measured), so 1 micrometre here
    np.testing.assert_allclose(ours, expected, atol=1e-6)
    assert np.abs(ours - expected).max() < 1e-6 and np.abs(ours).max() > 0.1
    np.testing.assert_allclose(c.centres(q)[1], 0.0)          # side b: the base frame's origin


@pytest.fixture(scope="module")
def iiwa5():
    robot = load_robot("kuka_iiwa", tip_link="lbr_iiwa_link_5", beyond_tip="drop")
    return robot, compute_base_parameters(robot, seed=0)


def _pair():
    return MinDistance(spheres=[Sphere("wrist", "lbr_iiwa_link_5", (0.0, 0.0, 0.2), 0.06),
                                Sphere("shoulder", "lbr_iiwa_link_2", (0.0, 0.0, 0.0), 0.06)],
                       pairs=[("wrist", "shoulder", 0.45)])


KW = dict(q_home=[0, 0.6, 0, -1.0, 0], n_harmonics=3, period=6.0, rate=10.0, starts=1, screen=2, shortlist=1,
          maxiter=100, seed=0)


def test_a_design_keeps_the_spheres_apart_on_pybullets_kinematics(iiwa5):
    robot, base = iiwa5
    lim = robot.limits.replaced(acceleration=5.0)
    t = np.linspace(0.0, 6.0, 6001)                           # every millisecond

    def surface_gap(traj):
        frames = _pybullet_frames(robot, traj.sample(t)[0], ["lbr_iiwa_link_5", "lbr_iiwa_link_2"])
        wrist = np.array([pos + R @ [0.0, 0.0, 0.2] for (pos, R), _ in frames])
        shoulder = np.array([pos for _, (pos, R) in frames])
        return np.linalg.norm(wrist - shoulder, axis=1) - 0.12

    free = design_trajectory(base, "dopt", limits=lim, **KW).best
    assert surface_gap(free.trajectory).min() < 0.35          # measured 0.28 m: the free design folds the arm
    res = design_trajectory(base, "dopt", limits=lim, workspace=[_pair()], **KW)
    s = res.best
    gap = surface_gap(s.trajectory)
    assert s.feasible and gap.min() >= 0.45
    assert gap.min() < 0.46                                    # the constraint is active, not idle
    (record,) = s.workspace
    assert record["name"] == "min_distance" and record["pairs"] == [["wrist", "shoulder", 0.45]]
    assert 0.0 <= record["clearance"] < 0.01
    assert res.settings["workspace"][0]["spheres"][0]["link"] == "lbr_iiwa_link_5"
    # certified: with the between-samples allowance the end point still clears
    problem = build_problem(base, lim, n_harmonics=3, period=6.0, rate=10.0, q_home=KW["q_home"],
                            workspace=[_pair()])
    assert problem.workspace[0].worst(s.z, between=True) <= 0.0


def test_the_home_posture_too_close_names_the_pair(iiwa5):
    robot, base = iiwa5
    c = MinDistance(spheres=[Sphere("wrist", "lbr_iiwa_link_5", (0.0, 0.0, 0.2), 0.06)],
                    pairs=[("wrist", "lbr_iiwa_link_2", 0.7)])
    with pytest.raises(InfeasibleError, match=r"the pair 'wrist' on 'lbr_iiwa_link_5'-'lbr_iiwa_link_2' at the home "
                                              r"posture is 0.6\d* m apart .* less than its minimum 0.7 m"):
        build_problem(base, robot.limits, n_harmonics=3, period=6.0, rate=10.0, q_home=KW["q_home"],
                      workspace=[c])


def test_unknown_parts_list_the_links(iiwa5):
    robot, _ = iiwa5
    c = MinDistance(pairs=[("lbr_iiwa_link_9", "base", 0.1)])
    with pytest.raises(InputError, match=r"part a of pair lbr_iiwa_link_9:base .* a link \(base, lbr_iiwa_link_1, "
                                         r".*lbr_iiwa_link_5\), got 'lbr_iiwa_link_9'"):
        c.bind(robot)
    with pytest.raises(InputError, match="at least one pair"):
        MinDistance(spheres=[Sphere("a", "base")])
    with pytest.raises(InputError, match=r"radius of sphere 'a' \(m\) as a finite number >= 0, got -1"):
        MinDistance(spheres=[Sphere("a", "base", radius=-1)], pairs=[("a", "lbr_iiwa_link_1")])


def test_the_rows_jacobian_is_the_finite_difference(iiwa5):
    robot, base = iiwa5
    problem = build_problem(base, robot.limits.replaced(acceleration=5.0), n_harmonics=3, period=6.0, rate=10.0,
                            q_home=KW["q_home"], torque_fraction=None)
    rows = ClearanceRows(problem, _pair())
    rng = np.random.default_rng(3)
    z = rng.standard_normal(problem.n_z) * 0.05
    J = rows.jac(z)
    assert J.shape == (rows.n_rows, problem.n_z) and np.abs(J).max() > 0
    h = 1e-7
    for k in rng.choice(problem.n_z, 6, replace=False):
        e = np.zeros(problem.n_z)
        e[k] = h
        fd = (rows.fun(z + e) - rows.fun(z - e)) / (2 * h)
        np.testing.assert_allclose(J[:, k], fd, rtol=1e-5, atol=1e-7)


def test_the_sphere_file(tmp_path, iiwa5):
    robot, _ = iiwa5
    path = tmp_path / "spheres.toml"
    path.write_text('[[sphere]]\nname = "wrist"\nlink = "lbr_iiwa_link_5"\ncentre = [0, 0, 0.2]\nradius = 0.06\n\n'
                    '[[pair]]\na = "wrist"\nb = "base"\ndistance = 0.1\n')
    spec = read_spheres(path)
    assert spec == {"spheres": [{"name": "wrist", "link": "lbr_iiwa_link_5", "centre": [0.0, 0.0, 0.2],
                                 "radius": 0.06}], "pairs": [("wrist", "base", 0.1)]}
    c = MinDistance(**spec)
    c.bind(robot)
    assert c.clearance(np.zeros((1, 5))).shape == (1, 1)
    path.write_text('[[sphere]]\nname = "wrist"\nlink = "lbr_iiwa_link_5"\ncentre = [0, 0]\n')
    with pytest.raises(InputError, match=r"centre of sphere 'wrist' as 3 finite numbers .* got \[0, 0\]"):
        read_spheres(path)
    path.write_text('[[pair]]\na = "x"\nc = "y"\n')
    with pytest.raises(InputError, match=r"\[\[pair\]\] 1 of spheres.toml with keys a, b and distance"):
        read_spheres(path)


def test_the_docs_sphere_file():
    from pathlib import Path

    path = Path(__file__).resolve().parents[2] / "docs" / "examples" / "iiwa_spheres.toml"
    c = MinDistance(**read_spheres(path))
    robot = load_robot("kuka_iiwa")
    c.bind(robot)
    home = np.zeros((1, 7))
    assert c.labels == ["the pair 'flange' on 'lbr_iiwa_link_7'-'shoulder' on 'lbr_iiwa_link_2'",
                        "the pair 'flange' on 'lbr_iiwa_link_7'-'base'"]
    assert np.all(c.clearance(home) > 0)                       # the arm upright clears both pairs
