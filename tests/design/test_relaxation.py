"""design_trajectory(relax=...): the first search stage on a relaxation of the criterion (docs/design.md)."""

import numpy as np
import pytest

from dynid_env.criteria.d_optimality import DOptimality, RidgeDOptimality
from dynid_env.design.optimizer import build_problem, design_trajectory, resolve_criterion
from dynid_env.errors import InputError, UnknownPluginError
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.trajectory.fourier import TrajectoryLimits

LIM = TrajectoryLimits.symmetric(2, 3.14, 5.2, 4.5)
SMALL = dict(limits=LIM, n_harmonics=4, period=20.0, rate=10.0, Sigma=[0.50832, 0.00499], starts=1, maxiter=80)


class Counting(RidgeDOptimality):
    """The ridge relaxation, counting the evaluations it is asked for."""

    calls = 0

    def evaluate(self, W, *, Sigma=None):
        type(self).calls += 1
        return super().evaluate(W, Sigma=Sigma)


@pytest.fixture(scope="module")
def model():
    return Planar2PaperModel()


def test_d_optimal_designs_search_with_the_ridge_first_and_report_f2(model):
    res = design_trajectory(model, "dopt", **SMALL)
    s = res.settings
    assert s["relaxation"] == {"criterion": "dopt_ridge", "options": {"ridge": 3.0}}
    assert (s["screen"], s["finalists"]) == (64, 2)
    best = res.best
    assert best.feasible
    # the value reported is F2 of the exact model, not the relaxation's
    prob = build_problem(model, LIM, n_harmonics=4, period=20.0, rate=10.0, Sigma=SMALL["Sigma"])
    W = prob.observation_matrix(prob.z_from_trajectory(best.trajectory))
    assert best.value == pytest.approx(DOptimality().evaluate(W, Sigma=prob.Sigma), rel=1e-9)
    assert best.value != pytest.approx(RidgeDOptimality().evaluate(W, Sigma=prob.Sigma), rel=1e-3)


def test_the_relaxation_is_what_the_search_evaluates(model):
    Counting.calls = 0
    res = design_trajectory(model, "dopt", relax=Counting(), **SMALL)
    assert Counting.calls > 50
    assert res.settings["relaxation"]["criterion"] == "dopt_ridge"
    assert res.best.feasible and np.isfinite(res.best.criteria["dopt"])


def test_relax_none_searches_with_the_criterion_throughout(model):
    Counting.calls = 0
    res = design_trajectory(model, "dopt", relax=None, **SMALL)
    assert res.settings["relaxation"] is None
    assert (res.settings["screen"], res.settings["finalists"]) == (32, 1)
    # explicit screening settings win over the relaxation's defaults
    res2 = design_trajectory(model, "dopt", screen=8, finalists=1, **SMALL)
    assert (res2.settings["screen"], res2.settings["finalists"]) == (8, 1)
    assert Counting.calls == 0


def test_criteria_without_a_relaxation_are_unchanged(model):
    a = design_trajectory(model, "cond", **SMALL)
    b = design_trajectory(model, "cond", relax=None, **SMALL)
    assert a.settings["relaxation"] is None and a.settings["screen"] == 32
    np.testing.assert_array_equal(a.best.z, b.best.z)


def test_a_single_smoothing_stage_still_finishes_with_the_criterion(model):
    Counting.calls = 0
    res = design_trajectory(model, "dopt", relax=Counting(), sign_eps=(0.01,), finalists=1, **SMALL)
    assert Counting.calls > 0 and res.best.feasible


def test_the_same_seed_gives_the_same_design(model):
    a = design_trajectory(model, "dopt", seed=3, **SMALL)
    b = design_trajectory(model, "dopt", seed=3, **SMALL)
    np.testing.assert_array_equal(a.best.z, b.best.z)


@pytest.mark.parametrize("relax, error, match", [
    ("ridge", UnknownPluginError, "unknown criterion 'ridge'. Available: armstrong"),
    (True, InputError, "expected relax 'auto', None or a criterion"),
    ("cond_dopt", InputError, "auxiliary variables"),
])
def test_a_bad_relaxation_is_refused(model, relax, error, match):
    with pytest.raises(error, match=match):
        design_trajectory(model, "dopt", relax=relax, **SMALL)


def test_dynid_design_relax_option_is_recorded(tmp_path, capsys):
    import json

    from dynid_env.cli import main

    args = ["design", "-r", "planar2", "-c", "dopt", "--starts", "1", "-T", "10", "--rate", "10", "--maxiter", "60"]
    for relax, expected in (("auto", "dopt_ridge"), ("none", None)):
        out = tmp_path / relax
        assert main([*args, "--relax", relax, "-o", str(out)]) == 0
        settings = json.loads((out / "summary.json").read_text())["settings"]
        assert (settings["relaxation"] or {}).get("criterion") == expected
    with pytest.raises(SystemExit):
        main([*args, "--relax", "ridge", "-o", str(tmp_path / "x")])
    assert "--relax" in capsys.readouterr().err


@pytest.mark.parametrize("limit_rows", ["peaks", "samples"])
def test_a_stage_never_ends_worse_than_it_began(model, monkeypatch, limit_rows):
    """SLSQP returns its last iterate; after a failed line search that can be far worse than its start."""
    from scipy.optimize import OptimizeResult

    from dynid_env.design import optimizer
    from dynid_env.design.starts import random_start

    prob = build_problem(model, LIM, n_harmonics=4, period=20.0, rate=10.0, Sigma=SMALL["Sigma"])
    z0 = random_start(prob, np.random.default_rng(0), (0.9, 1.0))
    f0 = DOptimality().evaluate(prob.observation_matrix(z0), Sigma=prob.Sigma)

    def failing(fun, x0, **kwargs):  # a feasible but much worse point, as after a failed line search
        x = np.asarray(x0, dtype=float) * 0.05
        return OptimizeResult(x=x, fun=fun(x), nit=3, success=False, status=8,
                              message="Positive directional derivative for linesearch")

    monkeypatch.setattr(optimizer, "minimize", failing)
    run = optimizer._optimize(prob, DOptimality(), z0, sign_eps=(0.01, 0.003), maxiter=50, ftol=1e-10,
                              search_stride=2, limit_rows=limit_rows)
    z = run["v"][:prob.n_z]
    f = DOptimality().evaluate(prob.observation_matrix(z), Sigma=prob.Sigma)
    assert f == pytest.approx(f0, abs=1e-3)  # the start kept (up to the certified scale)
    np.testing.assert_allclose(z, z0, rtol=1e-4)
    # with criterion constraints the start may break them, so the end point stands
    run = optimizer._optimize(prob, resolve_criterion("cond_dopt", {"omega2": -20.0}), z0, sign_eps=(0.01,),
                              maxiter=50, ftol=1e-10, limit_rows=limit_rows)
    assert np.abs(run["v"][:prob.n_z]).max() < 0.1 * np.abs(z0).max()


def test_progress_says_when_the_objective_is_the_relaxations(model):
    from dynid_env.design.results import DesignProgress

    seen = []

    def progress(i, n, report):
        if isinstance(report, DesignProgress):
            seen.append((report.phase, report.value))

    design_trajectory(model, "dopt", progress=progress, progress_interval=1e-9, **SMALL)
    phases = [p for p, _ in seen]
    assert "relaxed (dopt_ridge)" in phases and "search" in phases
    # the relaxed phase comes first, then F2 finishes: its values are F2's (higher than the relaxation's)
    assert phases.index("search") > phases.index("relaxed (dopt_ridge)")
    last_relaxed = max(i for i, p in enumerate(phases) if p != "search")
    assert all(p == "search" for p in phases[last_relaxed + 1:])
    assert seen[-1][1] > min(v for p, v in seen if p != "search")
