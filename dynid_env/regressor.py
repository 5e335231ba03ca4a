r"""Vectorised Newton--Euler regressor of a serial chain.

For M samples at once, with no Python loop over samples.  The forward pass
computes, in the base frame, each link frame's rotation ``R_i``, origin
``o_i``, angular velocity ``w_i``, angular acceleration ``dw_i`` and the
acceleration ``a_i`` of its origin, gravity entering as a base acceleration
``-g``.  The wrench that link i needs, about its origin and in its own frame,
is linear in its ten inertial parameters ``phi_i``:

.. math::

    f_i &= m a + \dot\omega \times mc + \omega \times (\omega \times mc) \\
    n_i &= I_o \dot\omega + \omega \times I_o \omega + mc \times a

Joint j (revolute, world axis ``z_j``) carries the wrenches of every link
``i >= j``; its torque is ``z_j . (R_i n_i + (o_i - o_j) x R_i f_i)``.  Using
``z . (d x F) = F . (z x d)`` each block ``Y[:, j, cols(i)]`` is two dot
products with vectors expressed in frame i, so the cost is O(n^2 M) small
array operations.

Only ``sin``, ``cos``, ``tanh`` and products are used, so the function is
complex-step safe (``sign_eps > 0``).
"""

from __future__ import annotations

import numpy as np


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (M, 3) arrays (complex-safe, faster than np.cross here)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _sym(w: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Coefficients of ``w . (I v)`` in (XX, XY, XZ, YY, YZ, ZZ); shape (M, 6)."""
    w0, w1, w2 = w[:, 0], w[:, 1], w[:, 2]
    v0, v1, v2 = v[:, 0], v[:, 1], v[:, 2]
    return np.stack([w0 * v0, w0 * v1 + w1 * v0, w0 * v2 + w2 * v0, w1 * v1, w1 * v2 + w2 * v1, w2 * v2], axis=1)


def _to_frame(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R^T v`` row-wise for R (M, 3, 3), v (M, 3)."""
    return np.einsum("mji,mj->mi", R, v)


def kinematics(model, q, dq, ddq):
    """Forward pass; returns per-joint lists of R (M,3,3), o, z, w, dw, a (M,3), all in the base frame."""
    m = q.shape[0]
    dtype = np.result_type(q, dq, ddq, float)
    R_p = np.broadcast_to(np.eye(3), (m, 3, 3))
    o_p = np.zeros((m, 3), dtype=dtype)
    w_p = np.zeros((m, 3), dtype=dtype)
    dw_p = np.zeros((m, 3), dtype=dtype)
    a_p = np.broadcast_to(-model.gravity.astype(dtype), (m, 3)).copy()
    Rs, os_, zs, ws, dws, as_ = [], [], [], [], [], []
    for j in range(model.n_dof):
        R_fixed = R_p @ model._R0[j]  # joint frame at q = 0
        z = R_fixed @ model._axis[j]
        r = np.einsum("mij,j->mi", R_p, model._p0[j])
        qj, dqj, ddqj = q[:, j], dq[:, j], ddq[:, j]
        if model._prismatic[j]:
            R = np.broadcast_to(R_fixed, (m, 3, 3)) if R_fixed.ndim == 2 else R_fixed
            r = r + z * qj[:, None]
            w = w_p
            dw = dw_p
            a = a_p + _cross(dw_p, r) + _cross(w_p, _cross(w_p, r)) + 2 * _cross(w_p, z * dqj[:, None]) + z * ddqj[:, None]
        else:
            s, c = np.sin(qj)[:, None, None], np.cos(qj)[:, None, None]
            R = R_p @ (model._R0[j] + s * model._R0K[j] + (1 - c) * model._R0K2[j])
            w = w_p + z * dqj[:, None]
            dw = dw_p + z * ddqj[:, None] + _cross(w_p, z) * dqj[:, None]
            a = a_p + _cross(dw_p, r) + _cross(w_p, _cross(w_p, r))
        o = o_p + r
        Rs.append(R), os_.append(o), zs.append(z), ws.append(w), dws.append(dw), as_.append(a)
        R_p, o_p, w_p, dw_p, a_p = R, o, w, dw, a
    return Rs, os_, zs, ws, dws, as_


def standard_regressor(model, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
    """Y of shape (M, n_dof, n_params); see :meth:`dynid_env.model.RobotModel.regressor`."""
    n = model.n_dof
    m = q.shape[0]
    npj = model.n_per_joint
    Rs, os_, zs, ws, dws, as_ = kinematics(model, q, dq, ddq)
    dtype = np.result_type(q, dq, ddq, float)
    Y = np.zeros((m, n, n * npj), dtype=dtype)
    for i in range(n):
        R = Rs[i]
        w, dw, a = _to_frame(R, ws[i]), _to_frame(R, dws[i]), _to_frame(R, as_[i])
        k = i * npj
        for j in range(i + 1):
            zj = zs[j]
            if model._prismatic[j]:
                u = _to_frame(R, zj)  # only the force acts on a prismatic joint
                Y[:, j, k + 6:k + 9] = _cross(u, dw) + _cross(_cross(u, w), w)
                Y[:, j, k + 9] = np.einsum("mk,mk->m", u, a)
                continue
            zl = _to_frame(R, zj)
            ul = _to_frame(R, _cross(zj, os_[i] - os_[j]))
            # moment part: zl . (I dw + w x I w) = sym(zl, dw) + sym(zl x w, w); zl . (mc x a) = -(zl x a) . mc
            Y[:, j, k:k + 6] = _sym(zl, dw) + _sym(_cross(zl, w), w)
            # force part: ul . (dw x mc + w x (w x mc)) = (ul x dw + (ul x w) x w) . mc; ul . (m a)
            Y[:, j, k + 6:k + 9] = _cross(ul, dw) + _cross(_cross(ul, w), w) - _cross(zl, a)
            Y[:, j, k + 9] = np.einsum("mk,mk->m", ul, a)
    # joint-space terms: friction and actuator
    for j in range(n):
        k = j * npj
        Y[:, j, k + 10] = dq[:, j]
        Y[:, j, k + 11] = np.tanh(dq[:, j] / sign_eps) if sign_eps > 0 else np.sign(dq[:, j])
        extra = k + 12
        if model.rotor_inertia:
            Y[:, j, extra] = ddq[:, j]
            extra += 1
        if model.coulomb_offset:
            Y[:, j, extra] = 1.0
    return Y
