"""Loading a URDF into PyBullet when its meshes cannot be found.

ROS URDFs name their meshes ``package://robot_description/meshes/...`` or by
paths relative to a workspace, which PyBullet cannot resolve on another
machine -- and then it refuses the whole file.  The dynamics need no geometry:
:func:`load_urdf` first loads the file as it is and, only if PyBullet refuses
it, loads a temporary copy without ``<visual>`` and ``<collision>`` elements,
with a :class:`MissingGeometryWarning`.  Joints, frames and inertials are
untouched, so the arm PyBullet simulates is the one dynid-env models (it just
has no shapes to draw or to collide).
"""

from __future__ import annotations

import os
import tempfile
import warnings
import xml.etree.ElementTree as ET

from dynid_env.errors import BackendError

__all__ = ["MissingGeometryWarning", "load_urdf", "zero_massless_links"]


class MissingGeometryWarning(UserWarning):
    """PyBullet could not load the URDF's meshes; it was loaded without visual and collision shapes."""


def load_urdf(load, path, **kwargs) -> int:
    """``load(path, **kwargs)`` -- ``pybullet.loadURDF`` or a client's -- with the geometry fallback.

    Raises :class:`~dynid_env.errors.BackendError` naming the file if even the
    stripped copy does not load.
    """
    import pybullet

    path = os.fspath(path)
    try:
        return load(path, **kwargs)
    except pybullet.error as first:
        stripped = _without_geometry(path)
        if stripped is None:
            raise BackendError(f"PyBullet could not load {path!r}: {first}") from first
        try:
            body = load(stripped, **kwargs)
        except pybullet.error as exc:
            raise BackendError(f"PyBullet could not load {path!r}, not even without its meshes: {exc}") from exc
        finally:
            os.unlink(stripped)
    warnings.warn(f"PyBullet could not load {path!r} as it is (missing meshes?); loaded it without its visual and "
                  "collision shapes -- the dynamics are the same, the arm has no shapes to draw or collide",
                  MissingGeometryWarning, stacklevel=2)
    return body


def _without_geometry(path: str) -> str | None:
    """A temporary copy of the URDF without ``<visual>``/``<collision>``; None if there were none."""
    try:
        tree = ET.parse(path)
    except (OSError, ET.ParseError):
        return None
    removed = 0
    for link in tree.getroot().iter("link"):
        for child in [c for c in link if c.tag in ("visual", "collision")]:
            link.remove(child)
            removed += 1
    if not removed:
        return None
    fd, out = tempfile.mkstemp(suffix=".urdf", prefix="dynid-no-geometry-")
    with os.fdopen(fd, "wb") as fh:
        tree.write(fh)
    return out


def zero_massless_links(pybullet, body: int, urdf_path, cid: int) -> list[str]:
    """Give the links that have no ``<inertial>`` mass 0 in PyBullet, as in the model (the URDF
    convention; PyBullet would give them 1 kg).  Returns their names."""
    try:
        root = ET.parse(os.fspath(urdf_path)).getroot()
    except (OSError, ET.ParseError):  # the model parsed it already; nothing to fix if we cannot
        return []
    massless = {link.get("name") for link in root.iter("link") if link.find("inertial") is None}
    zeroed = []
    for j in range(pybullet.getNumJoints(body, physicsClientId=cid)):
        name = pybullet.getJointInfo(body, j, physicsClientId=cid)[12].decode()
        if name in massless and pybullet.getDynamicsInfo(body, j, physicsClientId=cid)[0] != 0.0:
            pybullet.changeDynamics(body, j, mass=0.0, localInertiaDiagonal=[0.0, 0.0, 0.0], physicsClientId=cid)
            zeroed.append(name)
    return zeroed
