"""The optional compiled regressor kernel, and which code computes the regressor.

``dynid_env/model/_regressor_kernel.c`` is the same Newton--Euler regressor as the
numpy code in :mod:`dynid_env.model.regressor`, one sample at a time in C.  It is
built when the package is installed if a C compiler is present (it is an
*optional* extension: without a compiler the install goes on) and uses only
CPython's stable ABI, no numpy headers -- so a new numpy cannot break it.

:meth:`RobotModel.regressor <dynid_env.model.robot_model.RobotModel.regressor>` uses it
whenever it is available: for real input, and for complex input in the
complex-step regime (imaginary parts tiny, as in complex-step derivatives),
which it computes as dual numbers.  Other complex input and machines without
the kernel use the numpy code.
The two are tested equal, and both against PyBullet.  Set the environment
variable ``DYNID_NO_COMPILED=1`` to force the numpy code; :func:`status` says
which one is in use and why.
"""

from __future__ import annotations

import os

import numpy as np

__all__ = ["DISABLE_ENV", "built", "enabled", "status", "COMPLEX_STEP_REGIME", "in_complex_step_regime",
    "compiled_regressor", "information_row_function", "compiled_state_gradient"]

DISABLE_ENV = "DYNID_NO_COMPILED"

try:
    from dynid_env.model import _regressor_kernel as _kernel

    _IMPORT_ERROR: ImportError | None = None
except ImportError as exc:  # not built (no C compiler at install time) or broken
    _kernel, _IMPORT_ERROR = None, exc


def built() -> bool:
    """True if the compiled kernel was built and imports."""
    return _kernel is not None


def enabled() -> bool:
    """True if :meth:`RobotModel.regressor` will use the compiled kernel (real input, complex steps)."""
    return _kernel is not None and os.environ.get(DISABLE_ENV, "").strip() in ("", "0")


def status() -> str:
    """One line saying which code computes the regressor, and why."""
    if enabled():
        return "compiled kernel (C)"
    if _kernel is not None:
        return f"numpy (the compiled kernel is built but {DISABLE_ENV} is set)"
    return (f"numpy (the compiled kernel is not built: {_IMPORT_ERROR}; reinstall with a C compiler "
            "present, e.g. `pip install -e .`, to build it)")


def _constants(model) -> np.ndarray:
    """The kernel's per-joint constants (n_dof, 34), cached on the model."""
    consts = getattr(model, "_kernel_consts", None)
    if consts is None:
        n = model.n_dof
        axis0 = np.einsum("jab,jb->ja", model._R0, model._axis)
        consts = np.ascontiguousarray(np.concatenate(
            [model._R0.reshape(n, 9), model._R0K.reshape(n, 9), model._R0K2.reshape(n, 9), axis0, model._p0,
             model._prismatic.astype(float)[:, None]], axis=1), dtype=float)
        model._kernel_consts = consts
    return consts


#: complex input uses the kernel's dual numbers when every imaginary part is at most this
#: times max(1, |real part|): the terms dual numbers drop are then below rounding
COMPLEX_STEP_REGIME = 1e-8


def in_complex_step_regime(*arrays) -> bool:
    """True if the imaginary parts are small enough for the kernel's dual numbers (first order
    in them) to equal complex arithmetic to rounding -- as in complex-step differentiation."""
    for a in arrays:
        if np.iscomplexobj(a) and a.size:
            if np.abs(a.imag).max() > COMPLEX_STEP_REGIME * max(1.0, float(np.abs(a.real).max())):
                return False
    return True


def compiled_regressor(model, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
    """Y of shape (M, n_dof, n_params) by the compiled kernel.

    Same result as :func:`dynid_env.model.regressor.standard_regressor` (tested to
    1e-12).  Complex input is computed as dual numbers -- exact to first order in
    the imaginary parts, the complex-step regime (see :func:`in_complex_step_regime`).
    Inputs are validated by :meth:`RobotModel.regressor`.
    """
    if _kernel is None:
        raise RuntimeError(status())
    complex_ = any(np.iscomplexobj(a) for a in (q, dq, ddq))
    dtype = np.complex128 if complex_ else np.float64
    q, dq, ddq = (np.ascontiguousarray(a, dtype=dtype) for a in (q, dq, ddq))
    n, npj = model.n_dof, model.n_per_joint
    Y = np.zeros((q.shape[0], n, n * npj), dtype)
    run = _kernel.rnea_regressor_dual if complex_ else _kernel.rnea_regressor
    flags = int(bool(model.rotor_inertia)) | 2 * int(bool(model.coulomb_offset))
    run(_constants(model), np.ascontiguousarray(model.gravity, dtype=np.float64), q, dq, ddq, Y, n, npj,
        float(sign_eps), flags)
    return Y


def information_row_function():
    """The kernel's ``information_row`` (the env's information reward, one control step: see
    :mod:`dynid_env.envs.information`) when the kernel is enabled and was built with it, else None."""
    return getattr(_kernel, "information_row", None) if enabled() else None


def compiled_state_gradient(model, q, dq, ddq, G, *, sign_eps: float = 0.0):
    """``h`` (3n, M) with ``h[k*n + j, m] = sum_{r,c} G[m,r,c] dY[m,r,c] / ds_kj(m)`` for the states
    ``s = (q, dq, ddq)`` by the kernel's reverse mode (about three regressor evaluations per sample),
    ``G`` of the shape of the model's standard regressor (M, n, n_params); None when the kernel is
    off or the chain has a prismatic joint (the caller then takes complex steps)."""
    if not enabled() or bool(np.any(model._prismatic)):
        return None
    q, dq, ddq, G = (np.ascontiguousarray(a, dtype=np.float64) for a in (q, dq, ddq, G))
    m, n = q.shape
    h = np.empty((m, 3 * n))
    flags = int(bool(model.rotor_inertia)) | 2 * int(bool(model.coulomb_offset))
    _kernel.rnea_state_gradient(_constants(model), np.ascontiguousarray(model.gravity, dtype=np.float64), q, dq, ddq,
                                G, h, n, model.n_per_joint, float(sign_eps), flags)
    return h.T
