r"""Writing identified standard parameters back into a URDF.

:func:`write_urdf` copies the robot's own URDF and replaces, for every movable
joint ``j`` of the modelled chain,

* the ``<inertial>`` of the link it moves by the identified mass, centre of mass
  (``<origin xyz>`` = :math:`c = h/m`, ``rpy = 0``) and inertia about the centre of
  mass in the link frame, :math:`I_c = I - m(c^Tc\,1 - cc^T)`;
* the ``<inertial>`` of every link merged into it by the model (links hanging from
  it through fixed joints, locked off-chain joints) by a zero-mass one, since the
  identified body already contains them;
* its ``<dynamics damping friction>`` by ``FVj`` and ``FCj``.

Everything else (joints, frames, limits, visual and collision shapes) is kept;
relative mesh paths are made absolute so the copy can live anywhere.  Rotor
inertia ``IA`` and Coulomb offsets ``OFF`` have no URDF element and are not
written (:func:`write_urdf` returns them as notes).

The parameters must be physically consistent (pseudo-inertia PSD,
:mod:`dynid_env.model.consistency`); principal moments off by rounding
(``>= -1e-9`` relative) are clipped so that URDF readers accept them.
"""

from __future__ import annotations

import json
import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np

from dynid_env.errors import InputError, ModelError, UrdfError
from dynid_env.files import atomic_write

__all__ = ["write_urdf", "model_urdf", "urdf_standard_theta", "standard_parameters_dict", "link_mass_properties",
           "merged_links"]

_ROUNDING = 1e-9


def _f(x: float) -> str:
    return repr(float(x)) if x != 0 else "0"


def urdf_standard_theta(robot) -> np.ndarray:
    """The standard vector of ``robot``'s URDF itself (its inertials and dynamics), whatever ``robot.theta`` is."""
    theta = np.zeros(robot.n_params)
    k = robot.n_per_joint
    for j, joint in enumerate(robot.joints):
        b = joint.body
        I = b.inertia_com + b.mass * (b.com @ b.com * np.eye(3) - np.outer(b.com, b.com))
        theta[k * j:k * j + 10] = [I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2], *(b.mass * b.com), b.mass]
        theta[k * j + 10] = joint.damping
        theta[k * j + 11] = joint.friction
    return theta


def link_mass_properties(params, name: str = "link"):
    """``(mass, com (3,), inertia_com (3, 3))`` of ``XX XY XZ YY YZ ZZ MX MY MZ M``; rounding-level violations clipped.

    Raises :class:`~dynid_env.errors.ModelError` naming the link if the parameters are not
    physically consistent beyond rounding.
    """
    p = np.asarray(params, dtype=float)
    m = float(p[9])
    I = np.array([[p[0], p[1], p[2]], [p[1], p[3], p[4]], [p[2], p[4], p[5]]])
    scale = max(float(np.abs(p).max()), 1e-300)
    if m < -_ROUNDING * scale:
        raise ModelError(f"link {name!r}: mass {m:.6g} kg < 0 is not physically possible; estimate with the 'sdp' "
                         "estimator or check the result with dynid_env.model.consistency")
    if m <= 0:
        if np.abs(p[:9]).max() > _ROUNDING * scale:
            raise ModelError(f"link {name!r}: zero mass with non-zero first moments/inertia is not physically possible")
        return 0.0, np.zeros(3), np.zeros((3, 3))
    c = p[6:9] / m
    Ic = I - m * (c @ c * np.eye(3) - np.outer(c, c))
    lam, V = np.linalg.eigh(0.5 * (Ic + Ic.T))
    tol = _ROUNDING * max(float(np.abs(lam).max()), float(np.abs(I).max()), 1e-300)
    tri = lam[0] + lam[1] - lam[2]
    if lam[0] < -tol or tri < -tol:
        raise ModelError(
            f"link {name!r}: inertia about the centre of mass has principal moments {np.array2string(lam, precision=4)} "
            f"(smallest {lam[0]:.3g}, triangle margin {tri:.3g}); not physically possible -- estimate with the 'sdp' "
            "estimator or check the result with dynid_env.model.consistency")
    if lam[0] < 0 or tri < 0:
        lam = np.clip(lam, 0.0, None)
        lam[2] = min(lam[2], lam[0] + lam[1])
        Ic = (V * lam) @ V.T
    return m, c, 0.5 * (Ic + Ic.T)


def merged_links(robot, tree) -> dict[str, list[str]]:
    """For each chain link, the other links the model merged into it (reachable without a chain joint)."""
    root = tree.getroot()
    children: dict[str, list[tuple[str, str]]] = {}
    for j in root.findall("joint"):
        parent, child = j.find("parent"), j.find("child")
        if parent is not None and child is not None:
            children.setdefault(parent.get("link"), []).append((j.get("name"), child.get("link")))
    chain = set(robot.joint_names)
    out = {}
    for link in robot.link_names:
        found, todo = [], [link]
        while todo:
            here = todo.pop()
            for jn, child in children.get(here, []):
                if jn in chain:
                    continue
                found.append(child)
                todo.append(child)
        out[link] = found
    return out


def _set_inertial(link_el, mass: float, com, Ic) -> None:
    old = link_el.find("inertial")
    index = list(link_el).index(old) if old is not None else 0
    if old is not None:
        link_el.remove(old)
    el = ET.Element("inertial")
    el.text, el.tail = "\n      ", "\n    "
    ET.SubElement(el, "origin", {"xyz": " ".join(_f(v) for v in com), "rpy": "0 0 0"}).tail = "\n      "
    ET.SubElement(el, "mass", {"value": _f(mass)}).tail = "\n      "
    ET.SubElement(el, "inertia", {"ixx": _f(Ic[0, 0]), "ixy": _f(Ic[0, 1]), "ixz": _f(Ic[0, 2]),
                                  "iyy": _f(Ic[1, 1]), "iyz": _f(Ic[1, 2]), "izz": _f(Ic[2, 2])}).tail = "\n    "
    link_el.insert(index, el)


def _absolute_meshes(root, base_dir: str) -> None:
    """Relative mesh paths -> absolute; ``package://rest`` too when ``rest`` exists beside the URDF (as
    PyBullet resolves it); other ``package://`` names (a ROS package) are kept."""
    for mesh in root.iter("mesh"):
        fn = mesh.get("filename")
        if not fn:
            continue
        if fn.startswith("package://") and os.path.exists(os.path.join(base_dir, fn[len("package://"):])):
            mesh.set("filename", os.path.normpath(os.path.join(base_dir, fn[len("package://"):])))
        elif "://" not in fn and not os.path.isabs(fn):
            mesh.set("filename", os.path.normpath(os.path.join(base_dir, fn)))


def write_urdf(robot, theta, path, *, source=None, links=None) -> list[str]:
    """Write ``robot``'s URDF with standard parameters ``theta`` (shape (robot.n_params,)) to ``path``.

    Parameters
    ----------
    robot : :class:`~dynid_env.model.robot_model.RobotModel`
    theta : physically consistent standard parameters (see the module docstring).
    source : URDF to copy (default ``robot.urdf_path``).
    links : indices of the chain joints whose link and dynamics to rewrite (default: all).

    Returns
    -------
    notes : list of str -- what could not be written (``IA``, ``OFF``).
    """
    theta = np.asarray(theta, dtype=float)
    if theta.shape != (robot.n_params,):
        raise InputError(f"expected standard parameters of shape ({robot.n_params},), got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise InputError("theta has non-finite values")
    source = os.fspath(source or robot.urdf_path or "")
    if not os.path.isfile(source):
        raise UrdfError(f"cannot export: the robot's URDF {source!r} is not a file")
    tree = ET.parse(source)
    root = tree.getroot()
    joints = {el.get("name"): el for el in root.findall("joint")}
    merged = merged_links(robot, tree)
    k = robot.n_per_joint
    names = robot.per_joint_names
    notes = []
    rewrite = range(robot.n_dof) if links is None else sorted({int(j) for j in links})
    links = {el.get("name"): el for el in root.findall("link")}
    for j in rewrite:
        jn, ln = robot.joint_names[j], robot.link_names[j]
        m, c, Ic = link_mass_properties(theta[k * j:k * j + 10], ln)
        _set_inertial(links[ln], m, c, Ic)
        for other in merged[ln]:
            if links[other].find("inertial") is not None:
                _set_inertial(links[other], 0.0, np.zeros(3), np.zeros((3, 3)))
        joint_el = joints[jn]
        dyn = joint_el.find("dynamics")
        if dyn is None:
            dyn = ET.SubElement(joint_el, "dynamics")
            dyn.tail = "\n  "
        fv, fc = theta[k * j + names.index("FV")], theta[k * j + names.index("FC")]
        if fv < 0 or fc < 0:
            raise ModelError(f"joint {jn!r}: negative friction FV={fv:.4g}, FC={fc:.4g} cannot go into a URDF")
        dyn.set("damping", _f(fv))
        dyn.set("friction", _f(fc))
        for extra in ("IA", "OFF"):
            if extra in names and theta[k * j + names.index(extra)] != 0:
                notes.append(f"{extra}{j + 1} = {theta[k * j + names.index(extra)]:.6g} has no URDF element; not written")
    _absolute_meshes(root, os.path.dirname(os.path.abspath(source)))
    with atomic_write(path, "wb") as fh:
        tree.write(fh, encoding="utf-8", xml_declaration=True)
    return notes


def standard_parameters_dict(robot, theta, **extra) -> dict:
    """JSON-ready standard parameters: the vector with its names, and per link mass, CoM and inertia at the CoM."""
    theta = np.asarray(theta, dtype=float)
    k = robot.n_per_joint
    links = []
    for j, (jn, ln) in enumerate(zip(robot.joint_names, robot.link_names)):
        m, c, Ic = link_mass_properties(theta[k * j:k * j + 10], ln)
        links.append({"link": ln, "joint": jn, "mass": m, "com": c.tolist(),
                      "inertia_com": {"ixx": Ic[0, 0], "ixy": Ic[0, 1], "ixz": Ic[0, 2], "iyy": Ic[1, 1],
                                      "iyz": Ic[1, 2], "izz": Ic[2, 2]},
                      "damping": float(theta[k * j + 10]), "friction": float(theta[k * j + 11])})
    out = {"format": "dynid-env/standard-parameters", "robot": robot.name, "param_names": list(robot.param_names),
           "theta": theta.tolist(), "links": links}
    out.update(extra)
    json.dumps(out)  # fail here, not in the caller, if something is not serialisable
    return out


def model_urdf(model, *, who: str = "the simulator") -> tuple[str, bool]:
    """The URDF that makes a simulator (PyBullet) simulate ``model.theta``: ``(path, is_temporary)``.

    ``model.urdf_path`` when the model's inertial parameters are its URDF's; otherwise a
    temporary copy with the changed links' inertials rewritten by
    :func:`dynid_env.model.urdf_export.write_urdf` (full inertia tensors, so no
    ``changeDynamics`` approximation).  A changed link that is not physically consistent
    is refused with a :class:`~dynid_env.errors.ModelError` naming it.
    """
    theta = getattr(model, "theta", None)
    if theta is None or not hasattr(model, "joints") or not hasattr(model, "n_per_joint"):
        return model.urdf_path, False
    ref = urdf_standard_theta(model)
    k = model.n_per_joint
    changed = [j for j in range(model.n_dof)
               if not np.array_equal(np.asarray(theta[k * j:k * j + 10]), ref[k * j:k * j + 10])]
    if not changed:
        return model.urdf_path, False
    fd, path = tempfile.mkstemp(suffix=".urdf", prefix="dynid-model-")
    os.close(fd)
    try:
        write_urdf(model, theta, path, links=changed)
    except ModelError as exc:
        os.unlink(path)
        raise ModelError(f"{who} cannot simulate the model's parameters: {exc}") from None
    except BaseException:
        os.unlink(path)
        raise
    return path, True
