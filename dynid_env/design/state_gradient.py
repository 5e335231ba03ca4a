"""The gradient of a function of W with respect to the states, without forming dW/dstate.

For ``F(W)`` with ``G = dF/dW`` (shape of W, rows sample-major) the chain rule needs, per sample
``m`` and state component ``s = (q, dq, ddq)[k]`` of joint ``j``,

.. math:: h_{kj}(m) = \\sum_{r,c} G_{m r c}\\, \\partial Y_{m r c} / \\partial s_{kj}(m),

a directional derivative.  A complex step in ``s_kj`` gives it as
``Im(sum(G * Y(s + i h e_kj))) / h`` straight from the regressor's output: the state
derivatives ``D`` (3n x the size of Y) are never stored, and for a base-parameter model the
standard regressor is used with ``G`` scattered onto the kept columns (no copy of the
complex regressor's columns).  This is what makes one gradient of a 7-joint D-optimal
design cost about one batched regressor call.

With the compiled kernel (revolute chains) ``h`` comes from its reverse mode instead
(:func:`~dynid_env.model.compiled_regressor.compiled_state_gradient`): the adjoint of the
Newton--Euler recursion gives all ``3n`` sums per sample for about three real regressor
evaluations -- 10-20x less than the ``3n`` complex-step copies, equal to them to rounding
(``tests/design/test_regressor_derivatives.py``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["state_gradient"]

#: perturbed samples per batched regressor call (bounds the complex temporaries, ~ 40 MB for 7 joints)
BATCH_ROWS = 4200


def state_gradient(model, q, dq, ddq, G, *, sign_eps: float) -> np.ndarray:
    """``h`` of shape (3n, M) (see the module docstring); ``G`` of shape (M*n, N_b) or (M, n, N_b)."""
    m, n = q.shape
    G = np.asarray(G, dtype=float).reshape(m, n, -1)
    from dynid_env.model.base_parameters import BaseParameterModel
    from dynid_env.model.compiled_regressor import compiled_state_gradient
    from dynid_env.model.robot_model import RobotModel

    regressor = model.regressor
    if isinstance(model, BaseParameterModel) and isinstance(model.model, RobotModel):
        Gs = np.zeros((m, n, int(model.model.n_params)))
        Gs[:, :, np.asarray(model.index)] = G
        regressor, G = model.model.regressor, Gs
        h = compiled_state_gradient(model.model, q, dq, ddq, G, sign_eps=sign_eps)
        if h is not None:
            return h
    elif isinstance(model, RobotModel):
        h = compiled_state_gradient(model, q, dq, ddq, G, sign_eps=sign_eps)
        if h is not None:
            return h
    else:
        # any other linear model (the paper's closed form, a third party's): its own state derivatives
        from dynid_env.model.regressor_derivatives import regressor_state_derivatives

        _, D = regressor_state_derivatives(model, q, dq, ddq, sign_eps=sign_eps)
        return np.einsum("smrc,mrc->sm", D, G, optimize=True)
    step = 1e-30
    comps = [(k, j) for k in range(3) for j in range(n)]
    per_call = max(1, BATCH_ROWS // max(m, 1))
    h = np.empty((3 * n, m))
    states = (q, dq, ddq)
    for start in range(0, len(comps), per_call):
        chunk = comps[start:start + per_call]
        batch = [np.tile(np.asarray(s, dtype=complex), (len(chunk), 1)) for s in states]
        for c, (k, j) in enumerate(chunk):
            batch[k][c * m:(c + 1) * m, j] += 1j * step
        Yc = regressor(*batch, sign_eps=sign_eps)
        Yi = Yc.imag.reshape(len(chunk), m, n, -1)
        part = np.einsum("smrc,mrc->sm", Yi, G, optimize=True) / step
        for c, (k, j) in enumerate(chunk):
            h[k * n + j] = part[c]
    return h
