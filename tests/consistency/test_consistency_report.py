"""Per-link consistency reports against independent constructions (point masses, closed forms)."""

import numpy as np

from dynid_env.identification.identify import identify, resolve_model
from dynid_env.model.consistency import (check_result, consistency_report, format_consistency_report,
                                         link_consistency, standard_structure)
from dynid_env.model.robots import load_robot

from consistency_helpers import RAW, noisy_data, point_cloud_body, random_consistent_theta


def test_point_cloud_link_is_consistent_with_its_own_mass_properties():
    rng = np.random.default_rng(1)
    p, m, c, Ic, _ = point_cloud_body(rng)
    rep = link_consistency("arm", p)
    assert rep.consistent and rep.pseudo_min_eig > 0 and rep.triangle_margin >= 0
    assert np.isclose(rep.mass, m)
    np.testing.assert_allclose(rep.com, c, rtol=1e-12)
    np.testing.assert_allclose(rep.principal_moments, np.linalg.eigvalsh(Ic), rtol=1e-10)


def test_broken_triangle_and_negative_mass_are_reported_by_link():
    robot = load_robot("planar2")
    theta = robot.theta.copy()
    # link 2: inertia at the CoM diag(1, 1, 3) e-3 (3 > 1 + 1), CoM at the origin
    theta[12:22] = [1e-3, 0, 0, 1e-3, 0, 3e-3, 0, 0, 0, 0.5]
    rep = consistency_report(theta, robot)
    assert not rep.consistent
    assert rep.links[0].consistent and not rep.links[1].consistent
    assert np.isclose(rep.links[1].triangle_margin, -1e-3)
    text = format_consistency_report(rep)
    assert "INCONSISTENT" in text and f"worst link {robot.link_names[1]!r}" in text
    theta[21] = -0.5
    assert not consistency_report(theta, robot).links[1].consistent


def test_standard_structure_maps_like_the_models_own_from_standard():
    theta = random_consistent_theta(load_robot("planar2"), seed=2)
    base = resolve_model("planar2", "base")
    s = standard_structure(base)
    np.testing.assert_allclose(s["standard_map"] @ theta, base.from_standard(theta), rtol=1e-12, atol=1e-14)
    paper = resolve_model("planar2", "paper")
    theta[[7, 19]] = 0.0  # the paper's model assumes MY1 = MY2 = 0
    robot = load_robot("planar2")
    np.testing.assert_allclose(standard_structure(paper)["standard_map"] @ theta,
                               paper.from_standard(theta, param_names=robot.param_names), rtol=1e-12)
    assert standard_structure(load_robot("planar2"))["standard_map"] is None


def test_check_result_base_parameters():
    model, rec, data, s2, _ = noisy_data("planar2", "base", traj_seed=1, periods=3)
    ok = check_result(identify(rec, model, RAW, "sdp", sigma2=s2), model)
    assert ok.realisable and ok.report.consistent
    assert "reproduced by this consistent arm" in format_consistency_report(ok)
    model, rec, data, s2, _ = noisy_data("kuka_iiwa", "base", slow_joint=0)
    bad = check_result(identify(rec, model, RAW, "wls", sigma2=s2), model)
    assert not bad.realisable and bad.max_mismatch_std > 0.5
    assert "no consistent arm reproduces the result exactly" in format_consistency_report(bad)
