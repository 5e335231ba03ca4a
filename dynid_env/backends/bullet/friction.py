r"""Backward-Euler (implicit) joint friction for one physics step.

PyBullet integrates a fixed-base arm by semi-implicit Euler,
:math:`\dot q^+ = \dot q + \Delta t\,M(q)^{-1}(\tau - h(q,\dot q))`, :math:`q^+ = q + \Delta t\,\dot q^+`
(checked to rounding in ``tests/backends/test_implicit_friction.py``).  A friction torque computed
from :math:`\dot q` (explicit) is unstable once :math:`\Delta t\,F_v / I` exceeds 2: a light
wrist link (xArm: 0.1-0.2 kg, :math:`I \approx 10^{-4}` kg m², :math:`F_v` = 1-2 N m s/rad) has a
viscous time constant :math:`I/F_v` of some 70 us, far below a 1 ms step.  The implicit update
takes the friction at the step's *end* velocity instead,

.. math::

    \bigl(M + \Delta t\,F_v\bigr)\,\dot q^+ + \Delta t\,F_c \tanh(\dot q^+/\varepsilon)
    = M\dot q + \Delta t\,(\tau - h),

and gives PyBullet the friction torque :math:`F_v\dot q^+ + F_c\tanh(\dot q^+/\varepsilon)` it
implies, so that the step PyBullet takes is the backward-Euler step.  The left side is the gradient
of a strictly convex function of :math:`\dot q^+` (``M`` is positive definite, the friction
monotone), so the solution is unique for any :math:`\Delta t`, :math:`F_v`, :math:`F_c` and
:math:`\varepsilon`: the update is unconditionally stable, the Coulomb term does not chatter
however small :math:`\varepsilon` is (a link whose net torque is within :math:`\pm F_c` comes to
rest instead of flipping its velocity's sign), and a friction-dominated link settles on its
quasi-static velocity instead of ringing.  :func:`backward_euler_velocity` solves it by Newton's
method with a backtracking line search on that convex function.
"""

from __future__ import annotations

import numpy as np

from dynid_env.errors import BackendError

__all__ = ["backward_euler_velocity"]

_LOG2 = float(np.log(2.0))


def _log_cosh(x: np.ndarray) -> np.ndarray:
    """log(cosh(x)) to full relative precision: log1p(2 sinh(x/2)^2), which is exactly |x| - log 2
    in floating point beyond |x| = 40 (where sinh would eventually overflow)."""
    a = np.abs(x)
    return np.where(a > 40.0, a - _LOG2, np.log1p(2.0 * np.sinh(0.5 * np.minimum(a, 40.0)) ** 2))


def backward_euler_velocity(M, b, cv, cc, eps, v0, *, max_iter: int = 60) -> np.ndarray:
    r"""The velocity :math:`v` solving :math:`(M + \operatorname{diag} c_v)\,v + c_c \tanh(v/\varepsilon) = b`.

    Parameters
    ----------
    M : array (n, n)
        Joint-space mass matrix (symmetric positive definite).
    b : array (n,)
        :math:`M\dot q + \Delta t\,(\tau - h)`.
    cv, cc : arrays (n,)
        :math:`\Delta t\,F_v` and :math:`\Delta t\,F_c` (>= 0).
    eps : array (n,)
        Coulomb velocity scales (> 0, rad/s).
    v0 : array (n,)
        The velocity at the step's start, Newton's first iterate: a sliding joint's ``tanh`` is flat
        there and a sticking joint's is linearised where it stuck, so few iterations are needed.

    Newton's method on the gradient of the strictly convex
    :math:`\phi(v) = \tfrac12 v^\top A v - b^\top v + \sum_j c_{c,j}\varepsilon_j \log\cosh(v_j/\varepsilon_j)`,
    :math:`A = M + \operatorname{diag} c_v`.  A step is taken whole when it shrinks the residual
    (the usual case, and what keeps the cost at a few linear solves); otherwise, or after half the
    iterations, it is backtracked until :math:`\phi` decreases (Armijo), which converges from any
    start.  A joint sliding on the flat tail of ``tanh`` that a step would throw across zero
    velocity (the classic ``tanh`` overshoot) is stopped at zero instead, where the next
    linearisation is accurate.  Converged when the Newton step is below ``1e-10`` of the smallest
    Coulomb scale (the friction it leaves is ``1e-10 Fc``) and ``1e-13`` of the velocity.

    Raises :class:`~dynid_env.errors.BackendError` if it has not converged in ``max_iter``
    iterations (not seen: tests/backends/test_implicit_friction.py tries 200 random problems over
    ten orders of magnitude).
    """
    A = M + np.diag(cv)
    if not np.any(cc > 0):
        return np.linalg.solve(A, b)
    v = np.asarray(v0, dtype=float).copy()  # Newton from the start velocity: the first step linearises
    eps_tol = 1e-10 * float(eps.min())
    ce, coulomb = cc * eps, cc > 0.0

    def phi(x):
        return 0.5 * x @ (A @ x) - b @ x + ce @ _log_cosh(x / eps)

    def residual(x):
        """``tanh(x / eps)``, the gradient of phi at ``x`` and its largest entry."""
        tx = np.tanh(x / eps)
        gx = A @ x + cc * tx - b
        return tx, gx, float(np.abs(gx).max())

    def stopped_at_zero(trial, x):
        """``trial`` with the Coulomb joints it throws across zero velocity from ``x`` stopped at 0."""
        cross = coulomb & (trial * x < 0.0) & (np.abs(x) > eps)
        if cross.any():
            trial[cross] = 0.0
        return trial

    t, g, res = residual(v)
    for it in range(max_iter):
        step = np.linalg.solve(A + np.diag(cc / eps * (1.0 - t * t)), g)
        v_tol = eps_tol + 1e-13 * float(np.abs(v).max())
        if float(np.abs(step).max()) <= v_tol:
            return v - step
        trial = stopped_at_zero(v - step, v)
        t_trial, g_trial, res_trial = residual(trial)
        if res_trial >= res or 2 * it >= max_iter:
            decrease = float(g @ step)  # > 0: the Newton direction descends phi
            f0, alpha = phi(v), 1.0
            while phi(trial) > f0 - 1e-4 * alpha * decrease:
                alpha *= 0.5
                if alpha < 1e-6:  # phi's rounding hides any decrease: v is the minimiser to precision
                    return v
                trial = stopped_at_zero(v - alpha * step, v)
            t_trial, g_trial, res_trial = residual(trial)
        v, t, g, res = trial, t_trial, g_trial, res_trial
    raise BackendError(f"implicit friction update: Newton's method did not converge in {max_iter} iterations "
                       f"(expected a Newton step <= {v_tol:.3g} rad/s, got {float(np.abs(step).max()):.3g})")
