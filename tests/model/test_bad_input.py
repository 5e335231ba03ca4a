"""Bad input gives errors from the one exception tree, saying what was expected and what came."""

import numpy as np
import pytest

from dynid_env.errors import DynIdError, ModelError, NonFiniteError, ShapeError, UnknownOptionError, UnsupportedJointError, UrdfError
from dynid_env.model.robots import load_robot
from dynid_env.model.urdf import MasslessLinkWarning

INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'


def _urdf(tmp_path, body, name="r.urdf"):
    path = tmp_path / name
    path.write_text(f'<robot name="r">{body}</robot>')
    return path


def _link(name, inertial=True):
    return f'<link name="{name}">{INERTIAL if inertial else ""}</link>'


def _joint(name, kind, parent, child, extra=""):
    return f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/>{extra}</joint>'


def test_wrong_shapes_name_the_argument_and_both_shapes():
    model = load_robot("planar2")
    with pytest.raises(ShapeError, match=r"expected dq of shape \(2000, 2\), got \(2000, 3\)"):
        model.regressor(np.zeros((2000, 2)), np.zeros((2000, 3)), np.zeros((2000, 2)))
    with pytest.raises(ShapeError, match="theta"):
        model.inverse_dynamics(np.zeros((5, 2)), np.zeros((5, 2)), np.zeros((5, 2)), np.zeros(3))


def test_nan_names_the_column_and_first_bad_row():
    model = load_robot("planar2")
    q = np.zeros((10, 2))
    q[7, 1] = np.nan
    q[9, 0] = np.inf
    with pytest.raises(NonFiniteError, match=r"q has non-finite value nan in joint 2 at row 7 \(2 bad row\(s\)"):
        model.regressor(q, np.zeros((10, 2)), np.zeros((10, 2)))


def test_unknown_path_and_typo_of_a_builtin():
    with pytest.raises(UrdfError, match="did you mean 'planar2'"):
        load_robot("planar_2")
    with pytest.raises(UrdfError, match="not found"):
        from dynid_env.model.urdf import parse_urdf

        parse_urdf("/nonexistent/arm.urdf")
    with pytest.raises(UnknownOptionError, match="did you mean 'tip_link'"):
        load_robot("planar2", tiplink="x")


def test_errors_also_inherit_builtins():
    assert issubclass(ShapeError, ValueError) and issubclass(UrdfError, DynIdError)


def test_floating_joint_is_refused_by_name(tmp_path):
    path = _urdf(tmp_path, _link("world") + _link("a") + _joint("free", "floating", "world", "a"))
    with pytest.raises(UnsupportedJointError, match="'free' of type 'floating'"):
        load_robot(path)


def test_branching_tree_asks_for_a_tip_link(tmp_path):
    body = _link("b") + _link("l1") + _link("f1") + _link("f2") + _joint("j1", "continuous", "b", "l1") \
        + _joint("fa", "continuous", "l1", "f1") + _joint("fb", "continuous", "l1", "f2")
    path = _urdf(tmp_path, body)
    with pytest.raises(UrdfError, match="branches at link 'l1'.*tip_link"):
        load_robot(path)
    with pytest.warns(UserWarning, match=r"\['fb'\] are off the chain"):
        model = load_robot(path, tip_link="f1")
    assert model.joint_names == ["j1", "fa"]
    assert model.joints[1].body.mass == 1.0 and model.joints[0].body.mass == 2.0  # f2 merged into l1


def test_no_movable_joint(tmp_path):
    path = _urdf(tmp_path, _link("b") + _link("a") + _joint("weld", "fixed", "b", "a"))
    with pytest.raises(ModelError, match="no movable"):
        load_robot(path)


def test_malformed_xml_and_numbers(tmp_path):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot><link></robot>")
    with pytest.raises(UrdfError, match="not valid XML"):
        load_robot(bad)
    path = _urdf(tmp_path, _link("b") + _link("a") + _joint("j", "revolute", "b", "a", '<origin xyz="0 0"/>'))
    with pytest.raises(UrdfError, match=r"joint 'j' <origin xyz>: expected 3 numbers"):
        load_robot(path)


def test_link_without_inertial_is_massless_with_a_warning(tmp_path):
    path = _urdf(tmp_path, _link("b") + _link("a", inertial=False) + _joint("j", "continuous", "b", "a"))
    with pytest.warns(MasslessLinkWarning, match="'a' has no <inertial>"):
        model = load_robot(path)
    assert model.theta[model.param_names.index("M1")] == 0.0


def test_fixed_joints_merge_into_the_parent(tmp_path):
    # a 1 kg point mass welded 0.5 m along x of link a must add ZZ = 0.25 + 0.1 (its own) and MX = 0.5
    body = _link("b") + _link("a") + _link("tool") + _joint("j", "continuous", "b", "a") \
        + '<joint name="weld" type="fixed"><parent link="a"/><child link="tool"/><origin xyz="0.5 0 0"/></joint>'
    model = load_robot(_urdf(tmp_path, body))
    v = dict(zip(model.param_names, model.theta))
    assert v["M1"] == pytest.approx(2.0) and v["MX1"] == pytest.approx(0.5) and v["ZZ1"] == pytest.approx(0.1 + 0.1 + 0.25)


def test_limit_overrides_are_checked():
    model = load_robot("planar2", limits={"acceleration": 3.0, "velocity": [1.0, 2.0]})
    np.testing.assert_array_equal(model.limits.acceleration, [3.0, 3.0])
    np.testing.assert_array_equal(model.limits.velocity, [1.0, 2.0])
    with pytest.raises(ValueError, match="unknown limit 'accel'"):
        load_robot("planar2", limits={"accel": 3.0})
    with pytest.raises(ShapeError, match="limits.velocity"):
        load_robot("planar2", limits={"velocity": [1.0, 2.0, 3.0]})


def test_optional_rotor_inertia_and_offset_columns():
    model = load_robot("planar2", rotor_inertia=True, coulomb_offset=True)
    assert model.per_joint_names[-2:] == ("IA", "OFF") and model.n_params == 2 * 14
    assert model.param_names[12:14] == ["IA1", "OFF1"]
    rng = np.random.default_rng(0)
    q, dq, ddq = rng.standard_normal((3, 5, 2))
    Y = model.regressor(q, dq, ddq)
    np.testing.assert_array_equal(Y[:, 0, 12], ddq[:, 0])     # IA1 multiplies ddq1 on joint 1 only
    np.testing.assert_array_equal(Y[:, 1, 12], 0.0)
    np.testing.assert_array_equal(Y[:, 1, 27], 1.0)           # OFF2 is a constant torque on joint 2
    base = load_robot("planar2")
    np.testing.assert_allclose(Y[:, :, [c for c in range(28) if c % 14 < 12]], base.regressor(q, dq, ddq))
    # the mass matrix gains the rotor inertia on its diagonal and ignores the offset
    theta = model.theta.copy()
    theta[12], theta[13] = 0.4, 1.0
    M = model.mass_matrix(q, theta)
    np.testing.assert_allclose(M - base.mass_matrix(q), np.broadcast_to(np.diag([0.4, 0.0]), M.shape), atol=1e-12)


def test_a_xacro_file_is_recognised_and_the_fix_named(tmp_path):
    path = tmp_path / "arm.urdf.xacro"
    path.write_text('<robot name="arm" xmlns:xacro="http://www.ros.org/wiki/xacro">'
                    '<xacro:property name="l" value="0.3"/>' + _link("base") + "</robot>")
    with pytest.raises(UrdfError, match=r"arm.urdf.xacro is a xacro file .* `xacro arm.urdf.xacro > arm.urdf`"):
        load_robot(path)
