"""The common tail of the report figures: x labels, title, layout, save as PNG (matplotlib, Agg)."""

from __future__ import annotations

from pathlib import Path

from dynid_env.files import atomic_write

__all__ = ["finish_figure"]


def finish_figure(fig, axes, title: str, path, *, dpi: int = 110) -> Path:
    """Label the bottom row's time axes, add ``title``, save ``fig`` to ``path`` (folders created), close it."""
    import matplotlib.pyplot as plt

    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    path = Path(path)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    plt.close(fig)
    return path
