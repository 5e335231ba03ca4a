"""The issue's accuracy targets on PyBullet planar2 (slow: ~35 s).

F4 trajectory, the paper's noise as sensor noise, first period dropped, the rest
averaged (8 periods here to keep the suite fast; the 15-period run is in
benchmarks/estimation_accuracy.py): every base parameter within 3 reported std of the truth; the
validation RMS on raw samples of another trajectory within 10 % of the sensor
noise; the EKF on the same data within 3 reported std.
"""

import numpy as np
import pytest

from dynid_env.design.optimizer import design_trajectory
from dynid_env.identification.identify import identify
from dynid_env.validation.torque_validation import validate_model
from dynid_env.paper.identification_study import random_trajectory, simulate_recording
from dynid_env.processing.pipeline import ProcessingSettings

from identification_helpers import SIGMA2, paper_model

pytestmark = pytest.mark.slow
PAPER = ProcessingSettings(period=20.0, skip_periods=1, cutoff_hz=5.0, filter_order=2, derivative="reference")


@pytest.fixture(scope="module")
def setup():
    pm = paper_model()
    f4 = design_trajectory(pm, "F4", options={"omega2": -75.0}, Sigma=SIGMA2, starts=1, seed=0).trajectory
    rec = simulate_recording(f4, periods=8, noise_std=np.sqrt(SIGMA2), seed=3, source="pybullet")
    return pm, rec


def test_wls_within_three_sigma(setup):
    pm, rec = setup
    res = identify(rec, pm, PAPER, "wls", sigma2=SIGMA2)
    assert res.n_periods == 7
    assert np.all(np.abs(res.z_scores()) < 3), res.z_scores()


def test_validation_rms_is_the_sensor_noise(setup):
    pm, rec = setup
    res = identify(rec, pm, PAPER, "wls", sigma2=SIGMA2)
    other = simulate_recording(random_trajectory(pm.limits, seed=11), periods=2, noise_std=np.sqrt(SIGMA2), seed=4,
                               source="pybullet")
    v = validate_model(pm, res.theta, other)
    np.testing.assert_allclose(v.rms, np.sqrt(SIGMA2), rtol=0.10)


def test_ekf_within_three_sigma(setup):
    pm, rec = setup
    res = identify(rec, pm, PAPER, "ekf", sigma2=SIGMA2)
    z = res.z_scores()
    # "well excited": relative std below 25 %
    good = res.rel_std < 25
    assert good.sum() >= 7
    assert np.all(np.abs(z[good]) < 3), z
