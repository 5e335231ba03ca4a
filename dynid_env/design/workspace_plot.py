"""The path of the arm in space for a designed trajectory: what the joint-space plot does not show
(does the arm swing through the table, or into itself?).

:func:`plot_workspace` draws the origin of every link over one period in three views (top x-y,
side x-z, front y-z), the end of the chain (the tip link's frame) bold, the home posture as dots,
and the floor plane when the design had one; with other workspace constraints (distances between
links, plugins) a fourth panel draws each of their clearances over time.  ``dynid design`` writes
it as ``workspace.png``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dynid_env.design.workspace import _chain, link_origins
from dynid_env.files import atomic_write
from dynid_env.model.kinematics import link_frames
from dynid_env.trajectory.fourier import time_grid

__all__ = ["tip_path", "plot_workspace"]


def tip_path(model, q) -> np.ndarray:
    """Origin of the tip link's frame (the end of the chain) in the base frame, shape (M, 3)."""
    chain = _chain(model)
    R, p = link_frames(model, np.atleast_2d(np.asarray(q, dtype=float)))
    last = chain.joints[-1]
    tip = np.zeros(3) if getattr(last, "tip_p", None) is None else np.asarray(last.tip_p, dtype=float)
    return p[:, -1] + R[:, -1] @ tip


def plot_workspace(model, trajectory, path, *, rate: float = 100.0, floor: float | None = None,
                   title: str | None = None, constraints=()) -> Path:
    """Write the three views of the arm's path over one period of ``trajectory`` to ``path`` (PNG);
    ``constraints`` (workspace constraints bound to ``model``): their clearances over time too."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    chain = _chain(model)
    t = time_grid(trajectory.period, rate)
    q = trajectory.sample(t)[0]
    links = link_origins(model, q).real          # (M, n, 3)
    tip = tip_path(model, q)
    home_links = link_origins(model, trajectory.sample(np.zeros(1))[0]).real[0]
    home_tip = tip_path(model, trajectory.sample(np.zeros(1))[0])[0]
    views = (("top view", 0, 1), ("side view", 0, 2), ("front view", 1, 2))
    constraints = list(constraints or ())
    fig, axes = plt.subplots(1, 3 + bool(constraints), figsize=(13 + 4 * bool(constraints), 4.2))
    names = [j.link_name for j in chain.joints]
    for ax, (label, a, b) in zip(axes, views):
        for i in range(links.shape[1]):
            ax.plot(links[:, i, a], links[:, i, b], lw=0.6, alpha=0.6, label=f"origin of {names[i]}" if a == 0 and b == 1 else None)
        ax.plot(tip[:, a], tip[:, b], "k", lw=1.6, label="tip" if a == 0 and b == 1 else None)
        chain_home = np.vstack([np.zeros(3), home_links, home_tip])
        ax.plot(chain_home[:, a], chain_home[:, b], "o-", color="gray", ms=3, lw=1.0,
                label="home posture" if a == 0 and b == 1 else None)
        if floor is not None and b == 2:
            ax.axhline(floor, color="tab:red", ls="--", lw=1.0)
        ax.set_xlabel("xyz"[a] + " (m)")
        ax.set_ylabel("xyz"[b] + " (m)")
        ax.set_title(label, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    if constraints:
        ax = axes[3]
        for c in constraints:
            c.bind(model)
            for label, values in zip(c.labels, np.asarray(c.clearance(q)).T):
                ax.plot(t, values, lw=0.9, label=label[:60])
        ax.axhline(0.0, color="tab:red", ls="--", lw=1.0)
        ax.set_xlabel("t (s)")
        ax.set_ylabel("clearance (m), >= 0 kept")
        ax.set_title("workspace constraints", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="center right", fontsize=7)
    fig.suptitle(title or "the arm's path over one period" + ("" if floor is None else f" (floor at z = {floor:g} m)"),
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.86, 1))
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=110, format="png")
    plt.close(fig)
    return path
