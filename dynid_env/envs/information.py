r"""``reward="information"``: the log-det gain of every control step's regressor rows.

See :mod:`dynid_env.envs.rewards` for the reward's definition.  This module is how it is computed.

:math:`F_k = \delta I + \sum_{i \le k} A_i^T A_i` with the weighted base-parameter rows
:math:`A_i = \Sigma^{-1/2} Y_i` is kept as its Cholesky factor :math:`F = L L^T` (the square-root
information form) and every row is added by Givens rotations of :math:`[L^T; a^T]`.  The gain of
a control step is :math:`\log\det F_k - \log\det F_{k-1} = 2 \sum_j \log(L'_{jj} / L_{jj})`.
Orthogonal rotations keep the small diagonal entries (:math:`\sqrt\delta` along directions no row
has excited yet) to their relative accuracy; forming :math:`F` (a ``slogdet`` per step) or
:math:`F^{-1}` (Woodbury updates, formerly) loses about :math:`\epsilon\lVert A\rVert^2/\delta` of
them, which early in an episode is 1e-6 of a step's gain for ``slogdet`` and up to 1e-3 for the
former Woodbury updates (which could even make the lemma's determinant negative).  Each step's
gain is tested against the exact rational log det (:mod:`fractions`) to 1e-9, and the episode's
return telescopes: it is :math:`2\sum_j \log L_{jj}` of the final factor minus the start's.

Two implementations of the same update, tested equal to 1e-10 (and each against the exact gains):

* ``information_row`` of the compiled regressor kernel (``_regressor_kernel_info.h``): the
  regressor of one state, its base columns, the weights and the rotations in one C call on one
  float64 work buffer laid out here (:func:`workspace`) -- used when the kernel is built and
  enabled and the information model is a base-parameter model of a robot;
* numpy otherwise (``DYNID_NO_COMPILED=1``, no C compiler, another linear model): the rows from
  the model's regressor and a QR re-triangularisation of :math:`[L^T; A]`.
"""

from __future__ import annotations

import math
from operator import le as _le

import numpy as np

from dynid_env.errors import InputError
from dynid_env.input_checks import reject_unknown

__all__ = ["InformationTask", "workspace", "HEADER"]

#: the work buffer's header (``_regressor_kernel_info.h``): field -> index
HEADER = {"n": 0, "npj": 1, "nb": 2, "flags": 3, "sign_eps": 4, "inv_dt": 5, "delta": 6, "k": 7, "n_mu": 8,
          "gain": 9}
_HEADER_LEN = 16
_NCONST, _NWORK = 34, 24  # the kernel's per-joint constants and work values


def _nonnegative(options, key, default):
    v = float(options.get(key, default))
    if not (v >= 0 and math.isfinite(v)):
        raise InputError(f"reward_options[{key!r}] must be >= 0, got {options.get(key)!r}")
    return v


def workspace(robot, index, sqrt_w, sign_eps: float) -> tuple[np.ndarray, dict]:
    """The kernel's float64 work buffer for ``information_row`` and where its parts are.

    ``robot``: a :class:`~dynid_env.model.robot_model.RobotModel`; ``index``: the base columns;
    ``sqrt_w``: :math:`\\Sigma^{-1/2}` per joint.  Returns ``(ws, slices)``, ``slices[name]`` the
    slice of ``ws`` holding part ``name`` (``"L"``: the factor, row-major; ``"mu"``: the baseline's
    eigenvalues); views are taken when needed, so that a copied task keeps one buffer.
    """
    from dynid_env.model.compiled_regressor import _constants

    n, npj, nb = robot.n_dof, robot.n_per_joint, len(index)
    sizes = [("consts", _NCONST * n), ("gravity", 3), ("index", nb), ("sqrt_w", n), ("mu", n), ("L", nb * nb),
             ("Y", n * n * npj), ("work", _NWORK * n), ("x", 3 * n), ("A", n * nb), ("a", nb)]
    ws = np.zeros(_HEADER_LEN + sum(s for _, s in sizes))
    slices, at = {}, _HEADER_LEN
    for name, size in sizes:
        slices[name] = slice(at, at + size)
        at += size
    flags = int(bool(robot.rotor_inertia)) | 2 * int(bool(robot.coulomb_offset))
    for key, value in (("n", n), ("npj", npj), ("nb", nb), ("flags", flags), ("sign_eps", sign_eps)):
        ws[HEADER[key]] = value
    ws[slices["consts"]] = _constants(robot).reshape(-1)
    ws[slices["gravity"]] = np.asarray(robot.gravity, float)
    ws[slices["index"]] = np.asarray(index, float)
    ws[slices["sqrt_w"]] = sqrt_w
    return ws, slices


def _kernel_function():
    """``information_row`` of the compiled kernel if it is built (with it) and enabled, else None."""
    from dynid_env.model.compiled_regressor import information_row_function

    return information_row_function()


class InformationTask:
    """``reward="information"`` (see :mod:`dynid_env.envs.rewards`)."""

    kind = "information"
    needs_rows = True  # the env calls add_state() for every control step
    OPTIONS = ("limit_penalty", "termination_penalty", "baseline", "normalize", "sign_eps")

    def __init__(self, options: dict, *, model, n_dof: int, sigma2, prior: float, lower, upper, velocity) -> None:
        reject_unknown(options, "reward_options for reward='information'", self.OPTIONS)
        if not prior > 0:
            raise InputError(f"information_prior must be > 0, got {prior}")
        if getattr(model, "n_dof", None) != n_dof or not callable(getattr(model, "regressor", None)):
            raise InputError(f"information_model must be a linear model of the arm's {n_dof} joints "
                             f"(with regressor() and n_params), got {model!r}")
        self.model = model
        sigma2 = np.ones(n_dof) if sigma2 is None else np.asarray(sigma2, dtype=float) * np.ones(n_dof)
        if np.any(~np.isfinite(sigma2)) or np.any(sigma2 <= 0):
            raise InputError(f"sigma2 must hold positive variances, got {sigma2.tolist()}")
        self._inv_sigma2 = 1.0 / sigma2
        self._sqrt_w = np.sqrt(self._inv_sigma2)[:, None]
        self.prior = prior
        self.n_dof = n = n_dof
        self.n_b = nb = model.n_params
        self.limit_penalty = _nonnegative(options, "limit_penalty", 1.0)
        self.termination_penalty = _nonnegative(options, "termination_penalty", 1.0)
        baseline = options.get("baseline", "hold")
        if baseline not in ("hold", None):
            raise InputError(f"reward_options['baseline'] must be 'hold' or None, got {baseline!r}")
        self.baseline = baseline
        self.scale = 1.0 / nb if options.get("normalize", True) else 1.0
        self._lower_l, self._upper_l = list(map(float, lower)), list(map(float, upper))
        self._vel_l = [float(v) for v in velocity]
        self._state_lo = [*self._lower_l, *(-v for v in self._vel_l)]  # inside these: no penalty
        self._state_hi = [*self._upper_l, *self._vel_l]
        self.sign_eps = _nonnegative(options, "sign_eps", 1e-3)
        self._rows = _row_function(model, n, self.sign_eps)
        self._kernel, self._ws = None, None
        robot, index = getattr(model, "model", None), getattr(model, "index", None)
        run = _kernel_function()
        if run is not None and _robot_supported(robot, index):
            self._ws, self._slices = workspace(robot, index, self._sqrt_w[:, 0], self.sign_eps)
            self._kernel = run
        else:
            self._L = np.zeros((nb, nb))
        self._k, self._mu, self._gain, self._inv_dt = 0, [], 0.0, None

    @property
    def L(self) -> np.ndarray:
        """The Cholesky factor of :math:`F` (lower triangular, positive diagonal), (N_b, N_b)."""
        if self._ws is None:
            return self._L
        return self._ws[self._slices["L"]].reshape(self.n_b, self.n_b)

    @property
    def compiled(self) -> bool:
        """True if the compiled kernel computes the rows and the update."""
        return self._kernel is not None

    # -- per episode ----------------------------------------------------------------------------
    def reset(self, env, q0) -> None:
        nb = self.n_b
        L = self.L
        L[...] = 0.0
        L[np.diag_indices(nb)] = math.sqrt(self.prior)  # F = delta I
        self._k = 0
        self._mu = []
        if self.baseline == "hold":
            A0 = self._sqrt_w * self._rows(list(q0), [0.0] * self.n_dof, [0.0] * self.n_dof)
            mu = np.linalg.eigvalsh(A0 @ A0.T)  # the nonzero eigenvalues of A0^T A0 (rank <= n)
            self._mu = [float(v) for v in mu if v > 1e-12 * max(1.0, float(mu.max()))]
        self._gain = 0.0  # of the current env step, over its control steps
        self._inv_dt = 1.0 / float(env.backend_dt)
        if self._ws is not None:
            ws, h = self._ws, HEADER
            ws[h["inv_dt"]], ws[h["delta"]], ws[h["k"]], ws[h["gain"]] = self._inv_dt, self.prior, 0.0, 0.0
            ws[h["n_mu"]] = len(self._mu)
            mu = self._ws[self._slices["mu"]]
            mu[:] = 0.0
            mu[:len(self._mu)] = self._mu

    @property
    def log_det(self) -> float:
        """:math:`\\log\\det F` of the rows so far (from the factor)."""
        return 2.0 * float(np.log(np.diagonal(self.L)).sum())

    @property
    def rows_added(self) -> int:
        """Control steps added since the reset."""
        return int(self._ws[HEADER["k"]]) if self._ws is not None else self._k

    def add_state(self, q, dq_prev, dq) -> None:
        """One control step from the env: the state at its start (``q``, ``dq_prev``) and the
        velocity at its end (``dq``; acceleration ``(dq - dq_prev) / backend_dt``), float64 arrays."""
        if self._kernel is not None:
            try:
                self._gain += self._kernel(self._ws, q, dq_prev, dq)
                return
            except (TypeError, ValueError, BufferError):  # not C-contiguous float64 buffers
                q, dq_prev, dq = (np.ascontiguousarray(v, dtype=float) for v in (q, dq_prev, dq))
                self._gain += self._kernel(self._ws, q, dq_prev, dq)
                return
        dq_prev_l = [float(v) for v in dq_prev]
        inv_dt = self._inv_dt
        self.add_row([float(v) for v in q], dq_prev_l, [(float(b) - a) * inv_dt for a, b in zip(dq_prev_l, dq)])

    def add_row(self, q, dq, ddq) -> None:
        """One control step's regressor row (state at its start, mean acceleration over it)."""
        A = self._sqrt_w * self._rows(q, dq, ddq)
        L = self.L
        R = np.linalg.qr(np.concatenate((L.T, A)), mode="r")  # R^T R = L L^T + A^T A
        d = np.diagonal(R).copy()
        R[d < 0] *= -1.0  # a positive diagonal, as the Givens rotations keep it
        gain = 2.0 * float(np.log(np.abs(d) / np.diagonal(L)).sum())
        L[...] = R.T
        if self._ws is not None:
            self._ws[HEADER["k"]] += 1.0
            k = int(self._ws[HEADER["k"]])
        else:
            k = self._k = self._k + 1
        delta = self.prior
        for m in self._mu:
            gain -= math.log((delta + k * m) / (delta + (k - 1) * m))
        self._gain += gain

    def reward(self, q, dq, terminated: bool):
        info = self._gain * self.scale
        self._gain = 0.0
        pen = 0.0
        x = [*q, *dq]
        if self.limit_penalty and not (all(map(_le, self._state_lo, x)) and all(map(_le, x, self._state_hi))):
            for v, w, lo, hi, vm in zip(q, dq, self._lower_l, self._upper_l, self._vel_l):
                if v > hi:
                    pen += ((v - hi) * 2.0) ** 2  # / 0.5 rad
                elif v < lo:
                    pen += ((lo - v) * 2.0) ** 2
                a = abs(w)
                if a > vm:
                    pen += ((a - vm) / vm) ** 2
            pen *= self.limit_penalty
        terms = {"information": info, "limits": -pen}
        r = info - pen
        if terminated:
            terms["termination"] = -self.termination_penalty
            r -= self.termination_penalty
        return r, terms


def _robot_supported(robot, index) -> bool:
    return (index is not None and hasattr(robot, "n_per_joint") and hasattr(robot, "_R0")
            and not getattr(robot, "rotor_inertia", False) and not getattr(robot, "coulomb_offset", False))


def _row_function(model, n: int, sign_eps: float):
    """``rows(q, dq, ddq) -> (n, N_b)`` for one state given as lists: the compiled regressor
    kernel on a base-parameter model of a robot when it is built, ``model.regressor`` otherwise."""
    from dynid_env.model import compiled_regressor

    robot, index = getattr(model, "model", None), getattr(model, "index", None)
    if compiled_regressor.enabled() and _robot_supported(robot, index):
        buf = np.zeros((3, 1, n))
        q_a, dq_a, ddq_a = buf[0], buf[1], buf[2]
        flat = buf.reshape(-1)
        index = np.asarray(index)
        run = compiled_regressor.compiled_regressor

        def rows(q, dq, ddq):
            flat[:] = [*q, *dq, *ddq]
            return run(robot, q_a, dq_a, ddq_a, sign_eps=sign_eps)[0].take(index, axis=1)

        return rows

    def rows(q, dq, ddq):
        return model.regressor(np.array([q], float), np.array([dq], float), np.array([ddq], float),
                               sign_eps=sign_eps)[0]

    return rows
