"""Adaptive control helpers: TransitionRows pairs transitions as identification does, the public
reference, and docs/examples/adaptive_control.py (adaptive computed torque + online RLS or a chunked EKF)."""

from __future__ import annotations

import runpy
from pathlib import Path

import numpy as np
import pytest
from trajectory_helpers import excitation

from dynid_env.envs.adaptive import TransitionRows
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import InputError, ShapeError

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "adaptive_control.py"


def test_transition_rows_reproduce_the_measured_torque_on_ideal_sensors():
    env = TorqueArmEnv(reference=excitation(2, 2.0), truth_in_info=False)
    rows = TransitionRows(env, sigma2=[2.0, 0.5])
    beta = rows.true_params()
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        next_obs, *_ = env.step(rng.uniform(-3, 3, size=2))
        data = rows(obs, next_obs)
        assert data.W.shape == (2, len(beta)) and data.n_samples == 1
        np.testing.assert_allclose(data.Sigma, [2.0, 0.5])
        np.testing.assert_allclose(data.W @ beta, data.tau, atol=1e-9)  # the timing contract
        obs = next_obs
    with pytest.raises(ShapeError):
        rows(obs[:3], next_obs)
    # the start velocity instead misses the PyBullet reading by the half-step shift
    start = TransitionRows(env, sigma2=[2.0, 0.5], velocity="start")
    miss = start(obs, next_obs).W @ beta - data.tau
    assert np.abs(miss).max() > 1e-6
    with pytest.raises(InputError, match="velocity"):
        TransitionRows(env, velocity="end")
    env.close()
    fake = TorqueArmEnv(backend="fake", reference=excitation(2, 2.0), truth_in_info=False)
    rows = TransitionRows(fake, velocity="start")  # the fake integrates the model: its reading is at dq_k
    obs, _ = fake.reset(seed=0)
    for _ in range(20):
        next_obs, *_ = fake.step(rng.uniform(-3, 3, size=2))
        np.testing.assert_allclose(rows(obs, next_obs).W @ rows.true_params(), rows.states(obs, next_obs)[3],
                                   atol=1e-9)
        obs = next_obs
    fake.close()
    slow = TorqueArmEnv(action_repeat=5)
    with pytest.raises(InputError, match="action_repeat=1"):
        TransitionRows(slow)
    slow.close()


def test_public_reference_at_any_time_includes_the_phase():
    traj = excitation(2, 2.0)
    env = TorqueArmEnv(reference=traj, randomize={"phase": True})
    obs, _ = env.reset(seed=3)
    offset = env.references.offset * env.backend_dt
    assert offset > 0
    q, dq, ddq = env.reference_at(0.0)
    np.testing.assert_allclose(np.concatenate([q, dq, ddq]), np.hstack([a[0] for a in traj.sample(np.array([offset]))]))
    np.testing.assert_allclose(obs[6:12], np.concatenate([q, dq, ddq]), atol=1e-12)
    for _ in range(7):
        obs, *_ = env.step(np.zeros(2))
    np.testing.assert_allclose(obs[6:12], np.concatenate(env.reference_at()), atol=1e-12)
    Q, _, _ = env.reference_at(np.array([0.0, 0.5]))
    assert Q.shape == (2, 2)
    env.close()
    with pytest.raises(InputError, match="no reference"):
        TorqueArmEnv().reference_at(0.0)


def test_adaptive_computed_torque_with_online_rls_converges(capsys):
    out = runpy.run_path(str(EXAMPLE))["main"]()
    assert out["seconds"] == pytest.approx(20.0) and not out["terminated"]
    excited = out["excited"]
    assert excited.sum() >= 4  # ZZ1R, MX1R, ZZ2, MX2 at the paper's noise in 20 s
    assert out["rel_err"][excited].max() < 5.0
    assert out["max_err_last_s"] < 0.1 * out["max_err_first_s"]  # the adapted model tracks better
    assert "largest error on the 4 excited parameters" in capsys.readouterr().out


def test_adaptive_computed_torque_with_a_chunked_ekf_converges(capsys):
    # the same controller on ExtendedKalmanFilter.partial_fit over 0.25 s chunks (≈ 6 s CPU)
    main = runpy.run_path(str(EXAMPLE))["main"]
    out = main(estimator="ekf")
    assert out["estimator"] == "ekf" and out["seconds"] == pytest.approx(20.0) and not out["terminated"]
    excited = out["excited"]  # judged by the RLS covariance on the same rows
    assert excited.sum() >= 4
    assert np.all(out["rel_err"][excited] < 30.0)  # better than the prior on every excited parameter
    assert out["rel_err"][excited].max() < 5.0  # measured: 3.05 % (ZZ1R), RLS 3.35 %
    assert np.all(out["rel_std"][excited] < 2.5)  # the EKF's own std agrees on what is excited
    assert out["max_err_last_s"] < 0.1 * out["max_err_first_s"]
    printed = capsys.readouterr().out
    assert "an EKF (0.25 s chunks" in printed and "largest error on the 4 excited parameters" in printed
    with pytest.raises(ValueError, match="estimator"):
        main(estimator="ukf")
