"""The physically consistent estimator ('sdp'): consistency, accuracy against WLS, the prior on poor data."""

import sys

import numpy as np
import pytest

from dynid_env.errors import InputError, RankDeficientError, ShapeError
from dynid_env.estimators.physically_consistent import (MissingExtraError, PhysicallyConsistentWLS,
                                                        pseudo_inertia_map)
from dynid_env.estimators.weighted_least_squares import WeightedLeastSquares
from dynid_env.identification.identify import build_data, identify
from dynid_env.model.consistency import check_result, consistency_report
from dynid_env.plugins.estimator import IdentificationData
from dynid_env.processing.pipeline import process_recording

from consistency_helpers import RAW, noisy_data, point_cloud_body


def held_out_rms(model, theta, robot, seed=7):
    _, _, data, _, _ = noisy_data(robot, "base", traj_seed=seed, seed=5, periods=1)
    r = (data.tau - data.W @ theta).reshape(-1, model.n_dof)
    return np.sqrt(np.mean(r ** 2))


def test_pseudo_inertia_is_the_second_moment_of_the_mass():
    rng = np.random.default_rng(0)
    p, *_, (ms, pts) = point_cloud_body(rng)
    J = (pseudo_inertia_map() @ p).reshape(4, 4)
    ref = sum(m * np.outer(np.r_[r, 1.0], np.r_[r, 1.0]) for m, r in zip(ms, pts))
    np.testing.assert_allclose(J, ref, rtol=1e-12, atol=1e-14)


@pytest.fixture(scope="module")
def planar2():
    return noisy_data("planar2", "base", traj_seed=1, periods=3)


def test_planar2_consistent_and_predicts_like_wls(planar2):
    model, rec, data, s2, _ = planar2
    sdp = PhysicallyConsistentWLS().fit(data)
    wls = WeightedLeastSquares().fit(data)
    assert np.all(sdp.link_min_eig_ >= 0)
    assert consistency_report(sdp.standard_theta_, model).consistent
    # the model parameters are the base map of the consistent standard vector
    np.testing.assert_allclose(sdp.theta_, model.from_standard(sdp.standard_theta_), rtol=1e-12, atol=1e-12)
    ratio = held_out_rms(model, sdp.theta_, "planar2") / held_out_rms(model, wls.theta_, "planar2")
    assert ratio <= 1.02, ratio
    assert sdp.cov_.shape == wls.cov_.shape
    np.testing.assert_allclose(sdp.cov_, wls.cov_, rtol=1e-8)  # documented: the WLS covariance


@pytest.fixture(scope="module")
def kuka_poor():
    return noisy_data("kuka_iiwa", "base", slow_joint=0, amplitude=0.005)


def test_poor_data_stays_consistent_where_wls_is_not(kuka_poor):
    model, rec, data, s2, _ = kuka_poor
    wls = identify(rec, model, RAW, "wls", sigma2=s2)
    assert not check_result(wls, model).realisable
    sdp = PhysicallyConsistentWLS().fit(data)
    assert consistency_report(sdp.standard_theta_, model).consistent
    # joint 1 hardly moves: its inertia and friction come from the prior (the URDF, here also the truth)
    assert {"ZZ1R", "FV1"} <= set(sdp.prior_determined_), sdp.prior_determined_
    assert sdp.prior_directions_
    truth = model.theta  # the model's nominal (URDF) base parameters: the truth here
    for name in ("ZZ1R", "FV1"):
        i = model.param_names.index(name)
        assert sdp.data_fraction_[i] < 0.5
        assert abs(sdp.theta_[i] - truth[i]) < abs(wls.theta[i] - truth[i])
    assert sdp.data_fraction_[model.param_names.index("MX7")] > 0.9


def test_seven_joint_standard_parameters(kuka_poor):
    # 84 standard parameters, rank-deficient data: the prior decides the base map's null space
    model7, rec, _, s2, _ = kuka_poor
    from dynid_env.identification.identify import resolve_model

    std = resolve_model("kuka_iiwa", "standard")
    res = identify(rec, std, RAW, "sdp", sigma2=s2)
    assert res.extras["status"] in ("optimal", "unconstrained optimum feasible")
    assert consistency_report(res.theta, std).consistent
    # same data, same problem: the base parameters agree with the base-model fit
    base = identify(rec, model7, RAW, "sdp", sigma2=s2)
    np.testing.assert_allclose(model7.from_standard(res.theta), base.theta, rtol=1e-4,
                               atol=1e-4 * np.abs(base.theta).max())


def test_missing_cvxpy_names_the_extra(kuka_poor, monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(MissingExtraError, match=r"dynid-env\[sdp\]"):
        PhysicallyConsistentWLS().fit(kuka_poor[2])


def test_bad_options_and_fields(planar2):
    data = planar2[2]
    with pytest.raises(InputError, match="prior_weight"):
        PhysicallyConsistentWLS(prior_weight=-1.0).fit(data)
    with pytest.raises(ShapeError, match="link_columns"):
        IdentificationData(W=data.W, tau=data.tau, standard_map=data.standard_map, link_columns=np.zeros((2, 9), int))
    with pytest.raises(ShapeError, match="prior_theta"):
        IdentificationData(W=data.W, tau=data.tau, standard_map=data.standard_map, prior_theta=np.zeros(3))
    # the structure survives subset()
    sub = data.subset(slice(0, 100))
    assert sub.standard_map is data.standard_map and sub.prior_theta is data.prior_theta


def test_rank_deficient_without_prior_is_refused():
    from dynid_env.identification.identify import resolve_model

    model, rec, _, s2, _ = noisy_data("planar2", "base", periods=1)
    std = resolve_model("planar2", "standard")
    data = build_data(std, process_recording(rec, RAW), np.tile(s2, rec.t.size))
    with pytest.raises(RankDeficientError, match="prior"):
        PhysicallyConsistentWLS(use_prior=False).fit(data)


def test_prior_weight_pulls_towards_the_urdf_and_paper_parameters_are_tied():
    model, rec, data, s2, _ = noisy_data("planar2", "paper", traj_seed=1, periods=2)
    dist = []
    for w in (1e-6, 1e-2, 1.0):
        r = identify(rec, model, RAW, "sdp", sigma2=s2, estimator_options={"prior_weight": w})
        dist.append(np.linalg.norm((r.theta - model.theta) / r.std))
    assert dist[0] > dist[1] > dist[2]
    # any real planar arm has p2 = L1 * MX2 and p5 = g * MX2: the consistent estimate keeps the tie
    assert np.isclose(r.theta[1] / r.theta[4], model.link1_length / model.g, rtol=1e-6)
