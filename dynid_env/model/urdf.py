"""Reading a URDF into a serial kinematic chain.

Only the standard library's XML parser is used: the URDF is parsed here and
PyBullet is never needed to build a model.  What comes out is a list of
:class:`ChainJoint` (movable joints from the base to the tip) with the rigid
bodies each one moves, fixed joints already merged into their parent link.

Conventions (the URDF ones):

* the frame of a link coincides with the frame of the joint that moves it;
* ``<origin xyz rpy>`` is the pose of the joint frame in the parent link frame,
  ``rpy`` being fixed-axis roll, pitch, yaw (R = Rz(yaw) Ry(pitch) Rx(roll));
* ``<inertial><origin>`` is the pose of the centre-of-mass frame in the link
  frame and ``<inertia>`` is about the centre of mass, in that frame;
* a link with no ``<inertial>`` is massless (PyBullet would give it mass 1;
  we follow the URDF specification and warn, see :class:`MasslessLinkWarning`).
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from dynid_env.errors import ModelError, UnsupportedJointError, UrdfError

__all__ = ["SUPPORTED_MOVABLE", "XACRO_NS", "MasslessLinkWarning", "InertiaWarning", "LockedJointWarning",
    "MissingLimitWarning",
    "rpy_to_matrix", "RigidBody", "ChainJoint", "parse_urdf"]

SUPPORTED_MOVABLE = ("revolute", "continuous", "prismatic")
XACRO_NS = "{http://www.ros.org/wiki/xacro}"  # ElementTree's spelling of xacro:-prefixed tags


class MasslessLinkWarning(UserWarning):
    """A URDF link has no ``<inertial>``: it is taken as massless (URDF convention)."""


class InertiaWarning(UserWarning):
    """A link's inertia tensor is not physically consistent (negative or triangle inequality broken).

    dynid-env keeps the URDF's numbers; note that PyBullet replaces such a
    tensor by zero when it loads the file.
    """


class LockedJointWarning(UserWarning):
    """Movable joints off the selected chain are locked at zero and merged."""


class MissingLimitWarning(UserWarning):
    """A revolute or prismatic joint's ``<limit>`` lacks ``velocity`` or ``effort`` (the URDF
    specification requires both): that quantity is then unlimited, and the safety supervisor
    cannot check it.  Give the limit in the URDF, or say ``"unlimited"`` explicitly
    (``load_robot(..., limits={"velocity": {"j3": "unlimited"}})``) to silence this."""


def rpy_to_matrix(rpy) -> np.ndarray:
    """Rotation matrix of URDF fixed-axis roll/pitch/yaw: ``Rz(y) @ Ry(p) @ Rx(r)``."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


@dataclass
class RigidBody:
    """Mass properties expressed in some frame F.

    ``com`` is the centre of mass in F, ``inertia_com`` the 3x3 inertia about
    the centre of mass with axes parallel to F.
    """

    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia_com: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def transformed(self, R: np.ndarray, p: np.ndarray) -> "RigidBody":
        """The same body expressed in a frame G where F has rotation R, origin p."""
        return RigidBody(self.mass, p + R @ self.com, R @ self.inertia_com @ R.T)

    def inertia_origin(self) -> np.ndarray:
        """Inertia about the frame origin (parallel-axis theorem)."""
        c = self.com
        return self.inertia_com + self.mass * (c @ c * np.eye(3) - np.outer(c, c))

    def is_physically_consistent(self, tol: float = 1e-12) -> bool:
        """Principal moments non-negative and each at most the sum of the other two."""
        ev = np.linalg.eigvalsh(0.5 * (self.inertia_com + self.inertia_com.T))
        return bool(self.mass >= 0 and ev[0] >= -tol and ev[2] <= ev[0] + ev[1] + tol)

    def __add__(self, other: "RigidBody") -> "RigidBody":
        m = self.mass + other.mass
        if m == 0.0:
            return RigidBody()
        com = (self.mass * self.com + other.mass * other.com) / m
        total_origin = self.inertia_origin() + other.inertia_origin()
        inertia_com = total_origin - m * (com @ com * np.eye(3) - np.outer(com, com))
        return RigidBody(m, com, inertia_com)


@dataclass
class ChainJoint:
    """One movable joint of the chain and the rigid body it moves.

    ``origin_R``/``origin_p``: pose of the joint frame (at q = 0) in the frame of
    the previous movable joint's link (or the base); fixed joints in between
    are folded in.  ``axis`` is a unit vector in the joint frame.  ``body`` holds
    the mass properties of everything rigidly attached, in the joint frame.
    """

    name: str
    kind: str  # "revolute" or "prismatic"
    axis: np.ndarray
    origin_R: np.ndarray
    origin_p: np.ndarray
    body: RigidBody
    link_name: str
    lower: float = -np.inf
    upper: float = np.inf
    velocity: float = np.inf
    effort: float = np.inf
    damping: float = 0.0
    friction: float = 0.0
    #: last joint only: the tip link's frame in this joint's frame (rotation, origin), for payloads
    tip_R: np.ndarray | None = None
    tip_p: np.ndarray | None = None
    #: last joint only: what lay beyond ``tip_link`` -- ``"merge"`` or ``"drop"``, the links, their mass (kg)
    beyond_tip_mode: str | None = None
    beyond_tip: tuple = ()
    beyond_tip_mass: float = 0.0
    #: ``"velocity"`` / ``"effort"`` when a revolute or prismatic joint's URDF ``<limit>`` lacks it
    #: (the value is then inf); a zero in the URDF is kept as 0 for load_robot to refuse.
    missing_limits: tuple[str, ...] = ()


@dataclass
class _Joint:
    name: str
    kind: str
    parent: str
    child: str
    R: np.ndarray
    p: np.ndarray
    axis: np.ndarray
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    friction: float
    mimic: bool = False
    missing_limits: tuple[str, ...] = ()


def _floats(text: str | None, n: int, default, where: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        vals = np.array([float(v) for v in text.split()])
    except ValueError as exc:
        raise UrdfError(f"{where}: expected {n} numbers, got {text!r}") from exc
    if vals.shape != (n,):
        raise UrdfError(f"{where}: expected {n} numbers, got {text!r}")
    if not np.isfinite(vals).all():
        raise UrdfError(f"{where}: expected {n} finite numbers, got {text!r}")
    return vals


def _attr_float(elem, key: str, default: float, where: str) -> float:
    text = elem.get(key) if elem is not None else None
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError as exc:
        raise UrdfError(f"{where}: attribute {key!r} should be a number, got {text!r}") from exc
    if not np.isfinite(value):
        raise UrdfError(f"{where}: attribute {key!r} should be a finite number, got {text!r}")
    return value


def _origin(elem, where: str):
    o = elem.find("origin") if elem is not None else None
    xyz = _floats(o.get("xyz") if o is not None else None, 3, [0, 0, 0], f"{where} <origin xyz>")
    rpy = _floats(o.get("rpy") if o is not None else None, 3, [0, 0, 0], f"{where} <origin rpy>")
    return rpy_to_matrix(rpy), xyz


def _parse_body(link, path: str) -> RigidBody:
    name = link.get("name")
    inertial = link.find("inertial")
    if inertial is None:
        return RigidBody()
    where = f"{os.path.basename(path)}: link {name!r}"
    R, p = _origin(inertial, f"{where} <inertial>")
    mass_el = inertial.find("mass")
    mass = _attr_float(mass_el, "value", 0.0, f"{where} <mass>")
    if mass < 0:
        raise UrdfError(f"{where}: mass must be >= 0, got {mass}")
    ie = inertial.find("inertia")
    vals = {k: _attr_float(ie, k, 0.0, f"{where} <inertia>") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    I = np.array([
        [vals["ixx"], vals["ixy"], vals["ixz"]],
        [vals["ixy"], vals["iyy"], vals["iyz"]],
        [vals["ixz"], vals["iyz"], vals["izz"]],
    ])
    body = RigidBody(mass, p.copy(), R @ I @ R.T)
    if not body.is_physically_consistent():
        warnings.warn(
            f"{where}: inertia tensor violates the triangle inequality or is not positive "
            "(kept as given; PyBullet sets such a tensor to zero on load)",
            InertiaWarning, stacklevel=5,
        )
    return body


BEYOND_TIP = ("merge", "drop")


def _link_mass(link) -> float:
    mass = link.find("inertial/mass") if link is not None else None
    try:
        return float(mass.get("value", 0.0)) if mass is not None else 0.0
    except ValueError:
        return 0.0  # _parse_body names the bad number when the link is used


def parse_urdf(path: str | os.PathLike, *, tip_link: str | None = None,
               beyond_tip: str | None = None) -> tuple[str, list[ChainJoint]]:
    """Parse ``path`` into ``(robot_name, chain)``.

    Parameters
    ----------
    path : path to a ``.urdf`` file.
    tip_link : name of the last link of the chain to model.  Needed when the
        tree branches (e.g. a gripper with two fingers): movable joints that are
        not between the root and ``tip_link`` are then locked at zero and their
        links merged into the link they hang from (a :class:`LockedJointWarning`
        says which).
    beyond_tip : ``"merge"``, ``"drop"`` or None.  What to do with links *beyond*
        ``tip_link`` (a hand, fingers, a tool): ``"merge"`` makes them a rigid part of
        the last link (what they weigh is then identified with it), ``"drop"`` leaves
        them out (e.g. the data were taken without the gripper).  None with such links
        is an error listing them and their mass: the chain ends at ``tip_link`` only
        when the user says what lies beyond it.

    Raises
    ------
    UrdfError
        unknown path, malformed XML, missing parent/child links, several roots,
        a branching tree without ``tip_link``, no movable joint.
    UnsupportedJointError
        floating, planar or mimic joints on the chain.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise UrdfError(f"URDF file not found: {path!r}; give a path to a .urdf file or a built-in name (see dynid_env.model.robots.BUILTIN_ROBOTS)")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UrdfError(f"{path}: not valid XML ({exc})") from exc
    if root.tag != "robot":
        raise UrdfError(f"{path}: expected a <robot> root element, got <{root.tag}>")
    fname = os.path.basename(path)
    if any(el.tag.startswith(XACRO_NS) for el in root.iter()):
        raise UrdfError(f"{fname} is a xacro file (it has xacro: elements); expand it into a plain URDF first, "
                        f"with ROS's xacro tool: `xacro {fname} > {fname.split('.')[0]}.urdf`")

    links: dict[str, object] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise UrdfError(f"{fname}: a <link> has no name")
        if name in links:
            raise UrdfError(f"{fname}: two <link>s are named {name!r}; link names must be unique")
        links[name] = link
    joints: dict[str, _Joint] = {}
    children: dict[str, list[str]] = {name: [] for name in links}
    has_parent: set[str] = set()
    for j in root.findall("joint"):
        name = j.get("name")
        kind = j.get("type")
        where = f"{fname}: joint {name!r}"
        if not name:
            raise UrdfError(f"{fname}: a <joint> has no name")
        if name in joints:
            raise UrdfError(f"{where}: two <joint>s have this name; joint names must be unique")
        parent = j.find("parent").get("link") if j.find("parent") is not None else None
        child = j.find("child").get("link") if j.find("child") is not None else None
        if parent not in links or child not in links:
            raise UrdfError(f"{where}: parent {parent!r} / child {child!r} must both be <link>s of the file")
        R, p = _origin(j, where)
        axis = _floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, 3, [1, 0, 0], f"{where} <axis>")
        if kind in SUPPORTED_MOVABLE:
            norm = np.linalg.norm(axis)
            if norm == 0:
                raise UrdfError(f"{where}: axis is zero")
            axis = axis / norm
        lim = j.find("limit")
        dyn = j.find("dynamics")
        lower, upper = -np.inf, np.inf
        if kind in ("revolute", "prismatic") and lim is not None:
            lower = _attr_float(lim, "lower", -np.inf, where)
            upper = _attr_float(lim, "upper", np.inf, where)
            if lower == upper == 0.0 and lim.get("lower") is None and lim.get("upper") is None:
                lower, upper = -np.inf, np.inf
            elif lower > upper:
                raise UrdfError(f"{where}: <limit lower={lim.get('lower')!r} upper={lim.get('upper')!r}>: "
                                f"expected lower <= upper")
        joints[name] = _Joint(
            name, kind, parent, child, R, p, axis, lower, upper,
            # 0 stays 0 (it used to become inf: an unchecked joint); load_robot refuses it unless the
            # user says "unlimited".  A missing attribute is inf, noted in missing_limits.
            _attr_float(lim, "velocity", np.inf, where),
            _attr_float(lim, "effort", np.inf, where),
            _attr_float(dyn, "damping", 0.0, where),
            _attr_float(dyn, "friction", 0.0, where),
        )
        if kind in ("revolute", "prismatic"):
            joints[name].missing_limits = tuple(k for k in ("velocity", "effort") if lim is None or lim.get(k) is None)
        joints[name].mimic = j.find("mimic") is not None and kind in SUPPORTED_MOVABLE
        children[parent].append(name)
        if child in has_parent:
            raise UrdfError(f"{where}: link {child!r} has two parent joints (not a tree)")
        has_parent.add(child)

    roots = [n for n in links if n not in has_parent]
    if len(roots) != 1:
        raise UrdfError(f"{fname}: expected one root link, found {len(roots)}: {roots}")
    base = roots[0]

    # Links in breadth-first order from the base; walking it backwards visits children first, so
    # nothing below recurses (a chain of thousands of fixed joints is a valid URDF).
    order = [base]
    for link in order:
        order.extend(joints[jn].child for jn in children[link])
    has_movable_below = {}
    for link in reversed(order):
        has_movable_below[link] = any(joints[jn].kind != "fixed" or has_movable_below[joints[jn].child]
                                      for jn in children[link])

    def movable_below(link: str) -> bool:
        return has_movable_below[link]

    # The path of joints from the base to the tip.
    if tip_link is not None:
        if tip_link not in links:
            import difflib

            close = difflib.get_close_matches(tip_link, list(links), n=3)
            raise UrdfError(f"{fname}: tip_link {tip_link!r} is not a link of the file" + (f"; did you mean {close}?" if close else ""))
        path_joints: list[str] = []
        link = tip_link
        parent_joint = {j.child: j.name for j in joints.values()}
        while link != base:
            jn = parent_joint[link]
            path_joints.append(jn)
            link = joints[jn].parent
        path_joints.reverse()
    else:
        path_joints = []
        link = base
        while True:
            branches = [jn for jn in children[link] if joints[jn].kind != "fixed" or movable_below(joints[jn].child)]
            if not branches:
                break
            if len(branches) > 1:
                names = ", ".join(f"{jn!r} -> {joints[jn].child!r}" for jn in branches)
                raise UrdfError(
                    f"{fname}: the kinematic tree branches at link {link!r} ({names}); "
                    "dynid-env models serial chains: pass tip_link=<last link of the arm>, "
                    "the other branches are then locked and merged"
                )
            path_joints.append(branches[0])
            link = joints[branches[0]].child

    on_path = set(path_joints)
    locked: list[str] = []
    if beyond_tip not in (None, *BEYOND_TIP):
        raise UrdfError(f"beyond_tip must be one of {BEYOND_TIP} or None, got {beyond_tip!r}")
    beyond: list[str] = []
    dropped: set[str] = set()
    if tip_link is not None:
        queue = [tip_link]
        for link in queue:  # grows while it is walked: the whole subtree below the tip
            for jn in children[link]:
                beyond.append(joints[jn].child)
                queue.append(joints[jn].child)
        if beyond:
            mass = sum(_link_mass(links[b]) for b in beyond)
            if beyond_tip is None:
                raise UrdfError(
                    f"{fname}: links beyond the tip {tip_link!r}: {', '.join(beyond)} ({mass:.4g} kg in all); say "
                    f"what they are: beyond_tip='merge' (a rigid part of the last link, e.g. a mounted hand or tool) "
                    f"or 'drop' (not on the arm when the data were taken); on the command line --beyond-tip merge|drop")
            if beyond_tip == "drop":
                dropped = set(children[tip_link])

    def own_body(link: str) -> RigidBody:
        body = _parse_body(links[link], path)
        if links[link].find("inertial") is None and link != base:
            warnings.warn(
                f"{fname}: link {link!r} has no <inertial>; taken as massless (URDF convention; PyBullet would use mass 1)",
                MasslessLinkWarning, stacklevel=5,
            )
        return body

    def subtree_body(top: str) -> RigidBody:
        """Mass of ``top`` plus everything hanging from it that is not on the path, in ``top``'s frame."""
        below = [top]  # the off-path subtree, parents before children
        for link in below:
            for jn in children[link]:
                if jn in on_path or jn in dropped:
                    continue
                j = joints[jn]
                if j.kind in ("floating", "planar"):
                    raise UnsupportedJointError(f"{fname}: joint {jn!r} of type {j.kind!r} is not supported (fixed-base serial chains only)")
                if j.kind != "fixed":
                    locked.append(jn)
                below.append(j.child)
        bodies = {}
        for link in reversed(below):  # children first
            body = own_body(link)
            for jn in children[link]:
                if jn not in on_path and jn not in dropped:
                    j = joints[jn]
                    body = body + bodies.pop(j.child).transformed(j.R, j.p)
            bodies[link] = body
        return bodies[top]

    chain: list[ChainJoint] = []
    acc_R, acc_p = np.eye(3), np.zeros(3)  # pose of the pending joint frame in the last movable link frame
    for jn in path_joints:
        j = joints[jn]
        if j.kind in ("floating", "planar"):
            raise UnsupportedJointError(f"{fname}: joint {jn!r} of type {j.kind!r} is not supported (fixed-base serial chains only)")
        if j.kind not in SUPPORTED_MOVABLE + ("fixed",):
            raise UnsupportedJointError(f"{fname}: joint {jn!r} has unknown type {j.kind!r}")
        if j.mimic:
            raise UnsupportedJointError(f"{fname}: joint {jn!r} on the chain is a mimic joint, which is not supported; pick a tip_link before it")
        # Compose this joint's origin onto the pending fixed transform.
        R = acc_R @ j.R
        p = acc_p + acc_R @ j.p
        if j.kind == "fixed":
            child_body = subtree_body(j.child)
            if chain:
                chain[-1].body = chain[-1].body + child_body.transformed(R, p)
            acc_R, acc_p = R, p
            continue
        chain.append(ChainJoint(
            name=j.name, kind="prismatic" if j.kind == "prismatic" else "revolute", axis=j.axis,
            origin_R=R, origin_p=p, body=subtree_body(j.child), link_name=j.child,
            lower=j.lower, upper=j.upper, velocity=j.velocity, effort=j.effort,
            damping=j.damping, friction=j.friction, missing_limits=j.missing_limits,
        ))
        acc_R, acc_p = np.eye(3), np.zeros(3)
    if not chain:
        raise ModelError(f"{fname}: no movable (revolute, continuous or prismatic) joint between the root {base!r} and the tip")
    last = chain[-1]
    last.tip_R, last.tip_p = acc_R, acc_p  # the tip link's frame (after trailing fixed joints)
    if beyond:
        last.beyond_tip_mode, last.beyond_tip = beyond_tip, tuple(beyond)
        last.beyond_tip_mass = float(sum(_link_mass(links[b]) for b in beyond))
    if locked:
        warnings.warn(
            f"{fname}: joints {locked} are off the chain and are locked at 0 (their links are merged into the link they hang from)",
            LockedJointWarning, stacklevel=2,
        )
    return root.get("name", os.path.splitext(fname)[0]), chain
