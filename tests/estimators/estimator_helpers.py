"""Fixtures: the paper's 2-DOF 9-parameter model, written here independently of dynid_env."""

from __future__ import annotations

import numpy as np
from dynid_env.plugins.estimator import IdentificationData

PAPER_SIGMA2 = np.array([5.0832, 0.0499])
# Plausible base parameters p1..p9 (magnitudes of the paper's Table 4).
P_TRUE = np.array([0.11, 0.0126, 0.033, 4.05, 1.26, 0.074, 0.25, 0.026, 0.093])


class PaperPlanar2:
    """tau = F(q, dq, ddq) p with the paper's p = [p1..p9] (section 4.1, row 1 col 3 = ddq2)."""

    n_dof = 2
    param_names = ("p1", "p2", "p3", "p4", "p5", "FV1", "FC1", "FV2", "FC2")
    n_params = 9

    def regressor(self, q, dq, ddq, *, sign_eps=0.0):
        q, dq, ddq = (np.atleast_2d(np.asarray(x)) for x in (q, dq, ddq))
        c2, s2 = np.cos(q[:, 1]), np.sin(q[:, 1])
        s1, s12 = np.sin(q[:, 0]), np.sin(q[:, 0] + q[:, 1])
        sg = np.tanh(dq / sign_eps) if sign_eps > 0 else np.sign(dq)
        Y = np.zeros(q.shape[:1] + (2, 9), dtype=np.result_type(q, dq, ddq, float))
        Y[:, 0, 0] = ddq[:, 0]
        Y[:, 0, 1] = c2 * (2 * ddq[:, 0] + ddq[:, 1]) - s2 * (2 * dq[:, 0] * dq[:, 1] + dq[:, 1] ** 2)
        Y[:, 0, 2] = ddq[:, 1]
        Y[:, 0, 3] = s1
        Y[:, 0, 4] = s12
        Y[:, 0, 5] = dq[:, 0]
        Y[:, 0, 6] = sg[:, 0]
        Y[:, 1, 1] = c2 * ddq[:, 0] + s2 * dq[:, 0] ** 2
        Y[:, 1, 2] = ddq[:, 0] + ddq[:, 1]
        Y[:, 1, 4] = s12
        Y[:, 1, 7] = dq[:, 1]
        Y[:, 1, 8] = sg[:, 1]
        return Y

    def inverse_dynamics(self, q, dq, ddq, theta):
        return self.regressor(q, dq, ddq) @ np.asarray(theta)


def fourier_motion(t, seed=3, n_harm=5, period=20.0, scale=0.35):
    """A seeded 5-harmonic Fourier motion (an 'F4-style' excitation, not optimised)."""
    rng = np.random.default_rng(seed)
    w = 2 * np.pi / period
    a = rng.normal(size=(2, n_harm)) * scale
    b = rng.normal(size=(2, n_harm)) * scale
    ell = np.arange(1, n_harm + 1)
    wt = w * ell[None, :] * t[:, None]
    q = (np.sin(wt) @ (a / (w * ell)).T) - (np.cos(wt) @ (b / (w * ell)).T)
    dq = np.cos(wt) @ a.T + np.sin(wt) @ b.T
    ddq = -(np.sin(wt) * w * ell) @ a.T + (np.cos(wt) * w * ell) @ b.T
    return q, dq, ddq


def make_data(model, *, seed=0, n_samples=2000, sigma2=PAPER_SIGMA2, noise=True, with_sigma=True):
    t = np.arange(n_samples) * 0.01
    q, dq, ddq = fourier_motion(t)
    Y = model.regressor(q, dq, ddq)
    tau = Y @ P_TRUE
    if noise:
        tau = tau + np.random.default_rng(seed).normal(size=tau.shape) * np.sqrt(sigma2)
    Sigma = np.tile(sigma2, n_samples) if with_sigma else None
    return IdentificationData(W=Y.reshape(-1, 9), tau=tau.reshape(-1), Sigma=Sigma, param_names=model.param_names,
                              n_dof=2, model=model, t=t, q=q, dq=dq, ddq=ddq, tau_samples=tau)
