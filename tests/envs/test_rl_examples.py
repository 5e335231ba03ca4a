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
    return runpy.run_path(str(EXAMPLES / "sb3_ppo_information.py"))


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
        # the episode's information: log det F from 10 log 1e-6 (= -138.2) up; the zero policy swings
        # under gravity and gains, the random policy at 20 % gains more over the same 500 steps
        for s in res.values():
            for e in s["episodes"]:
                assert np.isfinite(e["logdet_F"]) and e["logdet_F"] > u.task.n_b * np.log(1e-6)
        assert safe["mean_logdet_F"] > zero["mean_logdet_F"]
        # the return telescopes: [log det F_K - log det F0_K] / N_b minus the limit penalties (>= 0;
        # the random policy at 20 % pays about 0.1 of them)
        e = safe["episodes"][0]
        obs, _ = env.reset(seed=e["seed"])
        mu = np.array(u.task._mu)  # the held-still rows' eigenvalues: log det F0_K in closed form
        K = 500 * u.action_repeat
        logdet_f0 = (u.task.n_b - len(mu)) * np.log(1e-6) + np.log(1e-6 + K * mu).sum()
        gained = (e["logdet_F"] - logdet_f0) / u.task.n_b
        assert gained - 0.5 < e["return"] <= gained + 1e-9
        # PPO's log det at the random policy's episode length: the same episode cut short
        ep = rnd["episodes"][0]
        assert information["logdet_at"](env, common.random_policy(env, seed=0), ep["seed"], 10_000) == \
            pytest.approx(ep["logdet_F"], rel=1e-12)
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
