"""Loading robot models: built-in arms by name, any serial arm from a URDF.

>>> from dynid_env.model.robots import load_robot
>>> model = load_robot("planar2")
>>> model.n_dof, model.param_names[:3]
(2, ['XX1', 'XY1', 'XZ1'])
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from dynid_env import paper_setup
from dynid_env.errors import InputError, UrdfError
from dynid_env.input_checks import reject_unknown
from dynid_env.model.robot_model import JointLimits, RobotModel
from dynid_env.model.urdf import LockedJointWarning, parse_urdf


__all__ = ["load_robot", "BuiltinRobot", "BUILTIN_ROBOTS", "builtin_urdf_path", "robot_reference"]


@dataclass(frozen=True)
class BuiltinRobot:
    """A robot that ships with dynid-env or with pybullet_data."""

    file: str                      # path inside dynid_env/data, or "pybullet_data:<relative path>"
    description: str
    tip_link: str | None = None
    acceleration: tuple[float, ...] | None = None  # URDF has no acceleration limits
    gear_ratio: float | None = None
    metadata: dict = field(default_factory=dict)


BUILTIN_ROBOTS: dict[str, BuiltinRobot] = {
    paper_setup.ROBOT: BuiltinRobot(
        "planar2.urdf",
        "the paper's torque-sensed 2-DOF arm in a vertical plane (harmonic drives 1:80, torque sensors at the joint outputs)",
        acceleration=(paper_setup.ACCELERATION_LIMIT,) * 2,  # the paper's design bound
        gear_ratio=80.0,
        metadata={"encoder_counts_per_rev": 4096, "torque_sensor": "joint output"},
    ),
    "kuka_iiwa": BuiltinRobot("pybullet_data:kuka_iiwa/model.urdf", "KUKA LBR iiwa 7-joint arm from pybullet_data"),
    "franka_panda": BuiltinRobot(
        "pybullet_data:franka_panda/panda.urdf",
        "Franka Emika Panda arm joints from pybullet_data (fingers locked at 0 and merged into the hand)",
        tip_link="panda_hand",
    ),
    "xarm6": BuiltinRobot("pybullet_data:xarm/xarm6_robot.urdf", "UFactory xArm 6 from pybullet_data"),
}


def robot_reference(model) -> str:
    """What to pass to :func:`load_robot` to get ``model`` again, from another folder too: its
    built-in name, else the absolute path of its URDF.  Written into trajectories and recordings."""
    name = getattr(model, "name", None)
    path = getattr(model, "urdf_path", None)
    if name in BUILTIN_ROBOTS and (path is None or Path(path).resolve() == Path(builtin_urdf_path(name)).resolve()):
        return name
    return str(Path(path).resolve()) if path else str(name)


def builtin_urdf_path(name: str) -> str:
    """Filesystem path of a built-in robot's URDF."""
    spec = BUILTIN_ROBOTS[name]
    if spec.file.startswith("pybullet_data:"):
        import pybullet_data

        return os.path.join(pybullet_data.getDataPath(), spec.file.split(":", 1)[1])
    return str(resources.files("dynid_env") / "data" / spec.file)


def load_robot(robot: str | os.PathLike = paper_setup.ROBOT, *, tip_link: str | None = None, limits: dict | None = None,
               rotor_inertia: bool = False, coulomb_offset: bool = False, gravity=None, **unknown) -> RobotModel:
    """Build a :class:`~dynid_env.model.robot_model.RobotModel` from a built-in name or a URDF path.

    Parameters
    ----------
    robot : a key of :data:`BUILTIN_ROBOTS` (``"planar2"``, ``"kuka_iiwa"``,
        ``"franka_panda"``, ``"xarm6"``) or a path to a ``.urdf`` file.
    tip_link : last link of the chain (needed for branching trees).
    limits : overrides of the joint limits, e.g. ``{"acceleration": 4.5,
        "velocity": [5.2, 5.2]}``; keys ``lower, upper, velocity, acceleration, effort``.
    rotor_inertia, coulomb_offset : add the per-joint ``IA`` / ``OFF`` parameters.
    gravity : gravity vector in the base frame (default ``(0, 0, -9.81)``).
    """
    reject_unknown(unknown, "load_robot", ["tip_link", "limits", "rotor_inertia", "coulomb_offset", "gravity"])
    name = os.fspath(robot)
    spec = BUILTIN_ROBOTS.get(name)
    if spec is not None:
        path = builtin_urdf_path(name)
        tip_link = tip_link or spec.tip_link
    else:
        path = name
        if not os.path.exists(path):
            import difflib

            close = difflib.get_close_matches(name, list(BUILTIN_ROBOTS), n=2)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise UrdfError(f"robot {name!r} is neither a built-in ({', '.join(BUILTIN_ROBOTS)}) nor an existing URDF file{hint}")
    with warnings.catch_warnings():
        if spec is not None and spec.tip_link is not None and tip_link == spec.tip_link:
            # locking the fingers is part of the built-in's documented definition
            warnings.simplefilter("ignore", LockedJointWarning)
        robot_name, chain = parse_urdf(path, tip_link=tip_link)
    n = len(chain)
    lim = JointLimits(
        lower=np.array([j.lower for j in chain]),
        upper=np.array([j.upper for j in chain]),
        velocity=np.array([j.velocity for j in chain]),
        acceleration=np.array(spec.acceleration if spec and spec.acceleration else [np.inf] * n, dtype=float),
        effort=np.array([j.effort for j in chain]),
    )
    if limits:
        if not isinstance(limits, dict):
            raise InputError(f"limits must be a dict of overrides, got {type(limits).__name__}")
        lim = lim.replaced(**limits)
    kwargs = {}
    if gravity is not None:
        kwargs["gravity"] = gravity
    return RobotModel(
        name=name if spec else robot_name,
        joints=chain,
        limits=lim,
        urdf_path=path,
        gear_ratio=np.full(n, spec.gear_ratio) if spec and spec.gear_ratio else None,
        rotor_inertia=rotor_inertia,
        coulomb_offset=coulomb_offset,
        tip_link=tip_link,
        description=spec.description if spec else f"loaded from {path}",
        metadata=dict(spec.metadata) if spec else {},
        **kwargs,
    )
