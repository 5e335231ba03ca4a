"""The Gymnasium environment over the network backend: by instance and by plugin name."""

from __future__ import annotations

import numpy as np
import pytest

import dynid_env.plugins
import dynid_env.plugins.registry
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.backends.network.backend import NetworkBackend
from dynid_env.model.robots import load_robot
from dynid_env.plugins import PluginHost, hookimpl


def episode(env, n_steps=100):
    obs, _ = env.reset(seed=4, options={"q0": [0.2, -0.3]})
    out = [obs]
    for k in range(n_steps):
        obs, *_ = env.step(np.array([1.5 * np.sin(0.05 * k), 0.3], dtype=np.float32))
        out.append(obs)
    return np.array(out)


def test_env_over_the_network_sees_the_same_arm(server):
    robot = load_robot("planar2")
    with TorqueArmEnv(backend=PyBulletBackend(model=robot)) as direct:
        expected = episode(direct)
    env = TorqueArmEnv(backend=NetworkBackend(address=server.address, model=robot))
    try:
        assert env.backend.deterministic is False
        np.testing.assert_array_equal(episode(env), expected)
    finally:
        env.close()


def test_env_finds_the_network_backend_by_name(server, monkeypatch):
    # How it works once dynid_env.backends._plugin lists NetworkBackend: a plugin
    # contributes the class and TorqueArmEnv(backend="network") builds it.
    class NetworkPlugin:
        @hookimpl
        def dynid_add_backends(self):
            return [NetworkBackend]

    host = PluginHost(entry_points=[])
    host.register(NetworkPlugin(), name="network")
    monkeypatch.setattr(dynid_env.plugins.registry, "_default_host", host)
    env = TorqueArmEnv(backend="network", backend_options={"address": f"127.0.0.1:{server.address[1]}"})
    try:
        # a real robot is supervised by default: the supervisor wraps the network backend
        assert env.supervised and isinstance(env.backend.backend, NetworkBackend) and env.n_dof == 2
        assert episode(env, 5).shape[0] == 6
    finally:
        env.close()
