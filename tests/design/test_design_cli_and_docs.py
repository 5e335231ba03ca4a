"""`dynid design` end to end, the docs example, and the paper study in quick mode."""

import json
import runpy
import subprocess
import sys
from pathlib import Path

import pytest

from dynid_env.cli import main

ROOT = Path(__file__).resolve().parents[2]


def test_cli_design_writes_every_output(tmp_path, capsys):
    out = tmp_path / "d"
    rc = main(["design", "--criterion", "F4", "--option", "omega2=-70", "--rate", "10", "--noise-var", "0.50832,0.00499",
               "--starts", "2", "--seed", "1", "--maxiter", "80", "--csv-rate", "50", "-o", str(out)])
    assert rc == 0
    err = capsys.readouterr().err
    assert "start 1/2" in err and "start 2/2" in err
    for name in ("trajectory.json", "trajectory.csv", "trajectory.png", "workspace.png", "summary.json"):
        assert (out / name).is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["criterion"] == "cond_dopt" and summary["options"]["omega2"] == -70.0
    assert len(summary["starts"]) == 2
    start = summary["starts"][summary["best_index"]]
    assert set(start["criteria"]) >= {"armstrong", "cond", "gautier_khalil", "presse_gautier", "dopt", "hadamard"}
    assert start["criteria"]["dopt"] <= -70.0
    assert start["limits_grid"]["max_violation"] <= 1e-6
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[2] == "t,q1,q2,dq1,dq2,ddq1,ddq2" and len(lines) == 3 + 1000


def test_cli_design_errors_are_one_line(tmp_path, capsys):
    assert main(["design", "--criterion", "cnd", "--rate", "10", "--out", str(tmp_path)]) == 2
    assert "did you mean 'cond'" in capsys.readouterr().err
    assert main(["design", "--harmonics", "1", "--rate", "10", "--out", str(tmp_path)]) == 2
    assert "too few harmonics" in capsys.readouterr().err
    assert main(["design", "--option", "omega3=1", "--rate", "10", "--out", str(tmp_path)]) == 2
    assert "did you mean 'omega2'" in capsys.readouterr().err


def test_cli_design_help_explains_options():
    out = subprocess.run([sys.executable, "-m", "dynid_env.cli", "design", "--help"], capture_output=True,
                         text=True, cwd=ROOT, check=True).stdout
    for flag in ("--criterion", "--option", "--harmonics", "--period", "--rate", "--velocity-limit", "--noise-var",
                 "--starts", "--seed", "--out", "summary.json"):
        assert flag in out


def test_docs_example_runs(tmp_path):
    mod = runpy.run_path(str(ROOT / "docs" / "examples" / "design_quickstart.py"))
    crit = mod["main"](tmp_path)
    assert crit["dopt"] <= -72.0
    assert (tmp_path / "f4.csv").is_file()


@pytest.mark.slow
def test_paper_study_quick(tmp_path):
    from dynid_env.paper.design_study import run_design_study

    summary = run_design_study(tmp_path, starts=1, quick=True)
    for name in ("table2.md", "table2.csv", "table3.md", "table3.csv", "figure5_cond_vs_points.png",
                 "figure6_f4_trajectory.png", "summary.json"):
        assert (tmp_path / name).is_file()
    assert "| median |" in (tmp_path / "table2.md").read_text()
    assert summary["worst_constraints"]["boundary_residual"] <= 1e-9
    assert summary["medians"]["F4 dopt (every start)"] <= -75.0


def test_cli_design_franka_around_its_home_within_its_torques(tmp_path, capsys):
    """franka_panda's joint 4 range excludes 0: the design is centred on the given home posture."""
    import numpy as np

    from dynid_env.experiment.safety import check_trajectory
    from dynid_env.model.robots import load_robot
    from dynid_env.trajectory.fourier import FourierTrajectory

    out = tmp_path / "fr"
    home = "0,0.2,0,-1.6,0,1.7,0"
    rc = main(["design", "-r", "franka_panda", "-c", "dopt", "-N", "3", "-T", "6", "--rate", "10",
               "--acceleration-limit", "5", "--starts", "1", "--maxiter", "30", f"--home={home}",
               "--position-limit=2.5,1.5,2.5,-3:-0.2,2.5,0.1:3.5,2.5", "--torque-fraction", "0.5", "--floor", "-0.5",
               "-o", str(out)])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["q_home"] == [float(v) for v in home.split(",")]
    assert summary["settings"]["limits"]["upper"][3] == -0.2 and summary["settings"]["torque_fraction"] == 0.5
    start = summary["starts"][summary["best_index"]]
    assert start["feasible"] and max(start["torque"]["relative"]) <= 0.5 * (1 + 1e-6)
    assert start["workspace"][0]["height"] == -0.5 and start["workspace"][0]["clearance"] > 0
    traj = FourierTrajectory.load_json(out / "trajectory.json")
    np.testing.assert_allclose(traj.sample(np.array([0.0]))[0][0], [float(v) for v in home.split(",")], atol=1e-12)
    robot = load_robot("franka_panda")
    check_trajectory(traj, robot.limits.replaced(effort=0.5 * robot.limits.effort), model=robot)
    assert main(["design", "-r", "franka_panda", "--home", "zero", "--rate", "10", "-o", str(out)]) == 2
    assert "home posture of joint 4 ('panda_joint4') at 0 rad" in capsys.readouterr().err
