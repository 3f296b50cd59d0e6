"""The steepest slope climbed, per friction coefficient and fan model, by each controller against
the static bound: one chart of an HROM sweep (``wair sweep --plant hrom --compare-controllers``).

From the runs' summaries (``wair.sim.summary``) of a sweep over slopes x mu x fan models (and
controllers), for every fan model (its deflection half-angle, degrees; 180 the free-direction
model), mu and "bound" (each controller that ran, "hrom-mpc" or "vlip", and "static"):

- a controller's steepest slope: the steepest slope of the sweep at which its run succeeded
  (``success``), with the gentlest at which it failed beside it (a climb can fail below a slope
  it climbs, e.g. on the tracking bound);
- the static bound: the steepest slope of the sweep at which the statics hold the robot with no
  fan beyond T_max (``thrust.static_feasible``: ``wair.statics.ClimbStatics`` on the diagonal
  pair, the same fans, ``HromMpcSettings.foot_force_min`` a foot, the pitch within the range the
  controllers allow: ``wair.sim.summary.controller_statics``). It is a bound for these slopes:
  a finer sweep can only raise it to the next slope of ``wair design``.

Files (``write_climb``): ``climb.csv`` (``COLUMNS``, one row per fan model, mu and bound; an empty
cell where no slope of the sweep succeeded), ``climb.json`` (the slopes, those rows, and every
run's cell: ``CELL_COLUMNS``) and ``climb.png`` (or ``.svg``, ``.pdf``: ``write_climb``'s
``format``): one panel per fan model, the steepest slope against mu, one line per bound.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from .figures import DPI, FigureFormat, figure, figure_legend
from .files import write_json, write_table

#: Columns of ``climb.csv`` (degrees).
COLUMNS = (
    "fan_deflection_deg", "mu", "bound", "steepest_slope_deg", "gentlest_failed_slope_deg",
    "successes", "slopes",
)  # fmt: skip
#: Columns of a run's cell in ``climb.json`` (degrees, N).
CELL_COLUMNS = (
    "controller", "fan_deflection_deg", "mu", "slope_deg", "success", "failure", "failure_time_s",
    "mean_total_N", "max_per_fan_N", "static_minimum_N", "static_feasible", "mean_over_static_minimum",
)  # fmt: skip
#: Line styles of the bounds in ``climb.png`` (the static bound a wide band under the runs', so
#: that equal values stay visible).
STYLES = {
    "static": {"color": "0.6", "lw": 7, "alpha": 0.45, "solid_capstyle": "round", "zorder": 1},
    "hrom-mpc": {"marker": "o", "color": "tab:blue", "lw": 1.6, "ms": 7, "zorder": 3},
    "vlip": {
        "marker": "s",
        "ls": "--",
        "color": "tab:orange",
        "lw": 1.4,
        "ms": 5,
        "mfc": "none",
        "zorder": 4,
    },
}


def fan_deflection_deg(summary: dict) -> float:
    """The fan model of an HROM run's summary: its deflection half-angle, degrees (to 1e-9)."""
    return round(summary["hrom"]["thrust"]["fan_model"]["deflection_deg"], 9)


def cell(summary: dict) -> dict:
    """A run's cell (``CELL_COLUMNS``) from its summary (an HROM run's)."""
    thrust, failure = summary["thrust"], summary["failure"]
    return {
        "controller": summary["controller"],
        "fan_deflection_deg": fan_deflection_deg(summary),
        "mu": summary["inputs"]["mu"],
        "slope_deg": summary["inputs"]["slope_deg"],
        "success": summary["success"],
        "failure": None if failure is None else failure["constraint"],
        "failure_time_s": None if failure is None else failure["time_s"],
    } | {k: thrust[k] for k in CELL_COLUMNS[7:]}


def steepest_rows(cells: Sequence[dict]) -> list[dict]:
    """The rows of ``COLUMNS``: per fan model, mu and bound (the controllers in the cells, then
    "static"), the steepest slope that succeeded (None: none did), the gentlest that failed."""
    controllers = sorted({c["controller"] for c in cells}, key=lambda c: (c != "hrom-mpc", c))
    rows = []
    for deflection in sorted({c["fan_deflection_deg"] for c in cells}):
        for mu in sorted({c["mu"] for c in cells}):
            case = [c for c in cells if (c["fan_deflection_deg"], c["mu"]) == (deflection, mu)]
            outcomes = {b: {} for b in [*controllers, "static"]}
            for c in case:
                outcomes[c["controller"]][c["slope_deg"]] = bool(c["success"])
                outcomes["static"].setdefault(c["slope_deg"], bool(c["static_feasible"]))  # None: no posture
            for bound, by_slope in outcomes.items():
                ok = [s for s, success in by_slope.items() if success]
                failed = [s for s, success in by_slope.items() if not success]
                rows.append({
                    "fan_deflection_deg": deflection, "mu": mu, "bound": bound,
                    "steepest_slope_deg": max(ok, default=None),
                    "gentlest_failed_slope_deg": min(failed, default=None),
                    "successes": len(ok), "slopes": len(by_slope),
                })  # fmt: skip
    return rows


def climb_figure(rows: Sequence[dict], title: str = ""):
    """One panel per fan model: the steepest slope climbed against mu, per bound (``STYLES``),
    the legend under the panels; the ``Figure``."""
    deflections = sorted({r["fan_deflection_deg"] for r in rows})
    fig = figure(max(5.0, 4.2 * len(deflections)), 5.2)
    axes = fig.subplots(1, len(deflections), sharey=True, squeeze=False)[0]
    for ax, deflection in zip(axes, deflections, strict=True):
        for bound in dict.fromkeys(r["bound"] for r in rows):
            rs = sorted((r for r in rows if (r["fan_deflection_deg"], r["bound"]) == (deflection, bound)),
                        key=lambda r: r["mu"])  # fmt: skip
            mus = [r["mu"] for r in rs]
            steepest = [math.nan if r["steepest_slope_deg"] is None else r["steepest_slope_deg"] for r in rs]
            label = "static bound (statics, no fan beyond T_max)" if bound == "static" else f"{bound} runs"
            ax.plot(mus, steepest, label=label, **STYLES.get(bound, {"marker": "d"}))
        model = "free direction" if deflection >= 180 else f"{deflection:g} deg vanes"
        ax.set_title(f"fans: {model}", fontsize=10)
        ax.set_xlabel("friction coefficient mu")
        ax.set_ylim(-2, 92)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("steepest slope of the sweep climbed (deg)")
    figure_legend(fig, axes, ncol=3)
    fig.suptitle("The steepest slope climbed" + (f": {title}" if title else ""), fontsize=11)
    return fig


def write_climb(
    summaries: Sequence[dict], out_dir: str | Path, title: str = "", format: str = "png", dpi: int = DPI
) -> list[Path]:
    """``climb.csv``, ``climb.json`` and ``climb.png`` of an HROM sweep's ``summaries`` into
    ``out_dir`` (existing), the chart in ``format`` ("png", "svg" or "pdf") at ``dpi``
    (``wair.report.figures.FigureFormat``: ValueError on a bad one, before any file is written);
    the paths written."""
    style, out = FigureFormat(format, dpi), Path(out_dir)
    cells = [cell(s) for s in summaries]
    rows = steepest_rows(cells)
    data = {
        "title": title,
        "slopes_deg": sorted({c["slope_deg"] for c in cells}),
        "method": "per fan model, mu and bound, the steepest slope of the sweep a controller's run "
        "succeeded at, and at which the statics hold the robot with no fan beyond T_max "
        "(wair.report.climb_chart)",
        "rows": rows,
        "cells": cells,
    }
    return [
        write_table(out / "climb.csv", COLUMNS, rows),
        write_json(out / "climb.json", data),
        style.save(climb_figure(rows, title), out / "climb.png"),
    ]


def format_steepest(rows: Sequence[dict]) -> str:
    """For the terminal: per fan model and mu, each bound's steepest slope."""
    lines = []
    for key in dict.fromkeys((r["fan_deflection_deg"], r["mu"]) for r in rows):
        parts = []
        for r in (r for r in rows if (r["fan_deflection_deg"], r["mu"]) == key):
            top = r["steepest_slope_deg"]
            parts.append(f"{r['bound']} {'none' if top is None else f'{top:g} deg'}")
        lines.append(f"fans {key[0]:g} deg, mu {key[1]:g}: steepest slope " + ", ".join(parts))
    return "\n".join(lines)
