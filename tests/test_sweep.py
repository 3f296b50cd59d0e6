"""The one sweep runner (``wair.sim.sweep.run_sweep``, on ``wair.sim.engine``'s Dask cluster):
order, ``jobs`` passed on for every plant, no cluster for one job, and workers that die with
their parent."""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import distributed
import pytest

from wair.cli import command as cli
from wair.sim import sweep
from wair.sim.scenario import Scenario


class _NoCluster:
    def __init__(self, *args, **kwargs) -> None:
        raise AssertionError("a cluster was started")


@pytest.mark.parametrize("plant", ["vlip", "hrom"])
def test_one_job_runs_here_without_a_pool(monkeypatch, tmp_path, plant: str) -> None:
    """``--jobs 1`` runs the scenarios in this process, for either plant (the HROM sweep used
    to ignore ``--jobs`` and start a pool of one worker per core)."""
    monkeypatch.setattr(distributed, "LocalCluster", _NoCluster)
    monkeypatch.setattr(distributed, "Client", _NoCluster)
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

    class Recording(distributed.LocalCluster):
        def __init__(self, *args, n_workers=None, **kwargs) -> None:
            seen.append(n_workers)
            super().__init__(*args, n_workers=n_workers, **kwargs)

    monkeypatch.setattr(distributed, "LocalCluster", Recording)
    scenarios = [Scenario(slope_deg=a, duration=0.05) for a in (0.0, 30.0, 60.0)]
    summaries = sweep.run_sweep(scenarios, "hrom", jobs=2)
    assert seen == [2]
    assert [s["inputs"]["slope_deg"] for s in summaries] == [0.0, 30.0, 60.0]  # in order
    assert all(s["plant"] == "hrom" for s in summaries)


def test_a_sweep_runs_on_an_existing_cluster_given_by_its_address() -> None:
    """The same code path as the local cluster's: a ``distributed.Client`` to that scheduler."""
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as cluster:  # fmt: skip
        scenarios = [Scenario(slope_deg=a, duration=0.05) for a in (0.0, 30.0)]
        summaries = sweep.run_sweep(scenarios, "hrom", scheduler=cluster.scheduler_address)
    assert [s["inputs"]["slope_deg"] for s in summaries] == [0.0, 30.0]


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="plant"):
        sweep.run_sweep([Scenario()], "no-such-plant")
    with pytest.raises(ValueError, match="jobs"):
        sweep.run_sweep([Scenario()], jobs=0)
    with pytest.raises(ValueError, match="scenarios"):
        sweep.run_sweep([{"slope_deg": 1.0}])
    with pytest.raises(ValueError, match="jobs: a cluster at a scheduler's address has its own workers"):
        sweep.run_sweep([Scenario()], jobs=2, scheduler="tcp://127.0.0.1:8786")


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
    """SIGKILL the process running a sweep: its Dask workers and the resource tracker are gone
    within a few seconds (a process pool's used to run on, orphaned)."""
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
    from wair.cli import options as cli
    from wair.sim.plants import PLANTS

    assert cli.PLANT_NAMES == tuple(PLANTS)


def test_the_cli_offers_the_controllers_of_each_plant():
    from wair.cli import options as cli
    from wair.control.hrom import CONTROLLERS
    from wair.control.mpc_config import QP_SOLVERS
    from wair.sim.plants import PLANTS

    assert cli.CONTROLLER_NAMES == CONTROLLERS
    assert cli.QP_SOLVER_NAMES == QP_SOLVERS
    assert cli.PLANT_CONTROLLERS == {name: plant.controllers for name, plant in PLANTS.items()}


def test_each_run_has_its_controller_in_the_pool() -> None:
    """Settings one per scenario reach the workers (the MPC's settings nested in them)."""
    from wair.control.hrom import HromSettings

    scenarios = [Scenario(slope_deg=30.0, duration=0.05)] * 2
    settings = [HromSettings(controller="hrom-mpc"), HromSettings()]
    summaries = sweep.run_sweep(scenarios, "hrom", jobs=2, settings=settings)
    assert [s["controller"] for s in summaries] == ["hrom-mpc", "vlip"]
    assert summaries[0]["hrom"]["settings"]["mpc"]["foot_force_min"] == 2.5


def test_a_controller_the_plant_lacks_is_refused() -> None:
    from wair.control.hrom import HromSettings
    from wair.sim.plants import PLANTS

    s = Scenario(duration=0.05)
    with pytest.raises(ValueError, match="settings: the vlip plant takes the controllers"):
        sweep.run_sweep([s], "vlip", settings=HromSettings(controller="hrom-mpc"))
    with pytest.raises(ValueError, match="settings: expected None, an HromSettings or 2 of them"):
        sweep.run_sweep([s, s], "hrom", settings=[HromSettings()])
    with pytest.raises(ValueError, match="controller"):
        PLANTS["vlip"].run(s, None, "hrom-mpc")
    assert PLANTS["vlip"].run(s).summary["controller"] == "vlip"


def test_the_grid_of_a_sweep() -> None:
    """Controller, fan model, mu, slope, outermost first; a fan model is the fans' deflection."""
    base = Scenario(duration=0.05, params={"mass": 8.5})
    scenarios, settings = sweep.grid(base, "hrom", [0.0, 40.0], [0.5], [20.0, 180.0], ("vlip", "hrom-mpc"))
    assert [s.controller for s in settings] == ["vlip"] * 4 + ["hrom-mpc"] * 4
    assert [s.slope_deg for s in scenarios] == [0.0, 40.0] * 4
    deflections = [s.husky_params().thruster_deflection for s in scenarios[:4]]
    assert deflections == pytest.approx([0.3490658503988659] * 2 + [3.141592653589793] * 2)
    assert all(s.params["mass"] == 8.5 for s in scenarios)
    assert sweep.grid(base, "vlip", [0.0], [0.5, 1.0])[1] is None
    with pytest.raises(ValueError, match="deflection"):
        sweep.grid(base, "hrom", [0.0], [0.5], [float("nan")])
