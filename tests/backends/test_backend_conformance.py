"""check_backend over every discovered backend, and check_backend itself catching violations."""

from __future__ import annotations

import numpy as np
import pytest

from dynid_env.backends.fake_backend import FakeBackend
from dynid_env.experiment.recording import Recording
from dynid_env.plugins.backend import Backend, BackendState
from dynid_env.plugins.checks_backend import BackendCheckError, check_backend
from dynid_env.plugins.registry import get_host


def _small_recording():
    t = np.arange(20) * 1e-3
    q = np.column_stack([np.sin(t), np.cos(t)])
    return Recording(t=t, q=q, dq=q * 0.1, tau_measured=q * 2.0)


def _factory(name, planar2):
    """Zero-configuration factories for backends this package knows how to configure."""
    from dynid_env.backends.pybullet_backend import PyBulletBackend
    from dynid_env.backends.replay_backend import ReplayBackend

    return {
        "pybullet": lambda: PyBulletBackend(model=planar2),
        "fake": lambda: FakeBackend(model=planar2),
        "replay": lambda: ReplayBackend(recording=_small_recording()),
    }.get(name)


@pytest.mark.parametrize("name", get_host().backends.names())
def test_every_discovered_backend_conforms(name, planar2):
    if name == "network":  # needs a robot to talk to: a loopback robot server on 127.0.0.1
        from dynid_env.backends.network.backend import NetworkBackend
        from dynid_env.backends.network.server import RobotServer

        with RobotServer() as server:
            check_backend(lambda: NetworkBackend(address=server.address))
        return
    factory = _factory(name, planar2)
    assert factory is not None, (f"backend {name!r} is registered but this test does not know how to build it; "
                                 "add a factory to _factory()")
    check_backend(factory)


def test_builtin_backends_are_registered_through_the_hook():
    names = get_host().backends.names()
    assert {"pybullet", "fake", "replay"} <= set(names)
    assert get_host().backends.info("pybullet").builtin


def test_fake_double_integrator_conforms():
    check_backend(lambda: FakeBackend(n_dof=3))


class _IgnoresNaN(FakeBackend):
    name = "ignores-nan"

    def step(self, tau):
        return super().step(np.nan_to_num(np.asarray(tau, dtype=float)[: self.n_dof]))


class _WrongClock(FakeBackend):
    name = "wrong-clock"

    def step(self, tau):
        s = super().step(tau)
        return BackendState(s.t * 2, s.q, s.dq, s.tau_measured, s.status, s.truth)


class _NotDeterministic(FakeBackend):
    name = "random"
    _rng = np.random.default_rng()

    def step(self, tau):
        s = super().step(tau)
        return BackendState(s.t, s.q + self._rng.normal(size=self.n_dof), s.dq, s.tau_measured, s.status)


class _WrongFacts(FakeBackend):
    name = "wrong-facts"
    torque_noise_std = (0.1, 0.2, 0.3)  # three values for a 2-joint arm


class _BadEffort(FakeBackend):
    name = "bad-effort"

    @property
    def effort_limits(self):
        return np.array([1.0, -1.0])


@pytest.mark.parametrize("cls, message", [
    (_WrongFacts, "torque_noise_std must have length n_dof=2"),
    (_BadEffort, "effort_limits must be > 0"),
    (_IgnoresNaN, "NaN torque must raise"),
    (_WrongClock, "advanced t by"),
    (_NotDeterministic, "claims deterministic"),
])
def test_check_backend_reports_the_broken_rule(cls, message):
    with pytest.raises(BackendCheckError, match=message):
        check_backend(lambda: cls(n_dof=2))


def test_backend_base_is_abstract():
    with pytest.raises(TypeError):
        Backend()


def test_the_contract_names_every_attribute_that_wrappers_and_the_runner_read():
    from dynid_env.plugins.backend import FACTS, RECORDED_FACTS

    fake = FakeBackend(n_dof=2)
    assert fake.model is None and fake.disable() is None and fake.facts() == {}
    assert set(RECORDED_FACTS) <= set(FACTS)
    for fact in FACTS:  # a documented default on the base class, no getattr(..., None) needed
        assert getattr(Backend, fact) is None
