"""SafetySupervisor on simulated backends: clamping, every stop cause, zero and hold, stop until reset."""

from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from safety_helpers import Scripted, Spy, bounded

from dynid_env.backends.fake_backend import FakeBackend
from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.errors import (StopReason, BackendError, BackendTimeoutError, InputError, ProtocolError, SafetyStop,
                              UnknownOptionError, UnsafeCommandError)
from dynid_env.model.robots import load_robot
from dynid_env.experiment.safety import STOP_REASONS, SafetySupervisor
from dynid_env.trajectory.fourier import TrajectoryLimits
from dynid_env.plugins.backend import BackendState, Status
from dynid_env.plugins.checks_backend import check_backend

LIMITS = TrajectoryLimits.symmetric(2, 1.0, 2.0, 50.0)


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


def supervised(script=None, **options):
    backend = Scripted(script)
    options.setdefault("limits", LIMITS)
    options.setdefault("effort", 5.0)
    sup = SafetySupervisor(backend, **options)
    sup.reset([0.0, 0.0])
    return sup, backend


def test_conformance():
    check_backend(lambda: SafetySupervisor(FakeBackend(n_dof=2, effort=5.0), limits=LIMITS))


def test_commands_beyond_the_limits_are_clamped_and_counted():
    sup, backend = supervised()
    state = sup.step([7.0, -1.0])
    np.testing.assert_array_equal(backend.commands[-1], [5.0, -1.0])
    assert state.status & Status.TORQUE_SATURATED
    sup.step([-9.0, 9.0])
    np.testing.assert_array_equal(backend.commands[-1], [-5.0, 5.0])
    state = sup.step([0.5, 0.5])
    assert not state.status & Status.TORQUE_SATURATED
    assert sup.clamped_steps == 2
    assert [e.reason for e in sup.events] == ["torque_clamped"]
    assert "joint 1" in sup.events[0].detail and "7" in sup.events[0].detail


def test_refuse_mode_stops_instead_and_never_sends_the_command():
    sup, backend = supervised(on_torque_limit="refuse")
    with pytest.raises(SafetyStop) as info:
        sup.step([0.0, 5.5])
    assert info.value.reason == "torque_limit" and "joint 2" in str(info.value)
    assert len(backend.commands) == 1 and not backend.commands[0].any()  # only the zero-torque stop
    assert backend.disabled == 1


@pytest.mark.parametrize("command, reason", [([np.nan, 0.0], "nan_command"), ([0.0, np.inf], "nan_command"),
                                             ([0.0, 0.0, 0.0], "bad_command"), ("ab", "bad_command"),
                                             ([[0.0, 0.0]], "bad_command")])
def test_bad_commands_stop_with_zero_torque(command, reason):
    sup, backend = supervised()
    sup.step([1.0, 1.0])
    with pytest.raises(UnsafeCommandError) as info:
        sup.step(command)
    assert info.value.reason == reason
    assert isinstance(info.value, InputError)  # the Backend contract
    np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])
    assert sup.stop_reason == reason and sup.stopped


def bad_state_at(k_bad, make):
    return lambda k, normal: make(normal) if k == k_bad else None


@pytest.mark.parametrize("make, reason, words", [
    (lambda s: BackendState(s.t, [np.nan, 0.0], s.dq, s.tau_measured), "nan_state", "q of joint 1"),
    (lambda s: BackendState(s.t, s.q, s.dq, [0.0, np.inf]), "nan_state", "tau_measured of joint 2"),
    (lambda s: BackendState(np.nan, s.q, s.dq, s.tau_measured), "nan_state", "time"),
    (lambda s: BackendState(s.t - 0.02, s.q, s.dq, s.tau_measured), "out_of_order", "did not increase"),
    (lambda s: BackendState(s.t - 0.01, s.q, s.dq, s.tau_measured), "out_of_order", "did not increase"),
    (lambda s: BackendState(s.t, s.q, s.dq, s.tau_measured, Status.STALE), "stale", "STALE"),
    (lambda s: BackendState(s.t, s.q, s.dq, s.tau_measured, Status.FAULT), "backend_fault", "FAULT"),
    (lambda s: BackendState(s.t, s.q, s.dq, s.tau_measured, Status.DISABLED), "drives_disabled", "DISABLED"),
    (lambda s: BackendState(s.t, s.q, s.dq, s.tau_measured, Status.END_OF_DATA), "end_of_data", "END_OF_DATA"),
    (lambda s: BackendState(s.t, [0.0, 1.06], s.dq, s.tau_measured), "position_limit", "joint 2 at q = 1.06"),
    (lambda s: BackendState(s.t, s.q, [-2.6, 0.0], s.tau_measured), "velocity_limit", "joint 1 at |dq| = 2.6"),
])
def test_each_state_cause_stops_and_is_named(make, reason, words):
    sup, backend = supervised(bad_state_at(3, make))
    sup.step([0.1, 0.1])
    sup.step([0.1, 0.1])
    with pytest.raises(SafetyStop) as info:
        sup.step([0.1, 0.1])
    exc = info.value
    assert exc.reason == reason and reason in STOP_REASONS
    assert words in str(exc) and f"({reason})" in str(exc)
    assert exc.t == pytest.approx(0.02)  # the last good state
    assert sup.stop_reason == reason
    assert sup.events[-1].reason == reason and words in sup.events[-1].detail
    if reason != "end_of_data":  # a finished log is not stepped again
        np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])
    assert backend.disabled == 1


def test_margins_tolerate_small_excursions_and_negative_ones_stop_early():
    inside = lambda k, s: BackendState(s.t, [1.04, 0.0], [2.4, 0.0], s.tau_measured)  # noqa: E731
    sup, _ = supervised(inside)
    sup.step([0.0, 0.0])  # 0.04 rad and 0.4 rad/s beyond the limits: within the default margins
    sup, _ = supervised(inside, position_margin=0.0)
    with pytest.raises(SafetyStop, match="position_limit"):
        sup.step([0.0, 0.0])
    early = lambda k, s: BackendState(s.t, [0.95, 0.0], s.dq, s.tau_measured)  # noqa: E731
    sup, _ = supervised(early, position_margin=-0.1)
    with pytest.raises(SafetyStop, match="position_limit"):
        sup.step([0.0, 0.0])


def test_velocity_is_differenced_when_the_backend_gives_none():
    backend = Scripted(dq_none=True)
    sup = SafetySupervisor(backend, limits=LIMITS, effort=100.0)
    sup.reset([0.0, 0.0])
    with pytest.raises(SafetyStop) as info:
        for _ in range(50):
            sup.step([100.0, 0.0])  # dq grows by 1 rad/s per step
    assert info.value.reason == "velocity_limit"
    assert backend.dq[0] > 2.5


@pytest.mark.parametrize("error, reason", [
    (BackendTimeoutError("no reply to COMMAND seq 7 within 0.1 s"), "timeout"),
    (ProtocolError("malformed datagram: bad CRC"), "protocol_error"),
    # the raiser names the cause (reason=); the supervisor never reads the text
    (ProtocolError("stale state from x: time went from 1.0 to 0.9 (seq 4)", reason=StopReason.OUT_OF_ORDER),
     "out_of_order"),
    (BackendError("the controller at x refused COMMAND (nothing listens there: not started, or it died)",
                  reason=StopReason.CONNECTION_LOST), "connection_lost"),
    (BackendError("simulator exploded"), "backend_error"),
])
def test_backend_errors_stop_without_commanding_it_again(error, reason):
    def script(k, s):
        if k == 2:
            raise error

    sup, backend = supervised(script)
    sup.step([0.1, 0.0])
    with pytest.raises(SafetyStop) as info:
        sup.step([0.1, 0.0])
    assert info.value.reason == reason
    assert info.value.__cause__ is error
    assert str(error) in str(info.value)
    assert len(backend.commands) == 2  # nothing sent after the failure ...
    assert backend.disabled == 1       # ... but the drives are asked to switch off
    assert "sent nothing more" in sup.events[-1].detail


def test_slow_step_trips_the_watchdog():
    def slow(k, s):
        if k == 2:
            time.sleep(0.06)

    sup, backend = supervised(slow, step_timeout=0.03)
    sup.step([0.0, 0.0])
    with bounded(1.0), pytest.raises(SafetyStop) as info:
        sup.step([0.0, 0.0])
    assert info.value.reason == "watchdog" and "step_timeout = 0.03 s" in str(info.value)
    assert sup.max_step_seconds >= 0.06


def test_ctrl_c_during_a_step_is_a_safe_stop():
    def interrupt(k, s):
        if k == 2:
            raise KeyboardInterrupt

    sup, backend = supervised(interrupt)
    sup.step([0.3, 0.0])
    with pytest.raises(SafetyStop) as info:
        sup.step([0.3, 0.0])
    assert info.value.reason == "interrupted"
    np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])


def test_after_a_stop_steps_raise_until_reset():
    sup, backend = supervised(bad_state_at(1, lambda s: BackendState(s.t, s.q, s.dq, s.tau_measured, Status.FAULT)))
    with pytest.raises(SafetyStop):
        sup.step([0.0, 0.0])
    n_sent = len(backend.commands)
    for _ in range(3):
        with pytest.raises(SafetyStop) as info:
            sup.step([0.0, 0.0])
        assert info.value.reason == "stopped" and "backend_fault" in str(info.value) and "reset()" in str(info.value)
    with pytest.raises(InputError):  # a bad command is still an InputError while stopped
        sup.step([np.nan, 0.0])
    assert len(backend.commands) == n_sent
    sup.reset([0.0, 0.0])
    assert sup.stop_reason is None and sup.events == [] and not sup.stopped
    backend.script = lambda k, s: None
    sup.step([0.0, 0.0])


def test_reset_refuses_a_start_outside_the_limits():
    backend = Spy(Scripted())
    sup = SafetySupervisor(backend, limits=LIMITS)
    for q0, dq0, words in (([1.2, 0.0], None, "q0 of joint 1"), ([0.0, 0.0], [0.0, 3.0], "dq0 of joint 2")):
        with pytest.raises(SafetyStop) as info:
            sup.reset(q0, dq0)
        assert info.value.reason == "reset_limits" and words in str(info.value)
    assert backend.resets == []
    with pytest.raises(BackendError, match="before reset"):
        sup.step([0.0, 0.0])


def test_zero_stop_on_pybullet_sends_one_zero_command(planar2):
    spy = Spy(PyBulletBackend(model=planar2))
    sup = SafetySupervisor(spy, on_stop="zero")
    sup.reset([0.0, 0.0])
    with pytest.raises(SafetyStop) as info:
        for _ in range(2000):
            sup.step([15.0, 6.0])
    assert info.value.reason == "velocity_limit"
    breach = spy.states[-2]  # the state that broke the limit, before the zero command
    assert np.abs(breach.dq).max() > 5.2 + 0.5
    np.testing.assert_array_equal(spy.commands[-1], [0.0, 0.0])
    assert np.all(np.abs(np.array(spy.commands[:-1])) <= planar2.limits.effort)
    sup.close()


def test_hold_brakes_to_the_last_safe_position_with_bounded_torque(planar2):
    spy = Spy(PyBulletBackend(model=planar2))
    sup = SafetySupervisor(spy, on_stop="hold", hold_time=1.0, hold_torque_fraction=0.8)
    sup.reset([0.0, 0.0])
    n_push = 0
    with pytest.raises(SafetyStop) as info:
        for n_push in range(2000):
            sup.step([15.0, 6.0])
    assert info.value.reason == "velocity_limit"
    q_safe = np.asarray(spy.states[n_push].q)  # states[0] is the reset; states[n_push] the last safe one
    hold = np.array(spy.commands[n_push + 1:])
    assert hold.shape[0] == 1000  # hold_time / control_dt
    assert np.all(np.abs(hold) <= 0.8 * planar2.limits.effort + 1e-12)
    final = spy.states[-1]
    assert np.abs(final.dq).max() < 0.05  # at rest
    assert np.abs(np.asarray(final.q) - q_safe).max() < 0.05  # back at the last safe position
    assert "held the last safe position" in str(info.value).lower()
    sup.close()


def test_hold_falls_back_to_zero_when_measurements_are_not_trusted():
    sup, backend = supervised(bad_state_at(2, lambda s: BackendState(s.t, s.q, s.dq, s.tau_measured, Status.STALE)),
                              on_stop="hold")
    sup.step([1.0, 1.0])
    with pytest.raises(SafetyStop, match="stale"):
        sup.step([1.0, 1.0])
    assert len(backend.commands) == 3  # two commands, one zero-torque stop: no hold loop
    np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])


def test_emergency_stop_from_outside_a_step():
    sup, backend = supervised()
    sup.step([1.0, 1.0])
    sup.emergency_stop(detail="the controller crashed")
    assert sup.stop_reason == "experiment_error" and "the controller crashed" in sup.events[-1].detail
    np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])
    sup.emergency_stop()  # already stopped: nothing more
    assert len(sup.events) == 1


def test_delegation_and_options(planar2):
    inner = PyBulletBackend(model=planar2, torque_noise_std=[0.5, 0.1])
    sup = SafetySupervisor(inner)
    assert sup.model is planar2 and sup.n_dof == 2 and sup.control_dt == inner.control_dt
    np.testing.assert_array_equal(sup.torque_noise_std, [0.5, 0.1])
    np.testing.assert_array_equal(sup.effort_limits, planar2.limits.effort)
    with pytest.raises(AttributeError):
        sup.step_reference  # methods are not passed through: they would bypass the checks
    with pytest.raises(UnknownOptionError, match="on_stop"):
        SafetySupervisor(inner, on_stp="zero")
    with pytest.raises(InputError, match="on_stop"):
        SafetySupervisor(inner, on_stop="brake")
    with pytest.raises(InputError, match="already supervised"):
        SafetySupervisor(sup)
    with pytest.raises(InputError, match="limits"):
        SafetySupervisor(FakeBackend(n_dof=2))
    assert SafetySupervisor(inner, effort=[1.0, 20.0]).effort_limits.tolist() == [1.0, 20.0]
    sup.close()


@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=2))
@settings(max_examples=60, deadline=None)
def test_what_reaches_the_backend_is_the_command_clipped_to_the_limits(command):
    sup, backend = supervised(effort=[5.0, 2.0])
    state = sup.step(command)
    sent = backend.commands[-1]
    np.testing.assert_array_equal(sent, np.clip(command, [-5.0, -2.0], [5.0, 2.0]))
    clipped = not np.array_equal(sent, command)
    assert bool(state.status & Status.TORQUE_SATURATED) == clipped and sup.clamped_steps == int(clipped)


def test_the_supervisor_reads_the_contracts_facts_and_disable_through():
    inner = PyBulletBackend(torque_noise_std=(0.5, 0.05))
    with SafetySupervisor(inner) as sup:
        np.testing.assert_array_equal(sup.torque_noise_std, inner.torque_noise_std)
        assert sup.physics_dt == inner.physics_dt and sup.stats is None and sup.model is inner.model
        assert set(sup.facts()) == set(inner.facts())
        with pytest.raises(AttributeError, match="set it there"):
            sup.torque_noise_std = 0.0
        assert not hasattr(sup, "step_reference")  # methods are never forwarded (they would bypass it)
    sup, backend = supervised()
    assert sup.disable() is None and backend.disabled == 1  # disable() reaches the drives


def test_a_simulator_is_not_watched_by_the_wall_clock_unless_asked():
    """A slow step of a deterministic (simulated) backend moves nothing: the default watchdog is
    for real arms and bridges (not deterministic), where the drives keep going while we wait."""
    def slow(k, s):
        if k == 2:
            time.sleep(0.06)

    sup, backend = supervised(slow)
    assert backend.deterministic and sup.step_timeout == float("inf")
    for _ in range(3):
        sup.step([0.0, 0.0])

    class RealLike(FakeBackend):
        deterministic = False

    real = SafetySupervisor(RealLike(n_dof=2, effort=5.0), limits=LIMITS)
    assert real.step_timeout == 1.0
