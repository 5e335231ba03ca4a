"""The information reward's fast path against the straightforward formula.

Every control step's gain is checked against ``log det F_k - log det F_{k-1}`` computed exactly
(rational arithmetic on the very rows the env saw, :mod:`fractions`), over random episodes that
cross the 64 rows where the former Woodbury updates re-synchronised.  A float ``slogdet`` per
step is not a fit reference for single steps: forming ``F = delta I + A^T A`` rounds ``delta``
(1e-6) against entries of 1e4 and is off by up to 1e-5 in the first steps of an episode; the
former Woodbury updates were off by up to 1e-3 there and failed on the paper's sigma2.
The compiled (C) and numpy updates are compared with each other, and the kernel's input checks.
"""

from __future__ import annotations

import copy
import math
import os
from fractions import Fraction

import numpy as np
import pytest

from dynid_env.envs import information
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.model import compiled_regressor

PAPER_SIGMA2 = [5.0832, 0.0499]
RAW = {"normalize": False, "limit_penalty": 0.0}


def _compiled_wanted():
    if os.environ.get(compiled_regressor.DISABLE_ENV, "").strip() not in ("", "0"):
        pytest.skip(f"{compiled_regressor.DISABLE_ENV} is set: this run uses the numpy code")
    if not compiled_regressor.built():
        pytest.fail(compiled_regressor.status())


def _episode(env, steps, seed=1, torque_seed=0, scale=1.0):
    """Random torques within the effort limits: observations and info of every step."""
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(torque_seed)
    observations, rewards, terms = [obs], [], []
    for _ in range(steps):
        obs, r, terminated, _, info = env.step(scale * rng.uniform(-1, 1, env.n_dof) * env.effort)
        assert not terminated
        observations.append(obs)
        rewards.append(r)
        terms.append(info["reward_terms"])
    return np.array(observations), np.array(rewards), terms


def _exact_log_det(M) -> float:
    """log det of a positive definite matrix of Fractions, by exact elimination."""
    M = [row[:] for row in M]
    n, det = len(M), Fraction(1)
    for i in range(n):
        p = M[i][i]
        det *= p
        for r in range(i + 1, n):
            f = M[r][i] / p
            if f:
                for c in range(i, n):
                    M[r][c] -= f * M[i][c]
    return math.log(det.numerator) - math.log(det.denominator)


def _exact_gains(env, observations):
    """Each control step's exact log-det gain of the rows of the observed states."""
    task, n = env.task, env.n_dof
    q, dq = observations[:, :n], observations[:, n:2 * n]
    Y = task.model.regressor(q[:-1], dq[:-1], (dq[1:] - dq[:-1]) / env.backend_dt, sign_eps=task.sign_eps)
    A = np.sqrt(task._inv_sigma2)[None, :, None] * Y
    nb = task.n_b
    F = [[Fraction(task.prior) if i == j else Fraction(0) for j in range(nb)] for i in range(nb)]
    prev, gains = _exact_log_det(F), []
    for Ak in A:
        for a in Ak:
            fa = [Fraction(float(v)) for v in a]
            for i in range(nb):
                for j in range(nb):
                    F[i][j] += fa[i] * fa[j]
        ld = _exact_log_det(F)
        gains.append(ld - prev)
        prev = ld
    return np.array(gains), A


@pytest.mark.parametrize("sigma2", [None, PAPER_SIGMA2], ids=["unit-sigma2", "paper-sigma2"])
def test_every_steps_gain_equals_the_exact_log_det_gain(sigma2):
    env = TorqueArmEnv(reward="information", truth_in_info=False, sigma2=sigma2,
                       reward_options={**RAW, "baseline": None})
    observations, rewards, _ = _episode(env, 140)
    exact, A = _exact_gains(env, observations)
    np.testing.assert_allclose(rewards, exact, rtol=0, atol=1e-9)
    assert exact[:5].min() > 10  # the first rows carry a lot of information: a demanding check
    # the episode telescopes: its return is the log det of the final factor, and a float slogdet
    # of F (fine for the total, where F is well conditioned) agrees
    task = env.task
    F = task.prior * np.eye(task.n_b) + np.einsum("kri,krj->ij", A, A)
    total = np.linalg.slogdet(F)[1] - task.n_b * math.log(task.prior)
    assert rewards.sum() == pytest.approx(total, rel=1e-12)
    assert task.log_det - task.n_b * math.log(task.prior) == pytest.approx(total, rel=1e-12)
    assert task.rows_added == 140
    env.close()


def test_the_default_reward_is_the_normalised_gain_over_holding_still_minus_penalties():
    env = TorqueArmEnv(reward="information", truth_in_info=False, sigma2=PAPER_SIGMA2)
    observations, rewards, terms = _episode(env, 100, seed=3, torque_seed=4)
    exact, _ = _exact_gains(env, observations)
    task = env.task
    assert task._mu  # the start posture's row is informative: a nonzero baseline
    base = np.array([sum(math.log((task.prior + k * m) / (task.prior + (k - 1) * m)) for m in task._mu)
                     for k in range(1, 101)])
    np.testing.assert_allclose([t["information"] for t in terms], (exact - base) / task.n_b, rtol=0, atol=1e-10)
    np.testing.assert_allclose(rewards, [t["information"] + t["limits"] for t in terms], rtol=0, atol=1e-15)
    env.close()


def test_compiled_and_numpy_updates_agree(monkeypatch):
    _compiled_wanted()
    fast = TorqueArmEnv(reward="information", truth_in_info=False, sigma2=PAPER_SIGMA2, action_repeat=3)
    monkeypatch.setattr(information, "_kernel_function", lambda: None)
    slow = TorqueArmEnv(reward="information", truth_in_info=False, sigma2=PAPER_SIGMA2, action_repeat=3)
    assert fast.task.compiled and not slow.task.compiled
    _, r_fast, _ = _episode(fast, 60, scale=0.3)
    _, r_slow, _ = _episode(slow, 60, scale=0.3)
    np.testing.assert_allclose(r_fast, r_slow, rtol=0, atol=1e-10)
    np.testing.assert_allclose(fast.task.L, slow.task.L, rtol=1e-10, atol=1e-14)
    assert fast.task.rows_added == slow.task.rows_added == 180
    fast.close()
    slow.close()


def test_the_task_takes_any_float_arrays_and_mixes_both_paths():
    """add_state with non-contiguous or float32 arrays, and the public add_row on the same
    factor, give the gains of contiguous float64 input."""
    env = TorqueArmEnv(reward="information", truth_in_info=False)
    env.reset(seed=0)
    task = env.task
    rng = np.random.default_rng(5)
    states = [rng.uniform(-1, 1, (3, 2)).astype(np.float32).astype(float) for _ in range(6)]  # float32 exact
    gains = []
    for q, dq_prev, dq in states:
        task.add_state(q, dq_prev, dq)
        gains.append(task._gain)
        task._gain = 0.0
    env.reset(seed=0)
    for i, (q, dq_prev, dq) in enumerate(states):
        if i % 3 == 0:
            wide = np.zeros((2, 2))
            wide[:, 0] = q
            task.add_state(wide[:, 0], dq_prev.astype(np.float32), dq)  # a strided view, float32
        elif i % 3 == 1:
            task.add_row(q.tolist(), dq_prev.tolist(), ((dq - dq_prev) / env.backend_dt).tolist())
        else:
            task.add_state(list(q), list(dq_prev), list(dq))
        assert task._gain == pytest.approx(gains[i], rel=1e-11)
        task._gain = 0.0
    env.close()


def test_the_kernel_checks_its_buffers():
    _compiled_wanted()
    env = TorqueArmEnv(reward="information", truth_in_info=False)
    env.reset(seed=0)
    run, ws, z = env.task._kernel, env.task._ws, np.zeros(2)
    with pytest.raises(TypeError, match="float64"):
        run(ws, z.astype(np.float32), z, z)
    with pytest.raises(ValueError, match="2 values"):
        run(ws, np.zeros(3), z, z)
    with pytest.raises(ValueError, match="header"):
        run(ws[:-1], z, z, z)
    with pytest.raises(ValueError, match="header"):
        run(np.zeros(4), z, z, z)
    bad = ws.copy()
    bad[env.task._slices["index"].start] = 99.0  # a base column index out of range
    with pytest.raises(ValueError, match="out of range"):
        run(bad, z, z, z)
    assert env.task.rows_added == 0  # nothing was added by the refused calls
    env.close()


def test_a_copied_task_keeps_its_own_consistent_factor():
    """deepcopy copies the work buffer; the factor is read from it, so the copy is whole."""
    env = TorqueArmEnv(reward="information", truth_in_info=False)
    env.reset(seed=0)
    task = env.task
    rng = np.random.default_rng(1)
    for _ in range(10):
        task.add_state(*rng.uniform(-1, 1, (3, 2)))
    twin = copy.deepcopy(task)
    for _ in range(30):
        state = rng.uniform(-1, 1, (3, 2))
        task.add_state(*state)
        twin.add_state(*state)
    assert task._gain == twin._gain
    np.testing.assert_array_equal(task.L, twin.L)
    twin.reset(env, np.zeros(2))  # resets the copy's factor, not the original's
    assert twin.rows_added == 0 and task.rows_added == 40
    assert twin.log_det == pytest.approx(task.n_b * math.log(task.prior))
    assert task.log_det > twin.log_det + 10
    env.close()
