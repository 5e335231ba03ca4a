import json

from dynid_env.cli import main
from dynid_env.model.compiled_regressor import status


def test_dynid_model_prints_parameters_and_pybullet_check(capsys):
    assert main(["model", "-r", "planar2", "--check", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "ZZ1R = ZZ1 + 0.09*M2" in out
    assert "regressor vs PyBullet inverse dynamics on 20 random states" in out
    assert f"computed by: {status()}" in out


def test_dynid_model_json(capsys):
    assert main(["model", "--robot", "kuka_iiwa", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["n_dof"] == 7 and len(doc["base_parameters"]) == 57


def test_unknown_robot_is_one_clear_line_and_exit_2(capsys):
    assert main(["model", "-r", "planar_2"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dynid model: error: robot 'planar_2' is neither a built-in") and "did you mean 'planar2'" in err


INERTIAL = '<inertial><mass value="1.5"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" iyy="0.02" izz="0.02" ixy="0" ixz="0" iyz="0"/></inertial>'


def _arm_with_an_inertial_less_link(tmp_path):
    # link "l1" has no <inertial>: massless in the URDF convention (PyBullet's default is 1 kg)
    limit = '<limit lower="-3" upper="3" velocity="2" effort="50"/>'
    urdf = (f'<robot name="arm"><link name="base"/><link name="l1"/><link name="l2">{INERTIAL}</link>'
            f'<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>{limit}</joint>'
            f'<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.3"/>'
            f'<axis xyz="0 1 0"/>{limit}</joint></robot>')
    path = tmp_path / "arm.urdf"
    path.write_text(urdf)
    return path


def test_the_check_compares_like_with_like_and_gives_a_verdict(tmp_path, capsys):
    import pytest

    from dynid_env.model.urdf import MasslessLinkWarning

    path = _arm_with_an_inertial_less_link(tmp_path)
    with pytest.warns(MasslessLinkWarning):
        assert main(["model", "-r", str(path), "--check", "--samples", "20"]) == 0
    out = capsys.readouterr().out
    assert "PASS: relative error" in out and "threshold 1e-06" in out


def test_a_failed_check_says_fail_and_exits_1(capsys, monkeypatch):
    import dynid_env.backends.bullet.reference as reference

    real = reference.pybullet_inverse_dynamics
    monkeypatch.setattr(reference, "pybullet_inverse_dynamics", lambda *a, **k: real(*a, **k) * 1.01)
    assert main(["model", "-r", "planar2", "--check", "--samples", "20"]) == 1
    out = capsys.readouterr().out
    assert "FAIL: relative error" in out and "> threshold 1e-06" in out


def test_warnings_are_one_line_on_the_command_line(tmp_path):
    import subprocess
    import sys

    path = _arm_with_an_inertial_less_link(tmp_path)
    out = subprocess.run([sys.executable, "-m", "dynid_env.cli", "model", "-r", str(path)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    warning = [line for line in out.stderr.splitlines() if "MasslessLinkWarning" in line]
    assert warning == [f"dynid: warning: {path.name}: link 'l1' has no <inertial>; taken as massless (URDF "
                       f"convention; PyBullet would use mass 1) (MasslessLinkWarning)"]
