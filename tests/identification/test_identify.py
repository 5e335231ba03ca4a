"""identify() end to end on synthetic recordings: estimates, honest uncertainties, JSON round trip."""

import json

import numpy as np
import pytest

from dynid_env.errors import InfeasibleError, InputError, RecordingError
from dynid_env.identification.identify import IdentificationResult, identify
from dynid_env.validation.torque_validation import validate_model
from dynid_env.identification.noise import characterise_noise
from dynid_env.processing.pipeline import ProcessingSettings

from identification_helpers import SIGMA2, paper_model, synthetic

PAPER = ProcessingSettings(period=20.0, skip_periods=1, cutoff_hz=5.0, filter_order=2, derivative="reference")


@pytest.fixture(scope="module")
def pm():
    return paper_model()


@pytest.fixture(scope="module")
def rec(pm):
    return synthetic(seed=0, periods=4, model=pm)[0]


def test_wls_within_three_sigma_and_settings_recorded(pm, rec, tmp_path):
    res = identify(rec, pm, PAPER, "wls", sigma2=SIGMA2)
    assert res.n_periods == 3 and res.n_samples == 2000
    assert np.all(np.abs(res.z_scores()) < 3.5), res.z_scores()
    # averaging 3 periods divides the raw variance by 3; filtering removes more noise still
    assert np.all(res.sigma2 < SIGMA2 / 3)
    path = res.save_json(tmp_path / "r.json")
    back = IdentificationResult.load_json(path)
    np.testing.assert_allclose(back.theta, res.theta)
    np.testing.assert_allclose(back.cov, res.cov)
    assert back.processing == PAPER and back.model["kind"] == "paper"
    d = json.loads(path.read_text())
    assert set(d) >= {"theta", "cov", "rel_std", "processing", "sigma2", "param_names", "estimator"}


def test_reported_std_matches_scatter_over_seeds(pm):
    # 30 noise seeds on the same trajectory: the scatter of the estimates matches the
    # reported std (filtering + averaging keep the white-noise covariance honest) to
    # within the sampling error of a 30-sample std (~13 %), here allowed 35 %.
    ests, stds = [], []
    for s in range(30):
        r, _ = synthetic(seed=100 + s, periods=3, model=pm)
        res = identify(r, pm, PAPER, "wls", sigma2=SIGMA2)
        ests.append(res.theta)
        stds.append(res.std)
    ratio = np.std(ests, axis=0, ddof=1) / np.mean(stds, axis=0)
    assert np.all((ratio > 0.65) & (ratio < 1.35)), ratio


def test_noise_characterisation_recovers_sigma(pm):
    r, _ = synthetic(seed=5, periods=2, model=pm)
    nc = characterise_noise(r, pm)
    # 4000 raw samples: relative std of a variance estimate sqrt(2/4000) = 2.2 %
    np.testing.assert_allclose(nc.sigma2, SIGMA2, rtol=0.08)


def test_validation_rms_equals_sensor_noise(pm, rec):
    res = identify(rec, pm, PAPER, "wls", sigma2=SIGMA2)
    other, _ = synthetic(seed=9, periods=2, traj_seed=7, model=pm)
    v = validate_model(pm, res.theta, other)
    np.testing.assert_allclose(v.rms, np.sqrt(SIGMA2), rtol=0.05)


def test_all_estimators_agree_on_this_data(pm, rec):
    wls = identify(rec, pm, PAPER, "wls", sigma2=SIGMA2)
    rls = identify(rec, pm, PAPER, "rls", sigma2=SIGMA2)
    np.testing.assert_allclose(rls.theta, wls.theta, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(rls.cov, wls.cov, rtol=1e-3, atol=1e-12)
    ols = identify(rec, pm, PAPER, "ols", sigma2=SIGMA2)
    assert np.all(np.diag(ols.cov) >= np.diag(wls.cov) * (1 - 1e-9))


def test_constrained_wls_bounds_and_infeasible(pm, rec):
    truth = pm.theta
    res = identify(rec, pm, PAPER, "cwls", sigma2=SIGMA2,
                   estimator_options={"bounds": {"p6": (0.069, 0.071)}})
    assert 0.069 - 1e-9 <= res.theta[5] <= 0.071 + 1e-9
    assert abs(res.theta[5] - truth[5]) < abs(identify(rec, pm, PAPER, "wls", sigma2=SIGMA2).theta[5] - truth[5]) + 1e-3
    with pytest.raises(InfeasibleError, match="p6"):
        identify(rec, pm, PAPER, "cwls", sigma2=SIGMA2,
                 estimator_options={"A": [[0, 0, 0, 0, 0, 1.0, 0, 0, 0]], "ub": [-1.0], "nonnegative": ["p6"]})


def test_unknown_estimator_and_bad_sigma(pm, rec):
    from dynid_env.errors import UnknownPluginError

    with pytest.raises(UnknownPluginError, match="wls"):
        identify(rec, pm, PAPER, "wlss")
    with pytest.raises(InputError, match="sigma2"):
        identify(rec, pm, PAPER, "wls", sigma2=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="positive"):
        identify(rec, pm, PAPER, "wls", sigma2=[1.0, -2.0])


def test_recording_with_nan_is_rejected(pm, rec):
    from dynid_env.experiment.recording import Recording

    tau = rec.tau_measured.copy()
    tau[17, 1] = np.nan
    with pytest.raises((InputError, RecordingError), match="17"):
        bad = Recording(t=rec.t, q=rec.q, tau_measured=tau, q_ref=rec.q_ref, dq_ref=rec.dq_ref, ddq_ref=rec.ddq_ref,
                        period_boundaries=rec.period_boundaries)
        identify(bad, pm, PAPER, "wls")


def test_parallel_filtering_removes_the_coulomb_smearing_bias(pm):
    # Noise-free data: filtering the torque but not the sgn(dq) columns biases the
    # friction terms by 5-18 %; filtering the regressor the same way is exact.
    clean, _ = synthetic(seed=0, periods=3, model=pm, noise_std=[0.0, 0.0])
    truth = pm.theta
    exact = identify(clean, pm, PAPER, "wls", sigma2=SIGMA2)
    np.testing.assert_allclose(exact.theta, truth, rtol=1e-3)
    naive = ProcessingSettings.from_dict({**PAPER.to_dict(), "filter_regressor": False})
    biased = identify(clean, pm, naive, "wls", sigma2=SIGMA2)
    assert np.max(np.abs(biased.theta[5:] - truth[5:]) / truth[5:]) > 0.05


def test_standard_parameters_are_rejected_with_the_regrouping_named(rec):
    from dynid_env.identification.identify import resolve_model
    from dynid_env.errors import RankDeficientError

    std = resolve_model("planar2", "standard")
    with pytest.raises(RankDeficientError) as info:
        identify(rec, std, PAPER, "wls", sigma2=SIGMA2)
    msg = str(info.value)
    # rank 10 = the numerical base set; M1 has no effect; M2 regroups with MX1 (L1 = 0.3) and ZZ1 (L1^2)
    assert "rank 10 < 24" in msg and "M1" in msg
    assert "+1*M2 -0.3*MX1 -0.09*ZZ1" in msg
