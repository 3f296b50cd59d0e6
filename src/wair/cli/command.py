"""The ``wair`` command: its subcommands (one module each in ``wair.cli``), errors and exit status.

``wair simulate`` (``wair.cli.simulate``: one climb, its log, summary and figures), ``wair sweep``
(``.sweep``), ``wair design`` (``.design``), ``wair montecarlo`` (``.montecarlo``) and ``wair
export-c`` (``.export_c``). ``wair --version``; ``wair COMMAND --help`` shows every option with its
default. Options common to the runs (``--scenario``, ``--params``, ``--format``, ...):
``wair.cli.options``.

Bad input (a slope outside [0, 90], mu <= 0, horizon < 1, dt <= 0, a duration shorter than dt, an
unknown key in a file, an output folder that cannot be written, ...) prints one line on stderr and
exits with status 2 before anything is written. DIR is locked against a second run and replaced
atomically at the end (``wair.report.folder``): a failed, interrupted or killed run leaves the
previous results complete, and files in DIR that wair did not write stay. Results reach disk
whatever becomes of stdout (closed pipe, full disk). Exit status: 0 success, 1 a failed run, 2 bad
input, 128 + N on signal N (130 Ctrl-C, 143 SIGTERM). Progress goes to stderr: a bar (tqdm) on a
terminal, else a line every ~10 % (``wair.report.terminal.Progress``).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys

from ..report.folder import OutputFolderError
from ..report.terminal import Interrupted, Progress, SafeStream, matplotlib_agg, one_line, signals_raise
from . import design, export_c, montecarlo, options, simulate, sweep

#: The subcommands: name -> the module with its ``add_parser(sub)`` and ``run(args) -> exit status``.
COMMANDS = {
    "simulate": simulate,
    "sweep": sweep,
    "design": design,
    "montecarlo": montecarlo,
    "export-c": export_c,
}


def build_parser() -> argparse.ArgumentParser:
    from ..report.provenance import version

    parser = options.Parser(
        prog="wair", description="WAIR climbs: QP-MPC on ProxSuite, simulation and figures."
    )
    parser.add_argument("--version", action="version", version=f"wair {version()}")
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(COMMANDS) + "}")
    for module in COMMANDS.values():
        module.add_parser(sub)
    return parser


def _run(argv: list[str] | None) -> int:
    prog = "wair"
    try:
        parser = build_parser()
        args, extra = parser.parse_known_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return options.EXIT_USAGE
        prog = f"wair {args.command}"
        if extra:
            raise options.UsageError(f"unrecognized arguments: {' '.join(extra)}")
        return COMMANDS[args.command].run(args)
    except (options.UsageError, OutputFolderError) as err:
        _error(f"{getattr(err, 'prog', None) or prog}: error: {err}")
        return options.EXIT_USAGE
    except (Interrupted, KeyboardInterrupt) as err:
        signum = getattr(err, "signum", signal.SIGINT)
        notes = "".join(f"; {n}" for n in getattr(err, "__notes__", ()))
        _error(f"{prog}: interrupted by {signal.Signals(signum).name}{notes}")
        return 128 + signum
    except Exception as err:  # a run that failed (a full disk, a defect): one line, no traceback
        _error(f"{prog}: failed: {one_line(err)}")
        return options.EXIT_FAILED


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
