"""The LinearModel contract: every model class has the same members with the same signatures."""

import inspect

import numpy as np
import pytest

from dynid_env.errors import InputError
from dynid_env.identification.identify import resolve_model
from dynid_env.model.base_parameters import BaseParameterModel, compute_base_parameters
from dynid_env.model.contract import LinearModel, ModelSpec
from dynid_env.model.planar2_paper import Planar2PaperModel
from dynid_env.model.regressor_derivatives import generic_state_derivatives, regressor_state_derivatives
from dynid_env.model.robot_model import JointLimits, RobotModel
from dynid_env.model.robots import load_robot

METHODS = ("regressor", "observation_matrix", "inverse_dynamics", "regressor_state_derivatives")


@pytest.fixture(scope="module")
def models():
    planar2 = load_robot("planar2")
    urdf = load_robot("kuka_iiwa")  # a URDF from pybullet_data
    return {"robot": planar2, "urdf": urdf, "base": compute_base_parameters(planar2), "paper": Planar2PaperModel()}


def states(n, m=4, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (m, n)), rng.uniform(-1, 1, (m, n)), rng.uniform(-1, 1, (m, n))


def test_every_model_satisfies_the_protocol_with_the_protocols_signatures(models):
    for key, model in models.items():
        assert isinstance(model, LinearModel), key
        for meth in METHODS:
            want = inspect.signature(getattr(LinearModel, meth))
            got = inspect.signature(getattr(type(model), meth))
            assert got == want, f"{key}.{meth}{got} differs from the contract's {want}"
        assert isinstance(model.limits, JointLimits), key
        assert isinstance(model.name, str) and model.name, key
        assert len(model.param_names) == model.n_params == model.theta.shape[0], key


def test_something_without_the_members_is_not_a_linear_model():
    class OnlyRegressor:
        n_dof = 2

        def regressor(self, q, dq, ddq, *, sign_eps=0.0):
            return np.zeros((len(q), 2, 1))

    assert not isinstance(OnlyRegressor(), LinearModel)


def test_members_agree_with_each_other(models):
    for key, model in models.items():
        q, dq, ddq = states(model.n_dof)
        Y = model.regressor(q, dq, ddq)
        assert Y.shape == (4, model.n_dof, model.n_params), key
        np.testing.assert_allclose(model.observation_matrix(q, dq, ddq), Y.reshape(-1, model.n_params))
        # theta is optional everywhere and defaults to the model's own
        np.testing.assert_allclose(model.inverse_dynamics(q, dq, ddq), Y @ model.theta, atol=1e-12)
        doubled = model.inverse_dynamics(q, dq, ddq, 2 * model.theta)
        np.testing.assert_allclose(doubled, 2 * (Y @ model.theta), atol=1e-12)
        with pytest.raises(InputError, match="theta"):
            model.inverse_dynamics(q, dq, ddq, np.zeros(model.n_params + 1))


def test_the_three_parameter_sets_give_the_same_torques(models):
    q, dq, ddq = states(2, m=6, seed=3)
    tau = models["robot"].inverse_dynamics(q, dq, ddq)
    np.testing.assert_allclose(models["base"].inverse_dynamics(q, dq, ddq), tau, atol=1e-10)
    np.testing.assert_allclose(models["paper"].inverse_dynamics(q, dq, ddq), tau, atol=1e-10)


def test_state_derivatives_come_from_the_model_itself(models):
    q, dq, ddq = states(2, m=5, seed=1)
    pm = models["paper"]
    Y, D = pm.regressor_state_derivatives(q, dq, ddq, sign_eps=0.05)
    Yg, Dg = generic_state_derivatives(pm, q, dq, ddq, sign_eps=0.05)
    np.testing.assert_allclose(D, Dg, atol=1e-12)
    np.testing.assert_allclose(Y, Yg, atol=1e-14)
    assert D.shape == (6, 5, 2, 9)

    class Counting(Planar2PaperModel):  # a subclass keeps its own (closed-form) method
        calls = 0

        def regressor_state_derivatives(self, q, dq, ddq, *, sign_eps: float) -> tuple[np.ndarray, np.ndarray]:
            Counting.calls += 1
            return super().regressor_state_derivatives(q, dq, ddq, sign_eps=sign_eps)

    regressor_state_derivatives(Counting(), q, dq, ddq, sign_eps=0.05)
    assert Counting.calls == 1
    for key in ("robot", "base"):
        _, D = models[key].regressor_state_derivatives(q, dq, ddq, sign_eps=0.05)
        assert D.shape == (6, 5, 2, models[key].n_params)
    with pytest.raises(InputError, match="sign_eps > 0"):
        models["base"].regressor_state_derivatives(q, dq, ddq, sign_eps=0.0)


@pytest.mark.parametrize("kind, cls", [("paper", Planar2PaperModel), ("base", BaseParameterModel),
                                       ("standard", RobotModel)])
def test_resolve_model_declares_spec_and_truth(kind, cls):
    model = resolve_model("planar2", kind)
    assert type(model) is cls and isinstance(model, LinearModel)
    assert model.spec == ModelSpec("planar2", kind, None)
    assert ModelSpec.from_dict(model.spec.to_dict()) == model.spec
    # nothing attached at run time: no instance attribute outside the class's declared ones
    assert not {"dynid_spec", "dynid_truth"} & set(vars(model))
    robot = load_robot("planar2")
    q, dq, ddq = states(2, m=3, seed=2)
    np.testing.assert_allclose(model.inverse_dynamics(q, dq, ddq), robot.inverse_dynamics(q, dq, ddq), atol=1e-10)


def test_model_spec_rejects_unknown_kinds_and_names_the_field():
    with pytest.raises(InputError, match=r"ModelSpec.kind must be one of .*got 'bogus'"):
        ModelSpec("planar2", "bogus")
    with pytest.raises(InputError, match="model spec dict"):
        ModelSpec.from_dict({"kind": "paper"})


def test_paper_model_for_robot_carries_the_robots_values():
    robot = load_robot("planar2", limits={"velocity": 1.0})
    pm = Planar2PaperModel.for_robot(robot)
    assert pm.name == "planar2" and pm.spec is None
    np.testing.assert_allclose(pm.limits.velocity, [1.0, 1.0])
    np.testing.assert_allclose(pm.theta, Planar2PaperModel().theta)


PUBLIC_PACKAGES = ("dynid_env.model", "dynid_env.identification", "dynid_env.validation", "dynid_env.paper",
                   "dynid_env.processing", "dynid_env.suite", "dynid_env.plugins", "dynid_env.criteria",
                   "dynid_env.estimators")


def test_every_public_module_declares_all_and_its_names_exist():
    import importlib
    import pkgutil

    modules = ["dynid_env.input_checks", "dynid_env.json_safe", "dynid_env.figures"]
    for pkg_name in PUBLIC_PACKAGES:
        pkg = importlib.import_module(pkg_name)
        modules.append(pkg_name)
        modules += [f"{pkg_name}.{m.name}" for m in pkgutil.iter_modules(pkg.__path__) if not m.name.startswith("_")]
    missing = []
    for name in modules:
        module = importlib.import_module(name)
        if not hasattr(module, "__all__"):
            missing.append(name)
            continue
        for public in module.__all__:
            assert getattr(module, public, None) is not None, f"{name}.__all__ lists {public!r}, which is not there"
    # suite/spec.py belongs to the CLI/spec work (issue 11); it may gain its __all__ there
    assert missing in ([], ["dynid_env.suite.spec"]), f"modules without __all__: {missing}"
