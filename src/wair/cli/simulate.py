"""``wair simulate``: one climb, its log, summary and figures.

``wair simulate [--slope DEG] [--mu MU] [--horizon N] [--dt S] [--duration S] [--discretisation
euler|zoh] [--qp-form dense|sparse] [--plant vlip|hrom|mujoco] [--controller vlip|hrom-mpc] [--push-force
FX,FY,FZ --push-time S --push-duration S] [--scenario SCENARIO.toml] [--params ROBOT.toml] [--no-figures]
[--format png|svg|pdf] [--dpi N] [--out DIR]`` writes into DIR (``out/sim``):

- ``log.csv``: one row per MPC step, the columns of ``wair.sim.schema.LOG_COLUMNS``: t (s); the
  state x (m), xdot (m/s) at the sample; the reference x_ref, xdot_ref; the COP x_cop (m); the
  applied ground reaction lambda_x, lambda_y (N) and thrust F_x, F_y (N, eq. 10), slope frame;
  xddot (m/s^2, eq. 12); solve_us (the whole MPC step, us), iterations, status ("solved" or
  why not), fallback ("", "plan" or "hold"), relinearised (0/1).
- ``summary.json``: the inputs and the run's figures and its verdict, ``success`` and ``failure``
  (see ``wair.sim.summary``), and its provenance (``wair.report.provenance``).
- the figures of ``wair.report.vlip_figures.FIGURES`` (Figs. 3-8 of the paper and an animated GIF).

``--plant hrom`` runs the scenario on the HROM (``wair.sim.hrom.run_hrom``), ``--plant mujoco``
on the MuJoCo engine (``wair.sim.mujoco_loop.run_mujoco``), under ``--controller vlip`` (the VLIP
MPC over the HROM controller, default) or ``hrom-mpc`` (the MPC on the full HROM), pushed by
``--push-force`` (N, slope frame; ``--push-force=-5,0,0`` for a negative first); the VLIP plant
takes neither (exit 2). Files: ``wair.report.outputs``.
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
    p = sub.add_parser("simulate", help="run one climb, write its log, summary and figures")
    p.add_argument("--slope", type=float, default=d.slope_deg, help="slope angle, degrees in [0, 90]")
    p.add_argument("--mu", type=float, default=d.mu, help=f"friction coefficient in (0, {MU_MAX:g}]")
    options.add_run_args(p, d)
    p.add_argument("--no-figures", action="store_true", help="write the log and summary only")
    options.add_figure_args(p)
    p.add_argument("--out", default="out/sim", help="output folder")


def run(args: argparse.Namespace) -> int:
    from ..report import outputs
    from ..sim.plants import PLANTS

    (controller,) = options.controllers(args)
    figure_format = options.figure_format(args)
    scenario = options.run_scenario(args)
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        run = PLANTS[args.plant].run(scenario, Progress(f"{args.plant} simulate"), controller)
        t_fig, figs = time.perf_counter(), not args.no_figures
        writer = outputs.WRITERS[args.plant]
        writer(run, tmp, figs, Progress("figures "), figure_format.format, figure_format.dpi)
        figures = f"; figures {time.perf_counter() - t_fig:.1f} s" if figs else ""
        print(outputs.format_run(run.summary) + figures)
        out.commit()
    return options.report(out.path, time.perf_counter() - t0, run.summary, f"wair {args.command}")
