"""Figures written the way every output of the project is: to a temporary file, then renamed."""

from __future__ import annotations

from pathlib import Path

from .atomic import atomic_path


def save_figure(fig, path, dpi: int = 110) -> Path:
    """Write a matplotlib figure to ``path`` (PNG by its suffix) atomically and close it."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return path
