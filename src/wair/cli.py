"""Command line: ``wair simulate`` (one climb, its log, summary and figures) and ``wair sweep``.

``wair simulate [--slope DEG] [--mu MU] [--horizon N] [--dt S] [--duration S]
[--discretisation euler|zoh] [--qp-form dense|sparse] [--plant vlip|hrom] [--no-figures]
[--out DIR]`` writes into DIR (default ``out/sim``):

- ``log.csv``: one row per MPC step, the columns of ``wair.vlip_sim.LOG_COLUMNS``: t (s); the
  state x (m), xdot (m/s) at the sample; the reference x_ref, xdot_ref; the COP x_cop (m); the
  applied ground reaction lambda_x, lambda_y (N) and thrust F_x, F_y (N, eq. 10), slope frame;
  xddot (m/s^2, eq. 12); solve_us (the whole MPC step, us), iterations, status ("solved" or
  why not), fallback ("", "plan" or "hold"), relinearised (0/1).
- ``summary.json``: the inputs and the run's figures (see ``wair.vlip_sim.summarise``).
- the figures of ``wair.plots.FIGURES`` (Figs. 3-8 of the paper and an animated GIF).

``wair sweep --slopes 0:90:10 [--mu MU ...] [--jobs N] [...]`` runs the scenario at each slope
(and each mu) in parallel processes and writes ``sweep.csv``, ``sweep.json`` and ``sweep.png``
into DIR (default ``out/sweep``).

Bad input (a slope outside [0, 90], mu <= 0, horizon < 1, dt <= 0, a duration shorter than dt,
an output folder that cannot be written, ...) prints one line on stderr and exits with status
2 before anything is written. Outputs are written into a temporary sibling folder and renamed
into place at the end, so an interrupted or failed run leaves nothing half-written (a previous
DIR is replaced only then). A progress bar is drawn on stderr when it is a terminal.

``--plant hrom`` hands the same scenario to ``wair.hrom_sim.simulate_hrom(scenario, out_dir,
progress)`` (``out_dir``: the temporary folder to write into; ``progress(done, total)`` or
None), and ``wair sweep --plant hrom`` to ``wair.hrom_sim.sweep_hrom(scenarios, out_dir,
progress)``, which returns one summary per scenario (then the table and plot are written here)
or None (it wrote its outputs itself).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

EXIT_USAGE = 2
#: File that marks an output folder as wair's: only such a folder (or an empty one) is replaced.
MARKER = ".wair-output"
PLANTS = ("vlip", "hrom")


class UsageError(Exception):
    """Bad input: reported on one line of stderr, exit status 2."""

    def __init__(self, message: str, prog: str | None = None) -> None:
        super().__init__(message)
        self.prog = prog


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, not argparse's usage block
        raise UsageError(message, self.prog)


class Progress:
    """A one-line progress bar on ``stream`` (stderr) when it is a terminal; silent otherwise."""

    def __init__(self, label: str, stream=None, width: int = 30) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.label, self.width = label, width
        self.active = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last = -1

    def __call__(self, done: int, total: int) -> None:
        if not self.active or total <= 0:
            return
        pct = int(100 * done / total)
        if pct == self._last:
            return
        self._last = pct
        fill = int(self.width * done / total)
        self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (self.width - fill)}] {pct:3d}%")
        if done >= total:
            self.stream.write("\n")
        self.stream.flush()


class OutputDir:
    """Write into a temporary sibling of ``path``; :meth:`commit` renames it into place.

    The constructor validates (raising UsageError) without creating anything. Used as a context
    manager, an exception inside removes the temporary folder and any parent folder it created.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path).expanduser().absolute()
        if self.path.exists() and not self.path.is_dir():
            raise UsageError(f"--out {path}: exists and is not a folder")
        if self.path.is_dir() and any(self.path.iterdir()) and not (self.path / MARKER).exists():
            raise UsageError(
                f"--out {path}: exists, is not empty and was not written by wair (no {MARKER}); "
                "choose a new or empty folder"
            )
        ancestor = self.path.parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise UsageError(f"--out {path}: {ancestor} is not a folder")
        if not os.access(ancestor, os.W_OK | os.X_OK):
            raise UsageError(f"--out {path}: cannot write in {ancestor}")
        self._ancestor = ancestor
        self._created: list[Path] = []
        self.tmp: Path | None = None

    def __enter__(self) -> Path:
        missing = []
        p = self.path.parent
        while p != self._ancestor:
            missing.append(p)
            p = p.parent
        try:
            for p in reversed(missing):
                p.mkdir()
                self._created.append(p)
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.tmp-", dir=self.path.parent))
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(self.tmp, 0o777 & ~umask)  # mkdtemp's 0700 would outlive the rename
            (self.tmp / MARKER).write_text("written by wair; a later run with this --out replaces it\n")
        except OSError as err:
            self._cleanup()
            raise UsageError(f"--out {self.path}: cannot write there ({err.strerror or err})") from None
        return self.tmp

    def commit(self) -> None:
        """Move the finished folder into place, replacing one an earlier run wrote."""
        old = None
        if self.path.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.old-", dir=self.path.parent))
            os.rename(self.path, old / "previous")
        os.rename(self.tmp, self.path)
        self.tmp = None
        self._created = []
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)

    def _cleanup(self) -> None:
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        for p in reversed(self._created):
            try:
                p.rmdir()
            except OSError:
                pass
        self._created = []

    def __exit__(self, kind, value, tb) -> None:
        if kind is not None:
            self._cleanup()


# ---------------------------------------------------------------------------------- parsing
def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {value}")
    return value


def _add_scenario_args(p: argparse.ArgumentParser, defaults) -> None:
    p.add_argument("--horizon", type=_positive_int, default=defaults.horizon, help="MPC horizon, steps")
    p.add_argument("--dt", type=float, default=defaults.dt, help="MPC step and prediction step, s")
    p.add_argument("--duration", type=float, default=defaults.duration, help="simulated time, s")
    p.add_argument("--discretisation", choices=("euler", "zoh"), default=defaults.discretisation)
    p.add_argument(
        "--qp-form",
        "--backend",
        dest="qp_form",
        choices=("dense", "sparse"),
        default=defaults.qp_form,
        help="QP form given to ProxSuite: dense (condensed) or sparse (--backend: old name)",
    )
    p.add_argument("--plant", choices=PLANTS, default="vlip", help="plant model (hrom: wair.hrom_sim)")


def build_parser() -> argparse.ArgumentParser:
    from .sim.vlip import Scenario

    d = Scenario()
    parser = _Parser(prog="wair", description="WAIR VLIP climb: QP-MPC on ProxSuite, simulation and figures.")
    sub = parser.add_subparsers(dest="command", metavar="{simulate,sweep}")
    ps = sub.add_parser("simulate", help="run one climb, write its log, summary and figures")
    ps.add_argument("--slope", type=float, default=d.slope_deg, help="slope angle, degrees in [0, 90]")
    ps.add_argument("--mu", type=float, default=d.mu, help="friction coefficient, > 0")
    _add_scenario_args(ps, d)
    ps.add_argument("--no-figures", action="store_true", help="write the log and summary only")
    ps.add_argument("--out", default="out/sim", help="output folder (default out/sim)")
    pw = sub.add_parser("sweep", help="run the climb across slopes, write a table and a plot")
    pw.add_argument("--slopes", default="0:90:10", help="START:STOP:STEP (stop included) or a,b,c; degrees")
    pw.add_argument("--mu", type=float, nargs="+", default=[d.mu], help="one or more friction coefficients")
    _add_scenario_args(pw, d)
    pw.add_argument(
        "--jobs", type=_positive_int, default=None, help="parallel processes (default: all cores)"
    )
    pw.add_argument("--out", default="out/sweep", help="output folder (default out/sweep)")
    return parser


def _hrom(function: str):
    from .sim import hrom as hrom_sim

    return getattr(hrom_sim, function)


def _scenario(args, slope: float, mu: float):
    from .sim.vlip import Scenario

    try:
        return Scenario(
            slope_deg=slope, mu=mu, horizon=args.horizon, dt=args.dt, duration=args.duration,
            discretisation=args.discretisation, qp_form=args.qp_form,
        ).validate()  # fmt: skip
    except ValueError as err:
        raise UsageError(_option_names(str(err))) from None


def _option_names(message: str) -> str:
    """Name the command-line option in a Scenario message ("slope_deg: ..." -> "--slope: ...")."""
    for field, option in (("slope_deg", "--slope"), ("discretisation", "--discretisation")):
        if message.startswith(field + ":"):
            return option + message[len(field) :]
    name = message.split(":", 1)[0]
    if name.isidentifier():
        return "--" + name.replace("_", "-") + message[len(name) :]
    return message


def _report(out: Path, t_wall: float) -> None:
    print(f"wrote {out}{os.sep} in {t_wall:.1f} s:")
    for f in sorted(out.iterdir()):
        print(f"  {f}")


# ---------------------------------------------------------------------------------- commands
def cmd_simulate(args) -> int:
    scenario = _scenario(args, args.slope, args.mu)
    simulate_hrom = _hrom("simulate_hrom") if args.plant == "hrom" else None
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        if simulate_hrom is not None:
            _, s = simulate_hrom(scenario, tmp, Progress("hrom simulate"), figures=not args.no_figures)
            h = s["hrom"]
            print(
                f"HROM: {s['steps']} MPC steps in {s['wall_time_s']:.2f} s "
                f"({s['realtime_factor']:.0f}x real time), {s['qp_failures']} QP failures; "
                f"position RMSE {1e3 * s['tracking']['position_rmse_m']:.1f} mm; "
                f"{'succeeded' if h['success'] else 'failed'}, binding constraint: {h['binding'] or 'none'}, "
                f"limiting: {h['limiting']}"
            )
        else:
            from .sim.vlip import simulate

            run = simulate(scenario, progress=Progress("simulate"))
            run.write_log(tmp / "log.csv")
            run.write_summary(tmp / "summary.json")
            t_fig = time.perf_counter()
            if not args.no_figures:
                from .report.vlip_figures import write_figures

                write_figures(run, tmp, progress=Progress("figures "))
            s, st = run.summary, run.summary["solve_time_us"]
            print(
                f"{s['steps']} MPC steps in {s['wall_time_s']:.3f} s "
                f"({s['realtime_factor']:.0f}x real time), "
                f"step median {st['median']:.1f} us, p99 {st['p99']:.1f} us, {s['qp_failures']} QP failures; "
                f"position RMSE {1e3 * s['tracking']['position_rmse_m']:.2f} mm"
                + ("" if args.no_figures else f"; figures {time.perf_counter() - t_fig:.1f} s")
            )
        out.commit()
    _report(out.path, time.perf_counter() - t0)
    return 0


def cmd_sweep(args) -> int:
    from .sim import sweep

    try:
        slopes = sweep.parse_slopes(args.slopes)
    except ValueError as err:
        raise UsageError(str(err)) from None
    scenarios = [_scenario(args, s, mu) for mu in args.mu for s in slopes]
    sweep_hrom = _hrom("sweep_hrom") if args.plant == "hrom" else None
    out = OutputDir(args.out)
    t0 = time.perf_counter()
    with out as tmp:
        bar = Progress(f"sweep {len(scenarios)} runs")
        if sweep_hrom is not None:
            summaries = sweep_hrom(scenarios, tmp, bar)
        else:
            summaries = sweep.run_vlip(scenarios, args.jobs, bar)
        if summaries is not None:
            rows = [sweep.row(s) for s in summaries]
            sweep.write_table(rows, tmp / "sweep.csv")
            (tmp / "sweep.json").write_text(
                json.dumps(summaries, indent=1, allow_nan=False) + "\n", encoding="utf-8"
            )
            from .report.vlip_figures import sweep_figure

            plant = "VLIP" if args.plant == "vlip" else "HROM"
            sweep_figure(
                rows, tmp / "sweep.png", title=f"{plant} climb across slopes, {args.duration:g} s each"
            )
            print(sweep.format_table(rows))
        out.commit()
    _report(out.path, time.perf_counter() - t0)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    prog = "wair"
    try:
        args, extra = parser.parse_known_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        prog = f"wair {args.command}"
        if extra:
            raise UsageError(f"unrecognized arguments: {' '.join(extra)}")
        return cmd_simulate(args) if args.command == "simulate" else cmd_sweep(args)
    except UsageError as err:
        print(f"{err.prog or prog}: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print(f"{prog}: interrupted, nothing written", file=sys.stderr)
        return 130
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): the outputs are written
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":
    sys.exit(main())
