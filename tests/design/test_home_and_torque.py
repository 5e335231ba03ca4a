"""Trajectories around a home posture, per-joint limit overrides and torque limits (issue 17)."""

import numpy as np
import pytest

from dynid_env.design.limit_rows import PeakConstraints
from dynid_env.design.optimizer import DesignProgress, DesignStart, design_trajectory, random_excitation
from dynid_env.design.problem import DesignProblem
from dynid_env.errors import InfeasibleError, InputError
from dynid_env.experiment.safety import check_trajectory
from dynid_env.model.base_parameters import compute_base_parameters
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.model.robots import load_robot
from dynid_env.trajectory.limits import LimitOverrideWarning, TrajectoryLimits, home_posture, override_limits

# one-sided ranges like Unitree Z1's joint 2 [0, 2.97] and Franka's joint 4 [-3.07, -0.07]
ONE_SIDED = TrajectoryLimits([0.0, -3.07], [2.97, -0.07], [5.2, 5.2], [4.5, 4.5])
SMALL = dict(n_harmonics=5, period=20.0, rate=10.0, starts=1, screen=4, shortlist=1, maxiter=60)


@pytest.fixture(scope="module")
def franka():
    robot = load_robot("franka_panda")
    return robot, compute_base_parameters(robot, seed=0)


def test_home_posture_mid_zero_given_and_refused():
    np.testing.assert_allclose(home_posture(ONE_SIDED), [1.485, -1.57])
    lim = TrajectoryLimits([-np.inf, -np.inf, 0.5], [np.inf, 1.0, np.inf], [1.0] * 3, [1.0] * 3)
    np.testing.assert_allclose(home_posture(lim), [0.0, 1.0 - np.pi, 0.5 + np.pi])  # continuous, one-sided
    np.testing.assert_allclose(home_posture(ONE_SIDED, [1.0, -1.0]), [1.0, -1.0])
    with pytest.raises(InfeasibleError, match=r"home posture of joint 2 \('j2'\) at 0 rad is not strictly inside "
                                              r"its position limits \[-3.07, -0.07\]"):
        home_posture(ONE_SIDED, [1.0, 0.0], joint_names=["j1", "j2"])
    with pytest.raises(InfeasibleError, match=r"joint 1 at 0 rad .* \[0, 2.97\]"):
        home_posture(ONE_SIDED, "zero")  # on the bound is not inside
    with pytest.raises(InputError, match="expected home 'mid', 'zero'"):
        home_posture(ONE_SIDED, "middle")


def test_overrides_replace_per_joint_and_warn_when_wider():
    lim = override_limits(ONE_SIDED, lower=[np.nan, -2.0], upper=[2.0, np.nan])
    np.testing.assert_allclose(lim.lower, [0.0, -2.0])
    np.testing.assert_allclose(lim.upper, [2.0, -0.07])
    with pytest.warns(LimitOverrideWarning, match=r"upper limit of joint 2 overridden to 0.5, wider than the "
                                                  r"robot's -0.07"):
        wide = override_limits(ONE_SIDED, upper=[np.nan, 0.5])
    assert wide.upper[1] == 0.5
    back = TrajectoryLimits.from_dict(ONE_SIDED.replaced(effort=[3.0, np.inf]).to_dict())
    np.testing.assert_array_equal(back.effort, [3.0, np.inf])


def test_design_on_one_sided_ranges_rests_at_home_and_stays_inside():
    res = design_trajectory(Planar2PaperModel(), "dopt", limits=ONE_SIDED, seed=1, **SMALL)
    s = res.best
    home = home_posture(ONE_SIDED)
    np.testing.assert_allclose(res.settings["q_home"], home)
    q, dq, ddq = s.trajectory.sample(np.array([0.0, 20.0]))
    np.testing.assert_allclose(q, [home, home], atol=1e-12)
    np.testing.assert_allclose(np.r_[dq, ddq], 0.0, atol=1e-12)
    assert s.feasible and s.boundary_residual < 1e-12
    check_trajectory(s.trajectory, ONE_SIDED, rate=1000.0, oversample=1, rtol=0.0)  # every millisecond
    assert s.trajectory.check_limits(ONE_SIDED, np.linspace(0, 20, 200_001)).relative_violation == 0.0


def test_peak_constraints_jacobian_matches_finite_differences():
    prob = DesignProblem(Planar2PaperModel(), ONE_SIDED, rate=10.0)
    peaks = PeakConstraints(prob)
    z = np.random.default_rng(3).normal(size=prob.n_z) * 0.2
    J = peaks.jac(z)
    d = np.random.default_rng(4).normal(size=prob.n_z)
    h = 1e-7
    fd = (peaks.fun(z + h * d) - peaks.fun(z - h * d)) / (2 * h)
    np.testing.assert_allclose(J @ d, fd, atol=1e-4)  # envelope theorem at the refined peak
    # the peaks are the continuous maxima: never below the fine grid's
    assert 1.0 - peaks.fun(z).min() >= peaks.fine_values(z).max() - 1e-12


def test_peak_rows_are_each_signals_local_maxima_in_rank_order():
    """Row 0 of a signal is its highest local maximum, then the next ones; a signal with fewer
    than N maxima repeats its lowest (so the rows of the active peak never shift)."""
    prob = DesignProblem(Planar2PaperModel(), ONE_SIDED, rate=10.0)
    peaks = PeakConstraints(prob)
    z = np.random.default_rng(5).normal(size=prob.n_z) * 0.2
    val = (1.0 - peaks.fun(z)).reshape(len(peaks.signals), peaks.n_peaks)
    fine = peaks.fine_values(z)
    for s, v in enumerate(fine):
        maxima = np.sort(v[(v >= np.roll(v, 1)) & (v > np.roll(v, -1))])[::-1]
        k = min(maxima.size, peaks.n_peaks)
        assert np.all(np.diff(val[s]) <= 1e-9)                       # rank order
        np.testing.assert_allclose(val[s, :k], maxima[:k], atol=1e-3)  # refined: close to the samples
        assert np.all(val[s, :k] >= maxima[:k] - 1e-9)                # and never below them
        np.testing.assert_allclose(val[s, k:], val[s, k - 1])          # padded with the lowest


def test_state_gradient_equals_the_pullback(franka):
    _, base = franka
    prob = DesignProblem(base, base.limits, n_harmonics=3, period=4.0, rate=10.0)
    z = np.random.default_rng(0).normal(size=prob.n_z) * 0.3
    W, D = prob.linearize(z, sign_eps=0.01)
    G = np.random.default_rng(1).normal(size=W.shape)
    np.testing.assert_allclose(prob.gradient(G, z, sign_eps=0.01), prob.pullback(G, D), rtol=1e-10, atol=1e-10)


def test_franka_random_excitation_centred_on_mid_range_passes_the_safety_check(franka):
    robot, base = franka
    lim = robot.limits.replaced(acceleration=5.0)
    traj, criteria = random_excitation(base, limits=lim, period=10.0, rate=20.0, fill=0.8, seed=1)
    np.testing.assert_allclose(traj.sample(np.array([0.0]))[0][0], home_posture(lim), atol=1e-12)
    assert np.isfinite(criteria["cond"])
    check = check_trajectory(traj, lim.replaced(effort=0.8 * lim.effort), model=robot)
    assert check.torque_checked


def test_franka_design_keeps_its_torques_within_the_fraction(franka):
    robot, base = franka
    lim = robot.limits.replaced(acceleration=5.0)
    reports = []
    res = design_trajectory(base, "dopt", limits=lim, n_harmonics=3, period=6.0, rate=10.0, starts=1, screen=2,
                            shortlist=1, maxiter=40, torque_fraction=0.4, progress_interval=1e-9,
                            progress=lambda i, n, r: reports.append(r))
    s = res.best
    assert s.feasible and res.settings["torque_fraction"] == 0.4
    assert max(r for r in s.torque["relative"] if r is not None) <= 0.4 * (1 + 1e-6)
    # the torque bound shapes the design (the share reached after 40 iterations depends on rounding: 0.39
    # with complex-step gradients, 0.389 with the reverse-mode kernel)
    assert max(s.torque["relative"]) > 0.38
    # what design promises, the safety check accepts: torques within 0.4 x effort, every millisecond
    check = check_trajectory(s.trajectory, lim.replaced(effort=0.4 * lim.effort), model=robot, rate=1000.0,
                             oversample=1)
    assert check.torque_checked
    inside = [r for r in reports if isinstance(r, DesignProgress)]
    assert inside and [r.iteration for r in inside] == sorted(r.iteration for r in inside)
    assert isinstance(reports[-1], DesignStart) and np.isfinite(inside[-1].value)


def test_home_torque_above_its_bound_is_refused(franka):
    robot, base = franka
    with pytest.raises(InfeasibleError, match=r"torque of joint 2 \('.*'\) resting at the home posture"):
        design_trajectory(base, "dopt", limits=robot.limits.replaced(acceleration=5.0), q_home=[0, 1.5, 0, -1.5,
                          0, 1.8, 0], torque_fraction=0.05, n_harmonics=3, period=6.0, rate=10.0)


def test_floor_plane_keeps_every_link_origin_above_it():
    from dynid_env.design.workspace import link_origins

    robot = load_robot("kuka_iiwa")
    base = compute_base_parameters(robot, seed=0)
    kw = dict(q_home=[0, 1.2, 0, 0, 0, 0, 0], limits=robot.limits.replaced(acceleration=5.0), n_harmonics=3,
              period=6.0, rate=10.0, starts=1, screen=2, shortlist=1, maxiter=150, seed=0)
    free = design_trajectory(base, "dopt", **kw).best.trajectory
    dense = np.linspace(0.0, 6.0, 30_001)
    # at the tilted home posture the free D-optimal design swings the outer links far below the
    # plane (measured 0.003 m and -0.30 m with one and two BLAS threads: the optimum depends on
    # the machine's floating point, the dip does not)
    assert link_origins(robot, free.sample(dense)[0])[..., 2].min() < 0.05
    s = design_trajectory(base, "dopt", floor=0.1, **kw).best
    heights = link_origins(robot, s.trajectory.sample(dense)[0])[..., 2]
    assert heights.min() >= 0.1 and s.feasible
    (floor,) = s.workspace
    assert floor["name"] == "floor" and floor["height"] == 0.1 and floor["clearance"] >= 0.0
    with pytest.raises(InfeasibleError, match=r"origin of link 1 \('lbr_iiwa_link_1'\) at the home posture is "
                                              r"0.3425 m below the floor plane"):
        design_trajectory(base, "dopt", floor=0.5, **kw)
