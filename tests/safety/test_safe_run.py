"""run_supervised: complete runs are saved complete, stopped runs are saved incomplete, nothing recorded is lost."""

from __future__ import annotations

import numpy as np
import pytest
from safety_helpers import Spy, excitation

from dynid_env.backends.pybullet_backend import PyBulletBackend
from dynid_env.experiment.controllers import ComputedTorque
from dynid_env.errors import InputError, SafetyStop, UnknownOptionError
from dynid_env.experiment.recording import Recording
from dynid_env.model.robots import load_robot
from dynid_env.experiment.supervised_run import run_supervised, stop_summary
from dynid_env.experiment.safety import SafetySupervisor
from dynid_env.plugins.backend import BackendState, Status


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="module")
def traj():
    return excitation(2, 1.0)


class FaultAt(Spy):
    """PyBullet with a drive fault reported at step ``k_fault``."""

    def __init__(self, model, k_fault):
        super().__init__(PyBulletBackend(model=model))
        self.k_fault = k_fault

    def step(self, tau):
        state = super().step(tau)
        if len(self.commands) == self.k_fault:
            return BackendState(state.t, state.q, state.dq, state.tau_measured, Status.FAULT, state.truth)
        return state


@pytest.mark.parametrize("suffix", [".npz", ".csv"])
def test_a_complete_run_is_saved_complete(planar2, traj, tmp_path, suffix):
    out = tmp_path / f"run{suffix}"
    backend = PyBulletBackend(model=planar2, torque_noise_std=[0.1, 0.01])
    rec = run_supervised(backend, traj, periods=2, out_path=out, seed=3)
    backend.close()
    loaded = Recording.load(out)
    assert loaded.metadata["complete"] is True and "stop_reason" not in loaded.metadata
    assert loaded.metadata["backend"] == "pybullet"
    safety = loaded.metadata["safety"]
    assert safety["reason"] is None and safety["steps"] == 2000 and safety["clamped_steps"] == 0
    assert safety["trajectory_check"]["torque_checked"] is True
    np.testing.assert_array_equal(loaded.tau_measured, rec.tau_measured)
    assert loaded.n_samples == 200 and loaded.period_boundaries.tolist() == [0, 100, 200]
    assert not list(tmp_path.glob(".*"))  # no temporary file left behind


def test_the_supervised_run_equals_the_unsupervised_one(planar2, traj):
    from dynid_env.experiment.runner import run_experiment

    direct = run_experiment(PyBulletBackend(model=planar2, torque_noise_std=[0.2, 0.02]), traj, periods=1, seed=5)
    guarded = run_supervised(PyBulletBackend(model=planar2, torque_noise_std=[0.2, 0.02]), traj, periods=1, seed=5)
    np.testing.assert_array_equal(direct.q, guarded.q)
    np.testing.assert_array_equal(direct.tau_measured, guarded.tau_measured)


def test_a_stop_saves_the_partial_recording_marked_incomplete(planar2, traj, tmp_path):
    out = tmp_path / "partial.npz"
    backend = FaultAt(planar2, k_fault=1355)
    with pytest.raises(SafetyStop) as info:
        run_supervised(backend, traj, periods=3, out_path=out, on_stop="hold")
    exc = info.value
    assert exc.reason == "backend_fault" and exc.saved_path == out
    rec = Recording.load(out)
    assert rec.metadata["complete"] is False
    assert rec.metadata["stop_reason"].startswith("backend_fault: safety stop (backend_fault)")
    assert [e["reason"] for e in rec.metadata["safety"]["events"]] == ["backend_fault"]
    assert rec.n_samples == 136  # steps 0, 10, ..., 1350 were logged
    assert rec.period_boundaries.tolist() == [0, 100]
    np.testing.assert_array_equal(rec.q, exc.partial_recording.q)
    # and the samples are the ones the arm produced, row k = step 10 k
    np.testing.assert_array_equal(rec.q[-1], backend.states[1350].q)
    np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])  # a faulted drive gets zero torque, no hold


def test_a_controller_crash_still_makes_the_arm_safe(planar2, traj, tmp_path):
    class Crashing(ComputedTorque):
        def __call__(self, k, q, dq):
            if k == 300:
                raise ZeroDivisionError("bug in the controller")
            return super().__call__(k, q, dq)

    backend = Spy(PyBulletBackend(model=planar2))
    sup = SafetySupervisor(backend)
    with pytest.raises(ZeroDivisionError):
        run_supervised(sup, traj, periods=1, controller=Crashing(planar2), out_path=tmp_path / "x.npz")
    assert sup.stop_reason == "experiment_error"
    np.testing.assert_array_equal(backend.commands[-1], [0.0, 0.0])


def test_an_unwritable_path_keeps_the_recording_on_the_exception(planar2, traj, tmp_path):
    (tmp_path / "a_file").write_text("not a folder")
    out = tmp_path / "a_file" / "run.npz"  # a missing folder would be created; one under a file cannot
    with pytest.raises(SafetyStop) as info:
        run_supervised(FaultAt(planar2, k_fault=500), traj, periods=1, out_path=out)
    exc = info.value
    assert exc.saved_path is None and exc.partial_recording.n_samples == 50  # steps 0, 10, ..., 490
    assert any("could not be saved" in note for note in exc.__notes__)


def test_options_are_checked(planar2, traj, tmp_path):
    backend = PyBulletBackend(model=planar2)
    with pytest.raises(UnknownOptionError, match="on_stop"):
        run_supervised(backend, traj, on_stp="hold")
    with pytest.raises(InputError, match=".npz or .csv"):
        run_supervised(backend, traj, out_path=tmp_path / "run.txt")
    with pytest.raises(InputError, match="already a SafetySupervisor"):
        run_supervised(SafetySupervisor(backend), traj, on_stop="hold")
    backend.close()


def test_stop_summary_says_why_and_where_the_data_went(planar2, traj, tmp_path):
    out = tmp_path / "s.npz"
    with pytest.raises(SafetyStop) as info:
        run_supervised(FaultAt(planar2, k_fault=500), traj, periods=1, out_path=out)
    line = stop_summary(info.value)
    assert line.startswith("safety stop (backend_fault) after t = 0.499 s: the backend reported status")
    assert line.endswith(f"partial recording (50 samples) saved to {out}")
    assert "\n" not in line
    with pytest.raises(SafetyStop) as info:
        run_supervised(PyBulletBackend(model=planar2), excitation(2, 1.0, vmax=9.0, amax=90.0), out_path=out)
    assert stop_summary(info.value).endswith("nothing was recorded")


def test_an_environment_is_supervised_through_its_backend(planar2, traj):
    from dynid_env.envs.torque_arm import TorqueArmEnv

    env = TorqueArmEnv(backend=PyBulletBackend(model=planar2))
    rec = run_supervised(env, traj, periods=1)
    assert rec.metadata["complete"] is True and rec.metadata["backend"] == "pybullet"
    env.close()
