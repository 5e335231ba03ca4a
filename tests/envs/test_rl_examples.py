"""docs/examples/sb3_ppo_tracking.py and sb3_ppo_information.py: their envs pass Gymnasium's
checker, their baselines and helpers work, and neither imports torch or stable-baselines3 until
``main()`` (PPO needs torch, which the test suite does not install: the optional `rl` extra; the
examples run with ``make rl-examples``)."""

from __future__ import annotations

import json
import runpy
import tomllib
from pathlib import Path

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "docs" / "examples"


@pytest.fixture(scope="module")
def tracking():
    return runpy.run_path(str(EXAMPLES / "sb3_ppo_tracking.py"))


@pytest.fixture(scope="module")
def information():
    from dynid_env.envs import rewards

    before = rewards.RESYNC_STEPS
    example = runpy.run_path(str(EXAMPLES / "sb3_ppo_information.py"))
    yield example
    rewards.RESYNC_STEPS = before  # make_env() sets the workaround for the process


def test_sb3_tracking_env_is_ready_for_rl_and_its_baselines_rank(tracking):
    env = tracking["make_env"]()
    common = tracking["common"]
    try:
        u = env.unwrapped
        assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
        assert u.dt == 0.01 and u.max_episode_steps == 500 and not u.truth_in_info and u.lean_info
        check_env(u)
        seeds = common.EVAL_SEEDS[:2]
        crash = common.evaluate(env, lambda obs: np.ones(2, np.float32), seeds)
        zero = common.evaluate(env, common.zero_policy(env), seeds)
        ct = common.evaluate(env, tracking["computed_torque_policy"](env), seeds)
        assert crash["mean_length"] < 500 and crash["terminated"] == 2
        assert zero["mean_length"] == ct["mean_length"] == 500 and zero["terminated"] == ct["terminated"] == 0
        # computed torque with the nominal model (friction off by up to 20 %) tracks: ~2 a step
        assert ct["mean_return"] > 0.99 * 2 * 500 > zero["mean_return"] > 500 > crash["mean_return"]
        again = common.evaluate(env, common.zero_policy(env), seeds)  # seeded episodes repeat
        assert again["episodes"] == zero["episodes"]
        assert tracking["evaluate"](common.zero_policy(env), env, episodes=2) == (zero["mean_return"], 500.0)
    finally:
        env.close()
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(r.startswith("stable-baselines3") for r in extras["rl"])


def test_sb3_information_env_and_its_baselines(information):
    env = information["make_env"]()
    common = information["common"]
    try:
        u = env.unwrapped
        assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
        assert u.dt == 0.01 and u.max_episode_steps == 500 and u.reward_kind == "information"
        assert not u.truth_in_info and u.lean_info
        check_env(u)
        seeds = common.EVAL_SEEDS[:2]
        res = {name: common.evaluate(env, policy, seeds) for name, policy in information["baselines"](env).items()}
        zero, rnd, safe = res["zero"], res["uniform_random"], res["uniform_random_x0.2"]
        # full-box random torque leaves the velocity bounds within a few steps; at 20 % it survives
        assert rnd["terminated"] == 2 and rnd["mean_length"] < 50
        assert zero["mean_length"] == safe["mean_length"] == 500 and zero["terminated"] == safe["terminated"] == 0
        for s in res.values():
            for e in s["episodes"]:
                assert np.isfinite(e["logdet_F"]) and e["logdet_F"] > 10 * np.log(1e-6)
        # PPO's log det at the random policy's episode length: the same episode cut short
        ep = rnd["episodes"][0]
        assert information["logdet_at"](env, common.random_policy(env, seed=0), ep["seed"], 10_000) == \
            pytest.approx(ep["logdet_F"], rel=1e-12)
    finally:
        env.close()


def test_information_logdet_is_exact_with_the_examples_workaround(information):
    """The example re-synchronises F at every row: the task's log det equals an independent
    ``slogdet`` of F rebuilt from the same rows, on a fast motion that the 64-row Woodbury path
    gets wrong (issue 18, reported)."""
    env = information["make_env"]()
    common = information["common"]
    try:
        u = env.unwrapped
        task = u.task
        rows = []
        add = task.add_row

        def spy(q, dq, ddq):
            rows.append(task._rows(q, dq, ddq).copy())
            add(q, dq, ddq)

        task.add_row = spy
        obs, _ = env.reset(seed=1002)
        rng = np.random.default_rng(0)
        for _ in range(5):  # 50 rows, before the task's first resync at 64
            obs, *_ = env.step((0.2 * rng.uniform(-1, 1, 2)).astype(np.float32))
        W = np.concatenate(rows)
        F = 1e-6 * np.eye(task.n_b) + W.T @ W  # sigma2 = 1
        assert common.information_logdet(task) == pytest.approx(np.linalg.slogdet(F)[1], abs=1e-6)
    finally:
        env.close()


def test_learning_curve_png_and_results_json(tmp_path, tracking):
    common = tracking["common"]
    points = [(512 * (i + 1), 500.0 + 10 * i, 500) for i in range(30)]
    png = common.plot_learning_curve(points, tmp_path / "rl" / "learning_curve.png", title="test",
                                     baselines={"zero torque": 650.0, "computed torque": 998.5})
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    np.testing.assert_allclose(common.smoothed([1.0, 2.0, 3.0, 4.0], 2), [1.0, 1.5, 2.5, 3.5])
    path = common.write_json(tmp_path / "rl" / "results.json", {"a": [1, 2]})
    assert json.loads(path.read_text()) == {"a": [1, 2]}
    assert not [p for p in (tmp_path / "rl").iterdir() if p.name.endswith(".part")]
