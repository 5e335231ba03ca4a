"""Env-level timing (action repeat, control period, time limit in seconds), tight observation
bounds from the limits, float32 spaces, truth left out of info, limits that cannot form bounds."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import dynid_env  # noqa: F401
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import InputError, ModelError


def test_action_repeat_holds_the_action_over_backend_steps():
    fine, coarse = TorqueArmEnv(), TorqueArmEnv(action_repeat=10)
    assert coarse.dt == pytest.approx(0.01) and coarse.backend_dt == pytest.approx(1e-3)
    fine.reset(seed=0)
    coarse.reset(seed=0)
    for _ in range(10):
        obs_f, *_ = fine.step(np.array([2.0, -0.5]))
    obs_c, _, _, _, info = coarse.step(np.array([2.0, -0.5]))
    np.testing.assert_array_equal(obs_c, obs_f)
    assert info["t"] == pytest.approx(0.01) and coarse.episode_time == pytest.approx(0.01)
    assert TorqueArmEnv(control_period=0.005).action_repeat == 5
    with pytest.raises(InputError, match="whole multiple"):
        TorqueArmEnv(control_period=0.0015)
    with pytest.raises(InputError, match="not both"):
        TorqueArmEnv(control_period=0.002, action_repeat=2)
    fine.close()
    coarse.close()


def test_time_limit_in_seconds_whatever_the_rate():
    for kwargs, steps in (({}, 20_000), ({"action_repeat": 10}, 2_000), ({"control_period": 0.004}, 5_000),
                          ({"max_episode_seconds": 0.05, "action_repeat": 10}, 5)):
        env = gym.make("dynid_env/TorqueArm-v0", **kwargs)
        assert env.unwrapped.max_episode_steps == steps and env.spec.max_episode_steps is None
        env.close()
    env = gym.make("dynid_env/TorqueArm-v0", max_episode_seconds=0.05, action_repeat=10)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    env.close()
    assert TorqueArmEnv(max_episode_seconds=None).max_episode_steps is None


def test_tight_observation_bounds_from_the_limits(kuka):
    env = TorqueArmEnv()
    hi = env.observation_space.high
    np.testing.assert_allclose(hi[:4], [3.64, 3.64, 10.4, 10.4])  # limits + 0.5 rad, 2 x velocity limits
    np.testing.assert_allclose(hi[4:6], [15.0 + 2 * 0.25, 6.0 + 2 * 0.09])  # effort + Coulomb margin
    env.close()
    env = TorqueArmEnv(robot="kuka_iiwa")
    assert env.observation_space.high[7:14].max() == 20.0  # was 8919 rad/s
    env.close()


def test_a_terminating_observation_is_clipped_into_the_space():
    env = TorqueArmEnv(backend="fake", backend_options={"dynamics": "double_integrator"})
    env.reset(seed=0)
    for _ in range(5000):
        obs, _, terminated, _, info = env.step(np.array([100.0, 0.0]))
        if terminated:
            break
    assert terminated and info["observation_clipped"] and env.observation_space.contains(obs)
    assert "left the observation bounds" in info["termination_reason"]
    env.close()


def test_float32_spaces_and_observations():
    env = TorqueArmEnv(dtype="float32", action_mode="normalized", reward="reaching")
    assert env.observation_space.dtype == np.float32 and env.action_space.dtype == np.float32
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    obs, *_ = env.step(np.array([0.5, -0.5], dtype=np.float32))
    assert obs.dtype == np.float32 and env.observation_space.contains(obs)
    # float32 bounds are rounded outwards: 10.4 rad/s is inside
    assert env.observation_space.high[2] >= 10.4
    env.close()
    with pytest.raises(InputError, match="dtype"):
        TorqueArmEnv(dtype="float16")


def test_truth_can_be_left_out_of_info():
    env = TorqueArmEnv(truth_in_info=False)
    _, info = env.reset(seed=0)
    assert "truth" not in info and "theta" not in info
    _, _, _, _, info = env.step(np.zeros(2))
    assert set(info) == {"t", "status", "action_clipped", "tau_commanded"}
    env.close()
    env = TorqueArmEnv()
    _, info = env.reset(seed=0)
    np.testing.assert_array_equal(info["theta"], env.model.theta)
    env.close()


def test_limits_that_cannot_form_bounds_name_the_joint(planar2):
    from dynid_env.model.robot_model import JointLimits

    lim = planar2.limits
    bad = dataclasses.replace(planar2, limits=JointLimits(lim.lower, lim.upper, np.array([5.2, 0.0]),
                                                          lim.acceleration, lim.effort))
    bad.theta = planar2.theta
    with pytest.raises(ModelError, match=r"joint 2 'joint2' \(link 'link2'\).*velocity limit 0"):
        TorqueArmEnv(backend="fake", backend_options={"model": bad})
    bad = dataclasses.replace(planar2, limits=JointLimits(np.array([-1.0, 1.0]), np.array([1.0, -1.0]), lim.velocity,
                                                          lim.acceleration, lim.effort))
    bad.theta = planar2.theta
    with pytest.raises(ModelError, match=r"joint 2 .*position limits \[1.0, -1.0\]"):
        TorqueArmEnv(backend="fake", backend_options={"model": bad})
