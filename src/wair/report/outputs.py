"""Everything a run or a sweep writes, from the data ``wair.sim`` returns.

A VLIP run (``write_run``): ``log.csv`` (``wair.sim.schema.LOG_COLUMNS``), ``summary.json``
(``wair.sim.summary``, and what made the run under "provenance": ``wair.report.provenance``) and
the paper's figures (``vlip_figures.FIGURES``). An HROM run
(``write_hrom_run``): ``log.csv`` (the VLIP columns for the HROM's COM, then
``hrom_columns()``), ``summary.json``, ``vlip_log.csv`` (the VLIP run of the same scenario, the
prediction it is compared with), the VLIP figures drawn from the HROM's COM and
``HROM_FIGURES``. A sweep (``write_sweep``): ``sweep.csv`` (one row per run, ``TABLE_COLUMNS``,
with its verdict), ``sweep.json`` (the summaries) and ``sweep.png``; on the HROM also the
feasibility map ``hrom_feasibility.csv/.json/.png`` (``FEASIBILITY_COLUMNS``). A sweep of several
controllers or fan models (``write_sweeps``) writes those files per controller and fan model, each
name prefixed with both (``hrom-mpc_fans20deg_sweep.csv``, ``sweep_groups``), and can write the
chart of the steepest slope climbed (``wair.report.climb_chart``).

Every writer takes ``format`` ("png", the default, "svg" or "pdf") and ``dpi`` for its static
figures (``wair.report.figures.FigureFormat``: one validation, one save), names them with that
format's suffix and returns the paths it wrote; animations are GIF in every format. ``drawings``
gives a run's static figures as matplotlib ``Figure`` objects, as the writers draw them.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from functools import partial
from pathlib import Path

from ..sim.schema import LOG_COLUMNS
from . import climb_chart, hrom_figures, vlip_figures
from .figures import DPI, FigureFormat
from .files import write_json, write_log, write_table
from .provenance import json_ready, provenance
from .render import NAME, render_run

#: The plants' names in titles.
TITLES = {"hrom": "HROM", "mujoco": "MuJoCo"}

Progress = Callable[[int, int], None] | None

#: The figures ``write_hrom_run`` writes beside the VLIP run's (``vlip_figures.FIGURES``), in the
#: default format (``FigureFormat.names`` gives them in another; the animation is GIF in every one).
HROM_FIGURES = (
    "hrom_com.png",
    "hrom_attitude.png",
    "hrom_feet.png",
    "hrom_legs.png",
    "hrom_thrust.png",
    "hrom_animation.gif",
)
#: The figures ``write_mujoco_run`` writes beside the HROM run's: the contact figure and, where
#: this machine can draw offscreen, MuJoCo's render (``wair.report.render.NAME``).
MUJOCO_FIGURES = ("mujoco_contact.png", NAME)
#: Columns of ``sweep.csv``, in order (units in the names).
TABLE_COLUMNS = (
    "slope_deg", "mu", "success", "failure", "failure_time_s", "thrust_max_along_N", "thrust_max_normal_N",
    "thrust_max_total_N", "thrust_capacity_N", "steps_over_capacity", "position_rmse_m", "velocity_rmse_mps",
    "cone_max_ratio", "cone_mean_ratio", "cone_min_margin_N", "cone_violations", "min_normal_force_N",
    "qp_failures", "solve_median_us", "solve_p99_us", "iterations_max", "wall_time_s",
)  # fmt: skip
#: Columns of ``hrom_feasibility.csv``.
FEASIBILITY_COLUMNS = (
    "slope_deg", "mu", "success", "failure", "failure_time_s", "completed", "thrust_needed_max_N",
    "thrust_needed_median_N", "thrust_limit_N", "thrust_needed_over_limit", "thrust_saturated_fraction",
    "cone_limited_steps", "fan_deflection_deg", "max_fan_angle_deg", "thrust_total_median_N",
    "static_min_total_N", "static_min_max_fan_N", "static_feasible", "static_pitch_deg",
    "needed_over_static", "total_over_static", "thrust_weight_share", "attitude_max_error_deg",
    "max_hip_angle_deg", "leg_length_min_m", "leg_length_max_m", "min_cone_margin_N", "max_friction_use",
    "tracking_max_abs_m", "normal_offset_max_abs_m", "realtime_factor",
)  # fmt: skip


def write_summary(out: Path, run) -> Path:
    """``summary.json``: the run's summary and, under "provenance", what made it (``provenance``);
    an infinite input (``relinearise_dlambda=inf``, the paper's LTI model) is written "inf"."""
    return write_json(out / "summary.json", json_ready(run.summary) | {"provenance": provenance(run)})


def write_run(
    run,
    out_dir: str | Path,
    figures: bool = True,
    progress: Progress = None,
    format: str = "png",
    dpi: int = DPI,
) -> list[Path]:
    """A VLIP run (``wair.sim.vlip.Run``) into ``out_dir`` (existing): log, summary and, with
    ``figures``, ``vlip_figures.FIGURES`` in ``format`` ("png", "svg" or "pdf") at ``dpi`` (the
    animation GIF in every format: ``FigureFormat``); the paths written. Raises ValueError on a bad
    ``format`` or ``dpi`` before writing anything."""
    style, out = FigureFormat(format, dpi), Path(out_dir)
    paths = [write_log(out / "log.csv", run.log, LOG_COLUMNS), write_summary(out, run)]
    if figures:
        paths += vlip_figures.write_figures(run.log, run.scenario, out, progress, style=style)
    return paths


def write_hrom_run(
    run,
    out_dir: str | Path,
    figures: bool = True,
    progress: Progress = None,
    format: str = "png",
    dpi: int = DPI,
) -> list[Path]:
    """An HROM run (``wair.sim.hrom.HromRun``) into ``out_dir`` (existing): log (every column),
    summary, the VLIP run's log and, with ``figures``, the VLIP run's figures (from the HROM's
    COM, titled for the plant and controller) and ``HROM_FIGURES``, in ``format`` at ``dpi`` as
    ``write_run``'s; the paths written. ``progress(done, total)`` after each figure and animation."""
    style, out = FigureFormat(format, dpi), Path(out_dir)
    paths = [write_log(out / "log.csv", run.log), write_summary(out, run)]
    if run.vlip is not None:
        paths.append(write_log(out / "vlip_log.csv", run.vlip.log, LOG_COLUMNS))
    if figures:
        paths += _hrom_figures(run, out, progress, style)
    return paths


def _names(run) -> tuple[str, str, str]:
    """The plant's name in titles, the controller and the title of an HROM or MuJoCo run."""
    s, controller = run.scenario, run.settings.controller
    plant = TITLES.get(run.summary["plant"], run.summary["plant"])
    return plant, controller, f"{plant}, {controller}, slope {s.slope_deg:g} deg, mu {s.mu:g}"


def _hrom_drawings(run) -> dict[str, Callable]:
    """The static figures of ``HROM_FIGURES`` (and ``mujoco_contact.png`` of a MuJoCo run) of an
    HROM or MuJoCo run: default file name -> a call drawing its ``Figure``."""
    s, log = run.scenario, run.log
    params = s.husky_params()
    _, controller, title = _names(run)
    vlip_log = run.vlip.log if run.vlip is not None else None
    out = {
        "hrom_com.png": partial(hrom_figures.plot_com, log, vlip_log, title, params.vlip_height),
        "hrom_attitude.png": partial(hrom_figures.plot_attitude, log, run.settings.attitude_bound, title),
        "hrom_feet.png": partial(hrom_figures.plot_feet, log, s.mu, title),
        "hrom_legs.png": partial(hrom_figures.plot_legs, log, params, title),
        "hrom_thrust.png": partial(
            hrom_figures.plot_thrust,
            log,
            params.thruster_max_thrust,
            title,
            params.thruster_deflection,
            controller,
        ),
    }
    if run.summary["plant"] == "mujoco":
        out["mujoco_contact.png"] = partial(hrom_figures.plot_contact, log, title)
    return out


def drawings(run) -> dict[str, Callable]:
    """Every static figure a run's writer (``WRITERS``) saves, of a run of any plant: default
    file name (PNG) -> a call drawing its matplotlib ``Figure`` (the animations are not in it)."""
    if run.summary["plant"] == "vlip":
        return vlip_figures.drawings(run.log, run.scenario)
    plant, controller, _ = _names(run)
    return vlip_figures.drawings(run.log, run.scenario, plant, controller) | _hrom_drawings(run)


def _hrom_figures(run, out: Path, progress: Progress, style: FigureFormat) -> list[Path]:
    """The figures of an HROM or MuJoCo run; ``progress(done, total)`` after each file written."""
    s, log = run.scenario, run.log
    plant, controller, _ = _names(run)
    hrom = {name: draw for name, draw in _hrom_drawings(run).items() if name in HROM_FIGURES}
    jobs = [lambda name=name, draw=draw: style.save(draw(), out / name) for name, draw in hrom.items()]
    jobs.append(lambda: hrom_figures.animate(log, s.husky_params(), s.slope, out / "hrom_animation.gif"))
    total = len(vlip_figures.FIGURES) + len(jobs)
    report = (lambda done, _: progress(done, total)) if progress is not None else None
    paths = vlip_figures.write_figures(log, s, out, report, plant=plant, controller=controller, style=style)
    for i, job in enumerate(jobs):
        paths.append(job())
        if progress is not None:
            progress(len(vlip_figures.FIGURES) + i + 1, total)
    return paths


def _verdict_cells(summary: dict) -> dict:
    failure = summary["failure"]
    return {
        "success": summary["success"],
        "failure": None if failure is None else failure["constraint"],
        "failure_time_s": None if failure is None else failure["time_s"],
    }


def table_row(summary: dict) -> dict:
    """One row of ``sweep.csv`` from a run's summary (either plant)."""
    inputs, thrust = summary["inputs"], summary["thrust_N"]
    cone, tracking = summary["friction_cone"], summary["tracking"]
    row = {"slope_deg": inputs["slope_deg"], "mu": inputs["mu"]} | _verdict_cells(summary)
    return row | {
        "thrust_max_along_N": thrust["max_along"],
        "thrust_max_normal_N": thrust["max_normal"],
        "thrust_max_total_N": thrust["max_total"],
        "thrust_capacity_N": thrust["capacity"],
        "steps_over_capacity": thrust["steps_over_capacity"],
        "position_rmse_m": tracking["position_rmse_m"],
        "velocity_rmse_mps": tracking["velocity_rmse_mps"],
        "cone_max_ratio": cone["max_ratio"],
        "cone_mean_ratio": cone["mean_ratio"],
        "cone_min_margin_N": cone["min_margin_N"],
        "cone_violations": cone["violations"],
        "min_normal_force_N": summary["min_normal_force_N"],
        "qp_failures": summary["qp_failures"],
        "solve_median_us": summary["solve_time_us"]["median"],
        "solve_p99_us": summary["solve_time_us"]["p99"],
        "iterations_max": summary["iterations"]["max"],
        "wall_time_s": summary["wall_time_s"],
    }


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b <= 0.0 else a / b


def feasibility_row(summary: dict) -> dict:
    """One row of the HROM's feasibility map from a run's summary: its verdict and margins, and
    the thrust the closed loop needed against the least a climb needs at all (the summary's
    ``static_minimum``, ``wair.sim.sweep.static_minimum``): ``needed_over_static`` the largest fan
    the closed loop's task needed (over the steps its cones allowed: ``cone_limited_steps`` counts
    the others) over the least largest fan, ``total_over_static`` its median total thrust (the sum
    of the fans' magnitudes) over the least total. None where a value does not apply (no static
    minimum or a zero one, no step the cones allowed)."""
    h = summary["hrom"]
    thrust, legs, feet, com = h["thrust"], h["legs"], h["feet"], h["com"]
    static = h.get("static_minimum") or {}
    row = {"slope_deg": summary["inputs"]["slope_deg"], "mu": summary["inputs"]["mu"]} | _verdict_cells(
        summary
    )
    return row | {
        "completed": summary["completed"],
        "thrust_needed_max_N": thrust["needed_max_N"],
        "thrust_needed_median_N": thrust["needed_median_N"],
        "thrust_limit_N": thrust["limit_per_thruster_N"],
        "thrust_needed_over_limit": thrust["needed_over_limit"],
        "thrust_saturated_fraction": thrust["saturated_fraction"],
        "cone_limited_steps": thrust["cone_limited_steps"],
        "fan_deflection_deg": thrust["fan_model"]["deflection_deg"],
        "max_fan_angle_deg": thrust["max_angle_deg"],
        "thrust_total_median_N": thrust["total_median_N"],
        "static_min_total_N": static.get("min_total_thrust_N"),
        "static_min_max_fan_N": static.get("min_max_fan_thrust_N"),
        "static_feasible": static.get("feasible"),
        "static_pitch_deg": static.get("posture_pitch_deg"),
        "needed_over_static": _ratio(thrust["needed_max_N"], static.get("min_max_fan_thrust_N")),
        "total_over_static": _ratio(thrust["total_median_N"], static.get("min_total_thrust_N")),
        "thrust_weight_share": thrust["weight_share_mean"],
        "attitude_max_error_deg": h["attitude"]["max_error_deg"],
        "max_hip_angle_deg": legs["max_hip_angle_deg"],
        "leg_length_min_m": legs["length_range_m"][0],
        "leg_length_max_m": legs["length_range_m"][1],
        "min_cone_margin_N": feet["min_cone_margin_N"],
        "max_friction_use": feet["max_friction_use"],
        "tracking_max_abs_m": com["tracking_max_abs_m"],
        "normal_offset_max_abs_m": com["normal_offset_max_abs_m"],
        "realtime_factor": summary["realtime_factor"],
    }


def write_mujoco_run(
    run,
    out_dir: str | Path,
    figures: bool = True,
    progress: Progress = None,
    format: str = "png",
    dpi: int = DPI,
) -> list[Path]:
    """A MuJoCo run (``wair.sim.mujoco_loop.run_mujoco``): the HROM run's files (its log with the
    engine's columns) and, with ``figures``, ``MUJOCO_FIGURES``: ``mujoco_contact.png`` (in
    ``format`` at ``dpi`` as ``write_run``'s) and MuJoCo's own offscreen render (``wair.report.render``,
    GIF), or where this machine cannot draw offscreen one line on stderr saying why:
    ``hrom_animation.gif``, drawn from the log, shows the run then. The paths written."""
    style, out = FigureFormat(format, dpi), Path(out_dir)
    paths = write_hrom_run(run, out, figures, progress, format, dpi)
    if figures:
        contact = MUJOCO_FIGURES[0]
        paths.append(style.save(_hrom_drawings(run)[contact](), out / contact))
        rendered, why = render_run(out)
        if rendered is None:
            print(
                f"wair: no offscreen render of the engine here ({why}); hrom_animation.gif shows the run",
                file=sys.stderr,
            )
        else:
            paths.append(rendered)
    return paths


#: plant name (``summary["plant"]``) -> what its run writes:
#: ``writer(run, out_dir, figures, progress, format=, dpi=)``.
WRITERS = {"vlip": write_run, "hrom": write_hrom_run, "mujoco": write_mujoco_run}


def write_sweep(
    summaries: Sequence[dict],
    out_dir: str | Path,
    title: str = "",
    prefix: str = "",
    format: str = "png",
    dpi: int = DPI,
) -> list[Path]:
    """``sweep.csv``, ``sweep.json`` and ``sweep.png`` of a sweep's summaries into ``out_dir``
    (existing); for HROM summaries also ``hrom_feasibility.csv``, ``.json`` and ``.png``; every
    name after ``prefix``, the figures in ``format`` ("png", "svg" or "pdf") at ``dpi``
    (``FigureFormat``); the paths written. Raises ValueError on a bad ``format`` or ``dpi`` before
    writing anything."""
    style, out = FigureFormat(format, dpi), Path(out_dir)
    rows = [table_row(s) for s in summaries]
    paths = [
        write_table(out / f"{prefix}sweep.csv", TABLE_COLUMNS, rows),
        write_json(out / f"{prefix}sweep.json", list(summaries)),
        style.save(vlip_figures.sweep_figure(rows, title=title), out / f"{prefix}sweep.png"),
    ]
    if summaries and all(s["plant"] != "vlip" for s in summaries):
        feasibility = [feasibility_row(s) for s in summaries]
        f_max = summaries[0]["hrom"]["thrust"]["limit_per_thruster_N"]
        name = f"{prefix}hrom_feasibility"
        paths += [
            write_table(out / f"{name}.csv", FEASIBILITY_COLUMNS, feasibility),
            write_json(out / f"{name}.json", feasibility),
            style.save(hrom_figures.plot_feasibility(feasibility, f_max), out / f"{name}.png"),
        ]
    return paths


def sweep_groups(summaries: Sequence[dict]) -> dict[str, list[dict]]:
    """A sweep's summaries by controller and fan model, in their order: file-name prefix (e.g.
    "hrom-mpc_fans20deg_"; the VLIP plant's, which has no fan model, "vlip_") -> summaries."""
    groups: dict[str, list[dict]] = {}
    for s in summaries:
        fans = f"fans{climb_chart.fan_deflection_deg(s):g}deg_" if s["plant"] != "vlip" else ""
        groups.setdefault(f"{s['controller']}_{fans}", []).append(s)
    return groups


def write_sweeps(
    summaries: Sequence[dict], out_dir: str | Path, chart: bool = False, format: str = "png", dpi: int = DPI
) -> str:
    """A sweep's files into ``out_dir`` (existing): ``write_sweep`` of its summaries, or where
    they hold several controllers or fan models, of each group of ``sweep_groups`` under its
    prefix; with ``chart`` (HROM summaries) also ``climb_chart.write_climb``; the figures in
    ``format`` at ``dpi`` (``write_sweep``). Returns the report for the terminal: each group's
    ``format_table``, with ``chart`` the steepest slopes, and how many runs succeeded."""
    FigureFormat(format, dpi)  # a bad format or dpi refused before any file is written
    groups, text, first = sweep_groups(summaries), [], summaries[0]
    controllers = " and ".join(dict.fromkeys(s["controller"] for s in summaries))
    which = f" ({controllers})" if first["plant"] != "vlip" else ""
    title = f"{first['plant'].upper()}{which} climb across slopes, {first['inputs']['duration']:g} s each"
    for prefix, group in groups.items():
        name = "" if len(groups) == 1 else prefix
        if name:
            text.append(f"{prefix.rstrip('_')}:")
        write_sweep(group, out_dir, f"{title}, {prefix.rstrip('_')}" if name else title, name, format, dpi)
        text.append(format_table([table_row(s) for s in group]))
    if chart:
        climb_chart.write_climb(summaries, out_dir, title, format, dpi)
        text.append(
            climb_chart.format_steepest(climb_chart.steepest_rows([climb_chart.cell(s) for s in summaries]))
        )
    failed = sum(not s["success"] for s in summaries)
    text.append(
        f"{len(summaries) - failed} of {len(summaries)} runs succeeded"
        + (f", {failed} failed" if failed else "")
    )
    return "\n".join(text)


def format_run(summary: dict) -> str:
    """A run's summary on one line for the terminal: the plant (and on the HROM the controller,
    the mean total thrust against the static minimum and the HROM's own figures), the MPC's
    figures, the tracking and the verdict."""
    s, st, hrom = summary, summary["solve_time_us"], "hrom" in summary
    text = f"{s['plant'].upper()}: {s['steps']} MPC steps"
    text += f" of the {s['controller']} controller" if hrom else ""
    text += (
        f" in {s['wall_time_s']:.3f} s ({s['realtime_factor']:.0f}x real time), "
        f"step median {st['median']:.1f} us, p99 {st['p99']:.1f} us, {s['qp_failures']} QP failures, "
        f"{s['fallbacks']['active_set']} QPs solved by the exact rescue; "
        f"position RMSE {1e3 * s['tracking']['position_rmse_m']:.2f} mm; "
    )
    if hrom:
        h, thrust = s["hrom"], s["thrust"]
        needed = h["thrust"]["needed_max_N"]  # None: no thrust within the fans' cones met the need
        mean, ratio = thrust["mean_total_N"], thrust["mean_over_static_minimum"]
        text += f"mean total thrust {'-' if mean is None else f'{mean:.1f} N'}"
        if ratio is not None:
            text += f" ({ratio:.2f} x the static minimum {thrust['static_minimum_N']:.1f} N)"
        text += (
            f", attitude error max {h['attitude']['max_error_deg']:.1f} deg, thrust needed max "
            f"{'beyond the cones' if needed is None else f'{needed:.1f} N'} of "
            f"{h['thrust']['limit_per_thruster_N']:g} N, "
            f"fans' weight share {h['thrust']['weight_share_mean']:.3f}; "
        )
    return text + ("succeeded" if s["success"] else f"FAILED ({s['failure']['constraint']})")


def format_table(rows: Sequence[dict]) -> str:
    """A short fixed-width view of ``sweep.csv``'s rows for the terminal."""
    cols = [
        ("slope", "slope_deg", "{:5.0f}"), ("mu", "mu", "{:5.2f}"),
        ("|F|max N", "thrust_max_total_N", "{:8.1f}"), ("Fx max", "thrust_max_along_N", "{:7.1f}"),
        ("|Fy|max", "thrust_max_normal_N", "{:7.1f}"), ("pos rmse mm", "position_rmse_m", "{:11.2f}"),
        ("cone ratio", "cone_max_ratio", "{:10.3f}"), ("fails", "qp_failures", "{:5d}"),
        ("med us", "solve_median_us", "{:6.1f}"), ("p99 us", "solve_p99_us", "{:6.1f}"),
    ]  # fmt: skip
    lines = ["  ".join(h.rjust(len(fmt.format(0))) for h, _, fmt in cols) + "  verdict"]
    for r in rows:
        cells = []
        for _, key, fmt in cols:
            v = r[key] * (1e3 if key == "position_rmse_m" else 1)
            cells.append(fmt.format(int(v) if "d" in fmt else float(v)))
        verdict = "ok" if r["success"] else f"FAILED: {r['failure']} at {r['failure_time_s']:.2f} s"
        lines.append("  ".join(cells) + "  " + verdict)
    return "\n".join(lines)
