"""FourierTrajectory: analytic derivatives, linear maps, boundary conditions, limits, persistence."""

import json
import math

import numpy as np
import pytest

from dynid_env.errors import InputError, ShapeError
from dynid_env.trajectory.fourier import (FourierTrajectory, TrajectoryLimits, boundary_matrix, fourier_basis,
                                  read_samples_csv, time_grid)


def random_traj(n_dof=2, n=5, period=20.0, seed=0):
    rng = np.random.default_rng(seed)
    return FourierTrajectory(rng.normal(size=(n_dof, n)), rng.normal(size=(n_dof, n)), rng.normal(size=n_dof), period)


def test_paper_equation_12_by_hand():
    # one joint, N = 2: write eq. 12 out term by term (omega_f^l read as omega_f * l)
    a, b, q0, T = np.array([[0.3, -0.2]]), np.array([[0.1, 0.4]]), np.array([0.05]), 20.0
    traj = FourierTrajectory(a, b, q0, T)
    t = np.array([0.0, 1.3, 7.7, 19.9])
    wf = 2 * math.pi / T
    q = q0[0] + sum(a[0, l - 1] / (wf * l) * np.sin(wf * l * t) - b[0, l - 1] / (wf * l) * np.cos(wf * l * t) for l in (1, 2))
    dq = sum(a[0, l - 1] * np.cos(wf * l * t) + b[0, l - 1] * np.sin(wf * l * t) for l in (1, 2))
    ddq = wf * sum(l * (b[0, l - 1] * np.cos(wf * l * t) - a[0, l - 1] * np.sin(wf * l * t)) for l in (1, 2))
    Q, DQ, DDQ = traj.sample(t)
    np.testing.assert_allclose(Q[:, 0], q, atol=1e-14)
    np.testing.assert_allclose(DQ[:, 0], dq, atol=1e-14)
    np.testing.assert_allclose(DDQ[:, 0], ddq, atol=1e-14)


def test_derivatives_match_finite_differences_and_period():
    traj = random_traj()
    t = np.linspace(0.1, 19.0, 50)
    h = 1e-5
    q_p, dq_p, _ = traj.sample(t + h)
    q_m, dq_m, _ = traj.sample(t - h)
    _, dq, ddq = traj.sample(t)
    np.testing.assert_allclose((q_p - q_m) / (2 * h), dq, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose((dq_p - dq_m) / (2 * h), ddq, rtol=1e-7, atol=1e-8)
    for x0, x1 in zip(traj.sample(t), traj.sample(t + traj.period)):
        np.testing.assert_allclose(x0, x1, atol=1e-12)


def test_basis_is_the_linear_map_of_the_coefficients():
    traj = random_traj(n_dof=3, n=4)
    t = time_grid(20.0, 10.0)
    Bq, Bdq, Bddq = fourier_basis(t, 4, 20.0)
    c = traj.to_vector().reshape(3, 9).T
    for B, X in zip((Bq, Bdq, Bddq), traj.sample(t)):
        np.testing.assert_allclose(B @ c, X, atol=1e-13)
    again = FourierTrajectory.from_vector(traj.to_vector(), 3, 4, 20.0)
    np.testing.assert_array_equal(again.to_vector(), traj.to_vector())


def test_boundary_null_space_gives_zero_state_at_t0():
    import scipy.linalg

    E = boundary_matrix(5, 20.0)
    assert E.shape == (3, 11)
    Z = scipy.linalg.null_space(E)
    c = Z @ np.random.default_rng(1).normal(size=Z.shape[1])
    traj = FourierTrajectory.from_vector(np.concatenate([c, 2 * c]), 2, 5, 20.0)
    assert traj.boundary_residual() < 1e-14
    assert traj.boundary_residual(20.0) < 1e-12


def test_limit_report_margins_and_violation():
    traj = random_traj()
    t = time_grid(20.0, 100.0)
    q, dq, ddq = traj.sample(t)
    peak = np.abs(dq).max(axis=0)
    lim = TrajectoryLimits(-10 * np.ones(2), 10 * np.ones(2), peak * 0.5, 100 * np.ones(2))
    rep = traj.check_limits(lim, t)
    np.testing.assert_allclose(rep.margin["velocity"], -0.5 * peak)
    assert not rep.ok
    assert rep.relative_violation == pytest.approx(1.0)  # peak is twice the limit
    assert rep.max_violation == pytest.approx(float(np.max(0.5 * peak)))
    ok = traj.check_limits(TrajectoryLimits.symmetric(2, 100, 100, 100), t)
    assert ok.ok and ok.worst_margin > 0


def test_json_and_csv_round_trip(tmp_path):
    traj = random_traj()
    lim = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)
    path = traj.save_json(tmp_path / "t.json", limits=lim, criteria={"cond": 3.5, "bad": float("inf")})
    rec = json.loads(path.read_text())
    assert rec["criteria"] == {"cond": 3.5, "bad": "inf"}
    assert rec["limits"]["velocity"] == [5.2, 5.2]
    back = FourierTrajectory.load_json(path)
    np.testing.assert_array_equal(back.to_vector(), traj.to_vector())
    csv_path = traj.save_csv(tmp_path / "t.csv", rate=50.0)
    samples = read_samples_csv(csv_path)
    assert samples["columns"] == ["t", "q1", "q2", "dq1", "dq2", "ddq1", "ddq2"]
    assert samples["t"].shape == (1000,)
    np.testing.assert_allclose(samples["q"], traj.sample(samples["t"])[0], atol=1e-15)
    refit = FourierTrajectory.load_csv(csv_path)
    np.testing.assert_allclose(refit.to_vector(), traj.to_vector(), atol=1e-9)


@pytest.mark.parametrize("make, err, match", [
    (lambda: FourierTrajectory(np.ones((2, 3)), np.ones((2, 2)), np.zeros(2), 20.0), ShapeError, "b of shape"),
    (lambda: FourierTrajectory(np.ones((2, 3)), np.ones((2, 3)), np.zeros(3), 20.0), ShapeError, "q0 of shape"),
    (lambda: FourierTrajectory(np.ones((2, 3)), np.ones((2, 3)), np.zeros(2), -1.0), InputError, "period"),
    (lambda: FourierTrajectory(np.full((1, 2), np.nan), np.ones((1, 2)), [0.0], 1.0), InputError, "non-finite"),
    (lambda: TrajectoryLimits.symmetric(2, 1.0, 0.0, 1.0), InputError, "velocity > 0"),
    (lambda: TrajectoryLimits([1.0], [0.5], [1.0], [1.0]), InputError, "lower < limits.upper"),
    (lambda: fourier_basis([0.0], 0, 1.0), InputError, "positive integer"),
    (lambda: time_grid(20.0, 100.0, oversample=0), InputError, "oversample"),
])
def test_invalid_inputs_are_explained(make, err, match):
    with pytest.raises(err, match=match):
        make()


def test_csv_without_header_is_rejected(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,q1\n0,1\n")
    with pytest.raises(InputError, match="expected header"):
        read_samples_csv(p)
