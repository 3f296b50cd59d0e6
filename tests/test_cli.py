"""The command line (wair.cli): outputs, bad inputs (exit 2, nothing written), the HROM hook."""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import wair
from wair.cli import command as cli
from wair.report.files import read_log
from wair.report.folder import MARKER
from wair.report.vlip_figures import FIGURES
from wair.sim.schema import LOG_COLUMNS

REQUIRED_LOG = ("t", "x", "xdot", "x_ref", "xdot_ref", "x_cop", "lambda_x", "lambda_y", "F_x", "F_y",
                "solve_us", "iterations", "status")  # fmt: skip
REQUIRED_SUMMARY = ("steps", "qp_failures", "solve_time_us", "iterations", "tracking", "friction_cone",
                    "min_normal_force_N", "thrust_N", "wall_time_s", "inputs")  # fmt: skip


def _messages(err: str) -> str:
    """stderr without the progress lines (``LABEL: P% (K/N) T s``, written when it is not a terminal)."""
    return "".join(
        line
        for line in err.splitlines(True)
        if not re.fullmatch(r"[\w ]+: \d+% \(\d+/\d+\) [\d.]+ s\n?", line)
    )


def _wair_script() -> str:
    path = shutil.which("wair", path=os.path.dirname(sys.executable))
    if path is None:
        pytest.skip("the wair console script is not installed next to this Python")
    return path


def _leftovers(folder: Path) -> list[str]:
    """What a run left in ``folder``, less the marker that says the folder is wair's."""
    return sorted(p.name for p in folder.iterdir() if p.name != MARKER) if folder.exists() else []


def test_a_folder_wair_did_not_write_is_never_replaced(tmp_path, capsys):
    theirs = tmp_path / "theirs"
    (theirs / "sub").mkdir(parents=True)
    (theirs / "sub" / "thesis.tex").write_text("x")
    assert cli.main(["simulate", "--duration", "0.05", "--no-figures", "--out", str(theirs)]) == 2
    assert "has no list of the files wair wrote" in capsys.readouterr().err
    assert (theirs / "sub" / "thesis.tex").read_text() == "x" and _leftovers(tmp_path) == ["theirs"]
    ours = tmp_path / "ours"
    assert cli.main(["simulate", "--duration", "0.05", "--no-figures", "--out", str(ours)]) == 0
    assert cli.main(["simulate", "--duration", "0.05", "--no-figures", "--out", str(ours)]) == 0  # replaced


@pytest.fixture(scope="module")
def sim_out(tmp_path_factory):
    """One full default-length run through the CLI, figures included."""
    base = tmp_path_factory.mktemp("cli")
    out = base / "deep" / "sim"  # parents that do not exist yet
    rc = cli.main(["simulate", "--out", str(out)])
    assert rc == 0
    return base, out


def test_simulate_writes_everything(sim_out, capsys):
    base, out = sim_out
    names = set(_leftovers(out))
    assert {"log.csv", "summary.json", *FIGURES} <= names
    assert _leftovers(out.parent) == ["sim"]  # no temporary sibling left
    log = read_log(out / "log.csv")
    assert set(REQUIRED_LOG) <= set(log) and tuple(log) == LOG_COLUMNS
    assert len(log["t"]) == 1000
    summary = json.loads((out / "summary.json").read_text())
    assert set(REQUIRED_SUMMARY) <= set(summary)
    for key in ("mean", "median", "p99", "max"):
        assert key in summary["solve_time_us"]
    assert {"position_rmse_m", "velocity_rmse_mps"} <= set(summary["tracking"])
    assert {"max_ratio", "violations"} <= set(summary["friction_cone"])
    assert {"max_along", "max_normal"} <= set(summary["thrust_N"])
    assert summary["inputs"]["slope_deg"] == 40.0 and summary["inputs"]["horizon"] == 5
    for name in FIGURES:
        with Image.open(out / name) as im:
            assert im.size[0] > 300 and im.size[1] > 200
            if name.endswith(".gif"):
                assert im.n_frames >= 20
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o777 & ~umask  # a normal folder, not mkdtemp's 0700


def test_cli_log_is_the_python_log(sim_out):
    """``wair.simulate()`` returns the log and summary the CLI writes (up to the timings)."""
    _, out = sim_out
    log = read_log(out / "log.csv")
    run = wair.simulate()
    for c in LOG_COLUMNS:
        if c in ("solve_us",):
            continue
        if log[c].dtype == object:
            assert list(log[c]) == list(run.log[c])
        else:
            np.testing.assert_allclose(log[c], run.log[c], rtol=0, atol=1e-9)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tracking"] == pytest.approx(run.summary["tracking"], abs=1e-9)


def test_no_figures_and_replacing_an_existing_folder(tmp_path, capsys):
    out = tmp_path / "sim"
    out.mkdir()
    (out / "stale.png").write_text("old")
    (out / "notes.txt").write_text("mine")
    (out / MARKER).write_text('{"written_by": "wair", "files": ["stale.png"]}')  # an earlier run's
    assert cli.main(["simulate", "--duration", "0.2", "--no-figures", "--out", str(out)]) == 0
    assert _leftovers(out) == ["log.csv", "notes.txt", "summary.json"]  # wair's replaced, the user's kept
    assert (out / "notes.txt").read_text() == "mine"
    assert _leftovers(tmp_path) == ["sim"]
    printed = capsys.readouterr()
    assert str(out) in printed.out and "log.csv" in printed.out and "summary.json" in printed.out
    lines = printed.err.splitlines()  # stderr is not a terminal: a line a tenth, no bar
    assert lines and all(line.startswith("vlip simulate: ") for line in lines) and "\r" not in printed.err
    assert lines[-1].startswith("vlip simulate: 100% (20/20) ") and len(lines) <= 10


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["--slope", "95"], "--slope"), (["--slope", "-5"], "--slope"), (["--mu", "0"], "--mu"),
     (["--mu", "-1"], "--mu"), (["--horizon", "0"], "--horizon"), (["--horizon", "2.5"], "--horizon"),
     (["--dt", "0"], "--dt"), (["--dt", "-0.01"], "--dt"), (["--duration", "0.001"], "--duration"),
     (["--discretisation", "rk4"], "--discretisation"), (["--slope", "abc"], "--slope"),
     (["--mu", "nan"], "--mu"), (["--dt", "inf"], "--dt"), (["--bogus"], "unrecognized")],
)  # fmt: skip
def test_bad_input_exits_2_writes_nothing(tmp_path, capsys, args, needle):
    out = tmp_path / "a" / "sim"
    assert cli.main(["simulate", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("wair simulate: error:") and needle in err
    assert _leftovers(tmp_path) == []


def test_output_path_that_cannot_be_written(tmp_path, capsys):
    afile = tmp_path / "file.txt"
    afile.write_text("x")
    for out in (afile, afile / "sim", afile / "deeper" / "sim"):
        assert cli.main(["simulate", "--duration", "0.1", "--out", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--out" in err
    assert _leftovers(tmp_path) == ["file.txt"]


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["simulate", "--out", "~nosuchuser-wair/x"], "no such user"),
     (["simulate", "--out", "a" * 300], "too long"),
     (["simulate", "--out", ""], "expected a folder name"),
     (["sweep", "--jobs", "99999999999999999999"], "--jobs"),
     (["sweep", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:8786"], "--jobs: the cluster at --scheduler"),
     (["simulate", "--horizon", "9" * 5000], "--horizon")],
)  # fmt: skip
def test_bad_names_and_counts_exit_2_with_one_line(tmp_path, monkeypatch, capsys, args, needle):
    monkeypatch.chdir(tmp_path)
    assert cli.main([*args, "--duration", "0.1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ": error: " in err and needle in err
    assert _leftovers(tmp_path) == []


def test_a_symlinked_out_is_followed_and_kept(tmp_path):
    link = tmp_path / "link"
    link.symlink_to(tmp_path / "scratch" / "sim")  # dangling, its parent missing too
    for _ in range(2):
        assert cli.main(["simulate", "--duration", "0.1", "--no-figures", "--out", str(link)]) == 0
        assert link.is_symlink() and _leftovers(link) == ["log.csv", "summary.json"]
    assert _leftovers(tmp_path) == ["link", "scratch"] and _leftovers(tmp_path / "scratch") == ["sim"]


def test_interrupt_keeps_the_previous_results(tmp_path, monkeypatch, capsys):
    import wair.report.vlip_figures

    out = tmp_path / "sim"
    assert cli.main(["simulate", "--duration", "0.1", "--no-figures", "--out", str(out)]) == 0
    before = (out / "log.csv").read_text()

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(wair.report.vlip_figures, "write_figures", ctrl_c)
    capsys.readouterr()
    assert cli.main(["simulate", "--duration", "0.2", "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert _messages(err) == f"wair simulate: interrupted by SIGINT; --out {out} keeps its previous results\n"
    assert (out / "log.csv").read_text() == before and _leftovers(tmp_path) == ["sim"]


def test_a_stdout_that_fails_cannot_stop_the_results(tmp_path, monkeypatch, capsys):
    class Closed:
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    monkeypatch.setattr(sys, "stdout", Closed())
    out = tmp_path / "sim"
    assert cli.main(["simulate", "--duration", "0.1", "--no-figures", "--out", str(out)]) == 0
    assert _leftovers(out) == ["log.csv", "summary.json"]
    err = capsys.readouterr().err  # a closed pipe is no error (`wair ... | head`): only progress lines
    assert all(line.startswith("vlip simulate: ") for line in err.splitlines()), err


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write anywhere")
def test_read_only_parent(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert cli.main(["simulate", "--duration", "0.1", "--out", str(ro / "sim")]) == 2
        assert _leftovers(ro) == []
    finally:
        ro.chmod(0o700)


def test_failure_midway_leaves_nothing(tmp_path, monkeypatch, capsys):
    import wair.report.vlip_figures

    def boom(*args, **kwargs):
        raise RuntimeError("figure failed")

    monkeypatch.setattr(wair.report.vlip_figures, "write_figures", boom)
    out = tmp_path / "new" / "sim"
    assert cli.main(["simulate", "--duration", "0.1", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert (
        _messages(err)
        == f"wair simulate: failed: RuntimeError: figure failed; --out {out} keeps its previous results\n"
    )
    assert _leftovers(tmp_path) == []  # neither the temporary folder nor the created parent


def test_failure_keeps_a_previous_folder(tmp_path, monkeypatch, capsys):
    import wair.report.vlip_figures

    out = tmp_path / "sim"
    out.mkdir()
    (out / "keep.txt").write_text("previous run")
    (out / MARKER).write_text('{"written_by": "wair", "files": ["keep.txt"]}')
    monkeypatch.setattr(wair.report.vlip_figures, "write_figures", lambda *a, **k: 1 / 0)
    assert cli.main(["simulate", "--duration", "0.1", "--out", str(out)]) == 1
    assert "ZeroDivisionError" in capsys.readouterr().err
    assert _leftovers(tmp_path) == ["sim"] and _leftovers(out) == ["keep.txt"]


def test_console_script_bad_input(tmp_path):
    out = tmp_path / "sim"
    p = subprocess.run(
        [_wair_script(), "simulate", "--slope", "91", "--out", str(out)], capture_output=True, text=True
    )
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "--slope" in p.stderr
    assert not out.exists()


def test_console_script_runs(tmp_path):
    out = tmp_path / "sim"
    p = subprocess.run(
        [_wair_script(), "simulate", "--duration", "0.3", "--dt", "0.02", "--horizon", "3", "--mu", "0.7",
         "--slope", "30", "--discretisation", "zoh", "--no-figures", "--out", str(out)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr
    s = json.loads((out / "summary.json").read_text())
    assert (
        s["inputs"].items()
        >= {"duration": 0.3, "dt": 0.02, "horizon": 3, "mu": 0.7, "slope_deg": 30.0}.items()
    )
    assert s["inputs"]["discretisation"] == "zoh" and s["steps"] == 15
    assert str(out) in p.stdout


def test_help_and_no_command(capsys):
    with pytest.raises(SystemExit) as e:
        cli.main(["simulate", "--help"])
    assert e.value.code == 0
    assert "--discretisation" in capsys.readouterr().out
    assert cli.main([]) == 2


# ---------------------------------------------------------------------------------- HROM hook
def test_plant_hrom_runs_the_scenario_on_the_hrom(tmp_path, capsys):
    out = tmp_path / "h"
    args = [
        "simulate",
        "--plant",
        "hrom",
        "--slope",
        "30",
        "--duration",
        "0.3",
        "--no-figures",
        "--out",
        str(out),
    ]
    assert cli.main(args) == 0
    assert _leftovers(out) == ["log.csv", "summary.json", "vlip_log.csv"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["inputs"]["slope_deg"] == 30.0 and summary["steps"] == 30 and "hrom" in summary
    assert "HROM: 30 MPC steps" in capsys.readouterr().out
    out2 = tmp_path / "hs"
    args = ["sweep", "--plant", "hrom", "--slopes", "0,45", "--duration", "0.1", "--out", str(out2)]
    assert cli.main(args) == 0
    assert {"sweep.csv", "sweep.json", "sweep.png", "hrom_feasibility.csv"} <= set(_leftovers(out2))


# ---------------------------------------------------------------------------------- sweep
def test_sweep_parallel(tmp_path, capsys):
    out = tmp_path / "sweep"
    args = [
        "sweep",
        "--slopes",
        "0:90:45",
        "--mu",
        "0.4",
        "0.6",
        "--duration",
        "0.3",
        "--jobs",
        "2",
        "--out",
        str(out),
    ]
    assert cli.main(args) == 0
    assert _leftovers(out) == ["sweep.csv", "sweep.json", "sweep.png"]
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1 + 6 and lines[0].startswith(
        "slope_deg,mu,success,failure,failure_time_s,thrust_max_along_N"
    )
    rows = [dict(zip(lines[0].split(","), line.split(","), strict=True)) for line in lines[1:]]
    assert sorted({float(r["slope_deg"]) for r in rows}) == [0.0, 45.0, 90.0]
    assert sorted({float(r["mu"]) for r in rows}) == [0.4, 0.6]
    thrust = {float(r["slope_deg"]): float(r["thrust_max_along_N"]) for r in rows if r["mu"] == "0.4"}
    assert thrust[0.0] < thrust[45.0] < thrust[90.0]  # the slope's share is carried by the thrusters
    assert "slope" in capsys.readouterr().out


@pytest.mark.parametrize(
    "slopes", ["0:100:10", "-10:90:10", "10:0:10", "0:90:0", "a:b:c", "0:90", "", "95", "0,,nan"]
)
def test_sweep_bad_slopes(tmp_path, capsys, slopes):
    assert cli.main(["sweep", "--slopes", slopes, "--out", str(tmp_path / "s")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert _leftovers(tmp_path) == []


def test_sweep_bad_mu(tmp_path, capsys):
    assert cli.main(["sweep", "--slopes", "0,10", "--mu", "0.5", "0", "--out", str(tmp_path / "s")]) == 2
    assert "--mu" in capsys.readouterr().err


def test_parse_slopes():
    from wair.sim.sweep import parse_slopes

    assert parse_slopes("0:90:10") == [float(v) for v in range(0, 91, 10)]
    assert parse_slopes("0:45:20") == [0.0, 20.0, 40.0]
    assert parse_slopes("10, 40") == [10.0, 40.0]


def test_progress_bar_on_a_terminal():
    class Tty:
        def __init__(self):
            self.text = ""

        def isatty(self):
            return True

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    tty = Tty()
    bar = cli.Progress("run", stream=tty)
    for k in range(1, 11):
        bar(k, 10)
    assert "100%" in tty.text and "10/10" in tty.text and tty.text.endswith("\n") and "\r" in tty.text
    log = io.StringIO()  # not a terminal: a line each tenth done, whatever the calls
    lines = cli.Progress("run ", stream=log)
    for k in range(1, 38):
        lines(k, 37)
    assert [line.split(" (")[0] for line in log.getvalue().splitlines()] == [
        f"run: {p}%" for p in (10, 21, 32, 40, 51, 62, 70, 81, 91, 100)
    ]
    cli.Progress("run", stream=types.SimpleNamespace(isatty=lambda: False))(1, 2)  # no write: no error
    tty.text = ""
    half = cli.Progress("run", stream=tty)
    half(3, 10)  # then the run fails: the error starts a line of its own
    cli.Progress.close_all()
    assert "3/10" in tty.text and tty.text.endswith("\n")
