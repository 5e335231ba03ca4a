"""TorqueArmEnv over a supervised backend: a valid Gymnasium env, and a limit breach stops it safely."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import SafetyStop
from dynid_env.model.robots import load_robot
from dynid_env.experiment.safety import SafetySupervisor


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


def test_env_over_a_supervisor_passes_check_env(planar2):
    env = TorqueArmEnv(backend=SafetySupervisor(PyBulletBackend(model=planar2, torque_noise_std=[0.1, 0.01])))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gymnasium's advice to normalise Box actions
        check_env(env, skip_render_check=True)
    np.testing.assert_array_equal(env.action_space.high, planar2.limits.effort)
    env.close()


def test_a_breach_inside_the_env_is_a_safe_stop(planar2):
    sup = SafetySupervisor(PyBulletBackend(model=planar2))
    env = TorqueArmEnv(backend=sup)
    env.reset(seed=0)
    # Today env.step lets SafetyStop through; an env that turns it into termination is fine too.
    outcome = None
    try:
        for _ in range(2000):
            _, _, terminated, _, info = env.step(np.array([15.0, 6.0]))
            if terminated and "velocity_limit" in str(info.get("termination_reason", "")):
                outcome = "velocity_limit"
                break
    except SafetyStop as exc:
        outcome = exc.reason
    assert outcome == "velocity_limit" and sup.stop_reason == "velocity_limit"
    env.reset(seed=1)  # a reset clears the stop
    assert not sup.stopped
    env.step(np.zeros(2))
    env.close()
