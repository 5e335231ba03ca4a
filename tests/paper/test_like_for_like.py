"""The like-for-like helpers: the filter's noise gain, the noise-only RMS, the paper's recipe, the abstract."""

import numpy as np
import pytest

from dynid_env import paper_setup
from dynid_env.errors import DynIdError
from dynid_env.identification.identify import resolve_model
from dynid_env.model.robots import load_robot
from dynid_env.paper.identification_study import PAPER_TABLE4, PAPER_TABLE6, random_trajectory, simulate_recording
from dynid_env.paper.like_for_like import (PAPER_ABSTRACT, abstract_statistics, filter_noise_gain, noise_only_rms,
                                           recipe_covariance, relative_std, rms_sampling_spread)
from dynid_env.processing.pipeline import ProcessingSettings, lowpass, process_recording
from dynid_env.validation.torque_validation import validate_model


def test_filter_noise_gain_is_what_the_pipeline_filter_does_to_white_noise():
    g = filter_noise_gain(100.0, 5.0, 2, 2000)
    assert g == pytest.approx(3 * np.pi * 5.0 / (4 * np.sqrt(2) * 100.0), rel=1e-3)  # the analogue value
    x = np.random.default_rng(0).normal(size=(2000, 300))
    assert np.var(lowpass(x, 100.0, 5.0, 2, periodic=True)) / np.var(x) == pytest.approx(g, rel=0.02)


def test_noise_only_rms_and_its_sampling_spread_on_simulated_processed_noise():
    """Over 12 seeded recordings of the exact model plus the paper's sensor noise, the processed RMS
    of the truth's residual averages sqrt(g sigma^2 / K) and scatters by rms_sampling_spread."""
    pm = resolve_model(paper_setup.ROBOT, "paper")
    traj = random_trajectory(load_robot(paper_setup.ROBOT).limits, seed=3)
    settings = ProcessingSettings.paper(paper_setup.PERIOD, skip_periods=1)
    std = np.sqrt(paper_setup.SIGMA2)
    expect = noise_only_rms(np.square(std), n_periods=3, gain=filter_noise_gain(100.0, 5.0, 2, 2000))
    ratios = []
    for seed in range(12):
        rec = simulate_recording(traj, periods=4, noise_std=std, seed=seed, source="model", paper_model=pm)
        ratios.append(validate_model(pm, pm.theta, process_recording(rec, settings)).rms / expect)
    ratios = np.array(ratios)
    spread = rms_sampling_spread(100.0, 5.0, 2, 2000)
    assert 0.04 < spread < 0.06
    assert np.all(np.abs(ratios.mean(axis=0) - 1) < 3 * spread / np.sqrt(12))
    assert np.all((ratios.std(axis=0, ddof=1) > 0.5 * spread) & (ratios.std(axis=0, ddof=1) < 1.6 * spread))
    np.testing.assert_allclose(noise_only_rms(paper_setup.SIGMA2), std)


def test_recipe_covariance_is_wls_with_the_post_processing_residual_variance_over_k():
    rng = np.random.default_rng(1)
    W = rng.normal(size=(400, 3))
    r = rng.normal(size=400) * np.tile([2.0, 0.5], 200)
    cov, s2 = recipe_covariance(W, r, 2, 5)
    rr = r.reshape(-1, 2)
    np.testing.assert_allclose(s2, (rr ** 2).sum(axis=0) / (200 - 1.5))
    w = np.tile(5.0 / s2, 200)
    np.testing.assert_allclose(cov, np.linalg.inv(W.T @ np.diag(w) @ W), rtol=1e-10)
    cov_p, s2_p = recipe_covariance(W, None, 2, 15, sigma2_post=(0.0516, 0.0161))
    assert s2_p.tolist() == [0.0516, 0.0161]
    np.testing.assert_allclose(relative_std(cov_p, [1.0, -2.0, 4.0]),
                               100 * np.sqrt(np.diag(cov_p)) / [1.0, 2.0, 4.0])
    with pytest.raises(DynIdError, match="sigma2_post"):
        recipe_covariance(W, None, 2, 15, sigma2_post=(1.0,))


def test_abstract_statistics_recompute_the_papers_abstract_from_its_tables():
    got = abstract_statistics({k: v[-1] for k, v in PAPER_TABLE4.items()}, PAPER_TABLE6["F4"],
                              PAPER_TABLE6["validation"])
    assert got == pytest.approx(PAPER_ABSTRACT, abs=1e-9)
    with pytest.raises(DynIdError, match="F3"):
        abstract_statistics({"F1": 1.0, "F4": 1.0}, [1, 1], [1, 1])
    with pytest.raises(DynIdError, match="filter|cutoff"):
        filter_noise_gain(100.0, 60.0, 2, 100)
