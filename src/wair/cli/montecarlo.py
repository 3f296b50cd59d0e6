"""``wair montecarlo``: a robustness study, runs in sampled worlds and their success rate.

``wair montecarlo --runs N [--spec mc.toml] [--seed S] [--scheduler ADDRESS | --workers K]
[--plant hrom|mujoco|vlip] [--controller vlip|hrom-mpc] [--scenario SCENARIO.toml] [--params
ROBOT.toml]`` runs N closed loops, each in a world drawn from the spec (``wair.sim.uncertainty``;
default ``DEFAULT_SPEC``), on Dask (``wair.sim.engine``), and writes ``runs.parquet``,
``summary.json`` and ``success_by_factor.<format>`` into DIR (default ``out/montecarlo``;
``wair.report.montecarlo``). Finished chunks of runs are kept beside DIR (``wair.report.chunks``):
the same command resumes a killed study without computing them again.

The nominal climb is the spec's ``[scenario]``, or the ``--scenario`` file (not both: a spec with a
``[scenario]`` table and ``--scenario`` is refused); ``--params`` is the robot over either's.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..report.folder import OutputDir
from ..report.terminal import Progress
from . import options


def add_parser(sub) -> None:
    p = sub.add_parser("montecarlo", help="a robustness study: runs in sampled worlds, their success rate")
    p.add_argument("--runs", type=options.positive_int, required=True, help="number of runs")
    p.add_argument("--spec", default=None, help="the factors' distributions, TOML (default: the README's)")
    p.add_argument("--seed", type=options.seed, default=0, help="seed of every run's world")
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="a Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)",
    )  # fmt: skip
    p.add_argument(
        "--workers",
        type=options.positive_int,
        default=None,
        help="local workers (default: all cores; 1: here)",
    )
    p.add_argument("--plant", choices=options.PLANT_NAMES, default="hrom", help="vlip, hrom or mujoco")
    p.add_argument(
        "--controller", choices=options.CONTROLLER_NAMES, default=None, help="vlip (default) or hrom-mpc"
    )
    options.add_files_args(p)
    options.add_figure_args(p)
    p.add_argument("--out", default="out/montecarlo", help="output folder")


def _spec(args: argparse.Namespace) -> dict:
    """The spec's tables with the nominal climb of --scenario and the robot of --params."""
    from ..sim import uncertainty

    spec = options.checked(uncertainty.read_spec, args.spec, args.plant)
    if args.scenario is not None:
        if args.spec is not None and spec.get("scenario"):
            raise options.UsageError(
                f"--scenario: the spec {args.spec} has a [scenario] table too; give the nominal climb once"
            )
        spec["scenario"] = options.base_scenario(args).to_dict()
    elif args.params is not None:
        table = dict(spec.get("scenario", {}))
        table["params"] = dict(table.get("params", {})) | options.robot_params(args)
        spec["scenario"] = table
    return spec


def run(args: argparse.Namespace) -> int:
    from ..report import montecarlo as report
    from ..report.chunks import ChunkStore
    from ..report.provenance import version
    from ..sim import montecarlo, uncertainty
    from ..sim.engine import Engine

    (controller,) = options.controllers(args)
    style = options.figure_format(args)
    where = f"--spec {args.spec or '(default)'}"
    folder = "." if args.spec is None else Path(args.spec).parent
    study = options.checked(uncertainty.study, _spec(args), args.plant, controller, where, folder)
    engine = options.checked(Engine, args.workers, args.scheduler)
    out = OutputDir(args.out)
    identity = {"spec": study.to_dict(), "seed": args.seed, "plant": args.plant, "controller": controller}
    store = ChunkStore(out.target, identity | {"wair_version": version()}, montecarlo.columns(study))
    sizes = [len(c) for c in montecarlo.chunks(args.runs, study.chunk_runs)]
    t0 = time.perf_counter()
    with out as tmp:
        with options.reachable(args.scheduler):
            engine.start()
        with engine:
            store.open(f"wair {args.command}")
            done = store.done(sizes)
            bar = Progress(f"montecarlo {args.runs} runs")
            computed = montecarlo.run_study(study, args.runs, args.seed, store.write, done, engine, bar)
        wall = time.perf_counter() - t0
        timing = {"where": engine.where, "runs_computed": computed, "runs_resumed": args.runs - computed,
                  "wall_time_s": wall, "runs_per_s": computed / wall}  # fmt: skip
        summary = report.write_study(store.table(len(sizes)), study, args.seed, timing, tmp, style)
        if computed < args.runs:
            print(f"resumed: {args.runs - computed} runs were done before; {computed} computed now")
        print(report.format_summary(summary) + f"; {computed} runs in {wall:.1f} s on {engine.where}")
        out.commit()
    store.remove()
    return options.report(out.path, time.perf_counter() - t0)
