"""``wair design``: the design chart's files, their columns, and bad arguments (exit 2, one line)."""

from __future__ import annotations

import csv
import json
import math

import pytest
from PIL import Image

from wair.cli import command as cli
from wair.report.design import COLUMNS, design_cases, design_row

REQUIRED = ("slope_deg", "mu", "deflection_deg", "stance", "min_total_thrust_N", "min_max_fan_thrust_N",
            "thrust_to_weight", "feasible", "posture_pitch_deg")  # fmt: skip


def test_design_writes_its_table_json_and_chart(tmp_path, capsys):
    out = tmp_path / "design"
    args = [
        "design",
        "--slopes",
        "0:90:30",
        "--mu",
        "0.5",
        "1.0",
        "--deflection",
        "0",
        "180",
        "--out",
        str(out),
    ]
    assert cli.main(args) == 0
    assert "16 cases in" in capsys.readouterr().out
    with (out / "design.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert set(REQUIRED) <= set(rows[0]) and tuple(rows[0]) == COLUMNS
    assert len(rows) == 16 and {r["slope_deg"] for r in rows} == {"0.0", "30.0", "60.0", "90.0"}
    fixed_steep = [r for r in rows if r["deflection_deg"] == "0.0" and r["slope_deg"] == "90.0"]
    assert all(r["min_total_thrust_N"] == "inf" and r["feasible"] == "0" and r["posture_pitch_deg"] == ""
               for r in fixed_steep)  # fmt: skip
    data = json.loads((out / "design.json").read_text())
    assert data["thrust_limit_to_weight"] == pytest.approx(4 * 30.0 / 78.48)
    assert len(data["rows"]) == 16 and data["settings"]["roll"] == 0.0
    assert any(r["min_total_thrust_N"] is None for r in data["rows"])  # inf in the CSV, null in the JSON
    with Image.open(out / "design.png") as png:
        assert png.size[0] > 500


def test_design_four_feet_roll_and_thrust_options(tmp_path, capsys):
    out = tmp_path / "four"
    args = ["design", "--slopes", "40", "--mu", "0.5", "--deflection", "20", "--stance", "four", "--roll",
            "--max-thrust", "5", "--lambda-min", "1", "--out", str(out)]  # fmt: skip
    assert cli.main(args) == 0
    (row,) = json.loads((out / "design.json").read_text())["rows"]
    assert row["stance"] == "four" and row["max_thrust_N"] == 5.0 and not row["feasible"]
    assert row["posture_roll_deg"] != 0.0


def test_design_rows_of_the_library_match():
    (r,) = design_cases([40.0], [0.5], [180.0])
    row = design_row(r)
    assert row["slope_deg"] == 40.0 and row["deflection_deg"] == 180.0 and row["stance"] == "pair"
    assert row["thrust_to_weight"] == pytest.approx(r.min_total_thrust_N / 78.48)
    assert math.isfinite(row["posture_pitch_deg"])


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--deflection", "190"], "--deflection: expected angles in [0, 180] degrees, got 190"),
        (["--deflection", "-1"], "--deflection"),
        (["--deflection", "nan"], "--deflection"),
        (["--mu", "0"], "--mu: expected friction coefficients in (0, 10], got 0"),
        (["--mu", "1e308"], "--mu: expected friction coefficients in (0, 10], got 1e+308"),
        (["--mu", "1e12"], "--mu"),
        (["--mu", "-0.5"], "--mu"),
        (["--mu", "inf"], "--mu"),
        (["--mu", "abc"], "--mu"),
        (["--max-thrust", "0"], "--max-thrust: expected a thrust in (0, 1e5] N, got 0"),
        (["--max-thrust", "1e300"], "--max-thrust"),
        (["--max-thrust", "-3"], "--max-thrust"),
        (["--lambda-min", "-1"], "--lambda-min"),
        (["--lambda-min", "1e300"], "--lambda-min: expected a force in [0, 1e5] N, got 1e+300"),
        (["--slopes", "10:0:5"], "--slopes"),
        (["--slopes", "0:100:10"], "--slopes"),
        (["--slopes", "abc"], "--slopes"),
        (["--stance", "three"], "--stance"),
    ],
)
def test_bad_design_arguments_exit_2_with_one_line(tmp_path, capsys, args, needle):
    out = tmp_path / "bad"
    assert cli.main(["design", "--slopes", "40", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and err.startswith("wair design: error:")
    assert not out.exists()
