"""Identification quick start: noise model, WLS with honest uncertainties, validation, a custom estimator.

Run: ``python docs/examples/identify_quickstart.py [OUT_DIR]`` (tested by
tests/identification/test_identify_docs_example.py).  Uses recordings of the
planar2 paper model plus Gaussian torque noise, so it runs in seconds; swap
``source="model"`` for ``source="pybullet"`` to simulate the arm instead.
"""

import sys
from pathlib import Path

import numpy as np

from dynid_env.identification.identify import identify, resolve_model
from dynid_env.validation.torque_validation import plot_torques, validate_model
from dynid_env.identification.noise import characterise_noise
from dynid_env.paper.identification_study import random_trajectory, simulate_recording
from dynid_env.processing.pipeline import ProcessingSettings
from dynid_env.model.robots import load_robot
from dynid_env.plugins import PluginHost, hookimpl
from dynid_env.plugins.checks_estimator import check_estimator
from dynid_env.plugins.estimator import Estimator


class RidgeLeastSquares(Estimator):
    """A third-party estimator: ridge-regularised WLS (shows the plugin contract).

    theta = (W' S^-1 W + alpha I)^-1 W' S^-1 tau, with the sandwich covariance
    A^-1 (W' S^-1 W) A^-1; without Sigma the rows get the pooled residual variance.
    """

    name = "ridge"
    sigma_weighted = True  # the conformance check verifies the Sigma^-1 weighting
    _defaults = {"alpha": 1e-9}

    def _fit(self, data):
        W, tau = data.W, data.tau
        if data.Sigma is None:
            theta0 = np.linalg.lstsq(W, tau, rcond=None)[0]
            r = tau - W @ theta0
            S = np.full(data.n_rows, r @ r / max(data.n_rows - data.n_params, 1))
        else:
            S = data.Sigma  # per-row variances (IdentificationData expands per-joint ones)
        WtSi = (W / S[:, None]).T
        info = WtSi @ W
        A_inv = np.linalg.inv(info + self.alpha * np.eye(data.n_params))
        theta = A_inv @ (WtSi @ tau)
        self._finish(data, theta, A_inv @ info @ A_inv)


class MyPlugin:
    @hookimpl
    def dynid_add_estimators(self):
        return [RidgeLeastSquares]


def main(out_dir="identify_quickstart_out"):
    out = Path(out_dir)
    model = resolve_model("planar2", "paper")          # the paper's 9 base parameters p1..p9
    limits = load_robot("planar2").limits
    noise_std = np.sqrt([5.0832, 0.0499])               # the paper's torque noise, as std (N m)

    # 1. Noise model from a random, non-optimised trajectory (paper section 4.2).
    rand = simulate_recording(random_trajectory(limits, seed=1), periods=1, noise_std=noise_std, seed=10,
                              source="model", paper_model=model)
    sigma2 = characterise_noise(rand, model).sigma2
    print("per-joint noise variances:", np.round(sigma2, 4))

    # 2. An excitation run of 4 periods: drop 1, average 3, 5 Hz zero-phase Butterworth.
    run = simulate_recording(random_trajectory(limits, seed=2), periods=4, noise_std=noise_std, seed=11,
                             source="model", paper_model=model)
    settings = ProcessingSettings.paper(period=20.0, skip_periods=1)
    result = identify(run, model, settings, "wls", sigma2=sigma2)
    print(result.table())
    print("z-scores vs the truth:", np.round(result.z_scores(), 2))
    result.save_json(out / "result.json")

    # 3. Validation on another trajectory, from its measured positions (raw samples).
    val = simulate_recording(random_trajectory(limits, seed=3), periods=1, noise_std=noise_std, seed=12,
                             source="model", paper_model=model)
    v = validate_model(model, result.theta, val)
    print("validation RMS per joint (N m):", np.round(v.rms, 4))
    plot_torques(v, out / "validation.png", show_position=True)

    # 4. A custom estimator, registered through the same hook as the built-ins.
    host = PluginHost()
    host.register(MyPlugin(), name="my_plugin")
    check_estimator(host.estimators.get("ridge"))
    ridge = identify(run, model, settings, "ridge", host=host)
    print("ridge vs wls max |difference|:", float(np.max(np.abs(ridge.theta - result.theta))))
    return result, v


if __name__ == "__main__":
    main(*sys.argv[1:])
