r"""Extended Kalman filter on the state-space robot model, parameters in the state.

Two formulations (hyperparameter ``torque``):

``torque="input"`` -- the classical EKF of the identification literature
(Gautier & Poignet; the paper's reference [13]).  State
:math:`x = (q, \dot q, \theta)` (length ``2 n + N``), input the measured
torque :math:`\tau`, measurement :math:`z = q` (optionally also :math:`\dot q`):

.. math::

    \dot x = \begin{pmatrix} \dot q \\ M(q;\theta)^{-1}\big(\tau - h(q,\dot q;\theta)\big) \\ 0\end{pmatrix},
    \qquad z_k = q_k + v_k .

The forward dynamics come from the linear model's regressor alone (the model
is affine in :math:`\ddot q`): :math:`h = Y(q,\dot q,0)\theta` and column ``i``
of :math:`M` is :math:`Y(q,\dot q,e_i)\theta - h`.  Between samples the state is
integrated by one RK4 step with :math:`\tau` linearly interpolated; the
transition Jacobian is a forward finite difference of that step, evaluated
for all perturbed states in one batched regressor call.

Initialisation (documented because the EKF is sensitive to it, as the paper's
reference [13] notes):

* :math:`q_0, \dot q_0` from the first sample (``dq`` if given, else a finite difference);
* :math:`\theta_0` = ``theta0`` if given, else weighted least squares on the
  first ``init_fraction`` (25 %) of the samples (the usual practice: a rough
  batch estimate, then the filter refines it online);
* parameter prior :math:`P_{0,\theta} = \operatorname{diag}((p0_{rel}|\theta_0| + p0_{abs})^2)`
  plus, for the fitted start, 100x the start window's WLS covariance (a
  parameter the window barely excites may come out near zero; a prior
  proportional to :math:`|\theta_0|` alone would pin it there);
  kinematic states: :math:`r_q`, :math:`100\,r_q/dt^2` (and the jerk scale).

Tuning: measurement variance ``r_q`` (rad², default 1e-10: encoder-grade);
process noise on :math:`\dot q` from the torque noise,
:math:`Q_{\dot q} = dt^2 M^{-1}\Sigma_\tau M^{-T}` with :math:`\Sigma_\tau` the
per-joint torque variances of ``data.Sigma`` (``tau_var`` if Sigma is None),
plus ``q_floor`` on every state; the parameters are constant (``q_theta = 0``)
unless a random walk is requested.

Coulomb friction uses :math:`\tanh(\dot q/\epsilon)` with ``sign_eps`` so that
finite-difference Jacobians stay meaningful at velocity reversals.

*Limitation, measured*: the measured torque is an **input** here, so its noise
is an errors-in-variables term correlated with the input; the filter then
attenuates :math:`M^{-1}` and over-estimates the inertia parameters.  On the
planar2 arm with the paper's noise (2.25 N m on joint 1, i.e. larger than the
inertial torques), PyBullet, 15 averaged periods: ``p1`` at z = 12.7, ``p3``
at 4.7, the rest within 1.2.  Use it on low-noise torques.

``torque="measurement"`` (default) -- the torque sensor is treated as what it
is, a noisy **measurement**.  State :math:`x = (q, \dot q, \ddot q, \theta)`
with a constant-acceleration kinematic model driven by white jerk
(``jerk_std``, rad/s³), measurement

.. math:: z_k = \begin{pmatrix} q_k \\ \tau_k\end{pmatrix}
          = \begin{pmatrix} q \\ Y(q, \dot q, \ddot q)\,\theta\end{pmatrix}
          + \begin{pmatrix} v_q \\ v_\tau\end{pmatrix},
   \qquad R = \operatorname{diag}(r_q, \Sigma_\tau),

the inverse dynamic model evaluated on the filtered state (bilinear in state
and parameters, hence an EKF; Jacobian: :math:`\partial\tau/\partial\theta = Y`,
the state part by finite differences in one batched regressor call).  The
noise is independent of the state, so there is no errors-in-variables bias.
When the data carry processed kinematics (``dq``, ``ddq``), the torque model is
expanded about them, :math:`\tau_k = (W_k + \sum_i \partial Y/\partial x_i\,(x_i - x^p_{k,i}))\theta`,
with :math:`W_k` the data's own regressor row: the filter then models the
torque it is actually given, and the Coulomb regime comes from the processed
velocity (sgn has zero derivative almost everywhere; the finite differences
step velocities away from zero).
Initialisation as above, plus :math:`\ddot q_0` from ``data.ddq`` (or zero).

Calibration, measured on the planar2 paper model with the paper's noise, 8
seeds each: with 3 or 15 averaged periods, the torque 5 Hz-filtered or not,
rms z-scores 0.6-1.4 and max |z| 2.6.  What made the difference was the
parameter prior (see the initialisation above): a prior proportional to
:math:`|\theta_0|` alone gave outliers of 5-80 std on poorly excited friction
terms.
"""

from __future__ import annotations

import time

import numpy as np

from dynid_env.errors import ConvergenceError, InputError
from dynid_env.plugins.estimator import Estimator

from dynid_env.estimators._weighted_lstsq import weighted_lstsq

__all__ = ["ExtendedKalmanFilter"]


class ExtendedKalmanFilter(Estimator):
    """EKF parameter estimator (filterpy) with state ``(q, dq, theta)``; see the module docstring.

    Parameters
    ----------
    theta0 : array_like or None
        Initial parameters; None = WLS on the first ``init_fraction`` of the samples.
    init_fraction : float, default 0.25
        Share of the samples for the initial fit (WLS with the data's torque variances).
    p0_rel, p0_abs : float, default 1.0, 1e-3
        Initial parameter std = ``p0_rel * |theta0| + p0_abs``.
    r_q : float, default 1e-10
        Position measurement variance (rad²).
    measure_velocity : bool, default False
        Also measure ``dq`` (variance ``r_dq``) when ``data.dq`` is present.
    r_dq : float, default 1e-6
    tau_var : float or array_like, default 1e-4
        Torque noise variances per joint when ``data.Sigma`` is None.
    q_floor : float, default 1e-14
        Process-noise floor on every state (keeps P positive).
    q_theta : float, default 0.0
        Parameter random-walk variance per step (0 = constant parameters).
    sign_eps : float, default 1e-3
        Smoothing of sign(dq) in Coulomb columns (rad/s).
    keep_history : bool, default True
        Store ``theta_history_`` and ``std_history_`` (M, N).
    torque : {"measurement", "input"}, default "measurement"
        Formulation (see the module docstring).
    jerk_std : float or None, default None
        Std of the white jerk driving the kinematic model (rad/s³), ``torque="measurement"`` only.
        None: the RMS jerk of ``data.ddq`` (``diff(ddq)/dt``), i.e. of the excitation itself
        (5 rad/s³ if ``ddq`` is absent).  Much larger values let the state follow position
        noise and bias the inertia terms; measured on PyBullet planar2: 5 fine, 20 biased.
    """

    name = "ekf"
    needs_time_series = True
    # Coulomb friction jumps at velocity reversals; the filtered velocity crosses
    # zero a sample or so off the true one (and "input" mode interpolates the
    # jumping torque inside an RK4 step), so even noise-free data leave a few-%
    # error on the friction terms of the checker's fast-reversing pendulum
    # (measured: 2.6 % FV, 3.9 % FC at 100 Hz); inertial/gravity terms < 0.2 %.
    recovery_rtol = 5e-2
    # The filter's parameter covariance P is an upper bound here: on the conformance check's
    # noisy two-joint Monte Carlo the empirical std of the estimates is 0.07-0.09 of the
    # reported std (the kinematic process noise keeps P wide); it is never overconfident.
    std_calibration = "conservative"
    _defaults = {"theta0": None, "init_fraction": 0.25, "p0_rel": 1.0, "p0_abs": 1e-3, "r_q": 1e-10,
                 "measure_velocity": False, "r_dq": 1e-6, "tau_var": 1e-4, "q_floor": 1e-14,
                 "q_theta": 0.0, "sign_eps": 1e-3, "keep_history": True, "torque": "measurement",
                 "jerk_std": None}

    # -- dynamics ----------------------------------------------------------------------
    def _accel(self, model, q, dq, theta, tau):
        """Forward dynamics for a batch: q, dq, tau (B, n), theta (B, N) -> ddq (B, n), M (B, n, n)."""
        B, n = q.shape
        qq = np.repeat(q, n + 1, axis=0)
        dd = np.repeat(dq, n + 1, axis=0)
        acc = np.tile(np.vstack([np.zeros(n), np.eye(n)]), (B, 1))
        Y = model.regressor(qq, dd, acc, sign_eps=self.sign_eps).reshape(B, n + 1, n, -1)
        out = np.einsum("bkjp,bp->bkj", Y, theta)
        h = out[:, 0, :]
        M = np.transpose(out[:, 1:, :] - h[:, None, :], (0, 2, 1))  # column i = M e_i
        try:
            ddq = np.linalg.solve(M, (tau - h)[..., None])[..., 0]
        except np.linalg.LinAlgError:
            raise ConvergenceError(
                "ekf: the inertia matrix M(q; theta) became singular; the parameter estimate diverged. "
                "Give a better theta0, a smaller p0_rel, or a larger r_q"
            ) from None
        return ddq, M

    def _step(self, model, X, tau0, tau1, dt, n):
        """One RK4 step for a batch of states X (B, 2n+N)."""
        th = X[:, 2 * n:]

        def f(Z, tau):
            ddq, _ = self._accel(model, Z[:, :n], Z[:, n:2 * n], th, tau)
            return np.hstack([Z[:, n:2 * n], ddq])

        Z = X[:, :2 * n]
        tm = 0.5 * (tau0 + tau1)
        k1 = f(Z, tau0)
        k2 = f(Z + 0.5 * dt * k1, tm)
        k3 = f(Z + 0.5 * dt * k2, tm)
        k4 = f(Z + dt * k3, tau1)
        Zn = Z + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return np.hstack([Zn, th])

    # -- fit -----------------------------------------------------------------------------
    def _fit(self, data) -> None:
        if self.torque not in ("measurement", "input"):
            raise InputError(f"ekf: torque must be 'measurement' or 'input', got {self.torque!r}")
        self.__dict__.pop("_ekf", None)
        theta0, tau_var, P0 = self._initial(data)
        if self.torque == "input":
            self._fit_input(data, theta0, tau_var, P0)
        else:
            self._fit_measurement(data, theta0, tau_var, P0)

    def partial_fit(self, data) -> "ExtendedKalmanFilter":
        """Continue filtering with the samples of ``data`` (taken to follow the last ones); return ``self``.

        The first call initialises as :meth:`fit` does; later calls keep the
        state, its covariance and the tuning (``torque="measurement"`` only).
        """
        data = self._check_data(data)
        if self.torque != "measurement":
            raise InputError("ekf: partial_fit needs torque='measurement' (the default)")
        if not hasattr(self, "_ekf"):
            self._fit(data)
        else:
            if data.n_params != self._ekf.dim_x - 3 * data.n_dof:
                raise InputError(f"ekf: partial_fit got {data.n_params} parameters, the state has "
                                 f"{self._ekf.dim_x - 3 * data.n_dof}")
            _, tau_var = self._noise(data)
            self._fit_measurement(data, None, tau_var, None, resume=True)
        self.param_names_ = data.param_names
        self.n_dof_ = data.n_dof
        return self

    def _noise(self, data):
        n = data.n_dof
        if data.t.size < 3:
            raise InputError(f"ekf: needs at least 3 samples, got {data.t.size}")
        if data.Sigma is not None:
            S = data.Sigma
            tau_var = (S if S.ndim == 1 else np.diag(S))[:n]
        else:
            tau_var = np.broadcast_to(np.asarray(self.tau_var, dtype=float), (n,))
        return n, np.asarray(tau_var, dtype=float)

    def _initial(self, data):
        n, tau_var = self._noise(data)
        N = data.n_params
        if not 0 < float(self.init_fraction) <= 1:
            raise InputError(f"ekf: init_fraction must be in (0, 1], got {self.init_fraction!r}")
        if self.theta0 is None:
            k = max(int(np.ceil(self.init_fraction * data.n_samples)), int(np.ceil(3 * N / n)))
            sig = np.tile(tau_var, k)
            theta0, cov0 = weighted_lstsq(data.W[: k * n], data.tau[: k * n], sig, data.param_names,
                                          "ekf (initial fit)")
            # The prior must cover the start's own error: a parameter the first window
            # barely excites may come out near 0, and a prior of p0_rel*|theta0| would
            # then pin it there.  So: the window's WLS covariance, inflated 100x.
            P0 = np.diag((float(self.p0_rel) * np.abs(theta0) + float(self.p0_abs)) ** 2) + 100.0 * cov0
        else:
            theta0 = np.asarray(self.theta0, dtype=float)
            if theta0.shape != (N,):
                raise InputError(f"ekf: expected theta0 of shape ({N},), got {theta0.shape}")
            P0 = np.diag((float(self.p0_rel) * np.abs(theta0) + float(self.p0_abs)) ** 2)
        return theta0, tau_var, P0

    def _fit_measurement(self, data, theta0, tau_var, P0, *, resume: bool = False) -> None:
        from filterpy.kalman import ExtendedKalmanFilter as _EKF

        model, n, N = data.model, data.n_dof, data.n_params
        t, q, tau = data.t, data.q, data.tau_samples
        dts = np.diff(t)
        dt_nom = float(np.median(dts))
        dq0 = data.dq[0] if data.dq is not None else (q[1] - q[0]) / dts[0]
        ddq0 = data.ddq[0] if data.ddq is not None else np.zeros(n)
        use_dq = bool(self.measure_velocity) and data.dq is not None
        # With processed kinematics, the torque model is expanded about them:
        # tau = (W_k + sum_i dY_k/dx_i (x_i - xp_i)) theta.  W_k is the data's own
        # regressor row (parallel-filtered like the torque, Coulomb regime from the
        # processed velocity: sgn has zero derivative almost everywhere), so the
        # filter models the torque it is given and never sees sgn flip at a
        # velocity reversal its state places a sample early or late.
        expand = data.dq is not None and data.ddq is not None
        if expand:
            xp = np.hstack([q, data.dq, data.ddq])
            hk = 1e-6 * (1.0 + np.abs(xp))
            # Step velocities away from zero so sgn(dq) keeps its regime (its derivative is 0 a.e.).
            hk[:, n:2 * n] *= np.where(data.dq < 0, -1.0, 1.0)
            rows = np.repeat(xp, 3 * n + 1, axis=0).reshape(t.size, 3 * n + 1, 3 * n)
            rows[:, 1:, :] += hk[:, None, :] * np.eye(3 * n)[None]
            rows = rows.reshape(-1, 3 * n)
            Yall = model.regressor(rows[:, :n], rows[:, n:2 * n], rows[:, 2 * n:], sign_eps=0.0)
            Yall = Yall.reshape(t.size, 3 * n + 1, n, N)
            dY = (Yall[:, 1:] - Yall[:, :1]) / hk[:, :, None, None]  # (M, 3n, n, N)
            W3 = data.W.reshape(t.size, n, N)
        nk, nx = 3 * n, 3 * n + N
        nz = 3 * n if use_dq else 2 * n
        if resume:
            ekf = self._ekf
            if ekf.dim_z != nz:
                raise InputError("ekf: partial_fit data must carry the same measurements as before (dq or not)")
            theta0 = self.theta0_
        else:
            ekf = _EKF(dim_x=nx, dim_z=nz)
            ekf.x = np.concatenate([q[0], dq0, ddq0, theta0])[:, None]
        if resume:
            jerk_std = self.jerk_std_
        elif self.jerk_std is not None:
            jerk_std = float(self.jerk_std)
        elif data.ddq is not None:
            jerk_std = float(np.sqrt(np.mean((np.diff(data.ddq, axis=0) / dts[:, None]) ** 2)))
        else:
            jerk_std = 5.0
        if not jerk_std > 0:
            raise InputError(f"ekf: jerk_std must be positive, got {jerk_std!r}")
        self.jerk_std_ = jerk_std
        jerk2 = jerk_std**2
        if not resume:
            ekf.P = np.zeros((nx, nx))
            ekf.P[:nk, :nk] = np.diag(np.concatenate([np.full(n, self.r_q), np.full(n, jerk2 * dt_nom**2),
                                                      np.full(n, jerk2)]))
            ekf.P[nk:, nk:] = P0
        # Measurements are whitened (divided by their std) so that S = H P H^T + I is
        # well conditioned for filterpy's explicit inverse (rad and N m differ by 1e5).
        r_std = np.sqrt(np.concatenate([np.full(n, self.r_q)] + ([np.full(n, self.r_dq)] if use_dq else [])
                                       + [tau_var]))
        ekf.R = np.eye(nz)
        eye_n = np.eye(n)

        def kinematics(dt):
            F = np.eye(nx)
            F[:n, n:2 * n] = dt * eye_n
            F[:n, 2 * n:3 * n] = 0.5 * dt**2 * eye_n
            F[n:2 * n, 2 * n:3 * n] = dt * eye_n
            Q = self.q_floor * np.eye(nx)
            blk = jerk2 * np.array([[dt**5 / 20, dt**4 / 8, dt**3 / 6], [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                                    [dt**3 / 6, dt**2 / 2, dt]])
            Q[:nk, :nk] += np.kron(blk, eye_n)
            if self.q_theta:
                Q[nk:, nk:] += float(self.q_theta) * np.eye(N)
            return F, Q

        def measure(x, k):
            """h(x) and its Jacobian H (nz, nx) at sample k."""
            kin, th = x[:nk], x[nk:]
            if expand:
                Y0 = W3[k] + np.einsum("i,ijp->jp", kin - xp[k], dY[k])
                tau0 = Y0 @ th
                dtau = dY[k] @ th  # (3n, n)
                Ytheta = Y0
            else:
                h = 1e-6 * (1.0 + np.abs(kin))
                K = np.vstack([kin, kin + np.diag(h)])
                Y = model.regressor(K[:, :n], K[:, n:2 * n], K[:, 2 * n:], sign_eps=self.sign_eps)
                tau_all = Y @ th
                tau0, dtau, Ytheta = tau_all[0], (tau_all[1:] - tau_all[0]) / h[:, None], Y[0]
            Hm = np.zeros((nz, nx))
            Hm[:n, :n] = eye_n
            m0 = n
            if use_dq:
                Hm[n:2 * n, n:2 * n] = eye_n
                m0 = 2 * n
            Hm[m0:, :nk] = dtau.T
            Hm[m0:, nk:] = Ytheta
            z = [kin[:n]] + ([kin[n:2 * n]] if use_dq else []) + [tau0]
            return np.concatenate(z) / r_std, Hm / r_std[:, None]

        cache = {}

        def hjac(x, k):
            cache["z"], cache["H"] = measure(x[:, 0], k)
            return cache["H"]

        def hx(_x):
            return cache["z"][:, None]

        M_s = t.size
        hist = np.empty((M_s, N)) if self.keep_history else None
        shist = np.empty((M_s, N)) if self.keep_history else None
        start = time.perf_counter()
        for k in range(M_s):
            if k > 0 or resume:
                # A resumed batch continues one nominal step after the previous one.
                F, Q = kinematics(dts[k - 1] if k > 0 else self._dt_last)
                ekf.F, ekf.Q = F, Q
                ekf.predict()  # the kinematic model is linear: filterpy's x = F x is exact here
            zk = [q[k]] + ([data.dq[k]] if use_dq else []) + [tau[k]]
            ekf.update((np.concatenate(zk) / r_std)[:, None], hjac, hx, args=(k,))
            if not np.all(np.isfinite(ekf.x)):
                raise ConvergenceError(f"ekf: the state became non-finite at sample {k}; tune theta0 / p0_rel / jerk_std")
            if hist is not None:
                hist[k] = ekf.x[nk:, 0]
                shist[k] = np.sqrt(np.clip(np.diag(ekf.P)[nk:], 0, None))
        elapsed = time.perf_counter() - start
        self.run_time_ = self.run_time_ + elapsed if resume else elapsed
        self.theta0_ = theta0
        if hist is not None:
            if resume and hasattr(self, "theta_history_"):
                hist, shist = np.vstack([self.theta_history_, hist]), np.vstack([self.std_history_, shist])
            self.theta_history_, self.std_history_ = hist, shist
        self.state_ = ekf.x[:nk, 0].copy()
        self._ekf, self._dt_last = ekf, dt_nom
        self._finish(data, ekf.x[nk:, 0].copy(), ekf.P[nk:, nk:].copy())

    def _fit_input(self, data, theta0, tau_var, P0) -> None:
        from filterpy.kalman import ExtendedKalmanFilter as _EKF

        model, n, N = data.model, data.n_dof, data.n_params
        t, q, tau = data.t, data.q, data.tau_samples
        M_s = t.size
        dts = np.diff(t)
        dt_nom = float(np.median(dts))
        dq0 = data.dq[0] if data.dq is not None else (q[1] - q[0]) / dts[0]
        use_dq = bool(self.measure_velocity) and data.dq is not None
        nz = 2 * n if use_dq else n
        nx = 2 * n + N

        ekf = _EKF(dim_x=nx, dim_z=nz)
        ekf.x = np.concatenate([q[0], dq0, theta0])[:, None]
        ekf.P = np.zeros((nx, nx))
        ekf.P[:2 * n, :2 * n] = np.diag(np.concatenate([np.full(n, self.r_q), np.full(n, 100 * self.r_q / dt_nom**2)]))
        ekf.P[2 * n:, 2 * n:] = P0
        p_std = np.sqrt(np.diag(P0))
        ekf.R = np.diag(np.concatenate([np.full(n, self.r_q)] + ([np.full(n, self.r_dq)] if use_dq else [])))
        H = np.zeros((nz, nx))
        H[:nz, :nz] = np.eye(nz)

        def hjac(_x):
            return H

        def hx(x):
            return H @ x

        hist = np.empty((M_s, N)) if self.keep_history else None
        shist = np.empty((M_s, N)) if self.keep_history else None
        if hist is not None:
            hist[0], shist[0] = theta0, p_std
        start = time.perf_counter()
        eye = np.eye(nx)
        for k in range(1, M_s):
            dt = dts[k - 1]
            x = ekf.x[:, 0]
            h = 1e-6 * (1.0 + np.abs(x))
            X = np.vstack([x, x + np.diag(h)])
            Xn = self._step(model, X, np.tile(tau[k - 1], (nx + 1, 1)), np.tile(tau[k], (nx + 1, 1)), dt, n)
            if not np.all(np.isfinite(Xn)):
                raise ConvergenceError(f"ekf: the state became non-finite at sample {k}; tune theta0 / p0_rel / r_q")
            ekf.F = ((Xn[1:] - Xn[0]) / h[:, None]).T
            _, Mq = self._accel(model, x[None, :n], x[None, n:2 * n], x[None, 2 * n:], tau[k][None])
            Minv = np.linalg.inv(Mq[0])
            Q = self.q_floor * eye
            Q[n:2 * n, n:2 * n] += dt**2 * (Minv * tau_var) @ Minv.T
            if self.q_theta:
                Q[2 * n:, 2 * n:] += float(self.q_theta) * np.eye(N)
            ekf.Q = Q
            # filterpy's predict() propagates x linearly; set the nonlinear RK4 result instead.
            ekf.predict_x = lambda u=0, _x=Xn[0]: setattr(ekf, "x", _x[:, None].copy())
            ekf.predict()
            z = np.concatenate([q[k], data.dq[k]]) if use_dq else q[k]
            ekf.update(z[:, None], hjac, hx)
            if hist is not None:
                hist[k] = ekf.x[2 * n:, 0]
                shist[k] = np.sqrt(np.clip(np.diag(ekf.P)[2 * n:], 0, None))
        self.run_time_ = time.perf_counter() - start
        self.theta0_ = theta0
        if hist is not None:
            self.theta_history_, self.std_history_ = hist, shist
        self.state_ = ekf.x[:2 * n, 0].copy()
        self._finish(data, ekf.x[2 * n:, 0].copy(), ekf.P[2 * n:, 2 * n:].copy())
