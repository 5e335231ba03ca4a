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
