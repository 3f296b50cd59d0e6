"""The MuJoCo plant's outputs: ``wair simulate --plant mujoco`` writes the HROM run's files with the
engine's columns, and the engine's own offscreen render, or one line saying why it cannot."""

from __future__ import annotations

import ctypes.util
import json
import os

import numpy as np
import pytest

from wair.cli import command as cli
from wair.report.files import read_log
from wair.report.render import NAME, render_run


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("mujoco") / "sim"
    args = ["simulate", "--plant", "mujoco", "--controller", "hrom-mpc", "--duration", "0.3", "--no-figures"]
    assert cli.main([*args, "--out", str(out)]) == 0
    return out


def test_a_mujoco_run_writes_the_hrom_files_and_the_engine_columns(run_dir) -> None:
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["plant"] == "mujoco" and summary["controller"] == "hrom-mpc" and summary["success"]
    assert summary["mujoco"]["model"]["leg_mass_kg"] > 0
    log = read_log(run_dir / "log.csv")
    for leg in ("FR", "HR", "FL", "HL"):
        assert np.isfinite(log[f"mj_f_{leg}_z"]).all()
    stance = log["contact_FR"] > 0
    measured, commanded = log["mj_f_FR_z"][stance], log["f_FR_z"][stance]
    assert np.median(np.abs(measured - commanded)) < 0.1 * np.median(np.abs(commanded))


def test_the_engine_renders_offscreen_where_the_machine_can(run_dir) -> None:
    path, why = render_run(run_dir)
    if ctypes.util.find_library("EGL") is None:  # no EGL here: the reason, in one line
        assert path is None and why and "\n" not in why
        return
    assert why == "" and path == run_dir / NAME and path.stat().st_size > 1000


def test_a_machine_that_cannot_draw_says_why_in_one_line(run_dir, monkeypatch) -> None:
    monkeypatch.setitem(os.environ, "MUJOCO_GL", "no-such-backend")
    (run_dir / NAME).unlink(missing_ok=True)
    path, why = render_run(run_dir)
    assert path is None and why and "\n" not in why and not (run_dir / NAME).exists()


def test_the_cli_refuses_the_mujoco_plant_a_bad_controller(capsys) -> None:
    assert cli.main(["simulate", "--plant", "mujoco", "--controller", "nonsense"]) == 2
