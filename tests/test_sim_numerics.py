"""Every run ends, and its verdict is true to its log: a numerics sweep over slopes, friction,
horizons, steps, both discretisations and both QP forms (VLIP and HROM), and the command's
exit status (0 success, 1 a failed run; a sweep that ran exits 0 and its table says which
cells failed)."""

from __future__ import annotations

import csv
import json
import math
import time

import numpy as np
import pytest

from wair.cli import command as cli
from wair.sim.scenario import SPEED_ERROR_MAX, Scenario
from wair.sim.summary import CHECK_TOL
from wair.sim.vlip import simulate


def _cases(n: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(n):
        dt = float(rng.choice([0.002, 0.01, 0.02, 0.05, 0.1]))
        cases.append(
            {
                "slope_deg": float(rng.choice([0.0, 40.0, 90.0])),
                "mu": float(rng.choice([0.05, 0.2, 0.5, 1.0, 10.0])),
                "horizon": int(rng.choice([1, 2, 5, 12, 40])),
                "dt": dt,
                "discretisation": str(rng.choice(["euler", "zoh"])),
                "qp_form": str(rng.choice(["dense", "sparse"])),
                "duration": float(rng.choice([dt, 0.3, 1.5, 4.0])),
                "t_step": float(rng.choice([0.0, 0.2, 1.0])),
            }
        )
    # The hostile review's diverging case, a long horizon, QPs that cannot be solved, the paper's.
    return cases + [
        {"mu": 0.05, "dt": 0.05, "discretisation": "zoh", "duration": 20.0},
        {"horizon": 100, "dt": 0.05, "duration": 2.0, "t_step": 1.0},
        {"lambda_min": 6.0, "lambda_y_max": 5.0, "duration": 1.0},
        {"duration": 2.0},
    ]


def _vlip_violations(s: Scenario, log: dict) -> tuple[dict, np.ndarray]:
    """What the log shows, computed here independently: first time of each failing check, and
    the rows outside the bounded region about the reference."""
    lx, ly = log["lambda_x"], log["lambda_y"]
    ex, ev = log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    bad = {
        "mpc": log["status"] != "solved",
        "friction": np.abs(lx) > s.mu * ly + CHECK_TOL,
        "force_bounds": (ly < s.lambda_min - CHECK_TOL)
        | (ly > s.lambda_y_max + CHECK_TOL)
        | (np.abs(lx) > s.lambda_x_max + CHECK_TOL),
        "tracking": np.abs(ex) > s.tracking_bound,
    }
    first = {k: float(log["t"][np.argmax(v)]) for k, v in bad.items() if v.any()}
    return first, (np.abs(ex) > s.divergence_bound) | (np.abs(ev) > SPEED_ERROR_MAX)


@pytest.mark.parametrize("case", _cases(30, 8))
def test_vlip_verdict_is_true_to_the_log(case: dict) -> None:
    t0 = time.perf_counter()
    run = simulate(**case)
    assert time.perf_counter() - t0 < 5.0  # every run ends, in time proportional to its steps
    s, log, sc = run.summary, run.log, run.scenario
    json.dumps(s, allow_nan=False)
    for c in ("x", "xdot", "lambda_x", "lambda_y", "F_x", "F_y", "xddot"):
        assert np.all(np.isfinite(log[c])), c  # never NaN passed on
    first, outside = _vlip_violations(sc, log)
    rows = len(log["t"])
    complete = rows == sc.steps and not outside.any() and s["checks"]["divergence"]["violation_steps"] == 0
    assert s["success"] == (complete and not first), (s["failure"], first, rows)
    assert s["completed"] == complete or not s["completed"]
    if outside.any():  # the state left the region: the run stopped there, on that row
        assert not s["success"] and np.flatnonzero(outside)[0] == rows - 1
        assert s["checks"]["divergence"]["first_violation_s"] == pytest.approx(log["t"][-1])
    elif rows < sc.steps:  # stopped on a non-finite state
        assert s["checks"]["divergence"]["violation_steps"] == 1
    if not s["success"]:
        stop = s["checks"]["divergence"]["first_violation_s"]
        times = list(first.values()) + ([stop] if stop is not None else [])
        assert s["failure"]["time_s"] == pytest.approx(min(times))
        if first:
            name = min(first, key=first.get)
            assert s["failure"]["constraint"] == name or first[name] == s["failure"]["time_s"]
    for name, when in first.items():
        assert s["checks"][name]["first_violation_s"] == pytest.approx(when)


@pytest.mark.parametrize(
    "case",
    [{"slope_deg": 90.0, "mu": 0.3, "duration": 0.6},
     {"slope_deg": 0.0, "dt": 0.05, "horizon": 2, "duration": 1.0},
     {"mu": 0.05, "dt": 0.05, "discretisation": "zoh", "duration": 8.0},
     {"slope_deg": 60.0, "qp_form": "sparse", "discretisation": "zoh", "duration": 0.5,
      "params": {"mass": 9.5}}],
)  # fmt: skip
def test_hrom_verdict_is_true_to_the_log(case: dict) -> None:
    from wair.sim.hrom import run_hrom

    t0 = time.perf_counter()
    run = run_hrom(Scenario(**case), compare_vlip=False)
    assert time.perf_counter() - t0 < 10.0
    s, log, sc = run.summary, run.log, run.scenario
    json.dumps(s, allow_nan=False)
    p = sc.husky_params()
    legs_ok = all(
        np.all((log[f"l_{leg}"] >= p.leg_length_min) & (log[f"l_{leg}"] <= p.leg_length_max))
        and np.all(np.abs(log[f"phi_{leg}"]) <= p.hip_angle_max)
        and np.all(np.abs(log[f"gamma_{leg}"]) <= p.hip_angle_max)
        for leg in ("FR", "HR", "FL", "HL")
    )
    att = np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2)
    ok = (
        len(log["t"]) == sc.steps
        and np.all(log["status"] == "solved")
        and np.all(np.abs(log["x"] - log["x_ref"]) <= sc.tracking_bound)
        and np.all(np.abs(log["com_s_z"] - p.vlip_height) <= 0.03)
        and np.all(att <= math.radians(15.0))
        and legs_ok
        and np.nanmin([log[f"cone_margin_{leg}"] for leg in ("FR", "HR", "FL", "HL")]) >= -1e-6
        and np.all(log["dist_residual"] <= 1e-6)
    )
    assert s["success"] == ok, s["failure"]


# ---------------------------------------------------------------------------------- the command


def test_a_diverging_run_exits_1_with_its_results_written(tmp_path, capsys) -> None:
    for duration in ("6", "20"):
        out = tmp_path / f"d{duration}"
        t0 = time.perf_counter()
        args = ["simulate", "--no-figures", "--mu", "0.05", "--dt", "0.05", "--discretisation", "zoh"]
        assert cli.main([*args, "--duration", duration, "--out", str(out)]) == 1
        assert time.perf_counter() - t0 < 10.0
        captured = capsys.readouterr()
        messages = [line for line in captured.err.splitlines() if "% (" not in line]  # less the progress
        assert len(messages) == 1 and "the run failed: tracking" in messages[0], captured.err
        assert "FAILED" in captured.out
        summary = json.loads((out / "summary.json").read_text())
        assert summary["success"] is False and summary["failure"]["constraint"] == "tracking"
        assert (out / "log.csv").exists()


def test_a_successful_run_exits_0(tmp_path, capsys) -> None:
    assert cli.main(["simulate", "--no-figures", "--duration", "0.2", "--out", str(tmp_path / "s")]) == 0
    assert "succeeded" in capsys.readouterr().out


@pytest.mark.parametrize("mu", ["1e308", "inf", "10.5"])
def test_mu_beyond_its_bound_is_bad_input(tmp_path, capsys, mu: str) -> None:
    assert cli.main(["simulate", "--mu", mu, "--out", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--mu" in err
    assert not (tmp_path / "s").exists()


def test_a_sweep_with_failed_cells_exits_0_and_says_which(tmp_path, capsys) -> None:
    out = tmp_path / "sw"
    args = ["sweep", "--slopes", "0,40", "--mu", "0.05", "0.5", "--dt", "0.05", "--discretisation", "zoh"]
    assert cli.main([*args, "--duration", "4", "--jobs", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "FAILED: tracking" in printed and "2 of 4 runs succeeded, 2 failed" in printed
    with (out / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert {(r["mu"], r["success"], r["failure"]) for r in rows} == {
        ("0.05", "0", "tracking"),
        ("0.5", "1", ""),
    }
