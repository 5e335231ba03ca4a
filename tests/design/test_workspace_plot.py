"""The arm's path in space (workspace.png of dynid design): the tip's path checked against PyBullet's
forward kinematics, and the plot written by the command."""

import numpy as np
import pybullet as p
import pytest

from dynid_env.cli import main
from dynid_env.design.workspace_plot import tip_path
from dynid_env.model.base_parameters import random_states
from dynid_env.model.robots import load_robot


def test_the_tip_path_is_pybullets_link_frame():
    robot = load_robot("franka_panda")  # tip panda_hand, after a fixed joint from link 7
    q = random_states(robot, 5, np.random.default_rng(0))[0]
    ours = tip_path(robot, q)
    cid = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(robot.urdf_path, useFixedBase=True, physicsClientId=cid)
        index = {p.getJointInfo(body, i, physicsClientId=cid)[1].decode(): i for i in range(p.getNumJoints(body, physicsClientId=cid))}
        link = {p.getJointInfo(body, i, physicsClientId=cid)[12].decode(): i for i in range(p.getNumJoints(body, physicsClientId=cid))}
        theirs = []
        for row in q:
            for name, value in zip(robot.joint_names, row):
                p.resetJointState(body, index[name], float(value), physicsClientId=cid)
            theirs.append(p.getLinkState(body, link[robot.tip_link], computeForwardKinematics=True,
                                         physicsClientId=cid)[4])
    finally:
        p.disconnect(cid)
    np.testing.assert_allclose(ours, np.array(theirs), atol=1e-9)


def test_design_writes_the_workspace_plot(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["design", "-r", "planar2", "--random", "0.5", "-o", str(out)]) == 0
    assert (out / "workspace.png").stat().st_size > 10_000
    assert "workspace.png" in (out / "summary.json").read_text()
