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
from dynid_env.model.urdf import LockedJointWarning, MissingLimitWarning, parse_urdf


__all__ = ["load_robot", "BuiltinRobot", "BUILTIN_ROBOTS", "builtin_urdf_path", "robot_reference",
           "builtin_name_of", "canonical_robot", "UNLIMITED"]

#: The word that says a limit is deliberately absent (``limits={"velocity": {"j3": UNLIMITED}}``).
UNLIMITED = "unlimited"


@dataclass(frozen=True)
class BuiltinRobot:
    """A robot that ships with dynid-env or with pybullet_data."""

    file: str                      # path inside dynid_env/data, or "pybullet_data:<relative path>"
    description: str
    tip_link: str | None = None
    beyond_tip: str | None = None  # what lies beyond tip_link: "merge" or "drop" (see parse_urdf)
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
        beyond_tip="merge",
    ),
    "xarm6": BuiltinRobot("pybullet_data:xarm/xarm6_robot.urdf", "UFactory xArm 6 from pybullet_data"),
    # Examples of arms whose ranges exclude 0 (one-sided shoulder and elbow), written for dynid-env
    # (docs/robots.md); like any URDF they have no acceleration limit: pass one to design.
    "z1_like": BuiltinRobot("z1_like.urdf", "a 6-joint arm modelled on the Unitree Z1: shoulder in [0, 2.97], "
                            "elbow in [-2.88, 0], harmonic-drive friction"),
    "so100_like": BuiltinRobot("so100_like.urdf", "a 5-joint hobby-servo arm modelled on the SO-100: one-sided "
                               "shoulder and elbow ranges, 1.9 N m servos, gearbox friction"),
}


def robot_reference(model) -> str:
    """What to pass to :func:`load_robot` to get ``model`` again, from another folder too: its
    built-in name, else the absolute path of its URDF.  Written into trajectories and recordings."""
    name = getattr(model, "name", None)
    path = getattr(model, "urdf_path", None)
    if name in BUILTIN_ROBOTS and (path is None or Path(path).resolve() == Path(builtin_urdf_path(name)).resolve()):
        return name
    if path and builtin_name_of(path) is not None:
        return builtin_name_of(path)
    return str(Path(path).resolve()) if path else str(name)


def builtin_name_of(path) -> str | None:
    """The built-in robot whose own URDF is at ``path`` (the same file, not a copy), else None."""
    try:
        target = Path(path).resolve()
    except (OSError, RuntimeError, TypeError, ValueError):
        return None
    for name in BUILTIN_ROBOTS:
        try:
            if Path(builtin_urdf_path(name)).resolve() == target:
                return name
        except (ImportError, OSError):  # pybullet_data missing: its robots cannot be that file
            continue
    return None


def canonical_robot(robot: str | os.PathLike) -> str:
    """``robot`` as :func:`robot_reference` would write it, without loading it: a built-in name (also
    for the path of a built-in's own URDF), else the absolute path; text that is neither is kept."""
    text = os.fspath(robot)
    if text in BUILTIN_ROBOTS:
        return text
    return builtin_name_of(text) or (str(Path(text).resolve()) if os.path.exists(text) else text)


def builtin_urdf_path(name: str) -> str:
    """Filesystem path of a built-in robot's URDF."""
    spec = BUILTIN_ROBOTS[name]
    if spec.file.startswith("pybullet_data:"):
        import pybullet_data

        return os.path.join(pybullet_data.getDataPath(), spec.file.split(":", 1)[1])
    return str(resources.files("dynid_env") / "data" / spec.file)


def load_robot(robot: str | os.PathLike = paper_setup.ROBOT, *, tip_link: str | None = None, limits: dict | None = None,
               rotor_inertia: bool = False, coulomb_offset: bool = False, gravity=None, beyond_tip: str | None = None,
               payload: dict | None = None, **unknown) -> RobotModel:
    """Build a :class:`~dynid_env.model.robot_model.RobotModel` from a built-in name or a URDF path.

    Parameters
    ----------
    robot : a key of :data:`BUILTIN_ROBOTS` (``"planar2"``, ``"kuka_iiwa"``,
        ``"franka_panda"``, ``"xarm6"``, ``"z1_like"``, ``"so100_like"``) or a path to a ``.urdf`` file.
    tip_link : last link of the chain (needed for branching trees).
    beyond_tip : ``"merge"`` or ``"drop"``: what to do with links beyond ``tip_link`` (required
        when there are any; :func:`~dynid_env.model.urdf.parse_urdf`).  Recorded in
        ``model.metadata["beyond_tip"]`` with the links and their mass.
    payload : a rigid body attached to the tip link: ``{"mass": kg, "com": (x, y, z) in the tip
        link's frame (m, default 0), "inertia": (ixx, iyy, izz) or (ixx, iyy, izz, ixy, ixz, iyz)
        about the CoM (kg m^2, default 0)}``; merged into the last link and recorded in
        ``model.metadata["payload"]``.
    limits : overrides of the joint limits, e.g. ``{"acceleration": 4.5,
        "velocity": [5.2, 5.2]}``; keys ``lower, upper, velocity, acceleration, effort``.
        A value is a number (every joint), one number per joint, ``"unlimited"`` (inf), or a
        dict joint name -> number or ``"unlimited"`` (only those joints):
        ``{"velocity": {"j3": "unlimited"}}``.

    A ``velocity`` or ``effort`` of 0 in the URDF is an error (:class:`~dynid_env.errors.UrdfError`
    naming the joint and the attribute) unless ``limits`` overrides it for that joint: 0 is
    not "no limit", and reading it as one would leave the joint unchecked by the safety
    supervisor.  A revolute or prismatic joint whose ``<limit>`` lacks ``velocity`` or ``effort``
    gets inf with a :class:`~dynid_env.model.urdf.MissingLimitWarning` (silenced by an override).
    rotor_inertia, coulomb_offset : add the per-joint ``IA`` / ``OFF`` parameters.
    gravity : gravity vector in the base frame (default ``(0, 0, -9.81)``).
    """
    reject_unknown(unknown, "load_robot", ["tip_link", "limits", "rotor_inertia", "coulomb_offset", "gravity",
                                           "beyond_tip", "payload"])
    name = os.fspath(robot)
    # A built-in loaded by the path of its own URDF is that built-in, with the limits the URDF
    # cannot hold (planar2's 4.5 rad/s^2 acceleration) and its gear ratio.
    name = name if name in BUILTIN_ROBOTS or not os.path.isfile(name) else (builtin_name_of(name) or name)
    spec = BUILTIN_ROBOTS.get(name)
    if spec is not None:
        path = builtin_urdf_path(name)
        if tip_link is None or tip_link == spec.tip_link:
            beyond_tip = beyond_tip or spec.beyond_tip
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
        robot_name, chain = parse_urdf(path, tip_link=tip_link, beyond_tip=beyond_tip)
    extra_meta = {}
    last = chain[-1]
    if last.beyond_tip:
        extra_meta["beyond_tip"] = {"mode": last.beyond_tip_mode, "links": list(last.beyond_tip),
                                    "mass": last.beyond_tip_mass}
    if payload is not None:
        body, extra_meta["payload"] = _payload_body(payload, tip_link or last.link_name)
        last.body = last.body + body.transformed(last.tip_R, last.tip_p)
    n = len(chain)
    lim = JointLimits(
        lower=np.array([j.lower for j in chain]),
        upper=np.array([j.upper for j in chain]),
        velocity=np.array([j.velocity for j in chain]),
        acceleration=np.array(spec.acceleration if spec and spec.acceleration else [np.inf] * n, dtype=float),
        effort=np.array([j.effort for j in chain]),
    )
    if limits is not None and not isinstance(limits, dict):
        raise InputError(f"limits must be a dict of overrides, got {type(limits).__name__}")
    overrides, given = _limit_overrides(limits or {}, chain)
    _check_urdf_limits(chain, given, path)
    if overrides:
        lim = lim.replaced(**overrides)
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
        metadata={**(dict(spec.metadata) if spec else {}), **extra_meta},
        **kwargs,
    )


def _limit_overrides(limits: dict, chain) -> tuple[dict, set]:
    """``limits`` as per-joint arrays for :meth:`JointLimits.replaced`, and the ``(kind, joint index)``
    pairs the user gave explicitly."""
    names = [j.name for j in chain]
    n = len(chain)
    current = {"lower": [j.lower for j in chain], "upper": [j.upper for j in chain],
               "velocity": [j.velocity for j in chain], "effort": [j.effort for j in chain]}
    out, given = {}, set()

    def value_of(v, where):
        if isinstance(v, str):
            if v.strip().lower() != UNLIMITED:
                raise InputError(f"{where}: expected a number or {UNLIMITED!r}, got {v!r}")
            return np.inf
        try:
            return float(v)
        except (TypeError, ValueError):
            raise InputError(f"{where}: expected a number or {UNLIMITED!r}, got {v!r}") from None

    for kind, value in limits.items():
        if kind not in JointLimits.FIELDS:
            raise InputError(f"unknown limit {kind!r}; expected one of {', '.join(JointLimits.FIELDS)}")
        if isinstance(value, dict):
            unknown = [k for k in value if k not in names]
            if unknown:
                raise InputError(f"limits[{kind!r}] names joint(s) {unknown} the chain does not have; "
                                 f"its joints are {names}")
            base = list(current.get(kind, [np.inf] * n))
            for joint, v in value.items():
                j = names.index(joint)
                base[j] = value_of(v, f"limits[{kind!r}][{joint!r}]")
                given.add((kind, j))
            out[kind] = base
        elif isinstance(value, str):
            out[kind] = value_of(value, f"limits[{kind!r}]")
            given.update((kind, j) for j in range(n))
        else:
            out[kind] = value
            given.update((kind, j) for j in range(n))
    return out, given


def _check_urdf_limits(chain, given: set, path) -> None:
    """Refuse zero (or negative) URDF velocity/effort limits the user did not override; warn on missing ones."""
    fname = os.path.basename(os.fspath(path))
    missing = []
    for j, joint in enumerate(chain):
        for kind in ("velocity", "effort"):
            if (kind, j) in given:
                continue
            raw = getattr(joint, kind)
            if not raw > 0:
                unit = "rad/s" if kind == "velocity" else "N*m"
                raise UrdfError(
                    f"{fname}: joint {joint.name!r}: <limit {kind}=\"{raw:g}\"> must be > 0 {unit}; a zero limit "
                    f"is not read as 'no limit' (the safety supervisor would never check this joint's {kind}). "
                    f"Give the real limit in the URDF, or say it is unlimited explicitly: "
                    f"limits={{{kind!r}: {{{joint.name!r}: 'unlimited'}}}} (command line: "
                    f"--limit {kind}:{joint.name}=unlimited)")
            if kind in joint.missing_limits:
                missing.append(f"{joint.name} ({kind})")
    if missing:
        warnings.warn(f"{fname}: no velocity/effort limit for joint(s) {', '.join(missing)}: unlimited, so the safety "
                      "supervisor cannot check them; give them in the URDF's <limit>, or pass "
                      "limits={KIND: {JOINT: 'unlimited'}} (--limit KIND:JOINT=unlimited) to say so",
                      MissingLimitWarning, stacklevel=3)


def _payload_body(payload, tip: str):
    """The payload's :class:`~dynid_env.model.urdf.RigidBody` in the tip link's frame, and its record."""
    from dynid_env.model.urdf import RigidBody

    if not isinstance(payload, dict):
        raise InputError(f"payload must be a dict with 'mass' (and 'com', 'inertia'), got {type(payload).__name__}")
    reject_unknown({k: v for k, v in payload.items() if k not in ("mass", "com", "inertia")}, "payload",
                   ["mass", "com", "inertia"])
    if "mass" not in payload:
        raise InputError("payload: expected a 'mass' (kg)")
    mass = float(payload["mass"])
    com = np.asarray(payload.get("com", (0.0, 0.0, 0.0)), dtype=float)
    inertia = np.asarray(payload.get("inertia", (0.0, 0.0, 0.0)), dtype=float)
    if not (np.isfinite(mass) and mass >= 0):
        raise InputError(f"payload: expected a finite mass >= 0 (kg), got {payload['mass']!r}")
    if com.shape != (3,) or not np.isfinite(com).all():
        raise InputError(f"payload: expected 'com' as 3 finite numbers (m, in the frame of {tip!r}), got {payload.get('com')!r}")
    if inertia.shape == (3,):
        I = np.diag(inertia)
    elif inertia.shape == (6,):
        ixx, iyy, izz, ixy, ixz, iyz = inertia
        I = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    else:
        raise InputError(f"payload: expected 'inertia' as 3 (ixx, iyy, izz) or 6 (+ ixy, ixz, iyz) numbers, "
                         f"got {payload.get('inertia')!r}")
    if not np.isfinite(I).all():
        raise InputError("payload: the inertia has a non-finite value")
    body = RigidBody(mass, com, I)
    if not body.is_physically_consistent(tol=1e-12 * max(1.0, float(np.abs(I).max()))):
        raise InputError(f"payload: the inertia {inertia.tolist()} about the CoM is not physically consistent "
                         f"(negative, or a principal moment larger than the other two together)")
    record = {"link": tip, "mass": mass, "com": com.tolist(), "inertia": [float(v) for v in inertia]}
    return body, record
