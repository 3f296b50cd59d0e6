"""What every command shares: bad input as ``UsageError`` (one line, exit 2), the parser whose
``--help`` shows each option's default (``Parser``), the options' types, the options of a run's
scenario, robot and figures, and turning them into a ``Scenario``.

An option given on the command line wins over the same field of ``--scenario FILE``, which wins
over the defaults; ``--params ROBOT.toml`` wins over the scenario file's ``params``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

EXIT_USAGE = 2
EXIT_FAILED = 1
#: The controllers of ``wair.control.hrom.CONTROLLERS``, and the plants of
#: ``wair.sim.plants.PLANTS`` with theirs (kept here so that ``--help`` imports no simulator).
CONTROLLER_NAMES = ("vlip", "hrom-mpc")
PLANT_CONTROLLERS = {"vlip": ("vlip",), "hrom": CONTROLLER_NAMES, "mujoco": CONTROLLER_NAMES}
PLANT_NAMES = tuple(PLANT_CONTROLLERS)
#: The compiled MPC steps' QP solvers (``wair.control.mpc_config.QP_SOLVERS``).
QP_SOLVER_NAMES = ("proxsuite", "daqp")
#: The largest count the command line takes (--horizon steps, --jobs processes): no machine runs more.
MAX_COUNT = 1_000_000


class UsageError(Exception):
    """Bad input: reported on one line of stderr, exit status 2."""

    def __init__(self, message: str, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


def _given(base: type[argparse.Action]) -> type[argparse.Action]:
    """``base`` that also records, in ``namespace.given``, that its option was given."""

    class Given(base):
        def __call__(self, parser, namespace, values, option_string=None) -> None:
            super().__call__(parser, namespace, values, option_string)
            namespace.given = getattr(namespace, "given", set()) | {self.dest}

    return Given


class HelpFormatter(argparse.HelpFormatter):
    """Each option's help ends with its default, unless the help already says it (or there is none:
    flags, required options)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "default" in text
            or any(default is v for v in (None, False, argparse.SUPPRESS))
            or not action.option_strings
        ):
            return text
        if isinstance(default, (list, tuple)):
            shown = ("," if isinstance(default, tuple) else " ").join(f"{v:g}" for v in default)
        else:
            shown = f"{default:g}" if isinstance(default, float) else str(default)
        return f"{text} (default {shown})".replace("%", "%%")


class Parser(argparse.ArgumentParser):
    """argparse's parser with one-line errors (``UsageError``), defaults in ``--help``, and the set of
    options given on the command line in ``args.given``."""

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        stores = ((None, argparse._StoreAction), ("store", argparse._StoreAction))  # None: no action= given
        for name, base in (*stores, ("store_true", argparse._StoreTrueAction)):
            self.register("action", name, _given(base))
        self.set_defaults(given=set())

    def error(self, message: str):  # one line, not argparse's usage block
        raise UsageError(message, self.prog)


# ---------------------------------------------------------------------------------- types
def positive_int(text: str) -> int:
    """argparse type of a count: an integer in [1, MAX_COUNT]."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None
    if not 1 <= value <= MAX_COUNT:
        raise argparse.ArgumentTypeError(f"expected an integer in [1, {MAX_COUNT}], got {text[:40]}")
    return value


def forces(text: str) -> tuple[float, float, float]:
    """argparse type of a force: "FX,FY,FZ", three numbers (N)."""
    try:
        x, y, z = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected three forces FX,FY,FZ (N), got {text[:40]!r}") from None
    return x, y, z


def seed(text: str) -> int:
    """argparse type of a seed: an integer in [0, 2^63)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text[:40]!r}") from None
    if not 0 <= value < 2**63:
        raise argparse.ArgumentTypeError(f"expected an integer in [0, 2^63), got {text[:40]}")
    return value


# ---------------------------------------------------------------------------------- option groups
def add_files_args(p: argparse.ArgumentParser) -> None:
    """--scenario and --params: the climb and the robot as files."""
    p.add_argument(
        "--scenario", default=None, metavar="SCENARIO.toml",
        help="the climb: TOML of Scenario fields, left-out fields at defaults (default: the paper's)",
    )  # fmt: skip
    p.add_argument(
        "--params", default=None, metavar="ROBOT.toml",
        help="the robot: TOML in husky.toml's schema, left-out keys at defaults (default: husky.toml's)",
    )  # fmt: skip


def add_run_args(p: argparse.ArgumentParser, defaults) -> argparse._MutuallyExclusiveGroup:
    """The options of a run's scenario, plant and controller; the group that holds --controller."""
    p.add_argument("--horizon", type=positive_int, default=defaults.horizon, help="MPC horizon, steps")
    p.add_argument("--dt", type=float, default=defaults.dt, help="MPC step and prediction step, s")
    p.add_argument("--duration", type=float, default=defaults.duration, help="simulated time, s")
    p.add_argument(
        "--discretisation",
        choices=("euler", "zoh"),
        default=defaults.discretisation,
        help="the MPC's prediction model: forward Euler (the paper's) or exact for held inputs",
    )
    p.add_argument(
        "--qp-form", "--backend", dest="qp_form", choices=("dense", "sparse"), default=defaults.qp_form,
        help="QP form given to ProxSuite: dense (condensed) or sparse (--backend: old name)",
    )  # fmt: skip
    p.add_argument(
        "--qp-solver", choices=QP_SOLVER_NAMES, default=defaults.qp_solver,
        help="the compiled MPC steps' QP solver (the VLIP MPC's and the HROM MPC's): proxsuite or daqp",
    )  # fmt: skip
    p.add_argument("--plant", choices=PLANT_NAMES, default="vlip",
                   help="vlip (the paper's), hrom (the generated body) or mujoco (the engine)")  # fmt: skip
    controller = p.add_mutually_exclusive_group()
    controller.add_argument(
        "--controller", choices=CONTROLLER_NAMES, default=None,
        help="the HROM's controller: vlip (the VLIP MPC over the HROM controller; default) or hrom-mpc",
    )  # fmt: skip
    p.add_argument(
        "--push-force", type=forces, default=defaults.push_force, metavar="FX,FY,FZ",
        help="a push on the HROM's COM, N, slope frame: x along, y lateral, z normal",
    )  # fmt: skip
    p.add_argument("--push-time", type=float, default=defaults.push_time, help="when the push starts, s")
    p.add_argument("--push-duration", type=float, default=defaults.push_duration, help="how long it lasts, s")
    add_files_args(p)
    return controller


def add_figure_args(p: argparse.ArgumentParser) -> None:
    """--format and --dpi of a command's figures (``wair.report.figures.FigureFormat`` checks them)."""
    from ..report.figures import DPI, FORMATS

    p.add_argument("--format", choices=FORMATS, default="png", help="the figures' format; animations: GIF")
    p.add_argument("--dpi", type=int, default=DPI, help="the figures' dots per inch")


# ---------------------------------------------------------------------------------- checks
def checked(make, *args, **kwargs):
    """``make(*args, **kwargs)``, its ValueError a UsageError that names the option."""
    try:
        return make(*args, **kwargs)
    except ValueError as err:
        raise UsageError(option_names(str(err))) from None


def option_names(message: str) -> str:
    """Name the command-line options in a Scenario message ("slope_deg: ..." -> "--slope: ...",
    "qp_solver, qp_form: ..." -> "--qp-solver, --qp-form: ..."); a message naming a field no option
    sets keeps its own names (a scenario file's keys)."""
    names = message.split(":", 1)[0]
    named = (*RUN_FIELDS, *((name, name) for name in ("format", "dpi", "deflection", "slopes", "jobs")))
    options = {field: "--" + dest.replace("_", "-") for dest, field in named}
    fields = names.split(", ")
    if all(field in options for field in fields):
        return ", ".join(options[field] for field in fields) + message[len(names) :]
    return message


def in_range(option: str, values: Iterable[float | None], ok, expected: str) -> None:
    """Refuse (UsageError, one line) a value of ``option`` that is not finite or not ``ok``."""
    for v in values:
        if not ((v is None or math.isfinite(v)) and ok(v)):
            raise UsageError(f"{option}: expected {expected}, got {v:g}")


def figure_format(args):
    """The figures' ``FigureFormat`` from --format and --dpi (checked: before any run)."""
    from ..report.figures import FigureFormat

    return checked(FigureFormat, args.format, args.dpi)


#: Scenario fields set by an option of the same meaning: (option's dest, field).
RUN_FIELDS = (
    ("slope", "slope_deg"), ("mu", "mu"), ("horizon", "horizon"), ("dt", "dt"), ("duration", "duration"),
    ("discretisation", "discretisation"), ("qp_form", "qp_form"), ("qp_solver", "qp_solver"),
    ("push_force", "push_force"),
    ("push_time", "push_time"), ("push_duration", "push_duration"),
)  # fmt: skip


def robot_params(args) -> dict:
    """The HuskyParams fields --params' file sets ({} without it): only those, so that they override
    the scenario's ``params`` and leave its other keys alone."""
    from ..params import HuskyParams

    if args.params is None:
        return {}
    return _from_file("--params", HuskyParams.toml_values, args.params)


def scenario_gives(args, field: str) -> bool:
    """Whether --scenario's file sets ``field`` (False without one)."""
    import tomllib

    if args.scenario is None:
        return False
    with open(args.scenario, "rb") as f:  # read and checked by ``base_scenario`` already
        return field in tomllib.load(f)


def base_scenario(args):
    """The Scenario of --scenario (default: the paper's) with --params' robot over its params;
    ValueError from the files a UsageError naming the option and the file."""
    from ..sim.scenario import Scenario

    if args.scenario is None:
        scenario = Scenario()
    else:
        scenario = _from_file("--scenario", Scenario.from_toml, args.scenario)
    if args.params is None:
        return scenario
    return checked(scenario.replace, params=dict(scenario.params) | robot_params(args))


def _from_file(option: str, read, path: str):
    try:
        return read(path)
    except ValueError as err:
        raise UsageError(f"{option}: {err}") from None


def run_scenario(args, **values):
    """The run's Scenario: --scenario and --params, then the options given on the command line (all
    of them without --scenario) and ``values`` (field: value) over it."""
    base = base_scenario(args)
    given = {field: getattr(args, dest) for dest, field in RUN_FIELDS if hasattr(args, dest)}
    if args.scenario is not None:
        given = {field: v for dest, field in RUN_FIELDS if dest in args.given for v in [getattr(args, dest)]}
    scenario = checked(base.replace, **(given | values))
    if getattr(args, "plant", None) == "vlip" and any(scenario.push_force):
        where = f"--scenario {args.scenario}: push_force"
        raise UsageError(f"{where}: expected --plant hrom or mujoco (the VLIP plant has no body)")
    return scenario


def controllers(args) -> tuple[str, ...]:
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


@contextmanager
def reachable(scheduler: str | None) -> Iterator[None]:
    """A scheduler that does not answer is bad input (UsageError naming --scheduler)."""
    from ..sim.engine import SchedulerUnreachable

    try:
        yield
    except (SchedulerUnreachable, ValueError) as e:  # ValueError: not an address (Dask's words)
        raise UsageError(f"--scheduler {scheduler}: {e}; expected an address like tcp://host:8786") from None


def report(out: Path, t_wall: float, summary: dict | None = None, prog: str = "wair") -> int:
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
