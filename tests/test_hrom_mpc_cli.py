"""The HROM MPC on the command line: ``--controller``, the pushes, the summary's ``controller`` and
``thrust``, its files and figures, the sweep of both controllers and the chart of the steepest
slope climbed (``wair.report.climb_chart``)."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from PIL import Image

from wair.cli import command as cli
from wair.report import climb_chart
from wair.report.files import read_log
from wair.report.folder import MARKER
from wair.report.outputs import HROM_FIGURES
from wair.report.vlip_figures import FIGURES

THRUST_KEYS = {"mean_total_N", "max_total_N", "max_per_fan_N", "static_minimum_N", "mean_over_static_minimum"}


def _files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != MARKER) if folder.exists() else []


def _strict_json(path: Path):
    """The JSON of ``path``, refusing NaN and inf (what ``json.loads`` would otherwise accept)."""

    def refuse(token: str):
        raise ValueError(f"{path.name}: {token} is not JSON")

    return json.loads(path.read_text(), parse_constant=refuse)


def _finite(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


@pytest.mark.parametrize(
    ("args", "needle"),
    [(["simulate", "--plant", "vlip", "--controller", "hrom-mpc"], "--controller: expected vlip with"),
     (["simulate", "--controller", "hrom-mpc"], "--controller"),
     (["simulate", "--plant", "hrom", "--controller", "mpc"], "--controller"),
     (["simulate", "--push-force", "0,20,0"], "--push-force: expected --plant hrom"),
     (["simulate", "--plant", "hrom", "--push-force", "0,20"], "--push-force"),
     (["simulate", "--plant", "hrom", "--push-force", "a,b,c"], "--push-force"),
     (["simulate", "--plant", "hrom", "--push-force", "nan,0,0"], "--push-force"),
     (["simulate", "--plant", "hrom", "--push-force", "1e6,0,0"], "--push-force"),
     (["simulate", "--plant", "hrom", "--push-time", "-1"], "--push-time"),
     (["simulate", "--plant", "hrom", "--push-duration", "nan"], "--push-duration"),
     (["sweep", "--plant", "hrom", "--compare-controllers", "--controller", "vlip"], "--compare-controllers"),
     (["sweep", "--compare-controllers"], "--compare-controllers: expected --plant hrom"),
     (["sweep", "--deflection", "20"], "--deflection: expected --plant hrom"),
     (["sweep", "--plant", "hrom", "--deflection", "200"], "--deflection"),
     (["sweep", "--plant", "hrom", "--deflection", "20", "nan"], "--deflection"),
     (["sweep", "--plant", "vlip", "--controller", "hrom-mpc"], "--controller"),
     (["sweep", "--plant", "hrom", "--controller", "hrom-mpc", "--mu", "0.5", "0"], "--mu")],
)  # fmt: skip
def test_options_a_plant_does_not_take_exit_2_with_one_line(tmp_path, capsys, args, needle) -> None:
    out = tmp_path / "a" / "out"
    assert cli.main([*args, "--slopes" if args[0] == "sweep" else "--slope", "30", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"wair {args[0]}: error:") and needle in err, err
    assert _files(tmp_path) == []


def test_help_imports_no_simulator() -> None:
    code = (
        "import sys\n"
        "from wair.cli import command as cli\n"
        "cli.build_parser().parse_args(['simulate', '--plant', 'hrom', '--controller', 'hrom-mpc'])\n"
        "print(sorted(m for m in sys.modules if m.startswith(('wair.sim.plants', 'wair.sim.hrom', "
        "'wair.control.hrom'))))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert p.stdout.strip() == "[]"


@pytest.fixture(scope="module")
def mpc_run(tmp_path_factory):
    """One short hrom-mpc climb through the CLI, pushed, figures included."""
    out = tmp_path_factory.mktemp("mpc") / "sim"
    args = ["simulate", "--plant", "hrom", "--controller", "hrom-mpc", "--duration", "0.1", "--out", str(out),
            "--push-force=0,20,0", "--push-time", "0.05", "--push-duration", "0.02"]  # fmt: skip
    return out, cli.main(args)


def test_hrom_mpc_writes_the_files_of_the_hrom_run(mpc_run, tmp_path) -> None:
    """The same files as the VLIP stack's HROM run: logs of the same columns, the summary, every
    figure (some columns are 0 under hrom-mpc, the posture target is constant)."""
    out, status = mpc_run
    assert status == 0
    assert _files(out) == sorted({"log.csv", "summary.json", "vlip_log.csv", *FIGURES, *HROM_FIGURES})
    for name in FIGURES + HROM_FIGURES:
        with Image.open(out / name) as im:
            assert im.size[0] > 300 and im.size[1] > 200, name
    stack = tmp_path / "stack"
    assert (
        cli.main(["simulate", "--plant", "hrom", "--duration", "0.1", "--no-figures", "--out", str(stack)])
        == 0
    )
    assert _files(stack) == ["log.csv", "summary.json", "vlip_log.csv"]
    assert list(read_log(out / "log.csv")) == list(read_log(stack / "log.csv"))
    mpc, vlip = _strict_json(out / "summary.json"), _strict_json(stack / "summary.json")
    assert (mpc["controller"], vlip["controller"]) == ("hrom-mpc", "vlip")
    assert mpc["inputs"]["push_force"] == [0.0, 20.0, 0.0] and mpc["inputs"]["push_time"] == 0.05


def test_the_summary_has_the_controller_and_the_thrust(mpc_run) -> None:
    """Top-level ``controller`` and ``thrust`` (finite numbers; the static minimum of the
    controller's pitch range); under hrom-mpc no distribution or allocation figures; the vector
    sum of the fans' thrust is ``max_resultant_N``, not a second ``max_total_N``."""
    out, _ = mpc_run
    s = _strict_json(out / "summary.json")
    thrust = s["thrust"]
    assert THRUST_KEYS <= set(thrust) and all(_finite(thrust[k]) for k in THRUST_KEYS)
    assert thrust["max_per_fan_N"] <= s["hrom"]["thrust"]["limit_per_thruster_N"] * (1 + 1e-9)
    assert thrust["mean_total_N"] <= thrust["max_total_N"] <= 4 * thrust["max_per_fan_N"]
    assert thrust["mean_over_static_minimum"] == pytest.approx(
        thrust["mean_total_N"] / thrust["static_minimum_N"]
    )
    assert thrust["static_feasible"] is True and thrust["static_minimum_N"] == pytest.approx(34.4, abs=0.1)
    lo, hi = thrust["static_pitch_range_deg"]
    assert lo < 0 < hi
    h = s["hrom"]
    assert h["feet"]["distribution_max_residual"] is None and h["feet"]["distribution_time_us"] is None
    assert h["thrust"]["max_wrench_residual"] is None and h["thrust"]["allocation_time_us"] is None
    assert "max_total_N" not in h["thrust"] and _finite(h["thrust"]["max_resultant_N"])
    assert h["settings"]["controller"] == "hrom-mpc" and h["settings"]["mpc"]["foot_force_min"] == 2.5


def test_the_vlip_plant_summary_says_vlip(tmp_path) -> None:
    out = tmp_path / "v"
    assert cli.main(["simulate", "--duration", "0.05", "--no-figures", "--out", str(out)]) == 0
    s = _strict_json(out / "summary.json")
    assert s["controller"] == "vlip" and s["thrust"]["max_per_fan_N"] is None
    assert all(_finite(s["thrust"][k]) for k in THRUST_KEYS - {"max_per_fan_N"})
    assert s["thrust"]["mean_total_N"] == pytest.approx(s["thrust_N"]["mean_total"])


def test_the_report_line_names_the_controller_and_the_thrust(tmp_path, capsys) -> None:
    args = ["simulate", "--plant", "hrom", "--controller", "hrom-mpc", "--duration", "0.05", "--no-figures"]
    assert cli.main([*args, "--out", str(tmp_path / "m")]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert line.startswith("HROM: 5 MPC steps of the hrom-mpc controller in ")
    assert "mean total thrust " in line and "x the static minimum" in line and line.endswith("succeeded")


def test_a_sweep_of_the_hrom_mpc(tmp_path, capsys) -> None:
    out = tmp_path / "s"
    args = ["sweep", "--plant", "hrom", "--controller", "hrom-mpc", "--slopes", "0,45", "--duration", "0.1",
            "--jobs", "1", "--out", str(out)]  # fmt: skip
    assert cli.main(args) == 0
    feasibility = [f"hrom_feasibility.{ext}" for ext in ("csv", "json", "png")]
    assert _files(out) == sorted(["sweep.csv", "sweep.json", "sweep.png", *feasibility])
    summaries = _strict_json(out / "sweep.json")
    assert [s["controller"] for s in summaries] == ["hrom-mpc", "hrom-mpc"]
    assert [s["inputs"]["slope_deg"] for s in summaries] == [0.0, 45.0]
    assert "2 of 2 runs succeeded" in capsys.readouterr().out


def test_comparing_the_controllers_charts_the_steepest_slope(tmp_path, capsys) -> None:
    """Both controllers on two fan models: each one's files under its prefix, and the chart of the
    steepest slope per mu and fan model with the static bound."""
    out = tmp_path / "c"
    args = ["sweep", "--plant", "hrom", "--compare-controllers", "--deflection", "20", "180",
            "--slopes", "0,40", "--duration", "0.1", "--jobs", "1", "--out", str(out)]  # fmt: skip
    assert cli.main(args) == 0
    names = set(_files(out))
    assert {"climb.csv", "climb.json", "climb.png"} <= names
    for prefix in ("vlip_fans20deg_", "vlip_fans180deg_", "hrom-mpc_fans20deg_", "hrom-mpc_fans180deg_"):
        assert {f"{prefix}sweep.csv", f"{prefix}hrom_feasibility.png"} <= names
    with (out / "climb.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == climb_chart.COLUMNS and len(rows) == 2 * 1 * 3
    assert {(r["fan_deflection_deg"], r["bound"]) for r in rows} == {
        (d, b) for d in ("20.0", "180.0") for b in ("hrom-mpc", "vlip", "static")
    }
    data = _strict_json(out / "climb.json")
    assert data["slopes_deg"] == [0.0, 40.0] and len(data["cells"]) == 8
    assert {c["controller"] for c in data["cells"]} == {"vlip", "hrom-mpc"}
    static = {
        r["fan_deflection_deg"]: r["steepest_slope_deg"] for r in data["rows"] if r["bound"] == "static"
    }
    assert static == {20.0: 40.0, 180.0: 40.0}  # both fan models hold the paper's climb
    with Image.open(out / "climb.png") as im:
        assert im.size[0] > 600
    printed = capsys.readouterr().out
    assert "fans 20 deg, mu 0.5: steepest slope hrom-mpc" in printed and "8 of 8 runs succeeded" in printed


def _summary(controller: str, deflection: float, mu: float, slope: float, success: bool, feasible) -> dict:
    return {
        "controller": controller, "success": success, "inputs": {"mu": mu, "slope_deg": slope},
        "failure": None if success else {"constraint": "tracking", "time_s": 1.0},
        "hrom": {"thrust": {"fan_model": {"deflection_deg": deflection}}},
        "thrust": {"mean_total_N": 40.0, "max_per_fan_N": 20.0, "static_minimum_N": 30.0,
                   "static_feasible": feasible, "mean_over_static_minimum": 40.0 / 30.0},
    }  # fmt: skip


def test_the_chart_writer(tmp_path) -> None:
    """The steepest slope that succeeded, not the first failure: a run that fails below a slope
    it climbs still counts the steeper one, the gentlest failure is beside it; the static bound
    from the statics' feasibility (None, no posture fits: not feasible)."""
    outcomes = {0.0: (True, True), 30.0: (False, True), 60.0: (True, False), 90.0: (False, None)}
    summaries = [
        _summary(c, 20.0, mu, slope, ok if c == "hrom-mpc" else slope < 30, feasible)
        for c in ("hrom-mpc", "vlip") for mu in (0.5, 1.0) for slope, (ok, feasible) in outcomes.items()
    ]  # fmt: skip
    paths = climb_chart.write_climb(summaries, tmp_path, "a test")
    assert [p.name for p in paths] == ["climb.csv", "climb.json", "climb.png"]
    rows = {(r["mu"], r["bound"]): r for r in _strict_json(tmp_path / "climb.json")["rows"]}
    assert rows[0.5, "hrom-mpc"]["steepest_slope_deg"] == 60.0
    assert rows[0.5, "hrom-mpc"]["gentlest_failed_slope_deg"] == 30.0
    assert rows[1.0, "vlip"]["steepest_slope_deg"] == 0.0 and rows[1.0, "vlip"]["successes"] == 1
    assert rows[0.5, "static"]["steepest_slope_deg"] == 30.0 and rows[0.5, "static"]["slopes"] == 4
    with (tmp_path / "climb.csv").open() as f:
        assert len(list(csv.DictReader(f))) == 2 * 3
    with Image.open(tmp_path / "climb.png") as im:
        assert im.format == "PNG"
    none = tmp_path / "none"
    none.mkdir()
    climb_chart.write_climb([_summary("vlip", 180.0, 0.5, 45.0, False, False)], none)
    with (none / "climb.csv").open() as f:
        assert [r["steepest_slope_deg"] for r in csv.DictReader(f)] == ["", ""]  # vlip, static


def test_the_thrust_block_is_json_whatever_the_run() -> None:
    """No NaN reaches the summary: a non-finite step or fan is left out or null; the statics in
    +-posture_pitch_max when it is set; none where the range is beyond +-pi/2 or the feet alone
    hold the robot (no ratio to a zero minimum)."""
    import numpy as np

    from wair.sim.scenario import Scenario
    from wair.sim.summary import controller_statics, thrust_block

    block = thrust_block(np.array([np.nan, 10.0, 30.0]), math.nan, None, None)
    assert block["mean_total_N"] == 20.0 and block["max_total_N"] == 30.0
    assert block["max_per_fan_N"] is None and block["static_minimum_N"] is None
    least, pitch_range = controller_statics(Scenario(), pitch_max=0.5)
    assert pitch_range == (-0.5, 0.5) and abs(least.posture_pitch) <= 0.5 + 1e-9
    assert least.min_total_thrust_N > 34.5  # more than in the legs' wider range
    held = controller_statics(Scenario(), pitch_max=0.2)[0]
    assert held is not None and not held.feasible  # no posture within +-0.2 rad lets the fans hold
    for case in ((least, pitch_range), (held, (-0.2, 0.2))):
        json.dumps(thrust_block(np.array([np.nan]), None, *case), allow_nan=False)
    assert controller_statics(Scenario(), pitch_max=2.0) == (None, None)
    flat = thrust_block(np.array([5.0]), 2.0, *controller_statics(Scenario(slope_deg=0.0)))
    assert flat["static_minimum_N"] == 0.0 and flat["mean_over_static_minimum"] is None


def test_the_static_minimum_is_the_hrom_mpcs_own() -> None:
    """The summary's statics are those the MPC chose its posture target with (same fans, lambda_min
    and pitch range), for either fan model."""
    from wair.control.hrom import HromSettings
    from wair.sim.hrom_mpc import MpcLoop
    from wair.sim.scenario import Scenario
    from wair.sim.summary import controller_statics

    for params in ({}, {"thruster_deflection": math.pi}):
        scenario = Scenario(duration=0.05, params=params)
        loop = MpcLoop(scenario, HromSettings(controller="hrom-mpc"))
        least, pitch_range = controller_statics(scenario)
        assert least.min_total_thrust_N == pytest.approx(loop.static_minimum, rel=1e-12)
        assert pitch_range == pytest.approx((loop.ctrl.pitch_min, loop.ctrl.pitch_max), abs=1e-12)
