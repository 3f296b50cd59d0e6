"""Command line: ``wair simulate`` (one climb, its log, summary and figures), ``wair sweep``,
``wair design`` and ``wair montecarlo``.

``wair simulate [--slope DEG] [--mu MU] [--horizon N] [--dt S] [--duration S] [--discretisation
euler|zoh] [--qp-form dense|sparse] [--plant vlip|hrom|mujoco] [--controller vlip|hrom-mpc] [--push-force
FX,FY,FZ --push-time S --push-duration S] [--no-figures] [--out DIR]`` writes into DIR (``out/sim``):

- ``log.csv``: one row per MPC step, the columns of ``wair.sim.schema.LOG_COLUMNS``: t (s); the
  state x (m), xdot (m/s) at the sample; the reference x_ref, xdot_ref; the COP x_cop (m); the
  applied ground reaction lambda_x, lambda_y (N) and thrust F_x, F_y (N, eq. 10), slope frame;
  xddot (m/s^2, eq. 12); solve_us (the whole MPC step, us), iterations, status ("solved" or
  why not), fallback ("", "plan" or "hold"), relinearised (0/1).
- ``summary.json``: the inputs and the run's figures and its verdict, ``success`` and ``failure``
  (see ``wair.sim.summary``).
- the figures of ``wair.report.vlip_figures.FIGURES`` (Figs. 3-8 of the paper and an animated GIF).

``wair sweep --slopes 0:90:10 [--mu MU ...] [--jobs N | --scheduler ADDRESS] [...]`` runs the
scenario at each slope (and each mu) on Dask distributed (``wair.sim.engine``: a local cluster
of N processes, or the cluster of the scheduler at ADDRESS; ``--jobs 1``: here, one run after the
other) and writes ``sweep.csv``, ``sweep.json`` and ``sweep.png``
into DIR (default ``out/sweep``); on the HROM, ``--deflection DEG ...`` (fan models) and
``--compare-controllers`` (every controller) run each cell per fan model and controller, and add
the chart of the steepest slope climbed against the static bound (``wair.report.climb_chart``).

``wair design [--slopes 0:90:5] [--mu 0.3 0.5 1.0] [--deflection 0 20 45 180] [--stance pair|four]
[--max-thrust N] [--lambda-min N] [--roll]`` writes the least thrust a climb needs
(``wair.statics``) per slope, mu and fan deflection (degrees) as ``design.csv``, ``design.json``
and ``design.png`` into DIR (default ``out/design``; ``wair.report.design``).

``wair montecarlo --runs N [--spec mc.toml] [--seed S] [--scheduler ADDRESS | --workers K]
[--plant hrom|mujoco|vlip] [--controller vlip|hrom-mpc]`` runs N closed loops, each in a world
drawn from the spec (``wair.sim.uncertainty``; default ``DEFAULT_SPEC``), on the same engine,
and writes ``runs.parquet``, ``summary.json`` and ``success_by_factor.png`` into DIR (default
``out/montecarlo``; ``wair.report.montecarlo``). Finished chunks of runs are kept beside DIR
(``wair.report.chunks``): the same command resumes a killed study without computing them again.

Bad input (a slope outside [0, 90], mu <= 0, horizon < 1, dt <= 0, a duration shorter than dt,
an output folder that cannot be written, ...) prints one line on stderr and exits with status
2 before anything is written. DIR is locked against a second run and replaced atomically at
the end (``wair.report.folder``): a failed, interrupted or killed run leaves the previous results
complete, and files in DIR that wair did not write stay. Results reach disk whatever becomes of
stdout (closed pipe, full disk). Exit status: 0 success, 1 a failed run, 2 bad input, 128 + N on
signal N (130 Ctrl-C, 143 SIGTERM). A progress bar (tqdm) is drawn on stderr when it is a terminal.

``--plant hrom`` runs the scenario on the HROM (``wair.sim.hrom.run_hrom``), ``--plant mujoco``
on the MuJoCo engine (``wair.sim.mujoco_loop.run_mujoco``), under ``--controller vlip`` (the VLIP
MPC over the HROM controller, default) or ``hrom-mpc`` (the MPC on the full HROM), pushed by
``--push-force`` (N, slope frame; ``--push-force=-5,0,0`` for a negative first); the VLIP plant
takes neither (exit 2). Files: ``wair.report.outputs``; sweeps: ``wair.sim.sweep.run_sweep``.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .report.folder import OutputDir, OutputFolderError
from .report.terminal import Interrupted, Progress, SafeStream, matplotlib_agg, one_line, signals_raise

EXIT_USAGE = 2
EXIT_FAILED = 1
#: The controllers of ``wair.control.hrom.CONTROLLERS``, and the plants of
#: ``wair.sim.plants.PLANTS`` with theirs (kept here so that ``--help`` imports no simulator).
CONTROLLER_NAMES = ("vlip", "hrom-mpc")
PLANT_CONTROLLERS = {"vlip": ("vlip",), "hrom": CONTROLLER_NAMES, "mujoco": CONTROLLER_NAMES}
PLANT_NAMES = tuple(PLANT_CONTROLLERS)


class UsageError(Exception):
    """Bad input: reported on one line of stderr, exit status 2."""

    def __init__(self, message: str, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, not argparse's usage block
        raise UsageError(message, self.prog)


# ---------------------------------------------------------------------------------- parsing
#: The largest count the command line takes (--horizon steps, --jobs processes): no machine runs more.
MAX_COUNT = 1_000_000


def _positive_int(text: str) -> int:
    """argparse type of a count: an integer in [1, MAX_COUNT]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None
    if not 1 <= value <= MAX_COUNT:
        raise argparse.ArgumentTypeError(f"expected an integer in [1, {MAX_COUNT}], got {text[:40]}")
    return value


def _forces(text: str) -> tuple[float, float, float]:
    """argparse type of a force: "FX,FY,FZ", three numbers (N)."""
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three forces FX,FY,FZ (N), got {text[:40]!r}") from None
    return x, y, z


def _add_scenario_args(p: argparse.ArgumentParser, defaults):
    """The options of a run's scenario, plant and controller; the group that holds --controller."""
    p.add_argument("--horizon", type=_positive_int, default=defaults.horizon, help="MPC horizon, steps")
    p.add_argument("--dt", type=float, default=defaults.dt, help="MPC step and prediction step, s")
    p.add_argument("--duration", type=float, default=defaults.duration, help="simulated time, s")
    p.add_argument("--discretisation", choices=("euler", "zoh"), default=defaults.discretisation)
    p.add_argument(
        "--qp-form", "--backend", dest="qp_form", choices=("dense", "sparse"), default=defaults.qp_form,
        help="QP form given to ProxSuite: dense (condensed) or sparse (--backend: old name)",
    )  # fmt: skip
    p.add_argument("--plant", choices=PLANT_NAMES, default="vlip",
                   help="vlip (the paper's), hrom (the generated body) or mujoco (the engine)")  # fmt: skip
    controller = p.add_mutually_exclusive_group()
    controller.add_argument(
        "--controller", choices=CONTROLLER_NAMES, default=None,
        help="the HROM's controller: vlip (the VLIP MPC over the HROM controller; default) or hrom-mpc",
    )  # fmt: skip
    p.add_argument(
        "--push-force", type=_forces, default=defaults.push_force, metavar="FX,FY,FZ",
        help="a push on the HROM's COM, N, slope frame: x along, y lateral, z normal (default 0,0,0)",
    )  # fmt: skip
    p.add_argument("--push-time", type=float, default=defaults.push_time, help="when the push starts, s")
    p.add_argument("--params", default=None, metavar="ROBOT.toml",
                   help="the robot: TOML in husky.toml's schema, left-out keys at defaults")  # fmt: skip
    p.add_argument("--push-duration", type=float, default=defaults.push_duration, help="how long it lasts, s")
    return controller


def build_parser() -> argparse.ArgumentParser:
    from .params import MU_MAX
    from .report.provenance import version as _version
    from .sim.scenario import Scenario

    d = Scenario()
    parser = _Parser(prog="wair", description="WAIR VLIP climb: QP-MPC on ProxSuite, simulation and figures.")
    parser.add_argument("--version", action="version", version=f"wair {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="{simulate,sweep,design,montecarlo}")
    ps = sub.add_parser("simulate", help="run one climb, write its log, summary and figures")
    ps.add_argument("--slope", type=float, default=d.slope_deg, help="slope angle, degrees in [0, 90]")
    ps.add_argument("--mu", type=float, default=d.mu, help=f"friction coefficient in (0, {MU_MAX:g}]")
    _add_scenario_args(ps, d)
    ps.add_argument("--no-figures", action="store_true", help="write the log and summary only")
    _add_figure_args(ps)
    ps.add_argument("--out", default="out/sim", help="output folder (default out/sim)")
    pw = sub.add_parser("sweep", help="run the climb across slopes, write a table and a plot")
    pw.add_argument("--slopes", default="0:90:10", help="START:STOP:STEP (stop included) or a,b,c; degrees")
    pw.add_argument(
        "--mu", type=float, nargs="+", default=[d.mu], help=f"friction coefficients in (0, {MU_MAX:g}]"
    )
    controller = _add_scenario_args(pw, d)
    pw.add_argument(
        "--deflection", type=float, nargs="+", default=None,
        help="fan models (--plant hrom): deflection half-angles, degrees in [0, 180] (180: free)",
    )  # fmt: skip
    controller.add_argument(
        "--compare-controllers", action="store_true",
        help="run every controller (--plant hrom); chart the steepest slope against the static bound",
    )  # fmt: skip
    pw.add_argument(
        "--jobs", type=_positive_int, default=None, help="parallel processes (default: all cores)"
    )
    pw.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="run on that Dask cluster (tcp://host:8786)"
    )
    pw.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    _add_figure_args(pw)
    _add_design_parser(sub)
    _add_montecarlo_parser(sub)
    return parser


def _add_figure_args(p: argparse.ArgumentParser) -> None:
    """--format and --dpi of a command's figures (``wair.report.figures.FigureFormat`` checks them)."""
    from .report.figures import DPI, FORMATS

    p.add_argument("--format", choices=FORMATS, default="png", help="the figures' format; animations: GIF")
    p.add_argument("--dpi", type=int, default=DPI, help=f"the figures' dots per inch (default {DPI})")


def _add_design_parser(sub) -> None:
    pd = sub.add_parser("design", help="the least thrust a climb needs across slopes: a table and a chart")
    pd.add_argument("--slopes", default="0:90:5", help="START:STOP:STEP (stop included) or a,b,c; degrees")
    pd.add_argument("--mu", type=float, nargs="+", default=[0.3, 0.5, 1.0], help="friction coefficients, > 0")
    pd.add_argument(
        "--deflection", type=float, nargs="+", default=[0.0, 20.0, 45.0, 180.0],
        help="fan models: deflection half-angles about the fans' axes, degrees in [0, 180] (180: free)",
    )  # fmt: skip
    pd.add_argument("--stance", choices=("pair", "four"), default="pair", help="FR+HL, or all four feet")
    pd.add_argument("--max-thrust", type=float, default=None, help="T_max per fan, N (default husky.toml's)")
    pd.add_argument("--lambda-min", type=float, default=None, help="least normal force a foot, N (2.5)")
    pd.add_argument("--roll", action="store_true", help="search the body's roll too (about 6 times slower)")
    pd.add_argument("--out", default="out/design", help="output folder (default out/design)")


def _add_montecarlo_parser(sub) -> None:
    pm = sub.add_parser("montecarlo", help="a robustness study: runs in sampled worlds, their success rate")
    pm.add_argument("--runs", type=_positive_int, required=True, help="number of runs")
    pm.add_argument("--spec", default=None, help="the factors' distributions, TOML (default: the README's)")
    pm.add_argument("--seed", type=_seed, default=0, help="seed of every run's world (default 0)")
    pm.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="a Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)",
    )
    pm.add_argument(
        "--workers", type=_positive_int, default=None, help="local workers (default: all cores; 1: here)"
    )
    pm.add_argument("--plant", choices=PLANT_NAMES, default="hrom", help="vlip, hrom (default) or mujoco")
    pm.add_argument("--controller", choices=CONTROLLER_NAMES, default=None, help="vlip (default) or hrom-mpc")
    pm.add_argument("--out", default="out/montecarlo", help="output folder (default out/montecarlo)")


def _seed(text: str) -> int:
    """argparse type of a seed: an integer in [0, 2^63)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2^63), got {text[:40]}")
    return value


def _checked(make, *args, **kwargs):
    """``make(*args, **kwargs)``, its ValueError a UsageError that names the option."""
    try:
        return make(*args, **kwargs)
    except ValueError as err:
        raise UsageError(_option_names(str(err))) from None


def _scenario(args, slope: float, mu: float):
    """The run's Scenario from the options (and --format, --dpi checked: before any run)."""
    from .params import HuskyParams
    from .report.figures import FigureFormat
    from .sim.scenario import Scenario

    _checked(FigureFormat, args.format, args.dpi)
    robot = {} if args.params is None else _checked(HuskyParams.from_toml, args.params).to_dict()
    return _checked(
        Scenario, slope_deg=slope, mu=mu, horizon=args.horizon, dt=args.dt, duration=args.duration,
        discretisation=args.discretisation, qp_form=args.qp_form,
        push_force=args.push_force, push_time=args.push_time, push_duration=args.push_duration,
        params={k: v for table in robot.values() for k, v in table.items()},
    )  # fmt: skip


def _controllers(args) -> tuple[str, ...]:
    """The run's controller (the plant's every one with --compare-controllers); UsageError (one
    line) for an option the plant does not take."""
    allowed = PLANT_CONTROLLERS[args.plant]
    if args.controller not in (None, *allowed):
        raise UsageError(f"--controller: expected {' or '.join(allowed)} with --plant {args.plant} "
                         f"(hrom-mpc runs on --plant hrom or mujoco), got {args.controller}")  # fmt: skip
    given = {"--push-force": any(getattr(args, "push_force", ())),
             "--deflection": getattr(args, "deflection", None),
             "--compare-controllers": getattr(args, "compare_controllers", False)}  # fmt: skip
    for option in (o for o, value in given.items() if value and args.plant == "vlip"):
        raise UsageError(f"{option}: expected --plant hrom or mujoco (the VLIP plant has no body)")
    return allowed if getattr(args, "compare_controllers", False) else (args.controller or allowed[0],)


def _in_range(option: str, values, ok, expected: str) -> None:
    """Refuse (UsageError, one line) a value of ``option`` that is not finite or not ``ok``."""
    for v in values:
        if not ((v is None or math.isfinite(v)) and ok(v)):
            raise UsageError(f"{option}: expected {expected}, got {v:g}")


def _option_names(message: str) -> str:
    """Name the command-line option in a Scenario message ("slope_deg: ..." -> "--slope: ...")."""
    for field, option in (("slope_deg", "--slope"), ("discretisation", "--discretisation")):
        if message.startswith(field + ":"):
            return option + message[len(field) :]
    name = message.split(":", 1)[0]
    if name.isidentifier():
        return "--" + name.replace("_", "-") + message[len(name) :]
    return message


def _report(out: Path, t_wall: float, summary: dict | None = None, prog: str = "wair") -> int:
    """Print what was written; with a run's ``summary``, its verdict (a failure also on one line
    of stderr). Returns the exit status: EXIT_FAILED for a failed run, else 0."""
    print(f"wrote {out}{os.sep} in {t_wall:.1f} s:")
    for f in sorted(out.iterdir()):
        if not f.name.startswith("."):
            print(f"  {f}")
    if summary is None or summary["success"]:
        return 0
    f = summary["failure"]
    print(f"{prog}: the run failed: {f['constraint']} at {f['time_s']:.3f} s: {f['reason']}", file=sys.stderr)
    return EXIT_FAILED


# ---------------------------------------------------------------------------------- commands
def cmd_simulate(args) -> int:
    from .report import outputs
    from .sim.plants import PLANTS

    (controller,) = _controllers(args)
    scenario = _scenario(args, args.slope, args.mu)
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        run = PLANTS[args.plant].run(scenario, Progress(f"{args.plant} simulate"), controller)
        t_fig, figs = time.perf_counter(), not args.no_figures
        outputs.WRITERS[args.plant](run, tmp, figs, Progress("figures "), args.format, args.dpi)
        figures = f"; figures {time.perf_counter() - t_fig:.1f} s" if figs else ""
        print(outputs.format_run(run.summary) + figures)
        out.commit()
    return _report(out.path, time.perf_counter() - t0, run.summary, f"wair {args.command}")


def cmd_sweep(args) -> int:
    from .report import outputs
    from .sim import sweep

    slopes, controllers = _checked(sweep.parse_slopes, args.slopes), _controllers(args)
    if args.jobs is not None and args.scheduler is not None:
        raise UsageError("--jobs: the cluster at --scheduler has its own workers; give one of the two")
    base = _scenario(args, slopes[0], args.mu[0])
    scenarios, per_run = _checked(sweep.grid, base, args.plant, slopes, args.mu, args.deflection, controllers)
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        bar = Progress(f"sweep {len(scenarios)} runs")
        with _reachable(args.scheduler):
            summaries = sweep.run_sweep(scenarios, args.plant, args.jobs, bar, per_run, args.scheduler)
        chart = args.compare_controllers or args.deflection is not None
        print(outputs.write_sweeps(summaries, tmp, chart, format=args.format, dpi=args.dpi))
        out.commit()
    return _report(out.path, time.perf_counter() - t0)


@contextmanager
def _reachable(scheduler: str | None) -> Iterator[None]:
    """A scheduler that does not answer is bad input (UsageError naming --scheduler)."""
    from .sim.engine import SchedulerUnreachable

    try:
        yield
    except SchedulerUnreachable as e:
        raise UsageError(f"--scheduler {scheduler}: {e}") from None


def cmd_montecarlo(args) -> int:
    from .report import montecarlo as report
    from .report.chunks import ChunkStore
    from .report.provenance import version
    from .sim import montecarlo, uncertainty
    from .sim.engine import Engine

    (controller,) = _controllers(args)
    spec = _checked(uncertainty.read_spec, args.spec, args.plant)
    study = _checked(uncertainty.study, spec, args.plant, controller, f"--spec {args.spec or '(default)'}")
    engine = _checked(Engine, args.workers, args.scheduler)
    out = OutputDir(args.out)
    identity = {"spec": study.to_dict(), "seed": args.seed, "plant": args.plant, "controller": controller}
    store = ChunkStore(out.target, identity | {"wair_version": version()}, montecarlo.columns(study))
    sizes = [len(c) for c in montecarlo.chunks(args.runs, study.chunk_runs)]
    t0 = time.perf_counter()
    with out as tmp:
        with _reachable(args.scheduler):
            engine.start()
        with engine:
            store.open(f"wair {args.command}")
            done = store.done(sizes)
            bar = Progress(f"montecarlo {args.runs} runs")
            computed = montecarlo.run_study(study, args.runs, args.seed, store.write, done, engine, bar)
        wall = time.perf_counter() - t0
        timing = {"where": engine.where, "runs_computed": computed, "runs_resumed": args.runs - computed,
                  "wall_time_s": wall, "runs_per_s": computed / wall}  # fmt: skip
        summary = report.write_study(store.table(len(sizes)), study, args.seed, timing, tmp)
        if computed < args.runs:
            print(f"resumed: {args.runs - computed} runs were done before; {computed} computed now")
        print(report.format_summary(summary) + f"; {computed} runs in {wall:.1f} s on {engine.where}")
        out.commit()
    store.remove()
    return _report(out.path, time.perf_counter() - t0)


def _design_numbers(args) -> None:
    """Refuse (UsageError, one line) a design argument out of its range, before anything runs."""
    from .params import FORCE_MAX, MU_MAX

    _in_range("--mu", args.mu, lambda v: 0 < v <= MU_MAX, f"friction coefficients in (0, {MU_MAX:g}]")
    _in_range("--deflection", args.deflection, lambda v: 0 <= v <= 180, "angles in [0, 180] degrees")
    thrust, force = lambda v: v is None or 0 < v <= FORCE_MAX, lambda v: v is None or 0 <= v <= FORCE_MAX
    _in_range("--max-thrust", [args.max_thrust], thrust, "a thrust in (0, 1e5] N")
    _in_range("--lambda-min", [args.lambda_min], force, "a force in [0, 1e5] N")


def cmd_design(args) -> int:
    from .report import design
    from .sim.sweep import parse_slopes
    from .statics import StaticsSettings

    slopes = _checked(parse_slopes, args.slopes)
    _design_numbers(args)
    least = {} if args.lambda_min is None else {"lambda_min": args.lambda_min}
    settings = StaticsSettings(roll=None if args.roll else 0.0, **least)
    cases = len(slopes) * len(args.mu) * len(args.deflection)
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        results = design.design_cases(
            slopes, args.mu, args.deflection, args.stance, max_thrust=args.max_thrust, settings=settings,
            progress=Progress(f"design {cases} cases"),
        )  # fmt: skip
        t_cases = time.perf_counter() - t0
        title = f"The least thrust a climb needs: {args.stance} stance, {results[0].max_thrust:g} N a fan"
        design.write_design(results, tmp, settings, title + (", roll searched" if args.roll else ""))
        print(design.format_summary([design.design_row(r) for r in results]))
        print(f"{cases} cases in {t_cases:.1f} s")
        out.commit()
    return _report(out.path, time.perf_counter() - t0)


def _run(argv: list[str] | None) -> int:
    prog = "wair"
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        prog = f"wair {args.command}"
        if extra:
            raise UsageError(f"unrecognized arguments: {' '.join(extra)}")
        commands = {
            "simulate": cmd_simulate,
            "sweep": cmd_sweep,
            "design": cmd_design,
            "montecarlo": cmd_montecarlo,
        }
        return commands[args.command](args)
    except (UsageError, OutputFolderError) as err:
        _error(f"{getattr(err, 'prog', None) or prog}: error: {err}")
        return EXIT_USAGE
    except (Interrupted, KeyboardInterrupt) as err:
        signum = getattr(err, "signum", signal.SIGINT)
        notes = "".join(f"; {n}" for n in getattr(err, "__notes__", ()))
        _error(f"{prog}: interrupted by {signal.Signals(signum).name}{notes}")
        return 128 + signum
    except Exception as err:  # a run that failed (a full disk, a defect): one line, no traceback
        _error(f"{prog}: failed: {one_line(err)}")
        return EXIT_FAILED


def _error(line: str) -> None:
    Progress.close_all()  # the message starts a line of its own, not the end of a bar's
    print(line, file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """The ``wair`` command. Returns the exit status: 0 success, 1 a failed run, 2 bad input,
    128 + N on signal N. Whatever becomes of stdout, the results reach disk: a report that cannot
    be printed (closed pipe: silently; full disk: with one line on stderr) changes nothing else."""
    streams = sys.stdout, sys.stderr
    out, err = (None if s is None else SafeStream(s) for s in streams)
    sys.stdout, sys.stderr = out, err
    try:
        with signals_raise(), matplotlib_agg():
            status = _run(argv)
    except Interrupted as sig:  # arrived after the command's own handling: it is done
        status = 128 + sig.signum
    finally:
        Progress.close_all()
        for s in (out, err):
            if s is not None:
                s.flush()
        sys.stdout, sys.stderr = streams
    if out is not None and out.error is not None:
        if err is not None and not isinstance(out.error, BrokenPipeError):
            print(f"wair: could not write to stdout: {one_line(out.error)}", file=err, flush=True)
        try:  # the interpreter's last flush of stdout would fail again: send it nowhere
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, streams[0].fileno())
            os.close(devnull)
        except (OSError, ValueError, AttributeError):
            pass
    return status


if __name__ == "__main__":
    sys.exit(main())
