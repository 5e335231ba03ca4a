"""The ``"replay"`` backend: plays a recorded log back as if it were the arm.

It ignores the torques it is given (the log's torques are what they were) and
returns sample after sample of a :class:`~dynid_env.experiment.recording.Recording`, so a
pipeline written against a live backend can be re-run offline on old data.

Timing: ``reset`` returns sample 0; the ``k``-th ``step`` returns sample ``k``
with ``tau_measured`` of sample ``k - 1`` (the torque the arm moved under from
sample ``k - 1`` to ``k``, see :mod:`dynid_env.plugins.backend`).  Once the log is
exhausted every further step repeats the last sample with
:attr:`~dynid_env.plugins.backend.Status.END_OF_DATA` set.
"""

from __future__ import annotations

import numpy as np

from dynid_env.plugins.backend import Backend, BackendState, Status

from dynid_env.errors import BackendError, InputError, RecordingError, ShapeError
from dynid_env.input_checks import reject_unknown

__all__ = ["ReplayBackend"]


class ReplayBackend(Backend):
    """Replay a recording (see the module docstring).

    Parameters (keyword-only)
    -------------------------
    recording : Recording or path
        The log to play (``.npz`` or native ``.csv``).
    model : optional, checked against the recording's number of joints.
    check_start : float or None
        If a number, ``reset(q0)`` raises unless ``q0`` is within this
        distance (rad, max norm) of the log's first sample.  Default: ``None``
        (``q0`` is ignored).
    """

    name = "replay"

    def __init__(self, *, recording=None, model=None, check_start=None, **unknown) -> None:
        reject_unknown(unknown, "ReplayBackend", ["recording", "model", "check_start"])
        from dynid_env.experiment.recording import Recording

        if recording is None:
            raise InputError("the replay backend needs recording= (a Recording or a .npz/.csv path)")
        if not isinstance(recording, Recording):
            recording = Recording.load(recording)
        if model is not None and model.n_dof != recording.n_dof:
            raise RecordingError(f"the recording has {recording.n_dof} joints, the model {model.n_dof}")
        self.recording = recording
        self.check_start = check_start
        self._k = None

    @property
    def n_dof(self) -> int:
        return self.recording.n_dof

    @property
    def control_dt(self) -> float:
        return self.recording.sample_period

    def _sample(self, k: int, tau_row: int | None, status=Status.OK) -> BackendState:
        rec = self.recording
        tau = np.zeros(rec.n_dof) if tau_row is None else rec.tau_measured[tau_row].copy()
        dq = None if rec.dq is None else rec.dq[k].copy()
        truth = {name[len("truth_"):]: v[k].copy() for name, v in rec.extras.items() if name.startswith("truth_")}
        return BackendState(float(rec.t[k] - rec.t[0]), rec.q[k].copy(), dq, tau, status, truth or None)

    def reset(self, q0, dq0=None, *, seed=None) -> BackendState:
        q0 = np.asarray(q0, dtype=float)
        if q0.shape != (self.n_dof,):
            raise ShapeError(f"expected q0 of shape ({self.n_dof},), got {q0.shape}")
        if self.check_start is not None and np.max(np.abs(q0 - self.recording.q[0])) > self.check_start:
            raise BackendError(f"q0={q0.tolist()} is not the log's first sample {self.recording.q[0].tolist()} "
                               f"(within {self.check_start} rad)")
        self._k = 0
        return self._sample(0, None)

    def step(self, tau) -> BackendState:
        if self._k is None:
            raise BackendError("step() called before reset(); call reset(q0) first")
        tau = np.asarray(tau, dtype=float)
        if tau.shape != (self.n_dof,):
            raise ShapeError(f"expected tau of shape ({self.n_dof},), got {tau.shape}")
        if not np.all(np.isfinite(tau)):
            raise InputError(f"tau must be finite, got {tau.tolist()}")
        last = self.recording.n_samples - 1
        if self._k >= last:
            state = self._sample(last, last, Status.END_OF_DATA)
            # time keeps advancing so that callers relying on t never see it stall
            self._k += 1
            return BackendState(state.t + (self._k - last) * self.control_dt, state.q, state.dq,
                                state.tau_measured, state.status, state.truth)
        self._k += 1
        return self._sample(self._k, self._k - 1)
