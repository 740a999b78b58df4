"""The figures of the reports: matplotlib without a display, PNGs written atomically."""

from __future__ import annotations

from pathlib import Path

from wbc._io import atomic_open


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (no display needed); imported on first use,
    so an experiment that draws nothing does not pay for it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` as a PNG (atomically: a reader never sees half a file) and
    close it; returns ``path``."""
    with atomic_open(path, "wb") as f:
        fig.savefig(f, format="png", dpi=dpi)
    pyplot().close(fig)
    return Path(path)
