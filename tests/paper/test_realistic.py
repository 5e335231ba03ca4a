"""The realistic arm of `dynid paper --realistic`: perturbed inertials within tolerance, PID, encoders."""

import numpy as np
import pytest

from dynid_env import paper_setup
from dynid_env.cli import main
from dynid_env.errors import DynIdError
from dynid_env.identification.identify import identify
from dynid_env.identification.noise import characterise_noise, raw_settings
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.model.robots import load_robot
from dynid_env.paper.identification_study import random_trajectory, simulate_recording
from dynid_env.paper.realistic import RealisticArm


def _pseudo_inertia(theta, names, j):
    v = dict(zip(names, theta))
    i_o = np.array([[v[f"XX{j}"], v[f"XY{j}"], v[f"XZ{j}"]], [v[f"XY{j}"], v[f"YY{j}"], v[f"YZ{j}"]],
                    [v[f"XZ{j}"], v[f"YZ{j}"], v[f"ZZ{j}"]]])
    h = np.array([v[f"MX{j}"], v[f"MY{j}"], v[f"MZ{j}"]])
    s = 0.5 * np.trace(i_o) * np.eye(3) - i_o
    return np.block([[s, h[:, None]], [h[None, :], np.array([[v[f"M{j}"]]])]])


def test_perturbation_stays_within_its_tolerances_and_physically_consistent():
    robot = load_robot(paper_setup.ROBOT)
    arm = RealisticArm()
    names = robot.param_names
    for seed in range(5):
        perturbed, dev = arm.perturb(robot, seed=seed)
        for j, d in enumerate(dev.values(), start=1):
            assert abs(d["mass"]) <= 0.05 and abs(d["com"]) <= 0.05 and abs(d["inertia"]) <= 0.10
            assert abs(d["friction"]) <= 0.20
            v0, v1 = dict(zip(names, robot.theta)), dict(zip(names, perturbed.theta))
            assert v1[f"M{j}"] == pytest.approx(v0[f"M{j}"] * (1 + d["mass"]))
            assert v1[f"MX{j}"] / v1[f"M{j}"] == pytest.approx(v0[f"MX{j}"] / v0[f"M{j}"] * (1 + d["com"]))
            assert v1[f"FC{j}"] == pytest.approx(v0[f"FC{j}"] * (1 + d["friction"]))
            assert np.linalg.eigvalsh(_pseudo_inertia(perturbed.theta, names, j)).min() > 0
        assert arm.perturb(robot, seed=seed)[1] == dev  # seeded
        # the paper's model still holds (centres of mass on the link axes) and its truth moved
        p = Planar2PaperModel.for_robot(perturbed).theta
        assert not np.allclose(p, Planar2PaperModel.for_robot(robot).theta)
    with pytest.raises(DynIdError, match="mass_tolerance"):
        RealisticArm(mass_tolerance=1.5)


def test_a_realistic_recording_identifies_the_perturbed_arm():
    robot = load_robot(paper_setup.ROBOT)
    arm = RealisticArm()
    perturbed, _ = arm.perturb(robot, seed=0)
    pm = Planar2PaperModel.for_robot(perturbed)
    traj = random_trajectory(robot.limits, seed=1)
    rec = simulate_recording(traj, periods=3, noise_std=np.sqrt(paper_setup.SIGMA2), seed=2, arm=arm,
                             robot=perturbed, paper_model=pm)
    assert "PID" in rec.metadata["controller"]
    # the encoder: positions are not the reference
    assert 1e-6 < np.max(np.abs(rec.q - rec.q_ref)) < 0.05
    settings = arm.processing_settings(paper_setup.PERIOD)
    # as the study does: Sigma from an LS fit on the raw samples (here the same recording), which
    # holds what the realism adds to the sensor noise
    sigma2 = characterise_noise(rec, pm, raw_settings()).sigma2
    assert np.all(sigma2 > 0.9 * np.array(paper_setup.SIGMA2))
    res = identify(rec, pm, settings, "wls", sigma2=sigma2)
    assert np.all(np.abs(res.z_scores()) < 4.5)
    with pytest.raises(DynIdError, match="pybullet"):
        simulate_recording(traj, periods=2, noise_std=[1.0, 1.0], seed=0, source="model", arm=arm, paper_model=pm)


def test_dynid_paper_realistic_refuses_the_model_source(tmp_path, capsys):
    assert main(["paper", "--quick", "--realistic", "--source", "model", "-o", str(tmp_path / "p")]) != 0
    assert "realistic" in capsys.readouterr().err and not (tmp_path / "p" / "design").exists()
