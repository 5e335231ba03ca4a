"""design (random and optimised) -> collect -> identify --noise-from -> validate from the command line on a
URDF given by path (the flow of docs/your-arm.md),
each step finding the robot from the previous step's file (run from different folders) -- except
collect, which takes the arm (and so the safety limits) from -r/--robot only and checks the
trajectory's robot against it (issue 14 §3)."""

import json
import shutil

import numpy as np

from dynid_env.cli import main
from dynid_env.model.robots import builtin_urdf_path


def test_pipeline_on_a_urdf_path_needs_the_robot_only_once(tmp_path, monkeypatch, capsys):
    work, elsewhere = tmp_path / "work", tmp_path / "elsewhere"
    work.mkdir(), elsewhere.mkdir()
    shutil.copy(builtin_urdf_path("planar2"), work / "my_arm.urdf")
    monkeypatch.chdir(work)
    assert main(["design", "-r", "my_arm.urdf", "-c", "dopt", "-N", "3", "-T", "10", "--rate", "10", "--starts", "1",
                 "--maxiter", "30", "-o", "design", "--quiet"]) == 0
    meta = json.loads((work / "design" / "trajectory.json").read_text())["metadata"]
    assert meta["robot"] == str((work / "my_arm.urdf").resolve()) and meta["model"] == "BaseParameterModel"
    monkeypatch.chdir(elsewhere)  # relative paths of the first folder no longer resolve
    traj = str(work / "design" / "trajectory.json")
    arm = str(work / "my_arm.urdf")
    assert main(["collect", traj, "-o", "ident.npz", "--periods", "3", "--noise-std", "0.05", "--seed", "1",
                 "--quiet"]) == 2  # the trajectory's robot is only checked: planar2 (the default) is not my_arm.urdf
    assert "was designed for robot" in capsys.readouterr().err and not (elsewhere / "ident.npz").exists()
    assert main(["collect", traj, "-r", arm, "-o", "ident.npz", "--periods", "3", "--noise-std", "0.05", "--seed", "1",
                 "--quiet"]) == 0
    assert main(["collect", traj, "-r", arm, "-o", "val.npz", "--periods", "1", "--noise-std", "0.05", "--seed", "2",
                 "--quiet"]) == 0
    # the noise measured on a random trajectory (docs/your-arm.md, paper 4.2)
    monkeypatch.chdir(work)
    assert main(["design", "--robot", "my_arm.urdf", "--random", "0.8", "-N", "3", "-T", "10", "--rate", "10", "--seed", "4",
                 "--out", "random", "--quiet"]) == 0
    monkeypatch.chdir(elsewhere)
    assert main(["collect", str(work / "random" / "trajectory.json"), "-r", arm, "-o", "noise.npz", "--periods", "2",
                 "--noise-var", "0.0025", "--seed", "3", "--quiet"]) == 0
    capsys.readouterr()
    assert main(["identify", "ident.npz", "--noise-from", "noise.npz", "-o", "result.json"]) == 0
    assert f"of {(work / 'my_arm.urdf').resolve()} (base parameters)" in capsys.readouterr().out
    res = json.loads((elsewhere / "result.json").read_text())
    np.testing.assert_allclose(res["sigma2_assumed"], 0.0025, rtol=0.25)
    z = (np.array(res["theta"]) - np.array(res["truth"])) / np.array(res["std"])
    assert len(z) == 10 and np.abs(z).max() < 4.5
    assert main(["validate", "result.json", "val.npz", "--json"]) == 0
    rms = np.array(json.loads(capsys.readouterr().out)["rms"])
    np.testing.assert_allclose(rms, 0.05, rtol=0.2)  # the residual is the sensor noise
