"""State derivatives of a regressor, ``dY/dq_j``, ``dY/d(dq_j)``, ``dY/d(ddq_j)`` at every sample.

Used by the design optimizer to chain criterion gradients through W(z).  The model decides
how: :meth:`~dynid_env.model.contract.LinearModel.regressor_state_derivatives` is part of the
model contract, and :func:`regressor_state_derivatives` calls it.  The two ways the built-in
models use, both here:

* closed form for :class:`~dynid_env.model.planar2_paper.Planar2PaperModel`
  (:func:`planar2_paper_state_derivatives`);
* generic (:func:`generic_state_derivatives`, the URDF and base-parameter models, and any
  model outside the contract that has only a ``regressor``): complex step (the regressors are
  complex-step safe when ``sign_eps > 0``) in every state component, the perturbed copies
  batched into few regressor calls.

All return ``Y`` of shape (M, n, N_b) and ``D`` of shape (3n, M, n, N_b) where
``D[k*n + j]`` is the derivative with respect to state ``k`` (0 q, 1 dq, 2 ddq)
of joint ``j``.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError

__all__ = ["regressor_state_derivatives", "generic_state_derivatives", "planar2_paper_state_derivatives",
           "BATCH_SAMPLES"]


def _check_eps(sign_eps) -> None:
    if not sign_eps > 0:
        raise InputError(f"state derivatives need sign_eps > 0 (the exact sign() has no derivative), got {sign_eps!r}")


def regressor_state_derivatives(model, q, dq, ddq, *, sign_eps: float):
    """``Y`` (M, n, N) and ``D`` (3n, M, n, N) of ``model`` at the states q, dq, ddq (M, n).

    Calls the model's own ``regressor_state_derivatives`` (the
    :class:`~dynid_env.model.contract.LinearModel` contract); a model that has only a
    ``regressor`` gets the generic complex step.
    """
    _check_eps(sign_eps)
    own = getattr(model, "regressor_state_derivatives", None)
    if callable(own):
        return own(q, dq, ddq, sign_eps=sign_eps)
    return _generic(model, q, dq, ddq, sign_eps)


def generic_state_derivatives(model, q, dq, ddq, *, sign_eps: float):
    """Complex-step ``(Y, D)`` of any regressor that accepts complex states when ``sign_eps > 0``;
    q, dq, ddq of shape (M, n)."""
    _check_eps(sign_eps)
    return _generic(model, q, dq, ddq, sign_eps)


def planar2_paper_state_derivatives(q, dq, ddq, *, sign_eps: float):
    """Closed-form ``(Y, D)`` of the paper's 2-DOF regressor; q, dq, ddq of shape (M, 2)."""
    _check_eps(sign_eps)
    return _planar2_paper(q, dq, ddq, sign_eps)


#: samples per batched regressor call in the generic path (bounds the complex temporaries)
BATCH_SAMPLES = 1024


def _generic(model, q, dq, ddq, sign_eps):
    """Complex step in every state component, batched: the ``3n`` perturbed copies of the
    samples go through as few regressor calls as memory allows (a serial-chain regressor
    loops over links, not samples, so one long call is far cheaper than ``3n`` short ones).
    Exact for ddq too (the regressor is affine in ddq)."""
    m, n = q.shape
    h = 1e-30
    per_call = max(1, BATCH_SAMPLES // max(m, 1))  # perturbed copies per call
    states = (q, dq, ddq)
    D = None
    Y = None
    comps = [(k, j) for k in range(3) for j in range(n)]
    for start in range(0, len(comps), per_call):
        chunk = comps[start:start + per_call]
        batch = [np.tile(s.astype(complex), (len(chunk), 1)) for s in states]
        for c, (k, j) in enumerate(chunk):
            batch[k][c * m:(c + 1) * m, j] += 1j * h
        Yc = model.regressor(*batch, sign_eps=sign_eps)
        if D is None:
            D = np.empty((3 * n, m) + Yc.shape[1:])
            Y = Yc[:m].real.copy()
        for c, (k, j) in enumerate(chunk):
            D[k * n + j] = Yc[c * m:(c + 1) * m].imag / h
    return Y, D


def _planar2_paper(q, dq, ddq, eps):
    """Closed form of the paper's 2-DOF regressor (rows as in :mod:`dynid_env.model.planar2_paper`)."""
    q1, q2 = q[:, 0], q[:, 1]
    dq1, dq2 = dq[:, 0], dq[:, 1]
    a1, a2 = ddq[:, 0], ddq[:, 1]
    s1, c1, s2, c2 = np.sin(q1), np.cos(q1), np.sin(q2), np.cos(q2)
    s12, c12 = np.sin(q1 + q2), np.cos(q1 + q2)
    t1, t2 = np.tanh(dq1 / eps), np.tanh(dq2 / eps)
    m = q.shape[0]
    Y = np.zeros((m, 2, 9))
    Y[:, 0, 0] = a1
    Y[:, 0, 1] = c2 * (2 * a1 + a2) - s2 * (2 * dq1 * dq2 + dq2 ** 2)
    Y[:, 0, 2] = a2
    Y[:, 0, 3] = s1
    Y[:, 0, 4] = s12
    Y[:, 0, 5] = dq1
    Y[:, 0, 6] = t1
    Y[:, 1, 1] = c2 * a1 + s2 * dq1 ** 2
    Y[:, 1, 2] = a1 + a2
    Y[:, 1, 4] = s12
    Y[:, 1, 7] = dq2
    Y[:, 1, 8] = t2
    D = np.zeros((6, m, 2, 9))
    # d/dq1
    D[0, :, 0, 3] = c1
    D[0, :, 0, 4] = c12
    D[0, :, 1, 4] = c12
    # d/dq2
    D[1, :, 0, 1] = -s2 * (2 * a1 + a2) - c2 * (2 * dq1 * dq2 + dq2 ** 2)
    D[1, :, 0, 4] = c12
    D[1, :, 1, 1] = -s2 * a1 + c2 * dq1 ** 2
    D[1, :, 1, 4] = c12
    # d/d dq1
    D[2, :, 0, 1] = -2 * s2 * dq2
    D[2, :, 0, 5] = 1.0
    D[2, :, 0, 6] = (1 - t1 ** 2) / eps
    D[2, :, 1, 1] = 2 * s2 * dq1
    # d/d dq2
    D[3, :, 0, 1] = -s2 * (2 * dq1 + 2 * dq2)
    D[3, :, 1, 7] = 1.0
    D[3, :, 1, 8] = (1 - t2 ** 2) / eps
    # d/d ddq1
    D[4, :, 0, 0] = 1.0
    D[4, :, 0, 1] = 2 * c2
    D[4, :, 1, 1] = c2
    D[4, :, 1, 2] = 1.0
    # d/d ddq2
    D[5, :, 0, 1] = c2
    D[5, :, 0, 2] = 1.0
    D[5, :, 1, 2] = 1.0
    return Y, D
