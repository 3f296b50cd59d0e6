"""``wair sweep``: the climb across slopes (and mu, fan models, controllers), a table and a plot.

``wair sweep --slopes 0:90:10 [--mu MU ...] [--jobs N | --scheduler ADDRESS] [...]`` runs the
scenario at each slope (and each mu) on Dask distributed (``wair.sim.engine``: a local cluster
of N processes, or the cluster of the scheduler at ADDRESS; ``--jobs 1``: here, one run after the
other) and writes ``sweep.csv``, ``sweep.json`` and ``sweep.png`` into DIR (default
``out/sweep``); on the HROM, ``--deflection DEG ...`` (fan models) and ``--compare-controllers``
(every controller) run each cell per fan model and controller, and add the chart of the steepest
slope climbed against the static bound (``wair.report.climb_chart``). With ``--scenario``, the
file's mu is the one mu unless ``--mu`` is given. Runs: ``wair.sim.sweep.run_sweep``.
"""

from __future__ import annotations

import argparse
import time

from ..report.folder import OutputDir
from ..report.terminal import Progress
from . import options


def add_parser(sub) -> None:
    from ..params import MU_MAX
    from ..sim.scenario import Scenario

    d = Scenario()
    p = sub.add_parser("sweep", help="run the climb across slopes, write a table and a plot")
    p.add_argument("--slopes", default="0:90:10", help="START:STOP:STEP (stop included) or a,b,c; degrees")
    p.add_argument(
        "--mu", type=float, nargs="+", default=[d.mu], help=f"friction coefficients in (0, {MU_MAX:g}]"
    )
    controller = options.add_run_args(p, d)
    p.add_argument(
        "--deflection", type=float, nargs="+", default=None,
        help="fan models (--plant hrom): deflection half-angles, degrees in [0, 180] (180: free); "
        "default: the robot's",
    )  # fmt: skip
    controller.add_argument(
        "--compare-controllers", action="store_true",
        help="run every controller (--plant hrom); chart the steepest slope against the static bound",
    )  # fmt: skip
    p.add_argument(
        "--jobs", type=options.positive_int, default=None, help="parallel processes (default: all cores)"
    )
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="run on that Dask cluster, e.g. tcp://host:8786 (default: a local cluster of --jobs)",
    )  # fmt: skip
    p.add_argument("--out", default="out/sweep", help="output folder")
    options.add_figure_args(p)


def run(args: argparse.Namespace) -> int:
    from ..report import outputs
    from ..sim import sweep

    slopes, controllers = options.checked(sweep.parse_slopes, args.slopes), options.controllers(args)
    if args.jobs is not None and args.scheduler is not None:
        raise options.UsageError(
            "--jobs: the cluster at --scheduler has its own workers; give one of the two"
        )
    figure_format = options.figure_format(args)
    mus = args.mu
    if options.scenario_gives(args, "mu") and "mu" not in args.given:
        mus = [options.base_scenario(args).mu]
    base = options.run_scenario(args, slope_deg=slopes[0], mu=mus[0])
    grid = options.checked(sweep.grid, base, args.plant, slopes, mus, args.deflection, controllers)
    scenarios, per_run = grid
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        bar = Progress(f"sweep {len(scenarios)} runs")
        with options.reachable(args.scheduler):
            summaries = sweep.run_sweep(scenarios, args.plant, args.jobs, bar, per_run, args.scheduler)
        chart = args.compare_controllers or args.deflection is not None
        print(outputs.write_sweeps(summaries, tmp, chart, format=figure_format.format, dpi=figure_format.dpi))
        out.commit()
    return options.report(out.path, time.perf_counter() - t0)
