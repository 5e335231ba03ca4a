"""Forward kinematics of a serial chain: every link frame's rotation and origin, complex-safe.

.. math:: {}^0T_i(q) = {}^0T_{i-1}(q)\\, T_{\\mathrm{origin},i}\\, T_{\\mathrm{joint},i}(q_i)

``T_origin,i`` is joint ``i``'s pose at ``q = 0`` in the previous link's frame (fixed joints
folded in, :class:`~dynid_env.model.urdf.ChainJoint`), ``T_joint,i`` the rotation by ``q_i``
about the axis (Rodrigues) or the slide along it.  The frame of link ``i`` is the URDF frame of
the joint's child link -- what PyBullet's ``getLinkState(...)[4:6]`` reports.  Only ``sin``,
``cos`` and products are used, so a complex ``q`` (complex-step derivatives) passes through.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError

__all__ = ["BASE_FRAME", "chain_of", "link_frames", "frame_names", "frame_of"]

#: the name of the base frame (the chain's root link, identity pose) in :func:`frame_of`
BASE_FRAME = "base"


def chain_of(model):
    """The serial chain under a robot model or a base-parameter model (the object with ``joints``)."""
    for m in (model, getattr(model, "model", None)):
        if m is not None and getattr(m, "joints", None) is not None and hasattr(m.joints[0], "origin_p"):
            return m
    raise InputError(f"expected a model with a kinematic chain (a robot model or its base-parameter model), "
                     f"got {type(model).__name__}, which has none")


def link_frames(model, q):
    """Rotation and origin of every link frame in the base frame.

    Parameters
    ----------
    model : robot model (or a base-parameter model of one)
    q : array (M, n_dof) or (n_dof,), real or complex

    Returns
    -------
    R : array (M, n_dof, 3, 3)
    p : array (M, n_dof, 3)
    """
    chain = chain_of(model)
    q = np.atleast_2d(q)
    m = q.shape[0]
    dtype = np.result_type(q, float)
    R = np.broadcast_to(np.eye(3), (m, 3, 3)).astype(dtype)
    p = np.zeros((m, 3), dtype)
    n = len(chain.joints)
    R_out, p_out = np.empty((m, n, 3, 3), dtype), np.empty((m, n, 3), dtype)
    for i, joint in enumerate(chain.joints):
        p = p + R @ joint.origin_p
        R = R @ joint.origin_R
        a = np.asarray(joint.axis, dtype=float)
        if joint.kind == "prismatic":
            p = p + (R @ a) * q[:, i:i + 1]
        else:
            K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
            s, c = np.sin(q[:, i])[:, None, None], np.cos(q[:, i])[:, None, None]
            R = R @ (np.eye(3) + s * K + (1 - c) * (K @ K))
        R_out[:, i], p_out[:, i] = R, p
    return R_out, p_out


def frame_names(model) -> list[str]:
    """Names :func:`frame_of` accepts: ``"base"``, every link of the chain and the tip link."""
    chain = chain_of(model)
    names = [BASE_FRAME] + [j.link_name for j in chain.joints]
    tip = getattr(chain, "tip_link", None)
    if tip and tip not in names:
        names.append(tip)
    return names


def frame_of(model, name: str, *, what: str = "link"):
    """``frame(q) -> (R (M, 3, 3), p (M, 3))`` for the named link frame (see :func:`frame_names`).

    The tip link (after fixed joints beyond the last movable one) composes the last link's frame
    with the fixed transform to it.  An unknown name raises :class:`InputError` listing the names.
    """
    chain = chain_of(model)
    names = frame_names(model)
    if name not in names:
        import difflib

        close = difflib.get_close_matches(str(name), names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(f"expected {what} to be one of the chain's links ({', '.join(names)}), got {name!r}{hint}")
    if name == BASE_FRAME:
        def frame(q):
            q = np.atleast_2d(q)
            dtype = np.result_type(q, float)
            return (np.broadcast_to(np.eye(3), (q.shape[0], 3, 3)).astype(dtype), np.zeros((q.shape[0], 3), dtype))
        return frame
    links = [j.link_name for j in chain.joints]
    if name in links:
        i = links.index(name)

        def frame(q):
            R, p = link_frames(model, q)
            return R[:, i], p[:, i]
        return frame
    last = chain.joints[-1]
    tip_R = np.eye(3) if last.tip_R is None else np.asarray(last.tip_R, dtype=float)
    tip_p = np.zeros(3) if last.tip_p is None else np.asarray(last.tip_p, dtype=float)

    def frame(q):
        R, p = link_frames(model, q)
        return R[:, -1] @ tip_R, p[:, -1] + R[:, -1] @ tip_p
    return frame
