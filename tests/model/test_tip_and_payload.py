"""--tip-link ends the chain: what lies beyond is merged or dropped only when the user says which,
and a payload can be attached to the tip (issue 17 §4)."""

from pathlib import Path

import numpy as np
import pytest

from dynid_env.errors import InputError, UnknownOptionError, UrdfError
from dynid_env.model.contract import ModelSpec
from dynid_env.model.robots import builtin_urdf_path, load_robot
from dynid_env.model.urdf import LockedJointWarning

PANDA = builtin_urdf_path("franka_panda")


def test_links_beyond_the_tip_need_a_decision_and_are_named_with_their_mass():
    with pytest.raises(UrdfError, match=r"links beyond the tip 'panda_link8': panda_hand, panda_leftfinger, "
                                        r"panda_rightfinger, panda_grasptarget \(1\.01 kg in all\).*--beyond-tip"):
        load_robot(PANDA, tip_link="panda_link8")


def test_merge_adds_their_mass_and_drop_leaves_it_out():
    with pytest.warns(LockedJointWarning, match="panda_finger_joint1"):  # the fingers, locked and merged
        merged = load_robot(PANDA, tip_link="panda_link8", beyond_tip="merge")
    dropped = load_robot(PANDA, tip_link="panda_link8", beyond_tip="drop")
    m = merged.param_names.index("M7")
    assert merged.theta[m] == pytest.approx(dropped.theta[m] + 1.01)
    assert merged.metadata["beyond_tip"] == {"mode": "merge", "mass": pytest.approx(1.01),
                                             "links": ["panda_hand", "panda_leftfinger", "panda_rightfinger",
                                                       "panda_grasptarget"]}
    assert dropped.metadata["beyond_tip"]["mode"] == "drop"
    # the built-in declares its own choice (the fingers are part of its hand)
    assert load_robot("franka_panda").metadata["beyond_tip"]["mode"] == "merge"


def test_a_payload_equals_the_same_body_written_into_the_urdf(tmp_path):
    # independent route: the payload as one more link on a fixed joint at the tip, merged by the parser
    payload = {"mass": 0.7, "com": [0.01, -0.02, 0.05], "inertia": [2e-3, 3e-3, 4e-3, 1e-4, -2e-4, 5e-5]}
    ixx, iyy, izz, ixy, ixz, iyz = payload["inertia"]
    text = Path(PANDA).read_text().replace("</robot>", f"""
  <link name="payload"><inertial><origin xyz="{' '.join(map(str, payload['com']))}"/><mass value="0.7"/>
    <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="{ixz}" iyz="{iyz}"/></inertial></link>
  <joint name="payload_mount" type="fixed"><parent link="panda_link8"/><child link="payload"/></joint>
</robot>""")
    path = tmp_path / "panda_with_payload.urdf"
    path.write_text(text)
    # both routes: link 7 + the hand and fingers (merged) + the payload
    with pytest.warns(LockedJointWarning):
        with_payload = load_robot(PANDA, tip_link="panda_link8", beyond_tip="merge", payload=payload)
    with pytest.warns(LockedJointWarning):
        urdf_route = load_robot(path, tip_link="payload")  # the hand is a side branch here, merged
    np.testing.assert_allclose(with_payload.theta, urdf_route.theta, rtol=1e-12, atol=1e-15)
    with pytest.warns(LockedJointWarning):
        without = load_robot(PANDA, tip_link="panda_link8", beyond_tip="merge")
    m = without.param_names.index("M7")
    assert with_payload.theta[m] == pytest.approx(without.theta[m] + 0.7)
    assert with_payload.metadata["payload"]["link"] == "panda_link8"


@pytest.mark.parametrize("payload, error, match", [
    ({"com": [0, 0, 0]}, InputError, "expected a 'mass'"),
    ({"mass": -1.0}, InputError, "finite mass >= 0"),
    ({"mass": 1.0, "com": [0, 0]}, InputError, "'com' as 3 finite numbers"),
    ({"mass": 1.0, "inertia": [1.0, 0.1, 0.1]}, InputError, "not physically consistent"),
    ({"mass": 1.0, "density": 3}, UnknownOptionError, "unknown option 'density'"),
])
def test_bad_payloads_name_the_field(payload, error, match):
    with pytest.raises(error, match=match):
        load_robot("planar2", payload=payload)


def test_the_model_spec_carries_the_end_of_the_chain():
    spec = ModelSpec(robot="franka_panda", kind="base", tip_link="panda_link8", beyond_tip="drop",
                     payload={"mass": 0.5})
    assert ModelSpec.from_dict(spec.to_dict()) == spec
    assert "beyond_tip" not in ModelSpec(robot="planar2", kind="paper").to_dict()  # old results unchanged
