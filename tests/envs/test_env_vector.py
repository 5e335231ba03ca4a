"""The env inside Gymnasium's vector environments (sync and async)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np

import dynid_env  # noqa: F401


def _roll(envs, n=20):
    obs, _ = envs.reset(seed=[1, 2])
    for _ in range(n):
        obs, rew, term, trunc, info = envs.step(np.tile([0.5, -0.2], (2, 1)))
    return obs, info


def test_sync_vector_env():
    envs = gym.make_vec("dynid_env/TorqueArm-v0", num_envs=2, vectorization_mode="sync",
                        backend_options={"torque_noise_std": 0.3})
    try:
        obs, info = _roll(envs)
        assert obs.shape == (2, 6) and info["truth"]["q"].shape == (2, 2)
        assert not np.array_equal(obs[0, 4:], obs[1, 4:])  # different seeds, different noise
        np.testing.assert_allclose(obs[0, :4], obs[1, :4], atol=1e-4)  # same motion
    finally:
        envs.close()


def test_async_vector_env_matches_sync():
    kwargs = dict(num_envs=2, backend_options={"torque_noise_std": 0.3})
    sync = gym.make_vec("dynid_env/TorqueArm-v0", vectorization_mode="sync", **kwargs)
    # "spawn": a fresh interpreter per worker, safe whatever threads earlier tests left running
    asyn = gym.make_vec("dynid_env/TorqueArm-v0", vectorization_mode="async", vector_kwargs={"context": "spawn"},
                        **kwargs)
    try:
        np.testing.assert_array_equal(_roll(sync)[0], _roll(asyn)[0])
    finally:
        sync.close()
        asyn.close()
