r"""Vectorised Newton--Euler regressor of a serial chain.

For M samples at once, with no Python loop over samples.  Arrays are kept
"structure of arrays" -- the sample axis last, ``(3, M)`` vectors and
``(3, 3, M)`` rotations -- so that every numpy operation runs over long
contiguous rows; that layout was about 2x faster than ``(M, 3)`` batches with
``matmul`` here.

Forward pass, in the base frame: each link frame's rotation ``R_i``, origin
``o_i``, joint axis ``z_i``, angular velocity ``w_i``, angular acceleration
``dw_i`` and the acceleration ``a_i`` of its origin, gravity entering as a
base acceleration ``-g``.  The wrench link i needs, about its origin and in
its own frame, is linear in its ten inertial parameters ``phi_i``:

.. math::

    f_i &= m a + \dot\omega \times mc + \omega \times (\omega \times mc) \\
    n_i &= I_o \dot\omega + \omega \times I_o \omega + mc \times a

(``A_i`` below, 6 x 10).  Joint j (revolute) carries the wrenches of every
link ``i >= j``; its torque is ``z_j . (R_i n_i + (o_i - o_j) x R_i f_i)``
``= zl . n_i + ul . f_i`` with ``zl = R_i^T z_j`` and
``ul = R_i^T (z_j x (o_i - o_j))`` (a prismatic joint: ``R_i^T z_j . f_i``).
So each block ``Y[:, j, cols(i)]`` is a 6-vector times ``A_i``.

Only ``sin``, ``cos``, ``tanh`` and products are used, so the function is
complex-step safe (``sign_eps > 0``).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["kinematics", "standard_regressor", "SMALL_BATCH", "small_batch_regressor"]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (3, M) vectors (complex-safe)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]
    return out


def _cross_stacked(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of (k, 3, M) stacks of vectors."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=np.result_type(a, b))
    out[:, 0] = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
    out[:, 1] = a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2]
    out[:, 2] = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    return out


def _rot_t(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R^T v`` per sample: R (3, 3, M), v (..., 3, M) -> (..., 3, M)."""
    return R[0] * v[..., 0:1, :] + R[1] * v[..., 1:2, :] + R[2] * v[..., 2:3, :]


def _matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` per sample for (3, 3, M) stacks."""
    return A[:, 0, None] * B[0] + A[:, 1, None] * B[1] + A[:, 2, None] * B[2]


def _matvec(A: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``A @ v`` per sample: A (3, 3, M), v (3,) constant -> (3, M)."""
    return A[:, 0] * v[0] + A[:, 1] * v[1] + A[:, 2] * v[2]


def kinematics(model, q, dq, ddq):
    """Forward pass.  Returns stacked arrays over joints (sample axis last):
    R (n, 3, 3, M), o, z, w, dw, a (n, 3, M), all in the base frame."""
    n, m = model.n_dof, q.shape[0]
    dtype = np.result_type(q, dq, ddq, float)
    qT, dqT, ddqT = q.T, dq.T, ddq.T
    Rs = np.empty((n, 3, 3, m), dtype)
    out = {k: np.empty((n, 3, m), dtype) for k in ("o", "z", "w", "dw", "a")}
    o_p = np.zeros((3, m), dtype)
    w_p = np.zeros((3, m), dtype)
    dw_p = np.zeros((3, m), dtype)
    a_p = np.broadcast_to((-model.gravity)[:, None], (3, m)).astype(dtype)
    R_p = None
    for j in range(n):
        qj, dqj, ddqj = qT[j], dqT[j], ddqT[j]
        if model._prismatic[j]:
            X = np.broadcast_to(model._R0[j][:, :, None], (3, 3, m))
        else:  # joint rotation in the parent frame: R0 Rot(axis, q) by Rodrigues
            X = model._R0[j][:, :, None] + np.sin(qj) * model._R0K[j][:, :, None] + (1 - np.cos(qj)) * model._R0K2[j][:, :, None]
        axis0 = model._R0[j] @ model._axis[j]
        if R_p is None:  # the base frame is the identity
            R = X
            z = np.broadcast_to(axis0[:, None], (3, m))
            r = np.broadcast_to(model._p0[j][:, None], (3, m))
        else:
            R = _matmul(R_p, X)
            z = _matvec(R_p, axis0)
            r = _matvec(R_p, model._p0[j])
        if model._prismatic[j]:
            r = r + z * qj
            w, dw = w_p, dw_p
            a = a_p + _cross(dw_p, r) + _cross(w_p, _cross(w_p, r)) + 2 * _cross(w_p, z * dqj) + z * ddqj
        else:
            w = w_p + z * dqj
            dw = dw_p + z * ddqj + _cross(w_p, z) * dqj
            a = a_p + _cross(dw_p, r) + _cross(w_p, _cross(w_p, r))
        o = o_p + r
        Rs[j] = R
        for key, val in (("o", o), ("z", z), ("w", w), ("dw", dw), ("a", a)):
            out[key][j] = val
        R_p, o_p, w_p, dw_p, a_p = Rs[j], o, w, dw, a
    return Rs, out["o"], out["z"], out["w"], out["dw"], out["a"]


def _link_wrench_regressor(wl, dwl, al) -> np.ndarray:
    """``A`` (6, 10, M): rows (n, f) of a link's wrench about its origin in its
    own frame, columns XX XY XZ YY YZ ZZ MX MY MZ M."""
    w0, w1, w2 = wl
    d0, d1, d2 = dwl
    a0, a1, a2 = al
    A = np.zeros((6, 10, wl.shape[-1]), dtype=np.result_type(wl, dwl, al))
    # I dw + w x (I w): the inertia columns of the moment rows
    A[0, 0], A[0, 1], A[0, 2] = d0, d1 - w0 * w2, d2 + w0 * w1
    A[0, 3], A[0, 4], A[0, 5] = -w1 * w2, w1 * w1 - w2 * w2, w1 * w2
    A[1, 0], A[1, 1], A[1, 2] = w0 * w2, d0 + w1 * w2, w2 * w2 - w0 * w0
    A[1, 3], A[1, 4], A[1, 5] = d1, d2 - w0 * w1, -w0 * w2
    A[2, 0], A[2, 1], A[2, 2] = -w0 * w1, w0 * w0 - w1 * w1, d0 - w1 * w2
    A[2, 3], A[2, 4], A[2, 5] = w0 * w1, d1 + w0 * w2, d2
    # mc x a = -S(a) mc
    A[0, 7], A[0, 8] = a2, -a1
    A[1, 6], A[1, 8] = -a2, a0
    A[2, 6], A[2, 7] = a1, -a0
    # force rows: (S(dw) + S(w)^2) mc + m a
    A[3, 6], A[3, 7], A[3, 8] = -(w1 * w1 + w2 * w2), w0 * w1 - d2, w0 * w2 + d1
    A[4, 6], A[4, 7], A[4, 8] = w0 * w1 + d2, -(w0 * w0 + w2 * w2), w1 * w2 - d0
    A[5, 6], A[5, 7], A[5, 8] = w0 * w2 - d1, w1 * w2 + d0, -(w0 * w0 + w1 * w1)
    A[3, 9], A[4, 9], A[5, 9] = a0, a1, a2
    return A


def _joint_space_columns(model, Y, dq, ddq, sign_eps):
    """Fill the per-joint columns of Y in place -- friction FV, FC and the optional IA, OFF -- and return Y."""
    joints = np.arange(model.n_dof)
    col = joints * model.n_per_joint + 10  # FV of each joint, on its own row
    Y[:, joints, col] = dq
    Y[:, joints, col + 1] = np.tanh(dq / sign_eps) if sign_eps > 0 else np.sign(dq)
    col = col + 2
    if model.rotor_inertia:
        Y[:, joints, col] = ddq
        col = col + 1
    if model.coulomb_offset:
        Y[:, joints, col] = 1.0
    return Y


def standard_regressor(model, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
    """Y of shape (M, n_dof, n_params); see :meth:`dynid_env.model.robot_model.RobotModel.regressor`."""
    n, m, npj = model.n_dof, q.shape[0], model.n_per_joint
    Rs, O, Z, Wv, DW, Av = kinematics(model, q, dq, ddq)
    dtype = Rs.dtype
    Y = np.zeros((m, n, n * npj), dtype)
    prismatic = model._prismatic
    for i in range(n):
        R = Rs[i]
        lw = _rot_t(R, np.stack([Wv[i], DW[i], Av[i]]))
        A = _link_wrench_regressor(lw[0], lw[1], lw[2])
        # the Pluecker vectors of joints 1..i, in frame i about o_i
        Sl = np.empty((i + 1, 6, m), dtype)
        zl = _rot_t(R, Z[: i + 1])
        ul = _rot_t(R, _cross_stacked(Z[: i + 1], O[i][None] - O[: i + 1]))
        Sl[:, :3] = zl
        Sl[:, 3:] = ul
        if prismatic[: i + 1].any():
            Sl[prismatic[: i + 1], :3] = 0.0
            Sl[prismatic[: i + 1], 3:] = zl[prismatic[: i + 1]]
        k = i * npj
        # A is block sparse: moment rows feed columns 0-8, force rows columns 6-9
        blk = np.einsum("jkm,kcm->mjc", Sl[:, :3], A[:3, :9])
        blk[:, :, 6:] += np.einsum("jkm,kcm->mjc", Sl[:, 3:], A[3:, 6:9])
        Y[:, : i + 1, k:k + 9] = blk
        Y[:, : i + 1, k + 9] = np.einsum("jkm,km->mj", Sl[:, 3:], A[3:, 9])
    return _joint_space_columns(model, Y, dq, ddq, sign_eps)


# -- a few samples at a time -------------------------------------------------------------
# One sample through the vectorised code above costs ~150 numpy calls per joint, about a
# millisecond: too slow for a 1 kHz controller or a per-step reward.  For a handful of real
# samples the same recursion on Python floats is 10-20x faster.  The two are tested equal.
SMALL_BATCH = 4  # at or below this many samples the float path is faster (measured: planar2, kuka)


def _mv(R, v):
    return (R[0] * v[0] + R[1] * v[1] + R[2] * v[2],
            R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
            R[6] * v[0] + R[7] * v[1] + R[8] * v[2])


def _mtv(R, v):  # R^T v
    return (R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
            R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
            R[2] * v[0] + R[5] * v[1] + R[8] * v[2])


def _mm(A, B):
    return tuple(A[3 * r] * B[c] + A[3 * r + 1] * B[3 + c] + A[3 * r + 2] * B[6 + c] for r in range(3) for c in range(3))


def _x(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _small_constants(model):
    consts = getattr(model, "_small_consts", None)
    if consts is None:
        consts = [(tuple(model._R0[j].ravel().tolist()), tuple(model._R0K[j].ravel().tolist()),
                   tuple(model._R0K2[j].ravel().tolist()), tuple((model._R0[j] @ model._axis[j]).tolist()),
                   tuple(model._p0[j].tolist()), bool(model._prismatic[j])) for j in range(model.n_dof)]
        model._small_consts = consts
    return consts


def small_batch_regressor(model, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
    """Same result as :func:`standard_regressor`, for a few real samples, on Python floats."""
    n, npj = model.n_dof, model.n_per_joint
    consts = _small_constants(model)
    g = (-model.gravity).tolist()
    Y = np.zeros((q.shape[0], n, n * npj))
    for s, (qs, dqs, ddqs) in enumerate(zip(q.tolist(), dq.tolist(), ddq.tolist())):
        Rp, op, wp, dwp, ap = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), \
            (0.0, 0.0, 0.0), tuple(g)
        Rs, Os, Zs, Ws, DWs, As = [], [], [], [], [], []
        for j, (R0, R0K, R0K2, ax0, p0, prismatic) in enumerate(consts):
            qj, dqj, ddqj = qs[j], dqs[j], ddqs[j]
            if prismatic:
                X = R0
            else:
                sj, cj = math.sin(qj), 1.0 - math.cos(qj)
                X = tuple(R0[k] + sj * R0K[k] + cj * R0K2[k] for k in range(9))
            R = _mm(Rp, X)
            z = _mv(Rp, ax0)
            r = _mv(Rp, p0)
            if prismatic:
                r = (r[0] + z[0] * qj, r[1] + z[1] * qj, r[2] + z[2] * qj)
                w, dw = wp, dwp
                t1, t2, t3 = _x(dwp, r), _x(wp, _x(wp, r)), _x(wp, z)
                a = tuple(ap[k] + t1[k] + t2[k] + 2.0 * dqj * t3[k] + z[k] * ddqj for k in range(3))
            else:
                w = (wp[0] + z[0] * dqj, wp[1] + z[1] * dqj, wp[2] + z[2] * dqj)
                t3 = _x(wp, z)
                dw = tuple(dwp[k] + z[k] * ddqj + t3[k] * dqj for k in range(3))
                t1, t2 = _x(dwp, r), _x(wp, _x(wp, r))
                a = tuple(ap[k] + t1[k] + t2[k] for k in range(3))
            o = (op[0] + r[0], op[1] + r[1], op[2] + r[2])
            Rs.append(R), Os.append(o), Zs.append(z), Ws.append(w), DWs.append(dw), As.append(a)
            Rp, op, wp, dwp, ap = R, o, w, dw, a
        Ys = Y[s]
        for i in range(n):
            R, oi = Rs[i], Os[i]
            w0, w1, w2 = _mtv(R, Ws[i])
            d0, d1, d2 = _mtv(R, DWs[i])
            a0, a1, a2 = _mtv(R, As[i])
            # the rows of A (see _link_wrench_regressor): moment rows cols 0-8, force rows cols 6-9
            n0 = (d0, d1 - w0 * w2, d2 + w0 * w1, -w1 * w2, w1 * w1 - w2 * w2, w1 * w2, 0.0, a2, -a1)
            n1 = (w0 * w2, d0 + w1 * w2, w2 * w2 - w0 * w0, d1, d2 - w0 * w1, -w0 * w2, -a2, 0.0, a0)
            n2 = (-w0 * w1, w0 * w0 - w1 * w1, d0 - w1 * w2, w0 * w1, d1 + w0 * w2, d2, a1, -a0, 0.0)
            f0 = (-(w1 * w1 + w2 * w2), w0 * w1 - d2, w0 * w2 + d1, a0)
            f1 = (w0 * w1 + d2, -(w0 * w0 + w2 * w2), w1 * w2 - d0, a1)
            f2 = (w0 * w2 - d1, w1 * w2 + d0, -(w0 * w0 + w1 * w1), a2)
            k = i * npj
            for j in range(i + 1):
                zj = Zs[j]
                if consts[j][5]:
                    z0 = z1 = z2 = 0.0
                    u0, u1, u2 = _mtv(R, zj)
                else:
                    z0, z1, z2 = _mtv(R, zj)
                    oj = Os[j]
                    u0, u1, u2 = _mtv(R, _x(zj, (oi[0] - oj[0], oi[1] - oj[1], oi[2] - oj[2])))
                row = Ys[j]
                for c in range(6):
                    row[k + c] = z0 * n0[c] + z1 * n1[c] + z2 * n2[c]
                for c in range(3):
                    row[k + 6 + c] = z0 * n0[6 + c] + z1 * n1[6 + c] + z2 * n2[6 + c] + u0 * f0[c] + u1 * f1[c] + u2 * f2[c]
                row[k + 9] = u0 * f0[3] + u1 * f1[3] + u2 * f2[3]
    return _joint_space_columns(model, Y, dq, ddq, sign_eps)
