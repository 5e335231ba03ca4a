"""Zero and missing URDF limits, explicit 'unlimited', built-ins loaded by the path of their URDF (issue 14 §3)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from dynid_env.cli import main
from dynid_env.errors import InputError, UrdfError
from dynid_env.model.robots import builtin_urdf_path, canonical_robot, load_robot, robot_reference
from dynid_env.model.urdf import MissingLimitWarning

INERTIAL = '<inertial><mass value="1"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'


def arm(tmp_path, limit2: str, kind2: str = "revolute"):
    text = (f'<robot name="arm"><link name="base"/><link name="l1">{INERTIAL}</link><link name="l2">{INERTIAL}</link>'
            '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/>'
            '<limit lower="-3" upper="3" velocity="2" effort="20"/></joint>'
            f'<joint name="j2" type="{kind2}"><parent link="l1"/><child link="l2"/><origin xyz="0.3 0 0"/>'
            f'<axis xyz="0 0 1"/>{limit2}</joint></robot>')
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("attr", ["velocity", "effort"])
def test_a_zero_limit_is_an_error_naming_the_joint_and_the_attribute(tmp_path, attr):
    limit = '<limit lower="-3" upper="3" velocity="0" effort="5"/>' if attr == "velocity" else \
            '<limit lower="-3" upper="3" velocity="4" effort="0"/>'
    path = arm(tmp_path, limit)
    with pytest.raises(UrdfError, match=rf"joint 'j2': <limit {attr}=\"0\">.*unlimited.*--limit {attr}:j2=unlimited"):
        load_robot(path)
    # said explicitly, it is unlimited (inf) for that joint only
    model = load_robot(path, limits={attr: {"j2": "unlimited"}})
    assert getattr(model.limits, attr)[1] == np.inf and np.isfinite(getattr(model.limits, attr)[0])
    # a number for that joint also replaces the zero
    assert getattr(load_robot(path, limits={attr: {"j2": 3.0}}).limits, attr)[1] == 3.0
    # per-joint inf in an array is explicit too
    other = [2.0, np.inf] if attr == "velocity" else [20.0, np.inf]
    assert getattr(load_robot(path, limits={attr: other}).limits, attr)[1] == np.inf


def test_a_negative_limit_and_a_zero_on_a_continuous_joint_are_errors(tmp_path):
    with pytest.raises(UrdfError, match=r"joint 'j2': <limit velocity=\"-1\">"):
        load_robot(arm(tmp_path, '<limit lower="-3" upper="3" velocity="-1" effort="5"/>'))
    with pytest.raises(UrdfError, match=r"joint 'j2': <limit effort=\"0\">"):
        load_robot(arm(tmp_path, '<limit velocity="1" effort="0"/>', kind2="continuous"))


def test_a_missing_limit_warns_and_is_unlimited_only_then(tmp_path):
    path = arm(tmp_path, '<limit lower="-3" upper="3" effort="5"/>')
    with pytest.warns(MissingLimitWarning, match=r"j2 \(velocity\)"):
        model = load_robot(path)
    assert model.limits.velocity[1] == np.inf and model.limits.effort[1] == 5.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert load_robot(path, limits={"velocity": {"j2": "unlimited"}}).limits.velocity[1] == np.inf
        # a continuous joint's <limit> is optional in the URDF specification: no warning
        assert load_robot(arm(tmp_path, "", kind2="continuous")).limits.velocity[1] == np.inf
    with pytest.warns(MissingLimitWarning, match=r"j2 \(velocity\), j2 \(effort\)"):
        load_robot(arm(tmp_path, '<limit lower="-1" upper="1"/>'))


def test_bad_overrides_are_named(tmp_path):
    path = arm(tmp_path, '<limit lower="-3" upper="3" velocity="1" effort="5"/>')
    with pytest.raises(InputError, match=r"names joint\(s\) \['j9'\].*\['j1', 'j2'\]"):
        load_robot(path, limits={"velocity": {"j9": 1.0}})
    with pytest.raises(InputError, match=r"limits\['velocity'\]\['j2'\]: expected a number or 'unlimited', got 'fast'"):
        load_robot(path, limits={"velocity": {"j2": "fast"}})
    with pytest.raises(InputError, match="unknown limit 'speed'"):
        load_robot(path, limits={"speed": 1.0})


def test_a_builtin_keeps_its_limits_when_loaded_by_the_path_of_its_own_urdf(tmp_path):
    by_path = load_robot(builtin_urdf_path("planar2"))
    assert by_path.name == "planar2" and robot_reference(by_path) == "planar2"
    np.testing.assert_array_equal(by_path.limits.acceleration, [4.5, 4.5])
    np.testing.assert_array_equal(by_path.limits.to_dict()["velocity"], load_robot("planar2").limits.velocity)
    assert canonical_robot(builtin_urdf_path("planar2")) == "planar2" == canonical_robot("planar2")
    copy = tmp_path / "copy.urdf"  # a copy is another robot: its file has no acceleration limit
    copy.write_bytes(Path(builtin_urdf_path("planar2")).read_bytes())
    assert np.all(np.isinf(load_robot(str(copy)).limits.acceleration))
    assert canonical_robot(str(copy)) == str(copy.resolve())


def test_cli_limit_spelling(tmp_path, capsys):
    path = arm(tmp_path, '<limit lower="-3" upper="3" velocity="0" effort="5"/>')
    assert main(["model", "-r", path]) == 2
    assert "--limit velocity:j2=unlimited" in capsys.readouterr().err
    assert main(["model", "-r", path, "--limit", "velocity:j2=unlimited"]) == 0
    assert main(["model", "-r", path, "--limit", "velocity:j2"]) == 2
    assert "--limit: expected KIND[:JOINT]=VALUE" in capsys.readouterr().err


def test_identify_and_validate_take_the_limit_spelling_too(tmp_path, capsys):
    from dynid_env.identification.identify import resolve_model

    path = arm(tmp_path, '<limit lower="-3" upper="3" velocity="4" effort="0"/>')
    with pytest.raises(UrdfError, match="effort"):
        resolve_model(path, "base")
    model = resolve_model(path, "base", limits={"effort": {"j2": "unlimited"}})
    assert model.n_dof == 2
    for command in ("identify", "validate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert "--limit KIND[:JOINT]=VALUE" in capsys.readouterr().out


def wide_copy(tmp_path) -> str:
    """planar2's URDF with 10x its velocity and effort limits: the edit the fault matrix made."""
    text = Path(builtin_urdf_path("planar2")).read_text().replace('velocity="5.2"', 'velocity="52"')
    path = tmp_path / "wide.urdf"
    path.write_text(text)
    return str(path)


def test_collect_never_takes_the_limits_from_the_trajectory_file(tmp_path, capsys, monkeypatch):
    import dynid_env.backends as backends
    from dynid_env.trajectory.fourier import FourierTrajectory

    started = []
    monkeypatch.setattr(backends, "get_backend_class", lambda name: started.append(name))
    fast = FourierTrajectory(a=[[6.0], [0.0]], b=[[0.0], [0.0]], q0=[0.0, 0.0], period=20.0)  # |dq| = 6 > 5.2
    wide = wide_copy(tmp_path)
    edited = fast.save_json(tmp_path / "fast.json", metadata={"robot": wide})
    out = tmp_path / "rec.npz"
    for extra in ([], ["-r", "planar2"]):
        assert main(["collect", str(edited), "-o", str(out), "--quiet", *extra]) == 2
        err = capsys.readouterr().err
        assert f"designed for robot {str(Path(wide).resolve())!r}, but this run is on 'planar2'" in err
    assert started == [] and not out.exists()


def test_collect_with_planar2_by_path_keeps_the_acceleration_limit(tmp_path, capsys):
    from dynid_env.trajectory.fourier import FourierTrajectory

    # |dq| = a = 0.8 rad/s < 5.2, |ddq| = a * 2 pi / T = 10 rad/s^2 > 4.5: only the acceleration limit refuses it
    jerky = FourierTrajectory(a=[[0.8], [0.0]], b=[[0.0], [0.0]], q0=[0.0, 0.0], period=0.5)
    path = jerky.save_json(tmp_path / "jerky.json")
    assert main(["collect", str(path), "-r", builtin_urdf_path("planar2"), "-o", str(tmp_path / "r.npz"),
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "acceleration" in err and "joint 1" in err and not (tmp_path / "r.npz").exists()
