"""Results that say what made them: ``summary.json``'s "provenance" block (``wair.report.provenance``)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import wair
from wair.report.outputs import write_hrom_run, write_run
from wair.sim.hrom import run_hrom
from wair.sim.scenario import Scenario


def test_a_vlip_summary_records_version_commit_platform_and_inputs(tmp_path: Path) -> None:
    run = wair.simulate(duration=0.2, mu=0.6, params={"mass": 8.5})
    write_run(run, tmp_path, figures=False)
    block = json.loads((tmp_path / "summary.json").read_text())["provenance"]
    assert block["wair_version"] == wair.__version__ != "unknown"
    assert block["scenario"] == run.scenario.to_dict() and block["scenario"]["mu"] == 0.6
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
