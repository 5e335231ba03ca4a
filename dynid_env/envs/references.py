"""The references an env plays: their grids at the control rate, the episode's phase, and the
public reference ``q, dq, ddq`` at any time of the episode."""

from __future__ import annotations

import numpy as np

from dynid_env.errors import InputError

__all__ = ["load_reference", "ReferenceSet"]


def load_reference(reference):
    """A trajectory object (anything with ``period`` and ``sample``) or one loaded from JSON."""
    if reference is None or hasattr(reference, "period"):
        return reference
    from dynid_env.trajectory.fourier import FourierTrajectory

    return FourierTrajectory.load_json(reference)


class ReferenceSet:
    """One or more periodic references sampled every ``dt`` s (the backend's control period).

    ``rows[i][k]`` is ``[q_ref, dq_ref, ddq_ref, sin(2 pi k/K), cos(2 pi k/K)]`` of reference
    ``i`` at grid step ``k``: the reference part of the observation, one array per step.
    """

    def __init__(self, references, dt: float, n_dof: int) -> None:
        from dynid_env.experiment.runner import reference_grid

        self.trajectories = [load_reference(r) for r in references]
        self.dt = dt
        self.grids, self.rows = [], []
        for traj in self.trajectories:
            k = traj.period / dt
            if abs(k - round(k)) > 1e-9 * k:
                raise InputError(f"reference period {traj.period:g} s is not a whole number of control "
                                 f"steps of {dt:g} s")
            K = int(round(k))
            q, dq, ddq = reference_grid(traj, np.arange(K) * dt)
            if q.shape[1] != n_dof:
                raise InputError(f"the reference has {q.shape[1]} joints, the arm {n_dof}")
            phase = 2.0 * np.pi * np.arange(K) / K
            self.grids.append((q, dq, ddq))
            self.rows.append(np.column_stack([q, dq, ddq, np.sin(phase), np.cos(phase)]))
        stacked = np.concatenate(self.rows)
        n = n_dof
        self.extremes = (stacked[:, :3 * n].min(axis=0).reshape(3, n), stacked[:, :3 * n].max(axis=0).reshape(3, n))
        self.select(0, 0)

    def select(self, index: int, offset: int) -> None:
        """Play reference ``index`` starting at its grid step ``offset``."""
        self.index, self.offset = index, offset
        self.trajectory = self.trajectories[index]
        self.q, self.dq, self.ddq = self.grids[index]
        self.K = self.q.shape[0]
        self.current_rows = self.rows[index]

    def row(self, k: int) -> np.ndarray:
        """The observation's reference entries after ``k`` control steps of the episode."""
        return self.current_rows[(k + self.offset) % self.K]

    def start(self):
        """``(q_ref, dq_ref)`` at the episode's start."""
        return self.q[self.offset].copy(), self.dq[self.offset].copy()

    def at(self, t):
        """``(q, dq, ddq)`` of the episode's reference at episode time(s) ``t`` (s), analytic.

        A scalar ``t`` gives arrays of shape (n_dof,), an array of M times (M, n_dof).
        """
        t_arr = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t_arr)):
            raise InputError(f"reference time must be finite, got {t!r}")
        shift = self.offset * self.dt
        q, dq, ddq = self.trajectory.sample(np.atleast_1d(t_arr).reshape(-1) + shift)
        if t_arr.ndim == 0:
            return q[0], dq[0], ddq[0]
        return q, dq, ddq

    def phase(self, k: int) -> float:
        """Fraction of the period in [0, 1) after ``k`` control steps."""
        return ((k + self.offset) % self.K) / self.K

    def __len__(self) -> int:
        return len(self.trajectories)
