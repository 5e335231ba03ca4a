"""The design optimizer on small cases (M = 200): feasibility, gradients, reproducibility, errors."""

import numpy as np
import pytest

from dynid_env.criteria import Condition, DOptimality
from dynid_env.design.optimizer import design_trajectory, resolve_criterion
from dynid_env.design.problem import DesignProblem
from dynid_env.errors import InfeasibleError, InputError
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.trajectory.fourier import TrajectoryLimits
from dynid_env.plugins.criterion import Criterion, RankOneRows

LIM = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)
# per-joint variances scaled by 200/2000 so that F2 keeps the scale of the paper's M = 2000 setup
SIGMA = [0.50832, 0.00499]
SMALL = dict(limits=LIM, n_harmonics=5, period=20.0, rate=10.0, Sigma=SIGMA, starts=1, screen=4, shortlist=1)


@pytest.fixture(scope="module")
def model():
    return Planar2PaperModel()


def test_chain_rule_matches_finite_differences_in_z(model):
    prob = DesignProblem(model, LIM, rate=10.0, Sigma=SIGMA)
    z = np.random.default_rng(0).normal(size=prob.n_z) * 0.3
    W, D = prob.linearize(z, sign_eps=0.05)
    for crit in (Condition(), DOptimality()):
        g = prob.pullback(crit.gradient(W, Sigma=prob.Sigma), D)
        d = np.random.default_rng(1).normal(size=prob.n_z)
        h = 1e-6
        f = lambda u: crit.evaluate(prob.observation_matrix(u, sign_eps=0.05), Sigma=prob.Sigma)
        assert g @ d == pytest.approx((f(z + h * d) - f(z - h * d)) / (2 * h), rel=1e-5)
    # rank-one rows and their dense form pull back alike
    rng = np.random.default_rng(2)
    rows = RankOneRows(rng.normal(size=(3, W.shape[0])), rng.normal(size=(3, W.shape[1])))
    np.testing.assert_allclose(prob.pullback_rows(rows, D), prob.pullback_rows(rows.dense(), D), rtol=1e-10)


def test_grid_view_is_a_quadrature_of_the_full_information(model):
    prob = DesignProblem(model, LIM, rate=100.0, Sigma=[5.0832, 0.0499])
    z = np.random.default_rng(0).normal(size=prob.n_z) * 0.3
    full = DOptimality().evaluate(prob.observation_matrix(z), Sigma=prob.Sigma)
    view = prob.view(4)
    coarse = DOptimality().evaluate(view.observation_matrix(z), Sigma=view.Sigma)
    assert coarse == pytest.approx(full, abs=0.05)


def test_cond_design_is_feasible_reproducible_and_better_than_its_start(model):
    r1 = design_trajectory(model, "cond", seed=3, maxiter=100, **SMALL)
    r2 = design_trajectory(model, "F1", seed=3, maxiter=100, **SMALL)
    s = r1.best
    assert s.feasible
    np.testing.assert_array_equal(s.z, r2.best.z)
    assert s.boundary_residual <= 1e-9
    assert s.grid["max_violation"] <= 1e-6
    assert s.fine["relative_violation"] <= 1e-3
    assert s.criteria["cond"] < 3.5          # random feasible starts sit at cond ~ 5-30
    assert set(s.criteria) >= {"armstrong", "cond", "gautier_khalil", "presse_gautier", "dopt", "hadamard"}
    # reported values are the exact model's (sign, not tanh)
    W = model.observation_matrix(*s.trajectory.sample(np.arange(200) / 10.0))
    assert s.criteria["cond"] == pytest.approx(np.linalg.cond(W), rel=1e-10)


def test_cond_dopt_meets_its_embedded_constraint(model):
    res = design_trajectory(model, "cond_dopt", options={"omega2": -72.0}, seed=0, **SMALL)
    s = res.best
    assert s.criteria["dopt"] <= -72.0
    assert s.constraints["F2 <= omega2"] >= 0
    assert s.value == s.criteria["cond_dopt"] == s.criteria["cond"]


def test_goal_attainment_moves_past_attainable_goals(model):
    res = design_trajectory(model, "goal_attainment", options={"goal_cond": 6.0, "goal_dopt": -65.0}, seed=0, **SMALL)
    s = res.best
    assert s.value < 0                    # both goals met with room to spare
    assert s.criteria["cond"] < 6.0 and s.criteria["dopt"] < -65.0


def test_numerical_base_parameters_of_a_urdf_arm():
    from dynid_env.model.base_parameters import compute_base_parameters
    from dynid_env.model.robots import load_robot

    robot = load_robot("planar2")
    base = compute_base_parameters(robot, seed=0)
    res = design_trajectory(base, "dopt", limits=LIM, n_harmonics=4, period=10.0, rate=10.0, starts=1, screen=2,
                            sign_eps=(0.01,))
    assert res.best.feasible
    assert res.best.grid["max_violation"] <= 1e-6


@pytest.mark.parametrize("kwargs, match", [
    (dict(n_harmonics=1), "too few harmonics"),
    (dict(limits=TrajectoryLimits([0.5, -1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.0]), q_home="zero"),
     r"home posture of joint 1 at 0 rad is not strictly inside its position limits \[0.5, 1\]"),
    (dict(n_harmonics=2, rate=0.2), "too few samples"),
])
def test_infeasible_settings_name_the_constraint(model, kwargs, match):
    settings = {**SMALL, **kwargs}
    with pytest.raises(InfeasibleError, match=match):
        design_trajectory(model, "cond", **settings)


def test_unattainable_omega2_is_reported(model):
    with pytest.raises(InfeasibleError, match="F2 <= omega2"):
        design_trajectory(model, "cond_dopt", options={"omega2": -150.0}, maxiter=15, **SMALL)


def test_non_identifiable_parameters_fail_early():
    from dynid_env.model.robots import load_robot

    robot = load_robot("planar2")  # standard parameters: W is rank deficient for every trajectory
    with pytest.raises(InfeasibleError, match="rank"):
        design_trajectory(robot, "cond", limits=LIM, rate=10.0)


def test_criterion_resolution():
    assert resolve_criterion("F4").name == "cond_dopt"
    assert resolve_criterion("cond_dopt", {"omega2": -70}).omega2 == -70
    with pytest.raises(InputError, match="options given together"):
        resolve_criterion(Condition(), {"x": 1})
    with pytest.raises(TypeError, match="unknown option 'bogus'"):
        design_trajectory(Planar2PaperModel(), "cond", bogus=1)


class _LogDetNoGradient(Criterion):
    """A third-party-style criterion: value only, no gradient, no formulation override."""

    name = "logdet_no_gradient"
    needs_sigma = True

    def evaluate(self, W, *, Sigma=None):
        sign, logdet = np.linalg.slogdet(W.T @ (W / Sigma[:, None]))
        return float(-logdet) if sign > 0 else float("inf")


def test_a_plain_criterion_without_gradient_needs_no_special_case(model):
    res = design_trajectory(model, _LogDetNoGradient, maxiter=30, sign_eps=(0.01,), **SMALL)
    s = res.best
    assert s.feasible
    assert s.value == pytest.approx(s.criteria["dopt"], rel=1e-9)
    assert s.value < -70.0          # random starts sit near -60


class _NaNGradient(Criterion):
    name = "nan_gradient_design"

    def evaluate(self, W, *, Sigma=None):
        return float(np.linalg.cond(W))

    def gradient(self, W, *, Sigma=None):
        return np.full_like(W, np.nan)


class _NaNValue(Criterion):
    name = "nan_value_design"

    def evaluate(self, W, *, Sigma=None):
        return float("nan")


@pytest.mark.parametrize("crit, what", [(_NaNGradient(), "gradient"), (_NaNValue(), "value")])
def test_a_criterion_returning_nan_fails_every_start_with_the_reason(crit, what):
    with pytest.raises(InfeasibleError, match=rf"every start failed \(2\); the first: the criterion returned NaN "
                                              rf"in its {what}"):
        design_trajectory(Planar2PaperModel(), crit, starts=2, maxiter=30, seed=0)
