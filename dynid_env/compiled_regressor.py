"""The optional compiled regressor kernel, and which code computes the regressor.

``dynid_env/_regressor_kernel.c`` is the same Newton--Euler regressor as the
numpy code in :mod:`dynid_env.regressor`, one sample at a time in C.  It is
built when the package is installed if a C compiler is present (it is an
*optional* extension: without a compiler the install goes on) and uses only
CPython's stable ABI, no numpy headers -- so a new numpy cannot break it.

:meth:`RobotModel.regressor <dynid_env.model.RobotModel.regressor>` uses it
for real (float64) input whenever it is available; complex input
(complex-step derivatives) and machines without the kernel use the numpy code.
The two are tested equal, and both against PyBullet.  Set the environment
variable ``DYNID_NO_COMPILED=1`` to force the numpy code; :func:`status` says
which one is in use and why.
"""

from __future__ import annotations

import os

import numpy as np

from .regressor import _joint_space_columns

DISABLE_ENV = "DYNID_NO_COMPILED"

try:
    from . import _regressor_kernel as _kernel

    _IMPORT_ERROR: ImportError | None = None
except ImportError as exc:  # not built (no C compiler at install time) or broken
    _kernel, _IMPORT_ERROR = None, exc


def built() -> bool:
    """True if the compiled kernel was built and imports."""
    return _kernel is not None


def enabled() -> bool:
    """True if :meth:`RobotModel.regressor` will use the compiled kernel for real input."""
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


def compiled_regressor(model, q, dq, ddq, *, sign_eps: float = 0.0) -> np.ndarray:
    """Y of shape (M, n_dof, n_params) by the compiled kernel; real input only.

    Same result as :func:`dynid_env.regressor.standard_regressor` (tested to
    1e-12); inputs are validated by :meth:`RobotModel.regressor`.
    """
    if _kernel is None:
        raise RuntimeError(status())
    q, dq, ddq = (np.ascontiguousarray(a, dtype=np.float64) for a in (q, dq, ddq))
    n, npj = model.n_dof, model.n_per_joint
    Y = np.zeros((q.shape[0], n, n * npj))
    _kernel.rnea_regressor(_constants(model), np.ascontiguousarray(model.gravity, dtype=np.float64), q, dq, ddq, Y,
                           n, npj)
    return _joint_space_columns(model, Y, dq, ddq, sign_eps)
