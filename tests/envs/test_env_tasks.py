"""The tasks: tracking (surviving beats crashing), reaching, the information reward (holding still
earns nothing, limits cost), reward terms in info, and a numpy cross-entropy policy search that
learns to survive on the tracking task."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from trajectory_helpers import excitation

import dynid_env  # noqa: F401
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import InputError, UnknownOptionError


def _tracking_env(**kw):
    return TorqueArmEnv(reference=excitation(2, 2.0), reward="tracking", action_repeat=10, max_episode_seconds=1.0,
                        truth_in_info=False, **kw)


def _run(env, policy, seed=0):
    obs, _ = env.reset(seed=seed)
    ret, steps = 0.0, 0
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        ret, steps = ret + r, steps + 1
        if terminated or truncated:
            return ret, steps, terminated, info


def test_tracking_reward_arithmetic_surviving_beats_crashing():
    env = _tracking_env()
    K = env.max_episode_steps
    assert K == 100 and env.task.termination_penalty == 1.0 * K  # "auto": tracking_weight x K
    crash_ret, crash_steps, crashed, info = _run(env, lambda o: np.array([15.0, 6.0]))
    assert crashed and crash_steps < K and info["reward_terms"]["termination"] == -K
    # the bound of the docs: a crash at step k < K earns at most k (b + w) - w K < b K
    assert crash_ret <= crash_steps * 2.0 - K < K * 1.0
    hold_ret, hold_steps, hold_crashed, info = _run(env, lambda o: np.zeros(2))
    assert not hold_crashed and hold_steps == K and hold_ret >= K * 1.0 > crash_ret
    terms = info["reward_terms"]
    assert terms["alive"] == 1.0 and 0.0 < terms["tracking"] <= 1.0 and "termination" not in terms
    env.close()


def test_reaching_task_draws_a_goal_and_pays_for_reaching_it():
    env = TorqueArmEnv(reward="reaching", action_repeat=10, max_episode_seconds=1.5, truth_in_info=False)
    assert env.observation_names[-2:] == ["q_goal1", "q_goal2"]
    goals = {tuple(env.reset(seed=s)[0][-2:]) for s in range(3)}
    assert len(goals) == 3
    model = env.model

    def pd_to_goal(obs):  # computed torque towards the goal
        q, dq, goal = obs[:2], obs[2:4], obs[6:8]
        ddq = 100.0 * (goal - q) - 20.0 * dq
        return np.clip(model.inverse_dynamics(q, dq, ddq)[0], -env.effort, env.effort)

    env.reset(seed=0)
    reach_ret, _, reach_crashed, info = _run(env, pd_to_goal, seed=0)
    idle_ret, *_ = _run(env, lambda o: np.zeros(2), seed=0)
    assert not reach_crashed and reach_ret > idle_ret
    assert info["reward_terms"]["reaching"] > 0.99  # on the goal at the end
    env.close()
    fixed = TorqueArmEnv(reward="reaching", reward_options={"goal": [0.5, -0.5]})
    np.testing.assert_allclose(fixed.reset(seed=0)[0][-2:], [0.5, -0.5])
    fixed.close()


def test_information_reward_holding_still_earns_nothing_and_limits_cost():
    env = TorqueArmEnv(reward="information", truth_in_info=False)
    q0 = np.array([0.4, -0.3])
    obs, _ = env.reset(seed=0, options={"q0": q0})
    hold = env.model.inverse_dynamics(q0, np.zeros(2), np.zeros(2))[0]  # exact gravity compensation
    still = [env.step(hold)[1] for _ in range(2000)]
    # ~2e-4 from the simulator's rounding-level drift; the former reward paid 81 for these 2 s
    # (8.1 per base parameter)
    assert abs(sum(still)) < 1e-3
    env.reset(seed=0, options={"q0": q0})
    rng = np.random.default_rng(0)
    moving = [env.step(hold + rng.uniform(-3, 3, size=2))[1] for _ in range(2000)]
    assert sum(moving) > 0.5
    # beyond the joint limit (3.14) the limits term costs ((q - 3.14) / 0.5)^2
    env.reset(seed=0, options={"q0": [3.34, 0.0]})
    _, r, _, _, info = env.step(np.zeros(2))
    q1 = env._state.q[0]
    assert info["reward_terms"]["limits"] == pytest.approx(-((q1 - 3.14) / 0.5) ** 2, rel=1e-9)
    assert r == pytest.approx(info["reward_terms"]["information"] + info["reward_terms"]["limits"])
    env.close()


@pytest.mark.filterwarnings("ignore:.*we recommend using a symmetric and normalized space")
@pytest.mark.parametrize("kwargs", [
    {"reward": "reaching", "dtype": "float32"},
    {"reward": "tracking", "reference": "TRAJ", "action_repeat": 5, "randomize": {"q0": 0.05, "phase": True}},
    {"reward": "information", "truth_in_info": False, "control_period": 0.002},
    {"randomize": {"friction": 0.3, "inertia": 0.2, "torque_noise_std": (0.0, 0.5), "q0": 0.1}, "lean_info": True},
], ids=["reaching-float32", "tracking-repeat-randomised", "information-2ms", "physics-randomised-lean"])
def test_check_env_on_the_new_modes(kwargs):
    kwargs = dict(kwargs)
    if kwargs.get("reference") == "TRAJ":
        kwargs["reference"] = excitation(2, 2.0)
    env = gym.make("dynid_env/TorqueArm-v0", **kwargs)
    try:
        check_env(env.unwrapped)
    finally:
        env.close()


def test_reward_options_are_checked():
    with pytest.raises(UnknownOptionError, match="did you mean 'alive_bonus'"):
        TorqueArmEnv(reference=excitation(2, 2.0), reward="tracking", reward_options={"alive_bonu": 1})
    with pytest.raises(InputError, match="tracking_scale"):
        TorqueArmEnv(reference=excitation(2, 2.0), reward="tracking", reward_options={"tracking_scale": 0})
    with pytest.raises(InputError, match="reward='none'"):
        TorqueArmEnv(reward_options={"alive_bonus": 1})


# -- a numpy cross-entropy policy search (no torch in the test suite) --------------------------
def _features(obs):
    """Tracking error, its rate and a constant: a linear function of the observation."""
    return np.concatenate([obs[6:8] - obs[:2], obs[8:10] - obs[2:4], [1.0]])


def _policy(params):
    W = params.reshape(2, 5)
    return lambda obs: np.clip(W @ _features(obs), -1.0, 1.0)


def test_cross_entropy_search_learns_a_linear_policy_that_survives():
    env = _tracking_env(action_mode="normalized")
    rng = np.random.default_rng(0)
    crash = np.zeros(10)
    crash[[4, 9]] = 1.0  # full torque on both joints: the crash-early policy
    crash_ret, crash_steps, crashed, _ = _run(env, _policy(crash))
    assert crashed
    mean, std = crash.copy(), np.full(10, 1.0)
    for it in range(8):
        pop = mean + std * rng.standard_normal((16, 10))
        returns = np.array([_run(env, _policy(p), seed=it)[0] for p in pop])
        elite = pop[np.argsort(returns)[-4:]]
        mean, std = elite.mean(axis=0), elite.std(axis=0) + 0.05
    ret, steps, terminated, _ = _run(env, _policy(mean), seed=123)
    assert not terminated and steps == env.max_episode_steps
    assert ret > crash_ret + env.max_episode_steps  # it learnt to survive the whole episode
    env.close()


def test_information_reward_on_seven_joints_with_action_repeat_is_exact():
    """The n x n lemma path (kuka_iiwa) and one row per backend step under action_repeat."""
    env = TorqueArmEnv(robot="kuka_iiwa", reward="information", action_repeat=3, truth_in_info=False,
                       reward_options={"baseline": None, "normalize": False, "limit_penalty": 0.0, "sign_eps": 0.0})
    base = env.information_model
    env.reset(seed=0)
    rng = np.random.default_rng(2)
    total, rows = 0.0, []
    q, dq = env._state.q.copy(), env._dq.copy()
    for _ in range(40):  # 120 rows: one exact resync (every 64) and Woodbury updates on both sides
        tau = rng.uniform(-0.5, 0.5, size=7)
        _, r, terminated, _, _ = env.step(tau)
        total += r
        assert not terminated
    env.close()
    # replay the same torques on a fresh backend to collect the rows independently
    replay = TorqueArmEnv(robot="kuka_iiwa", truth_in_info=False)
    replay.reset(seed=0)
    rng = np.random.default_rng(2)
    for _ in range(40):
        tau = rng.uniform(-0.5, 0.5, size=7)
        for _sub in range(3):
            obs, *_ = replay.step(tau)
            rows.append((q, dq, (obs[7:14] - dq) / replay.dt))
            q, dq = obs[:7].copy(), obs[7:14].copy()
    replay.close()
    W = base.observation_matrix(*(np.array(x) for x in zip(*rows)))
    F = 1e-6 * np.eye(base.n_params) + W.T @ W
    assert total == pytest.approx(np.linalg.slogdet(F)[1] - base.n_params * np.log(1e-6), rel=1e-8)
