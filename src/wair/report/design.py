"""The design chart of ``wair design``: the least thrust a climb needs (``wair.statics``) across
slopes, friction coefficients and fan models, as ``design.csv``, ``design.json`` and ``design.png``
(or ``.svg``, ``.pdf``: ``write_design``'s ``format``).

Rows (``COLUMNS``, one per slope, mu and deflection): degrees and N; ``min_total_thrust_N``,
``min_max_fan_thrust_N`` and ``thrust_to_weight`` are ``inf`` in the CSV (null in the JSON) where
no thrust holds the robot, and the posture is then empty (null).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

from ..params import HuskyParams
from ..statics import ClimbStatics, FanModel, MinimumThrust, StaticsSettings
from .figures import DPI, FigureFormat, figure, legend
from .files import write_json, write_table

#: Columns of ``design.csv``, in order (units in the names).
COLUMNS = (
    "slope_deg", "mu", "deflection_deg", "stance", "max_thrust_N", "min_total_thrust_N",
    "min_max_fan_thrust_N", "thrust_to_weight", "feasible", "posture_pitch_deg", "posture_roll_deg",
)  # fmt: skip


def design_cases(
    slopes_deg: Sequence[float],
    mus: Sequence[float],
    deflections_deg: Sequence[float],
    stance: str = "pair",
    params: HuskyParams | None = None,
    max_thrust: float | None = None,
    settings: StaticsSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[MinimumThrust]:
    """``ClimbStatics.solve`` of every deflection (deg), mu and slope (deg), in that order, for the
    robot ``params`` with its fans (``FanModel.from_params``) of ``max_thrust`` N each (default:
    the robot's); ``progress(done, total)`` after each case."""
    params = HuskyParams() if params is None else params
    total, out = len(slopes_deg) * len(mus) * len(deflections_deg), []
    for deflection in deflections_deg:
        fans = FanModel.from_params(params, math.radians(deflection), max_thrust)
        statics = ClimbStatics(params, fans, settings)
        for mu in mus:
            for slope in slopes_deg:
                out.append(statics.solve(math.radians(slope), mu, stance))
                if progress is not None:
                    progress(len(out), total)
    return out


def design_row(result: MinimumThrust) -> dict:
    """A case as a row of ``COLUMNS`` (degrees; None where there is no posture)."""

    def degrees(angle: float | None) -> float | None:  # to 1e-10 deg: 15.0, not 14.999999999999998
        return None if angle is None else round(math.degrees(angle), 10)

    return {
        "slope_deg": degrees(result.slope),
        "mu": result.mu,
        "deflection_deg": degrees(result.deflection),
        "stance": result.stance,
        "max_thrust_N": result.max_thrust,
        "min_total_thrust_N": result.min_total_thrust_N,
        "min_max_fan_thrust_N": result.min_max_fan_thrust_N,
        "thrust_to_weight": result.thrust_to_weight,
        "feasible": result.feasible,
        "posture_pitch_deg": degrees(result.posture_pitch),
        "posture_roll_deg": degrees(result.posture_roll),
    }


def _finite(row: dict) -> dict:
    """The row for JSON: inf (no thrust holds the robot) as null."""
    return {k: None if isinstance(v, float) and not math.isfinite(v) else v for k, v in row.items()}


def write_design(
    results: Sequence[MinimumThrust],
    out_dir: str | Path,
    settings: StaticsSettings,
    title: str = "",
    format: str = "png",
    dpi: int = DPI,
) -> list[Path]:
    """``design.csv``, ``design.json`` (the settings, the weight and the rows) and ``design.png``
    of ``results`` (one stance, one T_max) into ``out_dir`` (existing), the chart in ``format``
    ("png", "svg" or "pdf") at ``dpi`` (``wair.report.figures.FigureFormat``: ValueError on a bad
    one, before any file is written); the paths written."""
    style, out, rows = FigureFormat(format, dpi), Path(out_dir), [design_row(r) for r in results]
    weight = results[0].weight if results else math.nan
    limit = 4 * results[0].max_thrust / weight if results else math.nan
    data = {
        "weight_N": weight,
        "thrust_limit_to_weight": limit,
        "settings": asdict(settings),
        "method": "least fan thrust of the statics on a slope, a second-order cone program per posture "
        "(true friction and fan cones, Clarabel), the posture searched (wair.statics)",
        "rows": [_finite(r) for r in rows],
    }
    return [
        write_table(out / "design.csv", COLUMNS, rows),
        write_json(out / "design.json", data),
        style.save(design_figure(rows, limit, title), out / "design.png"),
    ]


def design_figure(rows: Sequence[dict], limit: float, title: str = ""):
    """The least thrust-to-weight against slope, one curve per mu (colour) and deflection (line
    style); hollow marks where one fan would need more than T_max, the fans' limit 4 T_max / W
    (``limit``); the legend right of the axes; the ``Figure``."""
    fig = figure(11.0, 6.0)
    ax = fig.subplots()
    mus = sorted({r["mu"] for r in rows})
    deflections = sorted({r["deflection_deg"] for r in rows})
    styles = ("-", "--", "-.", ":")
    for i, mu in enumerate(mus):
        for j, deflection in enumerate(deflections):
            case = [r for r in rows if (r["mu"], r["deflection_deg"]) == (mu, deflection)]
            rs = sorted(
                (r for r in case if math.isfinite(r["thrust_to_weight"])), key=lambda r: r["slope_deg"]
            )
            if not rs:
                continue
            x, y, c = [r["slope_deg"] for r in rs], [r["thrust_to_weight"] for r in rs], f"C{i}"
            label = f"mu {mu:g}, deflection {deflection:g} deg"
            ax.plot(x, y, styles[j % len(styles)], color=c, lw=1.4, label=label)
            over = [(s, t) for s, t, r in zip(x, y, rs) if not r["feasible"]]
            if over:
                ax.plot(*zip(*over), "o", mfc="none", color=c, ms=5)
    if math.isfinite(limit):
        ax.axhline(limit, color="k", lw=1.0, ls=":", label=f"fans' limit 4 T_max / W = {limit:.2f}")
    ax.set_xlabel("slope (deg)")
    ax.set_ylabel("least total thrust / weight")
    note = "a curve ends where no thrust holds the robot; hollow: a fan over T_max"
    ax.set_title((title or "The least thrust a climb needs") + "\n" + note, fontsize=10)
    ax.grid(True, alpha=0.3)
    legend(ax)
    return fig


def format_summary(rows: Sequence[dict]) -> str:
    """For the terminal: per mu and deflection, the steepest slope the fans hold and the least
    thrust-to-weight there."""
    lines = []
    for mu in sorted({r["mu"] for r in rows}):
        for deflection in sorted({r["deflection_deg"] for r in rows}):
            held = [r for r in rows if r["mu"] == mu and r["deflection_deg"] == deflection and r["feasible"]]
            if held:
                top = max(held, key=lambda r: r["slope_deg"])
                text = f"up to {top['slope_deg']:g} deg (thrust/weight {top['thrust_to_weight']:.3f} there)"
            else:
                text = "no slope of the list"
            lines.append(f"mu {mu:g}, deflection {deflection:g} deg: the fans hold {text}")
    return "\n".join(lines)
