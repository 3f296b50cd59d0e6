"""The closed-loop climb (wair.simulate): the log against the model, the rules, the summary,
the scenario's validation and the verdict of a run that fails."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import wair
from wair.report.files import read_log, write_log
from wair.sim.scenario import Scenario, cop_rule, rk4_step
from wair.sim.schema import LOG_COLUMNS
from wair.sim.vlip import simulate

M, G, Y0 = 8.0, 9.81, 0.40  # the defaults of data/husky.toml, written here independently


@pytest.fixture(scope="module")
def run():
    return simulate()


def _eq12(x, u, x_cop):
    """xddot = -(x_cop - x) lambda_y / (m y0) - lambda_x / m (paper eq. 12), by hand."""
    return -(x_cop - x) * u[1] / (M * Y0) - u[0] / M


def test_defaults_are_the_paper(run):
    sc = run.scenario
    assert (sc.slope_deg, sc.mu, sc.horizon, sc.dt, sc.duration, sc.plant_dt) == (
        40.0,
        0.5,
        5,
        0.01,
        10.0,
        0.001,
    )
    assert sc.discretisation == "euler"
    assert run.summary["steps"] == 1000
    assert set(LOG_COLUMNS) <= set(run.log)
    for c in LOG_COLUMNS:
        assert len(run.log[c]) == 1000
    np.testing.assert_allclose(run.log["t"], 0.01 * np.arange(1000), atol=1e-12)


def test_log_reintegrates_with_eq12(run):
    """Integrating eq. 12 (written by hand) from each logged state with the logged force and COP
    held over dt, at high accuracy, gives the next logged state."""
    log = run.log
    worst = 0.0
    for k in range(0, len(log["t"]) - 1, 7):
        u, xc = (log["lambda_x"][k], log["lambda_y"][k]), log["x_cop"][k]
        sol = solve_ivp(
            lambda t, y, u=u, xc=xc: [y[1], _eq12(y[0], u, xc)],
            (0.0, 0.01),
            [log["x"][k], log["xdot"][k]],
            rtol=1e-12,
            atol=1e-14,
        )
        worst = max(worst, np.abs(sol.y[:, -1] - [log["x"][k + 1], log["xdot"][k + 1]]).max())
    assert worst < 1e-9, worst


def test_logged_acceleration_is_eq12(run):
    log = run.log
    want = _eq12(log["x"], (log["lambda_x"], log["lambda_y"]), log["x_cop"])
    np.testing.assert_allclose(log["xddot"], want, rtol=0, atol=1e-12)


def test_thrust_is_eq10(run):
    """F_x = m xddot + lambda_x + m g sin(alpha), F_y = m g cos(alpha) - lambda_y (eq. 10, yddot = 0)."""
    log, a = run.log, math.radians(40.0)
    xdd = _eq12(log["x"], (log["lambda_x"], log["lambda_y"]), log["x_cop"])
    np.testing.assert_allclose(
        log["F_x"], M * xdd + log["lambda_x"] + M * G * math.sin(a), rtol=0, atol=1e-10
    )
    np.testing.assert_allclose(log["F_y"], M * G * math.cos(a) - log["lambda_y"], rtol=0, atol=1e-10)
    s = run.summary["thrust_N"]
    assert s["max_along"] == pytest.approx(np.abs(log["F_x"]).max())
    assert s["max_normal"] == pytest.approx(np.abs(log["F_y"]).max())


def test_every_logged_force_in_cone_and_bounds(run):
    log, sc, tol = run.log, run.scenario, 1e-7
    lx, ly = log["lambda_x"], log["lambda_y"]
    assert np.all(ly >= sc.lambda_min - tol) and np.all(ly <= sc.lambda_y_max + tol)
    assert np.all(np.abs(lx) <= sc.lambda_x_max + tol)
    assert np.all(np.abs(lx) <= sc.mu * ly + tol)
    assert run.summary["friction_cone"]["violations"] == 0
    assert run.summary["qp_failures"] == 0
    assert set(log["status"]) == {"solved"}


def test_tracking_settles_after_the_step(run):
    log, sc = run.log, run.scenario
    t, ex, ev = log["t"], log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    before = t < sc.t_step - 0.1
    assert np.abs(ex[before]).max() < 1e-4 and np.abs(ev[before]).max() < 1e-3  # on the reference
    assert np.abs(ev[t >= sc.t_step]).max() > 0.05  # the step is a real disturbance
    assert np.abs(ev[t >= sc.t_step + 0.5]).max() < 0.01
    late, early = np.abs(ex[t >= 9.0]).max(), np.abs(ex[(t >= sc.t_step) & (t < 6.0)]).max()
    assert late < 2e-3 and late < early / 5
    ts = run.summary["tracking"]["velocity_settling_time_s"]
    assert ts is not None and 0 < ts < 0.5


def test_cop_rule_symmetric_and_strided(run):
    log, sc = run.log, run.scenario
    xi = log["x"] - log["x_cop"]
    half = 0.5 * sc.stride
    assert np.all(np.abs(xi) <= half + 1e-9)
    jumps = np.diff(log["x_cop"])
    steps = jumps[jumps != 0]
    np.testing.assert_allclose(steps, sc.stride, rtol=0, atol=1e-12)  # forward by one stride
    assert len(steps) == int((log["x"][-1] - log["x"][0]) / sc.stride + 1e-9)
    # each stance: the COM enters half a stride behind the COP and leaves half a stride ahead
    for seg in np.split(xi, np.nonzero(jumps)[0] + 1)[1:-1]:
        assert seg[0] == pytest.approx(-half, abs=0.01) and seg[-1] == pytest.approx(half, abs=0.01)


def test_zoh_and_euler_agree_as_dt_shrinks():
    """With the horizon fixed in time (0.05 s), the two discretisations' closed loops converge to
    each other linearly in dt (Euler is first order): halving dt halves the gap."""
    gaps = []
    for dt in (0.01, 0.005, 0.0025):
        kw = {"dt": dt, "horizon": round(0.05 / dt), "duration": 1.0, "t_step": 0.3, "plant_dt": dt / 10}
        a, b = simulate(discretisation="euler", **kw).log, simulate(discretisation="zoh", **kw).log
        gaps.append([np.abs(a[c] - b[c]).max() for c in ("x", "xdot", "lambda_x")])
    gaps = np.array(gaps)
    assert gaps[0, 0] < 1e-3  # already close at the paper's dt
    ratios = gaps[:-1] / gaps[1:]
    assert np.all((ratios > 1.6) & (ratios < 2.5)), ratios


def test_summary_matches_log_and_is_json(run):
    s, log = run.summary, run.log
    json.dumps(s, allow_nan=False)
    ex, ev = log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    assert s["tracking"]["position_rmse_m"] == pytest.approx(np.sqrt(np.mean(ex**2)))
    assert s["tracking"]["velocity_rmse_mps"] == pytest.approx(np.sqrt(np.mean(ev**2)))
    assert s["solve_time_us"]["median"] == pytest.approx(np.median(log["solve_us"]))
    assert s["solve_time_us"]["p99"] == pytest.approx(np.percentile(log["solve_us"], 99))
    assert s["iterations"]["max"] == log["iterations"].max()
    assert s["min_normal_force_N"] == pytest.approx(log["lambda_y"].min())
    assert s["friction_cone"]["max_ratio"] == pytest.approx(np.max(np.abs(log["lambda_x"]) / log["lambda_y"]))
    assert s["inputs"]["slope_deg"] == 40.0 and s["inputs"]["mu"] == 0.5
    for key in ("steps", "qp_failures", "solve_time_us", "iterations", "tracking", "friction_cone",
                "min_normal_force_N", "thrust_N", "wall_time_s", "success", "failure", "checks"):  # fmt: skip
        assert key in s
    assert s["success"] is True and s["failure"] is None and s["completed"]
    assert all(c["violation_steps"] == 0 for c in s["checks"].values())
    assert s["wall_time_s"] > 0 and s["realtime_factor"] > 0


def test_log_csv_round_trip(run, tmp_path):
    path = write_log(tmp_path / "log.csv", run.log, LOG_COLUMNS)
    header = path.read_text().splitlines()[0].split(",")
    assert tuple(header) == LOG_COLUMNS
    back = read_log(path)
    for c in LOG_COLUMNS:
        if back[c].dtype == object:
            assert list(back[c]) == list(run.log[c])
        else:
            np.testing.assert_array_equal(back[c], run.log[c])


def test_paper_normal_force_sits_on_lambda_min(run):
    """As the paper notes, the optimizer takes the smallest normal force it may, except while it
    needs cone room to accelerate (at the velocity step)."""
    log, sc = run.log, run.scenario
    quiet = np.abs(log["t"] - sc.t_step) > 0.5
    np.testing.assert_allclose(log["lambda_y"][quiet], sc.lambda_min, atol=1e-7)
    assert log["lambda_y"].max() > 2 * sc.lambda_min
    above = log["lambda_y"] > sc.lambda_min + 1e-6  # the README's numbers: 23 rows, up to 30.2 N
    assert above.sum() == 23 and abs(log["lambda_y"].max() - 30.2) < 0.05


def test_slope_changes_only_the_thrust():
    a, b = simulate(slope_deg=0.0, duration=2.0), simulate(slope_deg=90.0, duration=2.0)
    for c in ("x", "xdot", "lambda_x", "lambda_y", "x_cop"):
        np.testing.assert_allclose(a.log[c], b.log[c], rtol=0, atol=1e-9)
    np.testing.assert_allclose(
        b.log["F_y"], -b.log["lambda_y"], atol=1e-9
    )  # at 90 deg it pushes into the wall


def test_initial_offset_converges():
    r = simulate(x0=0.0, xdot0=0.0, duration=3.0, t_step=10.0)  # starts at rest behind the reference speed
    ev = r.log["xdot"] - r.log["xdot_ref"]
    assert abs(ev[0]) == pytest.approx(0.2)
    assert np.abs(ev[r.log["t"] > 1.0]).max() < 0.01


def test_progress_and_substeps():
    calls = []
    r = simulate(duration=0.5, dt=0.015, progress=lambda d, n: calls.append((d, n)))
    assert calls[-1] == (33, 33) and 10 <= len(calls) <= 40
    assert r.summary["inputs"]["plant_substep_s"] == pytest.approx(0.001)  # 15 substeps of 1 ms
    r2 = simulate(duration=0.1, dt=0.0125)
    assert r2.summary["inputs"]["plant_substep_s"] == pytest.approx(0.0125 / 13)


@pytest.mark.parametrize(
    ("field", "value", "match"),
    [("slope_deg", -1.0, "slope_deg"), ("slope_deg", 90.5, "slope_deg"), ("mu", 0.0, "mu"),
     ("mu", -0.2, "mu"), ("horizon", 0, "horizon"), ("horizon", 1.5, "horizon"), ("dt", 0.0, "dt"),
     ("dt", -0.01, "dt"), ("duration", 0.005, "duration"), ("plant_dt", 0.02, "plant_dt"),
     ("discretisation", "rk4", "discretisation"), ("stride", 0.0, "stride"), ("dt", float("inf"), "dt"),
     ("mu", float("nan"), "mu"), ("params", {"massy": 1}, "params"), ("slope_deg", "40", "slope_deg"),
     ("horizon", True, "horizon"),
     # physically meaningless inputs (they made a run hang or return noise)
     ("stride", 1e-12, "stride"), ("stride", 1e3, "stride"), ("v_initial", 1e20, "v_initial"),
     ("v_final", -11.0, "v_final"), ("xdot0", 1e20, "xdot0"), ("x0", 1e20, "x0"), ("mu", 1e308, "mu"),
     ("mu", 10.5, "mu"), ("lambda_y_max", 1e308, "lambda_y_max"), ("q_position", 1e300, "q_position"),
     ("r_lambda_y", 1e-300, "r_lambda_y"), ("params", {"vlip_height": 1e-6}, "vlip_height|plant_dt"),
     ("params", {"mass": 1e-9}, "mass|plant_dt"), ("tracking_bound", 0.0, "tracking_bound"),
     ("tracking_bound", 0.6, "tracking_bound"), ("divergence_bound", float("inf"), "divergence_bound"),
     ("relinearise_dlambda", float("nan"), "relinearise_dlambda"), ("params", [1], "params")],
)  # fmt: skip
def test_scenario_validate(field, value, match):
    """A Scenario is validated where it is made, and so is every run's."""
    with pytest.raises(ValueError, match=match):
        Scenario(**{field: value})
    with pytest.raises(ValueError, match=match):
        simulate(**{field: value})


def test_scenario_cannot_be_changed_after_validation():
    s = Scenario(params={"mass": 9.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.mu = -1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="stride"):
        s.replace(stride=0.0)
    with pytest.raises(ValueError, match="unknown"):
        s.replace(slope=1.0)
    assert s.replace(mu=0.7).mu == 0.7 and s.replace(mu=0.7).params == {"mass": 9.0}
    assert s.slope == pytest.approx(math.radians(40.0))
    inertia = np.diag([0.05, 0.1, 0.12])
    d = Scenario(mu=np.float32(0.5), horizon=np.int64(3), params={"inertia": inertia}).to_dict()
    json.dumps(d, allow_nan=False)  # numbers and arrays as plain JSON
    assert type(d["mu"]) is float and type(d["horizon"]) is int and d["params"]["inertia"][1][1] == 0.1
    assert Scenario(slope_deg=90.0).slope == math.pi / 2


def test_limits_that_stay_accepted():
    """The bounds refuse only what is meaningless: the paper's variations all run."""
    for kw in ({"mu": 10.0}, {"stride": 0.01}, {"v_final": -10.0}, {"relinearise_dlambda": math.inf},
               {"lambda_min": 6.0, "lambda_y_max": 5.0}, {"params": {"vlip_height": 0.1}}):  # fmt: skip
        assert simulate(duration=0.05, **kw).summary["steps"] == 5
    with pytest.raises(ValueError, match="plant_dt: 0.1 s does not resolve"):
        Scenario(dt=0.1, plant_dt=0.1)  # 0.1 s times sqrt(200 N / (8 kg 0.4 m)) = 0.79 > 0.5
    assert Scenario(dt=0.05, plant_dt=0.05).substeps == 1  # 0.4: accepted


@pytest.mark.parametrize(
    ("x_com", "x_cop", "expected"),
    [(0.0, 0.1, 0.1), (0.1, 0.0, 0.0), (0.1 + 1e-9, 0.0, 0.2), (0.35, 0.0, 0.4), (-0.35, 0.0, -0.4),
     (1e6, 0.1, None), (-1e6, 0.1, None), (1e4 + 0.05, 0.1, None)],
)  # fmt: skip
def test_cop_rule(x_com, x_cop, expected):
    """The COM ends within half a stride of the COP, at whole strides from the old COP, in constant
    time however far the COM has gone (a diverged state made the old loop spin |x| / stride times)."""
    stride = 0.2
    t0 = time.perf_counter()
    got = cop_rule(x_com, x_cop, stride)
    assert time.perf_counter() - t0 < 1e-3
    assert -0.1 * (1 + 1e-9) - 1e-12 <= x_com - got <= 0.1
    n = (got - x_cop) / stride
    assert abs(n - round(n)) < 1e-6 * max(1.0, abs(n))
    if expected is not None:
        assert got == pytest.approx(expected, abs=1e-12)


def test_cop_rule_is_the_stepwise_rule():
    """Where the COM moves by less than a stride per step (every run that has not diverged), the
    rule gives exactly (bit for bit) what stepping one stride at a time gives."""
    rng = np.random.default_rng(7)
    x_cop = x = 0.1
    for _ in range(20000):
        x += rng.uniform(-0.05, 0.12)
        want = x_cop
        while x - want > 0.1:
            want += 0.2
        while want - x > 0.1 * (1 + 1e-9) + 1e-12:
            want -= 0.2
        x_cop = cop_rule(x, x_cop, 0.2)
        assert x_cop == want


def test_rk4_step_on_floats_and_arrays():
    """One RK4: on floats (the VLIP) and arrays (the HROM) alike, fourth order on a pendulum."""
    w2 = 4.0

    def accel(q, v):
        return -w2 * q

    q, v = rk4_step(accel, 1.0, 0.0, 0.01, 100)
    qa, va = rk4_step(accel, np.array([1.0, 2.0]), np.array([0.0, 0.0]), 0.01, 100)
    assert (qa[0], va[0]) == (q, v) and qa[1] == pytest.approx(2 * q, rel=1e-15)
    errors = []
    for h in (0.02, 0.01):
        q, v = rk4_step(accel, 1.0, 0.0, h, round(1.0 / h))
        errors.append(abs(q - math.cos(2.0)))
    assert 14 < errors[0] / errors[1] < 18  # 2^4


def test_a_diverged_run_is_a_failure_and_ends():
    """The hostile review's case: the state diverges (x = -276 m by 6 s before) while every QP is
    "solved". Now the run fails on tracking, stops where the state has left the bounded region
    about the reference, and a longer run ends just as soon (it never ended before), on the same
    states to rounding: ProxSuite's vectorised products round by the alignment of its arrays,
    which the run's length changes (1e-16 m measured)."""
    kw = {"mu": 0.05, "dt": 0.05, "discretisation": "zoh"}
    t0 = time.perf_counter()
    short, long = simulate(duration=6.0, **kw), simulate(duration=20.0, **kw)
    assert time.perf_counter() - t0 < 5.0
    for r in (short, long):
        s, log = r.summary, r.log
        assert s["success"] is False and not s["completed"] and s["qp_failures"] == 0
        assert s["failure"]["constraint"] == "tracking" and "stopped" in s["failure"]["reason"]
        first = np.flatnonzero(np.abs(log["x"] - log["x_ref"]) > 0.05)[0]
        assert s["failure"]["time_s"] == pytest.approx(log["t"][first])
        assert s["checks"]["divergence"]["violation_steps"] == 1
        assert abs(log["x"][-1] - log["x_ref"][-1]) > r.scenario.divergence_bound  # the last row shows it
        assert np.all(np.abs(log["x"][:-1] - log["x_ref"][:-1]) <= r.scenario.divergence_bound)
        json.dumps(s, allow_nan=False)
    np.testing.assert_allclose(short.log["x"], long.log["x"], rtol=0, atol=1e-12)


def test_a_failing_qp_fails_the_run():
    """Every QP infeasible (lambda_min above lambda_y_max): the forces fall back, the run fails on
    "mpc" at the first step."""
    s = simulate(duration=0.2, lambda_min=6.0, lambda_y_max=5.0).summary
    assert not s["success"] and s["failure"]["constraint"] == "mpc" and s["failure"]["time_s"] == 0.0
    assert s["checks"]["mpc"]["violation_steps"] == 20 and "infeasible" in s["failure"]["reason"]


def test_tracking_bound_is_the_scenarios():
    """The default climb tracks to 1 cm: a 5 mm bound fails it on tracking after the step."""
    s = simulate(tracking_bound=0.005).summary
    assert not s["success"] and s["failure"]["constraint"] == "tracking"
    assert s["failure"]["time_s"] >= 5.0 and s["completed"]


def test_unknown_override():
    with pytest.raises(ValueError, match="unknown"):
        simulate(slope=40.0)


def test_wair_simulate_is_the_function_after_its_module_is_imported():
    import wair.sim.vlip

    assert wair.simulate is wair.sim.vlip.simulate and wair.Scenario is Scenario
    assert wair.simulate(duration=0.05).summary["steps"] == 5


def test_run_unpacks_to_log_and_summary():
    log, summary = wair.simulate(duration=0.05)
    assert summary["steps"] == 5 and len(log["t"]) == 5


def test_import_wair_is_light():
    code = (
        "import sys, wair; assert 'matplotlib' not in sys.modules and 'proxsuite' not in sys.modules;"
        "r = wair.simulate(duration=0.05); assert 'matplotlib' not in sys.modules; print(r.summary['steps'])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "5"


def test_ground_force_leaves_a_moment_about_the_com(run):
    """Eq. 11 balances the point mass, not a rigid body: the ground force at the COP has a moment
    about the COM, (x_cop - x) lambda_y - y0 lambda_x (N m, about the slope's lateral axis), which
    the HROM's fans must cancel; on the paper's run it reaches 9.0 N m."""
    log, y0 = run.log, run.scenario.husky_params().vlip_height
    moment = (log["x_cop"] - log["x"]) * log["lambda_y"] - y0 * log["lambda_x"]
    assert 8.9 < np.abs(moment).max() < 9.1


def test_the_summary_says_how_many_steps_the_exact_rescue_solved():
    """Horizon 100 at dt = 0.05 s: ProxSuite cannot reach its tolerance on the condensed QP, the
    exact rescue solves every step, and the summary (not only the log) says so."""
    run = wair.simulate(horizon=100, dt=0.05, duration=0.5)
    rescued = int((run.log["fallback"] == "active_set").sum())
    assert run.summary["fallbacks"]["active_set"] == rescued == run.summary["steps"]
    assert run.summary["success"] and run.summary["qp_failures"] == 0
