"""The one sweep runner (``wair.sim.sweep.run_sweep``): order, ``jobs`` passed on for every plant,
no pool for one job, and workers that die with their parent."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from wair import cli
from wair.sim import sweep
from wair.sim.scenario import Scenario


class _NoPool:
    def __init__(self, *args, **kwargs) -> None:
        raise AssertionError("a pool was started")


@pytest.mark.parametrize("plant", ["vlip", "hrom"])
def test_one_job_runs_here_without_a_pool(monkeypatch, tmp_path, plant: str) -> None:
    """``--jobs 1`` runs the scenarios in this process, for either plant (the HROM sweep used
    to ignore ``--jobs`` and start a pool of one worker per core)."""
    monkeypatch.setattr(sweep, "ProcessPoolExecutor", _NoPool)
    out = tmp_path / "s"
    args = [
        "sweep",
        "--plant",
        plant,
        "--slopes",
        "0,45",
        "--duration",
        "0.1",
        "--jobs",
        "1",
        "--out",
        str(out),
    ]
    assert cli.main(args) == 0
    assert (out / "sweep.csv").exists()


def test_jobs_is_the_number_of_workers(monkeypatch) -> None:
    seen = []

    class Recording(sweep.ProcessPoolExecutor):
        def __init__(self, workers, *args, **kwargs) -> None:
            seen.append(workers)
            super().__init__(workers, *args, **kwargs)

    monkeypatch.setattr(sweep, "ProcessPoolExecutor", Recording)
    scenarios = [Scenario(slope_deg=a, duration=0.05) for a in (0.0, 30.0, 60.0)]
    summaries = sweep.run_sweep(scenarios, "hrom", jobs=2)
    assert seen == [2]
    assert [s["inputs"]["slope_deg"] for s in summaries] == [0.0, 30.0, 60.0]  # in order
    assert all(s["plant"] == "hrom" for s in summaries)


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="plant"):
        sweep.run_sweep([Scenario()], "mujoco")
    with pytest.raises(ValueError, match="jobs"):
        sweep.run_sweep([Scenario()], jobs=0)
    with pytest.raises(ValueError, match="scenarios"):
        sweep.run_sweep([{"slope_deg": 1.0}])


def _children(pid: int) -> dict[int, str]:
    """Live child processes of ``pid`` and their command lines (Linux /proc)."""
    out = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            fields = stat[stat.rindex(")") + 2 :].split()
            if int(fields[1]) == pid and fields[0] != "Z":
                out[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except (OSError, ValueError):
            continue
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat[stat.rindex(")") + 2] != "Z"


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_workers_die_with_their_parent() -> None:
    """SIGKILL the process running a sweep: its workers and the resource tracker are gone
    within a few seconds (they used to run on, orphaned)."""
    code = (
        "from wair.sim.scenario import Scenario\n"
        "from wair.sim.sweep import run_sweep\n"
        "run_sweep([Scenario(duration=2000.0) for _ in range(4)], 'vlip', jobs=2)\n"
    )
    parent = subprocess.Popen([sys.executable, "-c", code], env=os.environ | {"PYTHONUNBUFFERED": "1"})
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            children = _children(parent.pid)
            if sum("spawn_main" in c for c in children.values()) >= 2:
                break
            assert parent.poll() is None, "the sweep ended before its workers were seen"
            time.sleep(0.05)
        else:
            pytest.fail("the workers did not start")
        time.sleep(0.5)  # let the workers pick up their runs
        children = _children(parent.pid)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(_alive(pid) for pid in children):
            time.sleep(0.05)
        assert not [cmd for pid, cmd in children.items() if _alive(pid)]
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()


def test_the_cli_offers_the_plants_of_the_one_table():
    from wair import cli
    from wair.sim.plants import PLANTS

    assert cli.PLANT_NAMES == tuple(PLANTS)
