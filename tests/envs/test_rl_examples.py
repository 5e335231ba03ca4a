"""docs/examples/sb3_ppo_tracking.py: its env passes Gymnasium's checker and its helpers work
(PPO itself needs torch, which the test suite does not install: the optional `rl` extra)."""

from __future__ import annotations

import runpy
import tomllib
from pathlib import Path

import numpy as np
from gymnasium.utils.env_checker import check_env

ROOT = Path(__file__).resolve().parents[2]


def test_sb3_example_env_is_ready_for_rl():
    example = runpy.run_path(str(ROOT / "docs" / "examples" / "sb3_ppo_tracking.py"))
    env = example["make_env"]()
    try:
        u = env.unwrapped
        assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
        assert u.dt == 0.01 and u.max_episode_steps == 500 and not u.truth_in_info
        check_env(u)
        crash_return, crash_length = example["evaluate"](lambda obs: np.ones(2, np.float32), env, episodes=2)
        hold_return, hold_length = example["evaluate"](lambda obs: np.zeros(2, np.float32), env, episodes=2)
        assert crash_length < 500 and hold_return > crash_return
    finally:
        env.close()
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert any(r.startswith("stable-baselines3") for r in extras["rl"])
