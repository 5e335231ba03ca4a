"""Plot of a trajectory's q, dq, ddq per joint with its limits (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dynid_env.files import atomic_write
from dynid_env.trajectory.fourier import time_grid

__all__ = ["plot_trajectory"]


def plot_trajectory(traj, limits, path, *, title: str = "", rate: float = 100.0):
    """PNG of q, dq, ddq per joint over one period with the limits dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = time_grid(traj.period, rate)
    states = traj.sample(t)
    labels = ("q (rad)", "dq (rad/s)", "ddq (rad/s²)")
    bounds = ((limits.lower, limits.upper), (-limits.velocity, limits.velocity),
              (-limits.acceleration, limits.acceleration))
    fig, axes = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for ax, x, lab, (lo, hi) in zip(axes, states, labels, bounds):
        for j in range(traj.n_dof):
            line, = ax.plot(t, x[:, j], label=f"joint {j + 1}")
            for b in (lo[j], hi[j]):
                if np.isfinite(b):
                    ax.axhline(b, color=line.get_color(), ls="--", lw=0.7)
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=120, format="png")
    plt.close(fig)
    return Path(path)
