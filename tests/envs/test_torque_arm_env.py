"""TorqueArmEnv: registration, Gymnasium's checker, spaces, bad actions, rewards, determinism."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from trajectory_helpers import excitation
from gymnasium.utils.env_checker import check_env

import dynid_env  # noqa: F401  (registers the env)
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import InputError, NonFiniteError, ShapeError, UnknownOptionError
from dynid_env.errors import UnknownPluginError

ENV_ID = "dynid_env/TorqueArm-v0"


def test_make_after_import_gives_planar2_on_pybullet():
    env = gym.make(ENV_ID)
    try:
        u = env.unwrapped
        assert isinstance(u, TorqueArmEnv) and u.model.name == "planar2" and u.backend.name == "pybullet"
        assert env.spec.id == ENV_ID and not env.spec.nondeterministic
        # issue 18: the time limit is in seconds, kept by the env (20 s = 20 000 steps at 1 kHz),
        # no longer a step count in the registration that meant another duration at another rate
        assert env.spec.max_episode_steps is None and u.max_episode_steps == 20_000 and u.max_episode_seconds == 20.0
        np.testing.assert_array_equal(env.action_space.high, [15.0, 6.0])
        assert env.observation_space.shape == (6,)
        assert u.observation_names[:3] == ["q1", "q2", "dq1"]
    finally:
        env.close()


# check_env recommends a [-1, 1] action Box; torques in N*m are the documented choice
# (as in MuJoCo's Humanoid), so that one recommendation is expected, nothing else.
TORQUE_BOX_RECOMMENDATION = "ignore:.*we recommend using a symmetric and normalized space"


@pytest.mark.filterwarnings(TORQUE_BOX_RECOMMENDATION)
@pytest.mark.parametrize("kwargs", [
    {},
    {"reward": "tracking", "reference": "TRAJ"},
    {"reward": "information", "backend_options": {"torque_noise_std": [0.5, 0.1]}},
    {"backend": "fake"},
], ids=["default", "tracking", "information", "fake"])
def test_check_env_passes(kwargs):
    kwargs = dict(kwargs)
    if kwargs.get("reference") == "TRAJ":
        kwargs["reference"] = excitation(2, 2.0)
    env = gym.make(ENV_ID, **kwargs)
    try:
        check_env(env.unwrapped)
    finally:
        env.close()


def test_check_env_normalized_actions_without_any_warning():
    env = gym.make(ENV_ID, action_mode="normalized", render_mode="rgb_array")
    try:
        check_env(env.unwrapped)  # filterwarnings=error: any warning fails
        env.reset(seed=0)
        _, _, _, _, info = env.step(np.array([1.0, -0.5]))
        np.testing.assert_allclose(info["tau_commanded"], [15.0, -3.0])
    finally:
        env.close()


@pytest.mark.parametrize("robot", ["kuka_iiwa", "franka_panda"])
def test_check_env_on_other_arms(robot):
    """Full random torques on light distal links: even the terminating observation stays in the space."""
    env = gym.make(ENV_ID, robot=robot, action_mode="normalized")
    try:
        check_env(env.unwrapped, skip_render_check=True)
    finally:
        env.close()


def test_urdf_option_and_backend_by_name(kuka):
    env = gym.make(ENV_ID, urdf=kuka.urdf_path)
    try:
        assert env.observation_space.shape == (21,) and env.unwrapped.model.n_dof == 7
    finally:
        env.close()
    with pytest.raises(UnknownPluginError, match="pybullet"):
        TorqueArmEnv(backend="pybulet")
    with pytest.raises(UnknownOptionError, match="did you mean 'reward'"):
        TorqueArmEnv(rewards="none")


def test_nan_action_and_out_of_box_actions():
    env = TorqueArmEnv()
    env.reset(seed=0)
    with pytest.raises(NonFiniteError, match=r"action\[1\] \(joint 2\) is nan"):
        env.step(np.array([0.0, np.nan]))
    with pytest.raises(ShapeError, match=r"shape \(2,\)"):
        env.step(np.zeros(3))
    _, _, _, _, info = env.step(np.array([40.0, -1.0]))
    assert info["action_clipped"] and info["truth"]["tau_applied"][0] == 15.0
    np.testing.assert_allclose(info["tau_commanded"], [15.0, -1.0])
    env.close()
    strict = TorqueArmEnv(out_of_box="raise")
    strict.reset(seed=0)
    with pytest.raises(InputError, match=r"action\[0\] = 40 is outside the action space \[-15, 15\]"):
        strict.step(np.array([40.0, -1.0]))
    strict.close()


def _episode(env, seed, n=200):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(0)
    out = [obs]
    for _ in range(n):
        obs, *_ = env.step(rng.uniform(-2, 2, size=2))
        out.append(obs)
    return np.array(out)


def test_seeded_and_deterministic_with_noise():
    env = TorqueArmEnv(backend_options={"torque_noise_std": [0.5, 0.1], "position_noise_std": 1e-4})
    a, b, c = _episode(env, 7), _episode(env, 7), _episode(env, 8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    env.close()


def test_observation_layout_and_truth_in_info():
    traj = excitation(2, 2.0)
    env = TorqueArmEnv(reference=traj, reward="tracking")
    obs, info = env.reset(seed=0)
    q_ref, dq_ref, _ = traj.sample(np.array([0.0]))
    np.testing.assert_allclose(obs[6:8], q_ref[0])
    np.testing.assert_allclose(obs[:2], q_ref[0], atol=1e-4)  # starts on the reference (encoder rounding)
    obs, reward, term, trunc, info = env.step(np.array([1.0, 0.0]))
    # the tracking reward (issue 18): alive bonus 1 + exp(-|e|^2 / 0.1^2), no longer -|e|^2
    e2 = np.sum((obs[:2] - obs[6:8]) ** 2)
    assert reward == pytest.approx(1.0 + np.exp(-e2 / 0.01)) and reward == pytest.approx(sum(
        v for k, v in info["reward_terms"].items() if k != "squared_error"))
    assert set(info["truth"]) >= {"q", "dq", "ddq", "tau_joint"} and info["t"] == pytest.approx(1e-3)
    np.testing.assert_allclose(obs[4:6], info["truth"]["tau_joint"])  # ideal sensor by default
    env.close()


def test_information_reward_is_the_log_det_gain():
    """Sum of rewards = log det(delta I + sum Y^T S^-1 Y) - log det(delta I), from independent regressor rows.

    With the hold-still baseline, the per-parameter normalisation and the limit penalty off (the
    defaults since issue 18), the raw D-optimality gain of the former reward."""
    sigma2 = np.array([2.0, 0.5])
    env = TorqueArmEnv(reward="information", sigma2=sigma2, information_prior=1e-3,
                       reward_options={"baseline": None, "normalize": False, "limit_penalty": 0.0,
                                       "sign_eps": 0.0})
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(1)
    rewards, qs, dqs, ddqs = [], [], [], []
    for _ in range(300):
        q, dq = obs[:2].copy(), obs[2:4].copy()
        obs, r, *_ = env.step(rng.uniform(-8, 8, size=2) * np.array([1.0, 0.3]))
        qs.append(q), dqs.append(dq), ddqs.append((obs[2:4] - dq) / env.dt)
        rewards.append(r)
    base = env.information_model
    W = base.observation_matrix(np.array(qs), np.array(dqs), np.array(ddqs))
    w = np.tile(1.0 / sigma2, len(qs))
    F = 1e-3 * np.eye(base.n_params) + W.T @ (w[:, None] * W)
    expected = np.linalg.slogdet(F)[1] - base.n_params * np.log(1e-3)
    assert sum(rewards) == pytest.approx(expected, rel=1e-9)
    assert all(r >= -1e-12 for r in rewards)  # information never decreases
    env.close()


def test_leaving_the_bounds_terminates_with_a_reason():
    env = TorqueArmEnv(backend="fake", backend_options={"dynamics": "double_integrator"})
    env.reset(seed=0)
    for _ in range(2000):
        _, _, terminated, _, info = env.step(np.array([15.0, 0.0]))
        if terminated:
            break
    assert terminated and "left the observation bounds" in info["termination_reason"]
    env.close()


def test_replay_backend_env_ends_with_the_log(tmp_path):
    from dynid_env.experiment.recording import Recording

    t = np.arange(30) * 1e-3
    rec = Recording(t=t, q=np.column_stack([t, -t]), dq=np.ones((30, 2)), tau_measured=np.zeros((30, 2)))
    env = TorqueArmEnv(backend="replay", backend_options={"recording": rec})
    env.reset(seed=0)
    steps = 0
    terminated = False
    while not terminated:
        _, _, terminated, _, info = env.step(np.zeros(2))
        steps += 1
    assert steps == 30 and "END_OF_DATA" in info["termination_reason"]
    env.close()


def test_render_rgb_array_headless():
    env = TorqueArmEnv(render_mode="rgb_array", render_size=(160, 120))
    env.reset(seed=0, options={"q0": [0.0, 0.0]})
    down = env.render()
    env.reset(seed=0, options={"q0": [1.5, -1.0]})
    moved = env.render()
    assert down.shape == (120, 160, 3) and down.dtype == np.uint8
    assert down.std() > 1.0 and np.abs(down.astype(int) - moved).mean() > 0.5
    env.close()
    env.close()  # closing twice is allowed
    assert TorqueArmEnv().render() is None  # no render_mode


def test_reset_options_are_checked():
    env = TorqueArmEnv()
    with pytest.raises(UnknownOptionError):
        env.reset(options={"q_0": [0, 0]})
    with pytest.raises(ShapeError):
        env.reset(options={"q0": [0, 0, 0]})
    with pytest.raises(InputError, match="needs reference"):
        TorqueArmEnv(reward="tracking")
    env.close()


@pytest.mark.filterwarnings(TORQUE_BOX_RECOMMENDATION)
def test_network_env_passes_check_env_against_a_loopback_robot():
    from dynid_env.envs.registration import ENV_IDS
    from dynid_env.backends.network.server import RobotServer

    assert set(ENV_IDS) <= set(gym.registry)
    with RobotServer(watchdog_s=2.0) as server:
        host, port = server.address
        env = gym.make("dynid_env/TorqueArmNetwork-v0", backend_options={"address": f"{host}:{port}"})
        try:
            # a real (nondeterministic) backend is supervised by default
            assert env.spec.nondeterministic and env.unwrapped.supervised
            assert env.unwrapped.backend.name == "safety" and env.unwrapped.backend.backend.name == "network"
            # the checker's render/close checks make a second env; the robot serves one client at a time
            check_env(env.unwrapped, skip_render_check=True, skip_close_check=True)
        finally:
            env.close()
        env.close()  # closing twice is allowed


def test_fast_path_never_bypasses_a_wrapping_backend(planar2):
    """A backend overriding step() (a supervisor, say) is called even if it forwards step_floats."""
    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.plugins.backend import Backend

    calls = []

    class Counting(PyBulletBackend):
        def step(self, tau):
            calls.append(tau)
            return super().step(tau)

    class Forwarding(Backend):
        name = "forwarding"

        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, attr):  # blind forwarding, step_floats included
            return getattr(self.inner, attr)

        n_dof = property(lambda self: self.inner.n_dof)
        control_dt = property(lambda self: self.inner.control_dt)

        def reset(self, q0, dq0=None, *, seed=None):
            return self.inner.reset(q0, dq0, seed=seed)

        def step(self, tau):
            calls.append(tau)
            return self.inner.step(tau)

    for backend in (Counting(model=planar2), Forwarding(PyBulletBackend(model=planar2))):
        calls.clear()
        env = TorqueArmEnv(backend=backend)
        env.reset(seed=0)
        env.step(np.array([1.0, 0.5]))
        assert len(calls) == 1
        env.close()
    plain = TorqueArmEnv()
    assert plain._backend_step.__name__ == "step_floats"
    plain.close()


def test_information_reward_with_the_paper_model():
    from dynid_env.model.planar2_paper import Planar2PaperModel

    env = TorqueArmEnv(reward="information", information_model=Planar2PaperModel())
    env.reset(seed=0)
    total = sum(env.step(np.array([6.0, 1.0]))[1] for _ in range(50))
    assert env.information_model.n_params == 9 and total > 0
    env.close()
    with pytest.raises(InputError, match="linear model of the arm's 2 joints"):
        TorqueArmEnv(reward="information", information_model=object())


def test_step_before_reset_is_refused_without_order_enforcing():
    env = gym.make(ENV_ID)
    try:
        with pytest.raises(InputError, match="before reset"):
            env.step(np.zeros(2))
    finally:
        env.close()


def test_supervised_env_refuses_a_bad_reference_and_ends_the_episode_on_a_stop():
    from dynid_env.errors import SafetyStop
    from dynid_env.trajectory.fourier import FourierTrajectory

    # a = 6 rad/s at 0.05 Hz: |dq| reaches 6 > 5.2 rad/s
    fast = FourierTrajectory(a=[[6.0], [0.0]], b=[[0.0], [0.0]], q0=[0.0, 0.0], period=20.0)
    with pytest.raises(SafetyStop, match="velocity"):
        TorqueArmEnv(reference=fast, safety=True)
    env = TorqueArmEnv(safety={"position_margin": 0.0})
    assert env.supervised and not TorqueArmEnv().supervised  # simulators are unsupervised by default
    env.reset(seed=0, options={"q0": [3.13, 0.0], "dq0": [4.0, 0.0]})
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(np.zeros(2))
        if terminated:
            break
    assert terminated and info["termination_reason"].startswith("safety stop (")
    with pytest.raises(InputError, match="reset"):
        env.step(np.zeros(2))
    env.close()
