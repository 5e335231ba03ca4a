"""`dynid identify` / `dynid validate` and the paper study, on synthetic recordings (fast)."""

import json

import numpy as np
import pytest

from dynid_env.cli import main
from dynid_env.paper.identification_study import PAPER_TABLE4, random_trajectory, run_identification_study

from identification_helpers import SIGMA2, paper_model, synthetic


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("recs")
    pm = paper_model()
    ident, _ = synthetic(seed=0, periods=3, model=pm)
    val, _ = synthetic(seed=1, periods=1, traj_seed=5, model=pm)
    noise, _ = synthetic(seed=2, periods=1, traj_seed=9, model=pm)
    return {"ident": str(ident.save(d / "ident.npz")), "val": str(val.save(d / "val.npz")),
            "noise": str(noise.save(d / "noise.npz")), "dir": d}


def test_identify_then_validate(files, capsys):
    out = files["dir"] / "result.json"
    plots = files["dir"] / "plots"
    rc = main(["identify", files["ident"], "--noise-from", files["noise"], "--period", "20", "-o", str(out),
               "--plots", str(plots)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "| p1 |" in text and "wrote" in text
    res = json.loads(out.read_text())
    assert res["estimator"] == "wls" and res["processing"]["cutoff_hz"] == 5.0
    np.testing.assert_allclose(res["sigma2_assumed"], SIGMA2, rtol=0.1)
    assert (plots / "fit.png").stat().st_size > 10_000 and (plots / "noise.png").is_file()
    rc = main(["validate", str(out), files["val"], "--json", "--plots", str(plots)])
    assert rc == 0
    v = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(v["rms"], np.sqrt(SIGMA2), rtol=0.08)
    assert (plots / "validation.png").is_file()


def test_identify_estimator_options_and_errors(files, capsys):
    out = files["dir"] / "r_rls.json"
    assert main(["identify", files["ident"], "--noise-var", "5.0832,0.0499", "--estimator", "rls",
                 "--option", "forgetting=1.0", "-o", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["estimator_options"] == {"forgetting": 1.0}
    assert main(["identify", files["ident"], "--estimator", "wsl"]) == 2
    err = capsys.readouterr().err
    assert "wls" in err and "error" in err
    assert main(["identify", files["ident"], "--estimator", "wls", "--option", "n_itr=2"]) == 2
    assert "did you mean 'n_iter'" in capsys.readouterr().err
    assert main(["validate", str(files["dir"] / "missing.json"), files["val"]]) == 2


def test_one_sigma2_value_serves_every_joint(files, capsys):
    out = files["dir"] / "r_one.json"
    assert main(["identify", files["ident"], "--noise-var", "0.7", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["sigma2_assumed"] == [0.7, 0.7]
    assert main(["identify", files["ident"], "--noise-var", "0.7,0.1,0.2"]) == 2
    assert "--noise-var: expected 1 or 2 comma-separated variances (N^2 m^2) for planar2's 2 joints, got 3" in capsys.readouterr().err


def test_study_writes_tables_and_figures(tmp_path):
    pm = paper_model()
    trajs = {k: random_trajectory(pm.limits, seed=i) for i, k in enumerate(("F1", "F2", "F3", "F4"))}
    s = run_identification_study(tmp_path, source="model", periods=2, trajectories=trajs)
    for name in ("table4", "table5", "table6"):
        assert (tmp_path / f"{name}.md").is_file() and (tmp_path / f"{name}.csv").is_file()
    for fig in ("figure4", "figure7", "figure8"):
        assert (tmp_path / f"{fig}.png").stat().st_size > 10_000
    t4 = (tmp_path / "table4.md").read_text()
    assert "F4 paper p_b" in t4 and str(PAPER_TABLE4["F4"][0][0]) in t4
    np.testing.assert_allclose(s["noise_sigma2"], SIGMA2, rtol=0.1)
    for label in ("F1", "F2", "F3", "F4"):
        assert np.all(np.abs(s["table4"][label]["z"]) < 4)
    np.testing.assert_allclose(s["table6"]["validation_raw"], np.sqrt(SIGMA2), rtol=0.1)
    assert len(s["table5"]) == 6 and set(s["table5_spread"]) == {"F2", "F4"}
    assert "spread (%)" in (tmp_path / "table5.md").read_text()


def test_identify_takes_the_robot_from_the_recording(tmp_path, capsys):
    # a 7-joint recording made by the model itself: no --robot, no --model needed
    from dynid_env.identification.identify import resolve_model
    from dynid_env.paper.identification_study import simulate_recording

    base = resolve_model("kuka_iiwa", "base")  # has the robot's limits
    traj = random_trajectory(base.limits, seed=3, period=10.0)
    rec = simulate_recording(traj, periods=3, noise_std=np.full(7, 0.1), seed=4, source="model", paper_model=base)
    rec.metadata["robot"] = "kuka_iiwa"
    path = rec.save(tmp_path / "kuka.npz")
    out = tmp_path / "kuka.json"
    assert main(["identify", str(path), "--noise-var", "0.01", "-o", str(out)]) == 0
    assert "of kuka_iiwa (base parameters)" in capsys.readouterr().out
    res = json.loads(out.read_text())
    assert res["model"]["robot"] == "kuka_iiwa" and res["model"]["kind"] == "base" and len(res["theta"]) == 57
    z = (np.array(res["theta"]) - np.array(res["truth"])) / np.array(res["std"])
    assert np.abs(z).max() < 4.5
    rec.metadata["robot"] = "xarm6"
    mixed = rec.save(tmp_path / "xarm.npz")
    assert main(["identify", str(path), str(mixed), "--noise-var", "0.01"]) == 2
    assert "different robots ['kuka_iiwa', 'xarm6']" in capsys.readouterr().err


def test_the_reference_column_says_truth_only_for_simulated_data(files, tmp_path, capsys):
    from dynid_env.experiment.recording import Recording

    assert main(["identify", files["ident"], "--noise-var", "5.0832,0.0499", "-o", str(tmp_path / "a.json")]) == 0
    assert "| truth |" in capsys.readouterr().out  # made by the model itself
    rec = Recording.load(files["ident"])
    rec.metadata = {"backend": "network", "deterministic": False}  # as a real arm's recording says
    path = rec.save(tmp_path / "real.npz")
    assert main(["identify", str(path), "--noise-var", "paper", "-o", str(tmp_path / "b.json")]) == 0
    out = capsys.readouterr().out
    assert "| URDF |" in out and "truth" not in out


def test_identify_reports_physical_consistency(files, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["identify", files["ident"], "--model", "base", "--noise-var", "paper", "-o", str(out)]) == 0
    text = capsys.readouterr().out
    assert "physical consistency (" in text and "link1" in text and "link2" in text
    report = json.loads(out.read_text())["extras"]["consistency"]
    assert report["checked"] and report["consistent"] and report["inconsistent_links"] == []
    # the simulated arm is consistent, so a consistent arm reproduces the estimate (within 0.05 std)
    assert report["realisable"] and report["max_mismatch_std"] <= 0.05
    assert main(["identify", files["ident"], "--model", "base", "--no-consistency", "-o", str(out)]) == 0
    assert "physical consistency" not in capsys.readouterr().out
    assert "consistency" not in json.loads(out.read_text())["extras"]


def test_validate_and_export_rebuild_a_result_with_the_offset_term(files, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["identify", files["ident"], "--model", "base", "--friction", "viscous,coulomb,offset",
                 "--noise-var", "paper", "--no-consistency", "-o", str(out)]) == 0
    assert main(["validate", str(out), files["val"]]) == 0
    assert main(["export", str(out), "-o", str(tmp_path / "arm.urdf")]) == 0  # refused the OFF columns before
    text = capsys.readouterr().out
    assert "OFF1 = " in text and "has no URDF element" in text and (tmp_path / "arm.urdf").is_file()
