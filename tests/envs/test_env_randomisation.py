"""Per-episode randomisation: seeded draws, physically consistent inertia perturbations applied
through the backend's model=, friction, sensor noise, start posture, reference phase and choice."""

from __future__ import annotations

import numpy as np
import pytest
from trajectory_helpers import excitation

from dynid_env.envs.randomisation import link_inertials, perturb_inertials, theta_from_inertials
from dynid_env.envs.spaces import check_consistent_inertia
from dynid_env.envs.torque_arm import TorqueArmEnv
from dynid_env.errors import InputError, ModelError, UnknownOptionError


@pytest.mark.parametrize("robot", ["planar2", "kuka_iiwa"])
def test_inertia_perturbations_are_physical_and_follow_the_distribution(robot, request):
    model = request.getfixturevalue("kuka") if robot == "kuka_iiwa" else request.getfixturevalue("planar2")
    np.testing.assert_allclose(theta_from_inertials(model, model.theta, link_inertials(model, model.theta)),
                               model.theta, atol=1e-12)  # the round trip
    rng = np.random.default_rng(0)
    masses = []
    for _ in range(200):
        theta = perturb_inertials(model, model.theta, rng, 0.3)
        check_consistent_inertia(model, theta)  # raises on a non-physical link
        masses.append([m for m, _, _ in link_inertials(model, theta)])
        np.testing.assert_array_equal(theta[model.n_per_joint - 2::model.n_per_joint],
                                      model.theta[model.n_per_joint - 2::model.n_per_joint])  # friction kept
    ratio = np.array(masses) / np.array([m for m, _, _ in link_inertials(model, model.theta)])
    ratio = ratio[:, np.isfinite(ratio).all(axis=0)]
    assert 0.7 <= ratio.min() and ratio.max() <= 1.3 and abs(ratio.mean() - 1.0) < 0.03


def test_an_inconsistent_link_is_named(planar2):
    theta = planar2.theta.copy()
    theta[planar2.n_per_joint + 9] = -1.0  # M2 < 0
    with pytest.raises(ModelError, match=r"link of joint 2 .*'link2'.*mass -1"):
        check_consistent_inertia(planar2, theta)
    with pytest.raises(ModelError, match=r"'link2'"):
        TorqueArmEnv(backend="fake", backend_options={"model": planar2.with_theta(theta)})


def test_inertia_randomisation_reaches_the_simulated_dynamics_through_model(planar2):
    """The fake backend simulates any theta: the episode's accelerations are those of episode_theta."""
    env = TorqueArmEnv(backend="fake", randomize={"inertia": 0.3}, truth_in_info=True)
    thetas = []
    for seed in (1, 2, 1):
        _, info = env.reset(seed=seed, options={"q0": [0.3, -0.2]})
        _, _, _, _, info = env.step(np.array([1.0, 0.5]))
        expected = planar2.with_theta(env.episode_theta).forward_dynamics([0.3, -0.2], [0.0, 0.0], [1.0, 0.5])[0]
        np.testing.assert_allclose(info["truth"]["ddq"], expected, rtol=1e-12)
        thetas.append(env.episode_theta)
    np.testing.assert_array_equal(thetas[0], thetas[2])  # seeded
    assert not np.allclose(thetas[0], thetas[1])
    env.close()


def test_inertia_randomisation_changes_the_pybullet_arm(planar2):
    """PyBulletBackend(model=...) simulates the model's theta, so the episode's arm is the drawn one."""
    env = TorqueArmEnv(randomize={"inertia": 0.3}, truth_in_info=True, safety=False)
    q0, tau = [0.3, -0.7], np.array([2.0, 0.5])
    ddq = []
    for seed in (3, 4):
        env.reset(seed=seed, options={"q0": q0})
        _, _, _, _, info = env.step(tau)
        episode = planar2.with_theta(env.episode_theta)
        expected = episode.forward_dynamics([q0], [[0.0, 0.0]], [tau])[0]
        # one control step from rest: the Coulomb term is smoothed to 0 at dq = 0, viscous is 0
        np.testing.assert_allclose(info["truth"]["ddq"], expected, rtol=1e-5)
        ddq.append(info["truth"]["ddq"])
    assert not np.allclose(ddq[0], ddq[1], rtol=1e-3)  # two draws, two arms
    nominal = planar2.forward_dynamics([q0], [[0.0, 0.0]], [tau])[0]
    assert not np.allclose(ddq[0], nominal, rtol=1e-3)
    env.close()


def test_friction_and_noise_randomisation_on_pybullet():
    env = TorqueArmEnv(randomize={"friction": 0.5, "inertia": 0.2, "torque_noise_std": ([0.1, 0.01], [0.5, 0.05])})
    fv, noise = [], []
    for seed in range(4):
        _, info = env.reset(seed=seed, options={"q0": [0.0, 0.0], "dq0": [2.0, -1.0]})
        theta = info["theta"]
        _, _, _, _, info = env.step(np.zeros(2))
        n = env.nominal_model.n_per_joint
        FV, FC = theta[[n - 2, 2 * n - 2]], theta[[n - 1, 2 * n - 1]]
        # friction at |dq| >> eps: Fv dq + Fc sgn(dq), from the velocity at the step's start
        np.testing.assert_allclose(info["truth"]["tau_friction"], FV * [2.0, -1.0] + FC * [1.0, -1.0], rtol=1e-6)
        fv.append(FV / env.nominal_model.friction_viscous)
        # the backend is built with model=nominal.with_theta(episode_theta)
        np.testing.assert_array_equal(env.backend.model.theta, env.episode_theta)
        noise.append(env.backend.torque_noise_std)
    fv, noise = np.array(fv), np.array(noise)
    assert np.all((0.5 <= fv) & (fv <= 1.5)) and np.ptp(fv) > 0.05
    assert np.all((noise >= [0.1, 0.01]) & (noise <= [0.5, 0.05])) and np.ptp(noise[:, 0]) > 0
    # the observation space covers the largest noise that may be drawn
    assert env.observation_space.high[4] >= 15.0 + 6 * 0.5
    env.close()


def test_start_posture_phase_and_reference_choice():
    a, b = excitation(2, 2.0, seed=1), excitation(2, 1.0, seed=2)
    env = TorqueArmEnv(reference=a, randomize={"q0": 0.05, "phase": True, "references": [b]})
    seen = set()
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        q_ref, dq_ref, _ = env.reference_at(0.0)
        assert 0.0 < np.abs(obs[:2] - q_ref).max() < 0.3  # perturbed around the reference at the phase
        np.testing.assert_allclose(obs[2:4], dq_ref)
        seen.add((env.references.index, env.references.offset))
    assert {i for i, _ in seen} == {0, 1} and len(seen) == 12
    o1, o2 = env.reset(seed=5)[0], env.reset(seed=5)[0]
    np.testing.assert_array_equal(o1, o2)
    env.close()


def test_randomize_options_are_checked():
    with pytest.raises(UnknownOptionError, match="did you mean 'friction'"):
        TorqueArmEnv(randomize={"fricton": 0.1})
    with pytest.raises(InputError, match=r"randomize\['inertia'\] must be a relative spread in \[0, 1\)"):
        TorqueArmEnv(randomize={"inertia": 1.5})
    from dynid_env.backends.pybullet_backend import PyBulletBackend

    with pytest.raises(InputError, match="give backend= by name"):
        TorqueArmEnv(backend=PyBulletBackend(), randomize={"friction": 0.1})
