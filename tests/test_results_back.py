"""Results that say what made them and load back: ``summary.json``'s "provenance" block
(``wair.report.provenance``) and ``wair.load`` (``wair.report.load``)."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import wair
from wair.control.hrom import HromSettings
from wair.report.outputs import write_hrom_run, write_run
from wair.sim.hrom import run_hrom
from wair.sim.scenario import Scenario


def test_a_vlip_summary_records_version_commit_platform_and_inputs(tmp_path: Path) -> None:
    run = wair.simulate(duration=0.2, mu=0.6, params={"mass": 8.5})
    write_run(run, tmp_path, figures=False)
    block = json.loads((tmp_path / "summary.json").read_text())["provenance"]
    assert block["wair_version"] == wair.__version__ != "unknown"
    assert block["scenario"]["mu"] == 0.6 and block["scenario"]["xdot0"] is None
    assert block["params"]["model"]["mass"] == 8.5
    assert block["params"] == run.scenario.husky_params().to_dict()
    assert block["settings"] is None and block["seed"] is None
    assert block["python"] and block["platform"] and block["packages"]["proxsuite"]
    here = Path(wair.__file__).resolve().parent
    head = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"], capture_output=True, text=True)
    if head.returncode == 0:  # imported from a checkout: its commit
        assert block["git_commit"].startswith(head.stdout.strip())
    else:
        assert block["git_commit"] is None


def test_an_hrom_summary_records_the_controller_settings(tmp_path: Path) -> None:
    run = run_hrom(Scenario(duration=0.1), compare_vlip=False)
    write_hrom_run(run, tmp_path, figures=False)
    block = json.loads((tmp_path / "summary.json").read_text())["provenance"]
    assert block["settings"]["controller"] == "vlip"
    assert block["settings"]["mpc"]["input_blocks"] == [1, 4]


def _same_log(a: dict, b: dict, tol: float = 0.0) -> bool:
    """Equal logs (to ``tol``; 0: bit for bit), but for the wall-clock columns."""
    timed = {c for c in a if c.endswith("_us")}
    same = [
        np.array_equal(a[c], b[c])
        if a[c].dtype == object
        else np.allclose(a[c], b[c], rtol=0, atol=tol, equal_nan=True)
        for c in a
        if c not in timed
    ]
    return a.keys() == b.keys() and all(same)


def test_load_gives_the_log_summary_and_inputs_and_reproduces_the_run(tmp_path: Path) -> None:
    run = wair.simulate(duration=0.3, relinearise_dlambda=float("inf"), params={"mass": 8.3})
    write_run(run, tmp_path, figures=False)
    loaded = wair.load(tmp_path)
    assert isinstance(loaded.log, pd.DataFrame) and len(loaded.log) == len(run.log["t"])
    np.testing.assert_array_equal(loaded.log["x"].to_numpy(), run.log["x"])
    assert loaded.summary["steps"] == run.summary["steps"] and loaded.plant == "vlip"
    assert loaded.scenario.to_dict() == run.scenario.to_dict()
    assert loaded.scenario.relinearise_dlambda == float("inf") and loaded.params.mass == 8.3
    assert loaded.summary["inputs"]["relinearise_dlambda"] == "inf"
    assert _same_log(wair.simulate(loaded.scenario).log, run.log)


def test_load_rebuilds_an_hrom_mpc_run_with_its_settings(tmp_path: Path) -> None:
    settings = HromSettings(controller="hrom-mpc")
    run = run_hrom(Scenario(duration=0.2, mu=0.7), settings, compare_vlip=False)
    write_hrom_run(run, tmp_path, figures=False)
    loaded = wair.load(tmp_path)
    assert loaded.settings == settings and loaded.plant == "hrom" and loaded.vlip_log is None
    # Bit for bit, here and in a fresh process: the HROM MPC solves on the compiled ProxSuite
    # (CompiledQp), whose last bits do not depend on where NumPy put its inputs.
    assert _same_log(loaded.rerun().log, run.log)
    code = (
        "import os, sys, wair\n"
        "from wair.report.outputs import write_hrom_run\n"
        "os.mkdir(sys.argv[2])\n"
        "write_hrom_run(wair.load(sys.argv[1]).rerun(), sys.argv[2], figures=False)\n"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path), str(tmp_path / "again")], check=True)
    again = wair.load(tmp_path / "again").log
    timed = [c for c in again if c.endswith("_us")]
    pd.testing.assert_frame_equal(again.drop(columns=timed), loaded.log.drop(columns=timed), check_exact=True)


class _SteeperScenario(Scenario):
    """A user's subclass: its class is recorded and rebuilt."""


def test_a_scenario_subclass_is_recorded_and_rebuilt(tmp_path: Path) -> None:
    run = wair.simulate(_SteeperScenario(duration=0.1, slope_deg=45.0))
    write_run(run, tmp_path, figures=False)
    loaded = wair.load(tmp_path)
    assert type(loaded.scenario) is type(run.scenario)
    assert loaded.scenario.slope_deg == 45.0


def test_load_refuses_what_is_not_a_run_folder(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="expected a run folder with a summary.json"):
        wair.load(tmp_path)
    (tmp_path / "summary.json").write_text("{not json")
    with pytest.raises(ValueError, match="expected the JSON a run writes"):
        wair.load(tmp_path)
    (tmp_path / "summary.json").write_text(json.dumps({"steps": 3}))
    with pytest.raises(ValueError, match="'provenance' block"):
        wair.load(tmp_path)
    run = wair.simulate(duration=0.05)
    good = tmp_path / "good"
    good.mkdir()
    write_run(run, good, figures=False)
    (good / "log.csv").unlink()
    with pytest.raises(ValueError, match="log.csv"):
        wair.load(good)
    shutil.rmtree(good)


def _corrupted(tmp_path: Path, name: str, edit) -> Path:
    """A copy of a short VLIP run's folder with ``edit(summary)`` applied to its summary.json."""
    base = tmp_path / "base"
    if not base.exists():
        base.mkdir()
        write_run(wair.simulate(duration=0.1), base, figures=False)
    folder = tmp_path / name
    shutil.copytree(base, folder)
    summary = json.loads((folder / "summary.json").read_text())
    edit(summary)
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


@pytest.mark.parametrize(
    ("name", "edit", "needle"),
    [("no_params", lambda s: s["provenance"].pop("params"), "provenance.params: expected a JSON object"),
     ("params_list", lambda s: s["provenance"].update(params=[1]), "provenance.params"),
     ("no_scenario", lambda s: s["provenance"].pop("scenario"), "provenance.scenario: expected"),
     ("scenario_list", lambda s: s["provenance"].update(scenario=[1]), "provenance.scenario"),
     ("unknown_field", lambda s: s["provenance"]["scenario"].update(zz=1), "unknown fields ['zz']"),
     ("bad_plant", lambda s: s.update(plant="rocket"), "plant: expected one of"),
     ("bad_mass", lambda s: s["provenance"]["params"]["model"].update(mass=-3), "HuskyParams.mass"),
     ("hrom_without_settings", lambda s: s.update(plant="hrom"), "provenance.settings"),
     ("bad_settings", lambda s: s["provenance"].update(settings={"x": 1}), "missing key 'mpc'")],
)  # fmt: skip
def test_a_summary_that_does_not_rebuild_is_refused_naming_the_file(tmp_path, name, edit, needle) -> None:
    folder = _corrupted(tmp_path, name, edit)
    with pytest.raises(ValueError) as err:
        wair.load(folder)
    assert str(err.value).startswith(f"{folder / 'summary.json'}: ") and needle in str(err.value), err.value


def test_a_log_that_is_not_a_run_s_is_refused(tmp_path) -> None:
    for name, text in (("empty", ""), ("other", "a,b\n1,2\n")):
        folder = _corrupted(tmp_path, name, lambda s: None)
        (folder / "log.csv").write_text(text)
        with pytest.raises(ValueError, match=r"log\.csv: expected a log wair wrote"):
            wair.load(folder)


def test_a_results_folder_never_makes_wair_import_a_module(tmp_path, monkeypatch) -> None:
    marker = tmp_path / "imported"
    (tmp_path / "planted.py").write_text(f"open({str(marker)!r}, 'w').close()\nclass Scenario: pass\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    folder = _corrupted(
        tmp_path, "planted", lambda s: s["provenance"].update(scenario_type="planted.Scenario")
    )
    with pytest.raises(ValueError, match="not loaded here: import it and pass it"):
        wair.load(folder)
    assert not marker.exists()


def test_a_subclass_not_loaded_is_refused_and_rebuilt_when_given(tmp_path) -> None:
    kind = f"{__name__}.{_SteeperScenario.__qualname__}"
    folder = _corrupted(tmp_path, "mine", lambda s: s["provenance"].update(scenario_type="elsewhere.Mine"))
    with pytest.raises(ValueError, match="elsewhere.Mine, not loaded here"):
        wair.load(folder)
    with pytest.raises(ValueError, match="scenario_class: expected the run's class elsewhere.Mine"):
        wair.load(folder, scenario_class=_SteeperScenario)
    folder = _corrupted(tmp_path, "steeper", lambda s: s["provenance"].update(scenario_type=kind))
    assert type(wair.load(folder).scenario) is _SteeperScenario
    assert type(wair.load(folder, scenario_class=_SteeperScenario).scenario) is _SteeperScenario


def test_a_study_folder_is_not_a_run(tmp_path) -> None:
    (tmp_path / "summary.json").write_text(json.dumps({"spec": {}, "study": {}, "provenance": {}}))
    with pytest.raises(ValueError, match="a Monte Carlo study's folder, not a run's"):
        wair.load(tmp_path)
