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
    """log(cosh(x)) to full relative precision: log1p(2 sinh(x/2)^2) near 0, |x| + log1p(e^-2|x|) - log 2 beyond."""
    a = np.abs(x)
    small = np.minimum(a, 1.0)
    return np.where(a < 1.0, np.log1p(2.0 * np.sinh(0.5 * small) ** 2), a + np.log1p(np.exp(-2.0 * a)) - _LOG2)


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
        The velocity at the step's start: the Coulomb term is frozen at its ``tanh`` for the first
        guess, which is then exact unless a joint's velocity crosses or nears zero.

    Raises :class:`~dynid_env.errors.BackendError` if Newton's method has not converged in
    ``max_iter`` iterations (it converges from any start: the problem is strictly convex).
    """
    A = M + np.diag(cv)
    if not np.any(cc > 0):
        return np.linalg.solve(A, b)
    v = np.linalg.solve(A, b - cc * np.tanh(v0 / eps))
    # converged: a Newton step below 1e-10 of the Coulomb velocity scale (the friction it leaves is
    # 1e-10 Fc) and 1e-13 of the velocity, or a residual at the rounding level of the terms
    scale = 1e-15 * (float(np.abs(b).max()) + float(cc.max()) + float(np.abs(A @ v).max())) + 1e-300
    v_tol = 1e-10 * float(eps.min()) + 1e-13 * float(np.abs(v).max())
    ce = cc * eps

    def phi(x):
        return 0.5 * x @ (A @ x) - b @ x + ce @ _log_cosh(x / eps)

    def phi_size(x):  # the size of phi's terms, which bounds its rounding error
        return 0.5 * abs(x @ (A @ x)) + abs(b @ x) + ce @ _log_cosh(x / eps)

    for _ in range(max_iter):
        t = np.tanh(v / eps)
        g = A @ v + cc * t - b
        if float(np.abs(g).max()) <= scale:
            return v
        step = np.linalg.solve(A + np.diag(cc / eps * (1.0 - t * t)), g)
        if float(np.abs(step).max()) <= v_tol:
            return v - step
        decrease = float(g @ step)  # > 0: the Newton direction descends phi
        if not decrease > 0.0:  # no descent left at this precision
            return v
        f0, alpha = phi(v), 1.0
        trial = v - step
        if decrease <= 1e-12 * phi_size(v):
            # phi cannot resolve the decrease in floating point (the last steps of the quadratic
            # convergence): judge the full Newton step by the residual instead
            if float(np.abs(A @ trial + cc * np.tanh(trial / eps) - b).max()) >= float(np.abs(g).max()):
                return v  # converged as far as the precision allows
        else:
            # A joint sliding on the flat tail of tanh sees almost no Coulomb curvature, and Newton's
            # step throws it across zero velocity into the other tail (the classic tanh overshoot):
            # such a joint is stopped at zero instead, where the next linearisation is accurate.
            sliding = (np.abs(v) > eps) & (cc > 0.0)
            while True:
                trial = v - alpha * step
                cross = sliding & (trial * v < 0.0)
                if cross.any():
                    trial[cross] = 0.0
                if phi(trial) <= f0 - 1e-4 * alpha * decrease:
                    break
                alpha *= 0.5
                if alpha < 1e-6:
                    # phi's rounding hides the decrease: take the full step if it shrinks the residual
                    trial = v - step
                    if float(np.abs(A @ trial + cc * np.tanh(trial / eps) - b).max()) >= float(np.abs(g).max()):
                        return v  # converged as far as the precision allows
                    break
        v = trial
    if float(np.abs(g).max()) <= 1e7 * scale:  # 1e-8 of the terms: far below anything physical
        return v
    raise BackendError(f"implicit friction update: Newton's method did not converge in {max_iter} iterations "
                       f"(expected a residual <= {scale:.3g}, got {float(np.abs(g).max()):.3g})")
