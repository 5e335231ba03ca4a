"""Malformed URDFs are refused by our own parser with a named error, before PyBullet sees them
(PyBullet 3.2.7 segfaults on some, e.g. two joints of the same name)."""

import subprocess
import sys

import numpy as np
import pytest

from dynid_env.errors import UrdfError
from dynid_env.model.robots import load_robot

INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'


def _link(name):
    return f'<link name="{name}">{INERTIAL}</link>'


def _joint(name, parent, child, kind="revolute", origin='xyz="0 0 0.1"', axis="0 0 1",
           limit='lower="-1" upper="1" velocity="1" effort="1"'):
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin {origin}/><axis xyz="{axis}"/><limit {limit}/></joint>')


def _write(tmp_path, body):
    path = tmp_path / "arm.urdf"
    path.write_text(f'<robot name="arm">{body}</robot>')
    return path


def _two_joint_arm(**second):
    return _link("base") + _link("l1") + _link("l2") + _joint("j1", "base", "l1") + _joint("j2", "l1", "l2", **second)


def test_two_joints_of_the_same_name_are_refused(tmp_path):
    body = _link("base") + _link("l1") + _link("l2") + _joint("j1", "base", "l1") + _joint("j1", "l1", "l2")
    with pytest.raises(UrdfError, match=r"joint 'j1': two <joint>s have this name"):
        load_robot(_write(tmp_path, body))


def test_two_links_of_the_same_name_are_refused(tmp_path):
    body = _link("base") + _link("l1") + _link("l1") + _joint("j1", "base", "l1")
    with pytest.raises(UrdfError, match=r"two <link>s are named 'l1'"):
        load_robot(_write(tmp_path, body))


@pytest.mark.parametrize("second, field", [
    ({"origin": 'xyz="0 nan 0.1"'}, "<origin xyz>"),
    ({"axis": "0 0 inf"}, "<axis>"),
    ({"limit": 'lower="-1" upper="nan" velocity="1" effort="1"'}, "'upper'"),
])
def test_non_finite_numbers_name_the_field(tmp_path, second, field):
    with pytest.raises(UrdfError, match=f"joint 'j2'.*{field}.*finite"):
        load_robot(_write(tmp_path, _two_joint_arm(**second)))


def test_a_non_finite_mass_is_refused(tmp_path):
    body = _two_joint_arm().replace(_link("l2"), _link("l2").replace('<mass value="1"/>', '<mass value="inf"/>'))
    with pytest.raises(UrdfError, match=r"link 'l2' <mass>: attribute 'value' should be a finite number"):
        load_robot(_write(tmp_path, body))


def test_lower_above_upper_names_the_joint(tmp_path):
    path = _write(tmp_path, _two_joint_arm(limit='lower="1" upper="-1" velocity="1" effort="1"'))
    with pytest.raises(UrdfError, match=r"joint 'j2'.*lower='1' upper='-1'.*expected lower <= upper"):
        load_robot(path)


def test_thousands_of_nested_fixed_joints_load(tmp_path):
    # a valid, very deep tree: 3000 fixed joints between the two revolute ones
    n = 3000
    body = [_link("base"), _link("l1"), _joint("j1", "base", "l1")]
    parent = "l1"
    for i in range(n):
        body += [_link(f"f{i}"), _joint(f"fix{i}", parent, f"f{i}", kind="fixed", origin='xyz="0 0 0.001"')]
        parent = f"f{i}"
    body += [_link("l2"), _joint("j2", parent, "l2")]
    model = load_robot(_write(tmp_path, "".join(body)))
    assert model.n_dof == 2
    # the 3000 merged links count as mass on link 1: 1 + 3000 kg
    assert model.theta[model.param_names.index("M1")] == pytest.approx(1.0 + n)
    q = np.zeros((1, 2))
    assert np.isfinite(model.inverse_dynamics(q, q, q)).all()


def test_the_model_check_of_a_duplicate_joint_file_exits_with_a_message(tmp_path):
    body = _link("base") + _link("l1") + _link("l2") + _joint("j1", "base", "l1") + _joint("j1", "l1", "l2")
    path = _write(tmp_path, body)
    code = ("import sys; from dynid_env.model.robots import load_robot; from dynid_env.errors import UrdfError\n"
            "from dynid_env.backends.bullet.reference import compare_with_pybullet\n"
            "try:\n    compare_with_pybullet(load_robot(sys.argv[1]))\n"
            "except UrdfError as exc:\n    print('refused:', exc); sys.exit(3)\n")
    out = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 3, (out.returncode, out.stderr[-500:])  # not -11 (a segfault)
    assert "two <joint>s have this name" in out.stdout
