"""Faults around ``wair simulate`` in a subprocess: SIGKILL at every step of the commit and at
random moments, SIGTERM and SIGINT, a concurrent run, a closed or full stdout, a bad MPLBACKEND.

After any of them ``--out`` holds complete results, the previous run's or the new one's, and
the next run succeeds and leaves nothing behind (wair.report.folder's protocol)."""

from __future__ import annotations

import csv
import json
import os
import random
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wair.report.folder import MARKER, read_manifest

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals and flock")
SLOPES = (30.0, 40.0)  # runs alternate between two scenarios so that old and new results differ
RESULTS = ["log.csv", "summary.json"]


def _messages(err: str) -> str:
    """stderr without the progress lines (``LABEL: P% (K/N) T s``, written when it is not a terminal)."""
    return "".join(
        line
        for line in err.splitlines(True)
        if not re.fullmatch(r"[\w ]+: \d+% \(\d+/\d+\) [\d.]+ s\n?", line)
    )


def _start(out: Path, slope: float, pause: float | None = None, **popen) -> subprocess.Popen:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("WAIR_COMMIT_PAUSE_S", None)
    if pause is not None:
        env["WAIR_COMMIT_PAUSE_S"] = str(pause)
    args = [sys.executable, "-m", "wair.cli", "simulate", "--no-figures", "--duration", "0.5",
            "--slope", str(slope), "--out", str(out)]  # fmt: skip
    popen = {"stdout": subprocess.DEVNULL, "stderr": subprocess.PIPE, "text": True, **popen}
    return subprocess.Popen(args, env=env, **popen)


def _log(path: Path) -> list[dict]:
    """The log's rows without its timing columns (``*_us``), which differ from run to run."""
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if not k.endswith("_us")} for row in csv.DictReader(f)]


def _results(out: Path) -> tuple[float, list[dict]]:
    """(slope, log) of the complete results in ``out``; fails if they are not complete."""
    assert read_manifest(out) == RESULTS
    summary = json.loads((out / "summary.json").read_text())
    return summary["inputs"]["slope_deg"], _log(out / "log.csv")


def _beside(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name != out.name)


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> dict[float, list[dict]]:
    """The log of each scenario, from clean runs."""
    base = tmp_path_factory.mktemp("ref")
    procs = {s: _start(base / str(s), s) for s in SLOPES}
    for p in procs.values():
        assert p.wait(30) == 0, p.stderr.read()
    return {s: _log(base / str(s) / "log.csv") for s in SLOPES}


def _assert_complete(out: Path, reference, slopes: set[float]) -> float:
    slope, log = _results(out)
    assert slope in slopes and log == reference[slope]
    return slope


def _wait_for(p: subprocess.Popen, line: str) -> None:
    for got in p.stderr:
        if got.strip() == line:
            return
    raise AssertionError(f"the run ended (status {p.wait()}) before printing {line!r}")


def test_sigkill_at_every_commit_step_and_at_random_moments(tmp_path, reference):
    out = tmp_path / "sim"
    assert _start(out, SLOPES[0]).wait(30) == 0
    (out / "notes.txt").write_text("mine")
    old = SLOPES[0]
    kills = [("step", k) for k in range(1, 7)] + [
        ("delay", random.Random(seed).uniform(0.0, 0.6)) for seed in range(4)
    ]
    for kind, when in kills:
        new = SLOPES[1] if old == SLOPES[0] else SLOPES[0]
        if kind == "step":
            p = _start(out, new, pause=0.05)
            _wait_for(p, f"wair: commit step {when}")
        else:
            p = _start(out, new)
            time.sleep(when)
        p.kill()
        p.wait(30)
        old = _assert_complete(out, reference, {old, new})  # the previous results or the new ones
    p = _start(out, SLOPES[0])
    assert p.wait(30) == 0, p.stderr.read()  # the next run succeeds and cleans up
    _assert_complete(out, reference, {SLOPES[0]})
    assert (out / "notes.txt").read_text() == "mine"  # the user's file survived every kill
    assert sorted(os.listdir(out)) == sorted([MARKER, "notes.txt", *RESULTS]) and _beside(out) == []


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_during_the_run_cleans_up_and_keeps_the_previous_results(tmp_path, reference, sig, status):
    if signal.getsignal(sig) == signal.SIG_IGN:  # a background job of a shell: the CLI keeps it ignored
        pytest.skip(f"{sig.name} is ignored here and in every child; the CLI honours that, as nohup asks")
    out = tmp_path / "sim"
    assert _start(out, SLOPES[0]).wait(30) == 0
    p = _start(out, SLOPES[1], pause=0.05)
    _wait_for(p, "wair: commit step 1")  # the run is over, its files staged: stop it before the swap
    p.send_signal(sig)
    assert p.wait(30) == status
    err = [line for line in p.stderr.read().splitlines() if not line.startswith("wair: commit step")]
    assert err == [f"wair simulate: interrupted by {sig.name}; --out {out} keeps its previous results"]
    _assert_complete(out, reference, {SLOPES[0]})
    assert _beside(out) == []  # the staging folder and the lock file are gone


def test_sigterm_inside_the_commit_leaves_complete_results_and_nothing_beside(tmp_path, reference):
    out = tmp_path / "sim"
    assert _start(out, SLOPES[0]).wait(30) == 0
    for step in (3, 4, 5, 6):
        p = _start(out, SLOPES[1], pause=0.05)
        _wait_for(p, f"wair: commit step {step}")
        p.terminate()
        assert p.wait(30) == 143
        _assert_complete(out, reference, set(SLOPES))
        assert _beside(out) == []


def test_a_second_run_into_the_same_folder_is_refused(tmp_path, reference):
    out = tmp_path / "sim"
    first = _start(out, SLOPES[0], pause=1.5)  # holds the folder ~8 s: a loaded machine starts slowly
    _wait_for(first, "wair: commit step 1")
    second = _start(out, SLOPES[1])
    assert second.wait(30) == 2
    err = second.stderr.read()
    assert err.count("\n") == 1 and "another wair run" in err and f"pid {first.pid}" in err
    assert first.wait(30) == 0
    _assert_complete(out, reference, {SLOPES[0]})


def test_a_closed_stdout_does_not_stop_the_results(tmp_path, reference):
    out = tmp_path / "pipe"
    p = _start(out, SLOPES[0], stdout=subprocess.PIPE)
    p.stdout.close()  # `wair simulate ... | true`
    assert p.wait(30) == 0 and "error" not in p.stderr.read()
    _assert_complete(out, reference, {SLOPES[0]})
    if not os.path.exists("/dev/full"):
        return
    out = tmp_path / "full"
    with open("/dev/full", "w") as full:
        p = _start(out, SLOPES[0], stdout=full)
        assert p.wait(30) == 0
    err = _messages(p.stderr.read())
    assert err.count("\n") == 1 and "could not write to stdout" in err and "Traceback" not in err
    _assert_complete(out, reference, {SLOPES[0]})


def test_any_mplbackend_draws_the_figures(tmp_path):
    out = tmp_path / "sweep"
    env = {**os.environ, "MPLBACKEND": "nonsense"}  # the figures draw on Agg canvases whatever it says
    args = [
        sys.executable,
        "-m",
        "wair.cli",
        "sweep",
        "--slopes",
        "0",
        "--duration",
        "0.1",
        "--out",
        str(out),
    ]
    p = subprocess.run(args, env=env, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    assert (out / "sweep.png").stat().st_size > 1000
