"""``wair design``: the least thrust a climb needs across slopes, a table and a chart.

``wair design [--slopes 0:90:5] [--mu 0.3 0.5 1.0] [--deflection 0 20 45 180] [--stance pair|four]
[--max-thrust N] [--lambda-min N] [--roll] [--scenario SCENARIO.toml] [--params ROBOT.toml]`` writes
the least thrust a climb needs (``wair.statics``) per slope, mu and fan deflection (degrees) as
``design.csv``, ``design.json`` and ``design.<format>`` into DIR (default ``out/design``;
``wair.report.design``), for the robot of the scenario file with --params over it; with
``--scenario``, the file's mu is the one mu unless ``--mu`` is given.
"""

from __future__ import annotations

import argparse
import time

from ..report.folder import OutputDir
from ..report.terminal import Progress
from . import options


def add_parser(sub) -> None:
    p = sub.add_parser("design", help="the least thrust a climb needs across slopes: a table and a chart")
    p.add_argument("--slopes", default="0:90:5", help="START:STOP:STEP (stop included) or a,b,c; degrees")
    p.add_argument("--mu", type=float, nargs="+", default=[0.3, 0.5, 1.0], help="friction coefficients, > 0")
    p.add_argument(
        "--deflection", type=float, nargs="+", default=[0.0, 20.0, 45.0, 180.0],
        help="fan models: deflection half-angles about the fans' axes, degrees in [0, 180] (180: free)",
    )  # fmt: skip
    p.add_argument("--stance", choices=("pair", "four"), default="pair", help="FR+HL, or all four feet")
    p.add_argument("--max-thrust", type=float, default=None, help="T_max per fan, N (default: the robot's)")
    p.add_argument(
        "--lambda-min", type=float, default=None, help="least normal force a foot, N (default 2.5)"
    )
    p.add_argument("--roll", action="store_true", help="search the body's roll too (about 6 times slower)")
    options.add_files_args(p)
    options.add_figure_args(p)
    p.add_argument("--out", default="out/design", help="output folder")


def _check_numbers(args: argparse.Namespace) -> None:
    """Refuse (UsageError, one line) a design argument out of its range, before anything runs."""
    from ..params import FORCE_MAX, MU_MAX

    in_range = options.in_range
    in_range("--mu", args.mu, lambda v: 0 < v <= MU_MAX, f"friction coefficients in (0, {MU_MAX:g}]")
    in_range("--deflection", args.deflection, lambda v: 0 <= v <= 180, "angles in [0, 180] degrees")
    thrust, force = lambda v: v is None or 0 < v <= FORCE_MAX, lambda v: v is None or 0 <= v <= FORCE_MAX
    in_range("--max-thrust", [args.max_thrust], thrust, "a thrust in (0, 1e5] N")
    in_range("--lambda-min", [args.lambda_min], force, "a force in [0, 1e5] N")


def run(args: argparse.Namespace) -> int:
    from ..report import design
    from ..sim.sweep import parse_slopes
    from ..statics import StaticsSettings

    slopes = options.checked(parse_slopes, args.slopes)
    _check_numbers(args)
    figure_format = options.figure_format(args)
    scenario = options.base_scenario(args)
    mus = [scenario.mu] if options.scenario_gives(args, "mu") and "mu" not in args.given else args.mu
    least = {} if args.lambda_min is None else {"lambda_min": args.lambda_min}
    settings = StaticsSettings(roll=None if args.roll else 0.0, **least)
    cases = len(slopes) * len(mus) * len(args.deflection)
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        results = design.design_cases(
            slopes, mus, args.deflection, args.stance, params=scenario.husky_params(),
            max_thrust=args.max_thrust, settings=settings, progress=Progress(f"design {cases} cases"),
        )  # fmt: skip
        t_cases = time.perf_counter() - t0
        title = f"The least thrust a climb needs: {args.stance} stance, {results[0].max_thrust:g} N a fan"
        title += ", roll searched" if args.roll else ""
        design.write_design(results, tmp, settings, title, figure_format.format, figure_format.dpi)
        print(design.format_summary([design.design_row(r) for r in results]))
        print(f"{cases} cases in {t_cases:.1f} s")
        out.commit()
    return options.report(out.path, time.perf_counter() - t0)
