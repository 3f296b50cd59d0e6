"""The figures: every writer writes its static figures in the format asked for (the files' own
magic bytes, PNG at the resolution asked for), refuses a bad format or dpi naming it before it
writes anything, and returns the paths it wrote; the figures themselves (the matplotlib objects
the writers save, ``wair.report.outputs.drawings``): a panel whose every curve is zero says so,
Fig. 3 of another plant's run is titled for that plant, colour bars are labelled, legends lie
off the axes, and the animations carry a scale."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import wair
from wair.control.hrom import HromSettings
from wair.report import climb_chart, design, hrom_figures, outputs, render
from wair.report.figures import NONE_IN_RUN, ZERO, FigureFormat
from wair.report.vlip_figures import FIGURES
from wair.sim.hrom import run_hrom
from wair.sim.scenario import Scenario
from wair.sim.sweep import run_sweep
from wair.statics import StaticsSettings

MAGIC = {".svg": (b"<?xml", b"<svg"), ".pdf": (b"%PDF",), ".png": (b"\x89PNG",), ".gif": (b"GIF8",)}


def _kind(path) -> str:
    """The file type by its first bytes (not its name)."""
    head = path.read_bytes()[:256]
    kinds = [k for k, marks in MAGIC.items() if any(head.lstrip().startswith(m) for m in marks)]
    assert len(kinds) == 1, (path, head[:20])
    return kinds[0]


@pytest.fixture(scope="module")
def runs():
    """Short runs of each plant: the VLIP, the HROM under the VLIP stack and under hrom-mpc, MuJoCo."""
    from wair.sim.mujoco_loop import run_mujoco

    mpc = HromSettings(controller="hrom-mpc")
    return {
        "vlip": wair.simulate(duration=0.6),
        "hrom": run_hrom(Scenario(duration=0.6)),
        "hrom-mpc": run_hrom(Scenario(duration=0.6), settings=mpc),
        "mujoco": run_mujoco(Scenario(duration=0.2), settings=mpc),
    }


@pytest.fixture(scope="module")
def sweep():
    """Summaries of a two-run HROM sweep."""
    scenarios = [Scenario(slope_deg=20.0, duration=0.3), Scenario(slope_deg=40.0, duration=0.3)]
    return run_sweep(scenarios, "hrom", jobs=1)


def _design_results():
    return design.design_cases([0.0, 30.0], [0.5], [180.0])


def _writers(runs, sweep) -> dict:
    """writer name -> (call(out_dir, **format) -> paths, the figure files it writes by default)."""
    from wair.report.outputs import HROM_FIGURES, MUJOCO_FIGURES

    settings = StaticsSettings()
    return {
        "write_run": (lambda d, **k: outputs.write_run(runs["vlip"], d, **k), FIGURES),
        "write_hrom_run": (
            lambda d, **k: outputs.write_hrom_run(runs["hrom"], d, **k),
            FIGURES + HROM_FIGURES,
        ),
        "write_mujoco_run": (
            lambda d, **k: outputs.write_mujoco_run(runs["mujoco"], d, **k),
            FIGURES + HROM_FIGURES + MUJOCO_FIGURES,
        ),
        "write_sweep": (
            lambda d, **k: outputs.write_sweep(sweep, d, **k),
            ("sweep.png", "hrom_feasibility.png"),
        ),
        "write_climb": (lambda d, **k: climb_chart.write_climb(sweep, d, **k), ("climb.png",)),
        "write_design": (
            lambda d, **k: design.write_design(_design_results(), d, settings, **k),
            ("design.png",),
        ),
    }


@pytest.mark.parametrize("fmt", ["svg", "pdf"])
def test_each_writer_writes_its_figures_in_the_format_asked_for(runs, sweep, tmp_path, fmt) -> None:
    """Every writer in SVG; in PDF all but the MuJoCo run's (the HROM run's writer and one more
    figure through the same save), for time."""
    for name, (write, figures) in _writers(runs, sweep).items():
        if fmt == "pdf" and name == "write_mujoco_run":
            continue
        out = tmp_path / name
        out.mkdir()
        paths = write(out, format=fmt)
        on_disk = {p.name for p in out.iterdir()}
        assert {p.name for p in paths} == on_disk, name  # it returns what it wrote
        expected = set(FigureFormat(fmt).names(figures)) - ({render.NAME} - on_disk)  # the render: if it can
        assert expected <= on_disk, (name, expected - on_disk)
        for p in paths:
            if p.suffix in (".csv", ".json"):
                continue
            assert p.suffix in (f".{fmt}", ".gif"), (name, p.name)
            assert _kind(p) == p.suffix, (name, p.name)


def test_write_sweeps_writes_every_group_and_the_chart_in_the_format(sweep, tmp_path) -> None:
    mpc = [s | {"controller": "hrom-mpc"} for s in sweep]  # a second controller: two groups
    outputs.write_sweeps(list(sweep) + mpc, tmp_path, chart=True, format="pdf")
    figures = sorted(p.name for p in tmp_path.iterdir() if p.suffix not in (".csv", ".json"))
    prefixes = [prefix for prefix in outputs.sweep_groups(list(sweep) + mpc)]
    assert len(prefixes) == 2 and figures == sorted(
        ["climb.pdf"] + [f"{p}{n}.pdf" for p in prefixes for n in ("sweep", "hrom_feasibility")]
    )
    assert all(_kind(tmp_path / f) == ".pdf" for f in figures)


def test_dpi_sets_a_pngs_pixels(runs, tmp_path) -> None:
    """Pixels = inches x dpi: Fig. 4 is 11 x 6.5 in, the design chart 11 x 6 in."""
    for dpi in (55, 110, 200):
        out = tmp_path / str(dpi)
        out.mkdir()
        design.write_design(_design_results(), out, StaticsSettings(), dpi=dpi)
        with Image.open(out / "design.png") as im:
            assert im.size == (round(11.0 * dpi), round(6.0 * dpi))
    outputs.write_run(runs["vlip"], tmp_path, dpi=40)
    with Image.open(tmp_path / "fig4_world_tracking.png") as im:
        assert im.size == (round(11.0 * 40), round(6.5 * 40))
    with Image.open(tmp_path / "fig3_climb.gif") as im:  # the animation keeps its own size
        assert im.size == (360, 300)


@pytest.mark.parametrize(
    ("kw", "named"),
    [
        ({"format": "jpeg"}, "format"),
        ({"format": "PNG "}, "format"),
        ({"format": None}, "format"),
        ({"dpi": 0}, "dpi"),
        ({"dpi": 9}, "dpi"),
        ({"dpi": 1201}, "dpi"),
        ({"dpi": 100.5}, "dpi"),
        ({"dpi": True}, "dpi"),
        ({"dpi": "300"}, "dpi"),
    ],
)
def test_a_bad_format_or_dpi_is_refused_naming_it_before_anything_is_written(
    runs, sweep, tmp_path, kw, named
) -> None:
    writers = {n: w for n, (w, _) in _writers(runs, sweep).items()}
    writers["write_sweeps"] = lambda d, **k: outputs.write_sweeps(sweep, d, chart=True, **k)
    for name, write in writers.items():
        out = tmp_path / name
        out.mkdir()
        with pytest.raises(ValueError, match=rf"^{named}: expected") as e:
            write(out, **kw)
        assert ("png, svg, pdf" if named == "format" else "[10, 1200]") in str(e.value)
        assert list(out.iterdir()) == [], name


def test_figure_names_change_suffix_with_the_format_but_not_the_animations() -> None:
    assert FigureFormat("svg").names(("a.png", "b.gif")) == ("a.svg", "b.gif")
    assert FigureFormat().names(FIGURES) == FIGURES
    assert FigureFormat("pdf", 300).dpi == 300


def _panels(fig) -> list:
    return [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]


def _is_zero(line) -> bool:
    y = np.asarray(line.get_ydata(), dtype=float)
    y = y[np.isfinite(y)]
    return y.size == 0 or float(np.max(np.abs(y))) <= ZERO


def _empty_panels(run) -> set[tuple[str, str]]:
    """(figure, panel's y label) of each panel with curves (lines of more than two points) every
    one of which is zero; each must say so on the panel."""
    empty = set()
    for name, draw in outputs.drawings(run).items():
        for ax in _panels(draw()):
            curves = [line for line in ax.get_lines() if len(line.get_ydata()) > 2]
            if curves and all(_is_zero(c) for c in curves):
                assert any(NONE_IN_RUN in t.get_text() for t in ax.texts), (name, ax.get_ylabel())
                assert ax.get_legend() is None
                empty.add((name, ax.get_ylabel()))
    return empty


def test_the_hrom_mpc_run_has_no_all_zero_panel(runs) -> None:
    assert _empty_panels(runs["hrom-mpc"]) == set()


def test_a_panel_zero_throughout_the_run_says_so(runs) -> None:
    """Under the VLIP stack the HROM climbs in its plane: no lateral foot force, no abduction."""
    assert _empty_panels(runs["hrom"]) == {
        ("hrom_feet.png", "lateral foot force (N)"),
        ("hrom_legs.png", "gamma (deg)"),
    }
    fig = outputs.drawings(runs["hrom"])["hrom_attitude.png"]()
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "roll (0 throughout)" in labels and "pitch" in labels  # a zero curve beside others: named


def test_fig3_is_titled_for_the_plant_and_controller_that_made_it(runs) -> None:
    titles = {k: outputs.drawings(r)["fig3_snapshots.png"]().axes[0].get_title() for k, r in runs.items()}
    assert titles["vlip"].startswith("Fig. 3: VLIP climbing a 40 deg slope")
    assert titles["hrom"].startswith("Fig. 3: HROM (vlip controller) climbing")
    assert titles["hrom-mpc"].startswith("Fig. 3: HROM (hrom-mpc controller) climbing")
    assert titles["mujoco"].startswith("Fig. 3: MuJoCo (hrom-mpc controller) climbing")
    assert all("drawn as the VLIP" in t for k, t in titles.items() if k != "vlip")


def test_colour_bars_are_labelled(runs, sweep) -> None:
    figures = [draw() for run in runs.values() for draw in outputs.drawings(run).values()]
    rows = [outputs.feasibility_row(s) for s in sweep]
    figures.append(hrom_figures.plot_feasibility(rows, 30.0))
    bars = [ax for fig in figures for ax in fig.axes if ax.get_label() == "<colorbar>"]
    assert len(bars) == len(runs) + 2  # Fig. 7 of each run, two on the feasibility map
    for ax in bars:
        label = ax.get_ylabel() or ax.get_xlabel()
        assert label and "(" in label, label  # the quantity and its unit


def test_legends_lie_off_every_panel(runs, sweep) -> None:
    """The figures of every plant's run (the HROM's under hrom-mpc: the same functions as under the
    VLIP stack), the sweep's, the climb chart and the design chart: no legend box overlaps a panel."""
    chosen = [runs[k] for k in ("vlip", "hrom-mpc", "mujoco")]
    figures = {f"{r.summary['plant']}/{n}": d() for r in chosen for n, d in outputs.drawings(r).items()}
    rows = [outputs.table_row(s) for s in sweep]
    figures["sweep"] = outputs.vlip_figures.sweep_figure(rows)
    cells = [climb_chart.cell(s) for s in sweep]
    figures["climb"] = climb_chart.climb_figure(climb_chart.steepest_rows(cells))
    figures["design"] = design.design_figure([design.design_row(r) for r in _design_results()], 1.5)
    checked = 0
    for name, fig in figures.items():
        fig.draw_without_rendering()
        renderer = fig.canvas.get_renderer()
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
        assert legends, name
        for legend in legends:
            box = legend.get_window_extent(renderer)
            for ax in _panels(fig):
                panel = ax.get_window_extent(renderer)
                overlap = (
                    min(box.x1, panel.x1) - max(box.x0, panel.x0),
                    min(box.y1, panel.y1) - max(box.y0, panel.y0),
                )
                assert min(overlap) <= 0, (name, ax.get_ylabel())
            checked += 1
    assert checked > 30


def test_the_hrom_animation_has_a_scale_bar_of_its_drawing_scale(runs, tmp_path) -> None:
    """Frame 0's 0.2 m bar under the text: ink from x = 8 px over 0.2 m at the side view's scale
    (its height, 0.68 of the frame, is 1.4 m of world)."""
    run = runs["hrom"]
    path = hrom_figures.animate(run.log, run.scenario.husky_params(), run.scenario.slope, tmp_path / "a.gif")
    with Image.open(path) as gif:
        gif.seek(0)
        row = np.array(gif.convert("L"))[52]
    ink = np.flatnonzero(row < 100)
    length = 0.2 * int(400 * 0.68) / 1.4
    bar = ink[(ink >= 8) & (ink <= 8 + length + 1)]
    assert bar[0] == 8 and abs(bar[-1] - (8 + length)) <= 1 and len(bar) >= length - 1


def test_the_engines_render_is_stamped_with_the_time_and_a_scale() -> None:
    frame = Image.new("RGB", (320, 240), (255, 255, 255))
    px_per_m = 240 / (2 * 1.6 * math.tan(math.radians(45) / 2))
    row = np.array(render.stamp(frame, 1.25, px_per_m).convert("L"))[24]
    dark = np.flatnonzero(row < 100)
    assert dark[0] == 8 and abs(dark[dark < 8 + 0.2 * px_per_m + 2][-1] - (8 + 0.2 * px_per_m)) <= 1
