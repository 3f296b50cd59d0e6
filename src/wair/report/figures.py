"""The one helper set of every figure: a matplotlib figure on its own Agg canvas, the file format
it is written in (``FigureFormat``), its legends off the data and its panels with nothing to show.

Matplotlib is imported inside the functions (``import wair`` stays free of it), and figures are
drawn on their own Agg canvases, so nothing touches pyplot's global state or the user's backend
(``MPLBACKEND`` is never read). Animations are GIF whatever the format (Pillow).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Formats of the static figures (matplotlib's writers), the first the default.
FORMATS = ("png", "svg", "pdf")
#: Resolution of every PNG by default, dots per inch, and the range accepted.
DPI = 110
DPI_RANGE = (10, 1200)
#: Below this absolute value, in a panel's own units (N, deg, mm, ...), a curve is zero.
ZERO = 1e-6
#: The words on a panel whose every curve is zero throughout the run.
NONE_IN_RUN = "none in this run"


@dataclass(frozen=True)
class FigureFormat:
    """How the static figures of a writer are written: ``format`` one of ``FORMATS`` ("png",
    "svg" or "pdf") and ``dpi`` the resolution, dots per inch, an integer in ``DPI_RANGE`` (a PNG's
    pixels are inches x dpi; an SVG or PDF is vector, dpi only sets the pixels of an image drawn
    inside it). Animations stay GIF at their own size. Raises ValueError naming the argument."""

    format: str = FORMATS[0]
    dpi: int = DPI

    def __post_init__(self) -> None:
        if not isinstance(self.format, str) or self.format not in FORMATS:
            raise ValueError(f"format: expected one of {', '.join(FORMATS)}, got {self.format!r}")
        lo, hi = DPI_RANGE
        if (
            isinstance(self.dpi, bool)
            or not isinstance(self.dpi, numbers.Integral)
            or not lo <= self.dpi <= hi
        ):
            raise ValueError(f"dpi: expected an integer in [{lo}, {hi}] dots per inch, got {self.dpi!r}")

    def name(self, file_name: str) -> str:
        """``file_name`` (e.g. "sweep.png", as listed) in this format; a GIF's unchanged."""
        path = Path(file_name)
        return file_name if path.suffix == ".gif" else path.with_suffix(f".{self.format}").name

    def names(self, file_names: tuple[str, ...]) -> tuple[str, ...]:
        """Each of ``file_names`` in this format (``name``)."""
        return tuple(self.name(n) for n in file_names)

    def save(self, fig, path: str | Path) -> Path:
        """Write ``fig`` at ``path`` with its suffix made this format's; the path written. SVG
        and PDF carry no date and SVG fixed element ids, so the same figure gives the same bytes."""
        from matplotlib import rc_context

        path = Path(path)
        path = path.with_name(self.name(path.name))
        metadata = {"svg": {"Date": None}, "pdf": {"CreationDate": None}}.get(self.format)
        with rc_context({"svg.hashsalt": "wair"}):
            fig.savefig(path, format=self.format, dpi=self.dpi, metadata=metadata)
        return path


#: The default: PNG at ``DPI``.
PNG = FigureFormat()


def figure(width: float, height: float, layout: str | None = "constrained"):
    """A matplotlib ``Figure`` of ``width`` x ``height`` inches on its own Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout=layout)
    FigureCanvasAgg(fig)
    return fig


def stacked(rows: int, width: float = 10.0, height: float = 8.0):
    """A figure and its ``rows`` axes stacked over a shared time axis (room on the right for the
    panels' legends: ``finish``)."""
    fig = figure(width, height)
    return fig, fig.subplots(rows, 1, sharex=True)


def is_zero(values) -> bool:
    """Whether every finite value of ``values`` is within ``ZERO`` of 0 (all NaN: True)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return v.size == 0 or float(np.max(np.abs(v))) <= ZERO


def _curves(ax) -> list:
    """The curves of ``ax``: its lines with more than two points (not reference lines)."""
    return [line for line in ax.get_lines() if len(line.get_ydata()) > 2]


def legend(ax, fontsize: float = 7, **kw):
    """The legend of ``ax`` right of its axes, off the data; a curve zero throughout the run is
    labelled so ("(0 throughout)")."""
    for line in _curves(ax):
        label = line.get_label()
        if not label.startswith("_") and is_zero(line.get_ydata()):
            line.set_label(f"{label} (0 throughout)")
    return ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=fontsize, **kw)


def finish(ax, fontsize: float = 7, with_legend: bool = True, **kw) -> bool:
    """A time-series panel's last touch: its ``legend`` (``with_legend``) or, where every curve on
    it is zero throughout the run (``is_zero``), the words ``NONE_IN_RUN`` in its middle, no
    legend and the axis kept about 0; whether the panel was empty."""
    curves = _curves(ax)
    if curves and all(is_zero(line.get_ydata()) for line in curves):
        what = ", ".join(c.get_label() for c in curves if not c.get_label().startswith("_"))
        text = NONE_IN_RUN + (f"\n({what}: 0 throughout)" if what else "")
        box = {"facecolor": "white", "edgecolor": "0.7", "boxstyle": "round"}
        ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", bbox=box, zorder=5)
        ax.set_ylim(-1.0, 1.0)
        return True
    if with_legend:
        legend(ax, fontsize, **kw)
    return False


def step_marks(ax, t_step: float | None, duration: float) -> None:
    """A dotted line at the reference's velocity step ``t_step`` (s) if it is within the run (None:
    a reference profile, no step)."""
    if t_step is not None and 0 < t_step < duration:
        ax.axvline(t_step, color="0.6", lw=0.8, ls=":", zorder=0)


def shade(ax, t: np.ndarray, mask: np.ndarray, color: str = "tab:red", label: str | None = None) -> None:
    """Shade the time spans where ``mask`` holds."""
    if not np.any(mask):
        return
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    for k, (a, b) in enumerate(zip(edges[::2], edges[1::2])):
        ax.axvspan(t[a], t[b - 1] + dt, color=color, alpha=0.15, lw=0, label=label if k == 0 else None)


def figure_legend(fig, axes, ncol: int = 4, fontsize: float = 8):
    """One legend for ``axes`` (their labelled artists, each label once) under the figure, off
    every panel (the constrained layout makes room)."""
    entries: dict[str, object] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    return fig.legend(
        list(entries.values()), list(entries), loc="outside lower center", ncol=ncol, fontsize=fontsize
    )
