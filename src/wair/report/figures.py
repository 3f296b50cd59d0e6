"""The one helper set of every figure: a matplotlib figure on its own Agg canvas, and saving it.

Matplotlib is imported inside the functions (``import wair`` stays free of it), and figures are
drawn on their own Agg canvases, so nothing touches pyplot's global state or the user's backend
(``MPLBACKEND`` is never read).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: Resolution of every PNG, dots per inch.
DPI = 110


def figure(width: float, height: float, layout: str | None = "constrained"):
    """A matplotlib ``Figure`` of ``width`` x ``height`` inches on its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(fig)
    return fig


def stacked(rows: int, width: float = 8.0, height: float = 8.0):
    """A figure and its ``rows`` axes stacked over a shared time axis."""
    fig = figure(width, height)
    return fig, fig.subplots(rows, 1, sharex=True)


def save(fig, path: str | Path) -> Path:
    """Write ``fig`` as a PNG at ``DPI``; its path."""
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    return path


def step_marks(ax, t_step: float, duration: float) -> None:
    """A dotted line at the reference's velocity step ``t_step`` (s) if it is within the run."""
    if 0 < t_step < duration:
        ax.axvline(t_step, color="0.6", lw=0.8, ls=":", zorder=0)


def shade(ax, t: np.ndarray, mask: np.ndarray, color: str = "tab:red", label: str | None = None) -> None:
    """Shade the time spans where ``mask`` holds."""
    if not np.any(mask):
        return
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[b - 1] + dt, color=color, alpha=0.15, lw=0, label=label if k == 0 else None)
