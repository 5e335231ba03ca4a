"""The URDF writer and `dynid export`: reloaded by our reader and by PyBullet, same torques."""

import json
import os
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from dynid_env.backends.bullet.reference import pybullet_inverse_dynamics, rigid_body_theta
from dynid_env.cli import main
from dynid_env.errors import ModelError
from dynid_env.identification.identify import identify
from dynid_env.model.base_parameters import random_states
from dynid_env.model.robots import load_robot
from dynid_env.model.urdf import LockedJointWarning
from dynid_env.model.urdf_export import write_urdf

from consistency_helpers import RAW, noisy_data, random_consistent_theta


@pytest.mark.parametrize("name", ["kuka_iiwa", "franka_panda"])
def test_exported_urdf_reproduces_the_parameters(name, tmp_path):
    robot = load_robot(name)
    theta = random_consistent_theta(robot, seed=3)
    path = tmp_path / "arm.urdf"
    write_urdf(robot, theta, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LockedJointWarning)  # franka's fingers, locked as in the built-in
        # the same chain end as the robot's (franka: the fingers merged into the hand)
        back = load_robot(str(path), tip_link=robot.tip_link,
                          beyond_tip=(robot.metadata.get("beyond_tip") or {}).get("mode"))
    np.testing.assert_allclose(back.theta, theta, rtol=1e-12, atol=1e-14)
    q, dq, ddq = random_states(robot, 40, np.random.default_rng(0))
    ref = robot.regressor(q, dq, ddq) @ theta
    got = back.inverse_dynamics(q, dq, ddq)
    assert np.abs(got - ref).max() <= 1e-6 * np.abs(ref).max()
    # PyBullet reads the same arm (its inverse dynamics have no friction)
    ref_rb = robot.regressor(q, dq, ddq) @ rigid_body_theta(back)
    pb = pybullet_inverse_dynamics(back, q, dq, ddq)
    assert np.abs(pb - ref_rb).max() <= 1e-6 * np.abs(ref_rb).max()
    # meshes stay reachable from the copy
    for mesh in ET.parse(path).getroot().iter("mesh"):
        if "://" not in mesh.get("filename"):
            assert os.path.isfile(mesh.get("filename"))


def test_inconsistent_parameters_are_refused_by_link(tmp_path):
    robot = load_robot("kuka_iiwa")
    theta = robot.theta.copy()
    k = robot.n_per_joint
    theta[3 * k:3 * k + 6] = [1e-3, 0, 0, 1e-3, 0, 5e-3]
    theta[3 * k + 6:3 * k + 9] = 0.0
    with pytest.raises(ModelError, match=robot.link_names[3]):
        write_urdf(robot, theta, tmp_path / "x.urdf")


@pytest.fixture(scope="module")
def result_file(tmp_path_factory):
    model, rec, data, s2, _ = noisy_data("planar2", "base", traj_seed=1, periods=2)
    path = tmp_path_factory.mktemp("res") / "result.json"
    identify(rec, model, RAW, "wls", sigma2=s2).save_json(path)
    return model, path


def test_dynid_export_writes_urdf_json_and_plot(result_file, tmp_path, capsys):
    model, res = result_file
    out, png = tmp_path / "arm_identified.urdf", tmp_path / "params.png"
    assert main(["export", str(res), "-o", str(out), "--plot", str(png)]) == 0
    text = capsys.readouterr().out
    assert "every link physically consistent" in text and "reproduced by this consistent arm" in text
    assert png.stat().st_size > 1000
    assert main(["export", str(res), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    theta = np.array(doc["theta"])
    result = json.loads(res.read_text())
    beta = np.array(result["theta"])
    std = np.array(result["std"])
    assert np.all(np.abs(model.from_standard(theta) - beta) <= 0.05 * std)
    back = load_robot(str(out))
    np.testing.assert_allclose(back.theta, theta, rtol=1e-12, atol=1e-14)
    assert doc["links"][0]["mass"] > 0 and doc["consistency"]["consistent"]


def test_dynid_export_needs_an_output(result_file, capsys):
    assert main(["export", str(result_file[1])]) == 2
    assert "-o/--out" in capsys.readouterr().err
