"""The VLIP closed loop in C (``wair.sim._loop``) against the loop in Python, its reference.

The two run the same compiled MPC step and the same generated functions, so every column of the
log but the MPC's solve times is equal bit for bit, and so are the stop, the summary and the
progress reports: on the paper's run and on runs that take every other path of the loop (model
requests, exact rescues, the fallbacks of infeasible bounds, a divergence stop, DAQP).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from wair.control import _mpc
from wair.dynamics.vlip import Vlip
from wair.sim import _loop
from wair.sim.scenario import Scenario, cop_rule
from wair.sim.vlip import simulate

#: Runs over every path of the loop (name -> scenario overrides, a path each).
CASES = {
    "paper": {},
    "steep": {"slope_deg": 60.0},
    "horizon 10": {"horizon": 10},
    "model requests": {"linearise_about": "state", "duration": 3.0},
    "exact rescues": {"horizon": 60, "dt": 0.05},
    "infeasible bounds": {"lambda_min": 250.0, "duration": 1.0},
    "divergence stop": {"divergence_bound": 0.002, "tracking_bound": 0.001},
    "fast reference": {"v_final": 3.0, "lambda_x_max": 5.0},
    "zoh": {"discretisation": "zoh", "duration": 3.0},
    "chunks of 1000 steps": {"duration": 25.0, "linearise_about": "state"},
}


def _run(loop: str, **overrides):
    calls = []
    run = simulate(loop=loop, progress=lambda done, total: calls.append((done, total)), **overrides)
    return run, calls


def _same_log(a: dict, b: dict) -> list[str]:
    """The columns that differ (dtype or any bit), the solve times left out."""
    assert a.keys() == b.keys()
    return [k for k in b if k != "solve_us" and not (a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k]))]


@pytest.mark.parametrize("case", CASES)
def test_the_compiled_loop_logs_what_the_reference_logs_bit_for_bit(case: str) -> None:
    (fast, fast_calls), (ref, ref_calls) = _run("compiled", **CASES[case]), _run("python", **CASES[case])
    assert _same_log(fast.log, ref.log) == []
    assert fast_calls == ref_calls
    timing = ("wall_time_s", "solve_time_us", "realtime_factor")
    assert {k: v for k, v in fast.summary.items() if k not in timing} == {
        k: v for k, v in ref.summary.items() if k not in timing
    }
    assert np.all(fast.log["solve_us"] > 0.0)


def test_the_cases_take_the_paths_they_are_named_for() -> None:
    """Each case runs what it is there for: else the equality above proves less than it says."""
    assert set(simulate(**CASES["exact rescues"]).log["fallback"]) >= {"active_set"}
    infeasible = simulate(**CASES["infeasible bounds"]).log
    assert set(infeasible["status"]) == {"infeasible_bounds"} and set(infeasible["fallback"]) == {"hold"}
    assert not simulate(**CASES["divergence stop"]).summary["completed"]
    assert simulate(**CASES["model requests"]).log["relinearised"].sum() > 10


def test_daqp_runs_the_same_loop_in_c() -> None:
    """qp_solver "daqp" (the compiled step's other solver) through the compiled loop and the reference."""
    fast = simulate(qp_solver="daqp")
    assert fast.scenario.mpc(Vlip(fast.scenario.husky_params())).config.qp_solver == "daqp"
    assert _same_log(fast.log, simulate(loop="python", qp_solver="daqp").log) == []
    assert np.abs(fast.log["lambda_x"] - simulate().log["lambda_x"]).max() < 1e-6  # the same QPs


def test_the_scenario_names_its_qp_solver_and_the_hrom_mpc_takes_it(tmp_path) -> None:
    from wair.sim import sweep
    from wair.sim.plants import controller_settings

    with pytest.raises(ValueError, match=r"qp_solver: expected one of \('proxsuite', 'daqp'\), got 'osqp'"):
        Scenario(qp_solver="osqp")
    with pytest.raises(ValueError, match="qp_solver, qp_form: 'daqp' is the dense form's"):
        Scenario(qp_solver="daqp", qp_form="sparse")
    assert controller_settings(Scenario(qp_solver="daqp"), "hrom-mpc").mpc.qp_solver == "daqp"
    _, settings = sweep.grid(Scenario(qp_solver="daqp"), "hrom", [30.0], [0.5], controllers=("hrom-mpc",))
    assert settings[0].mpc.qp_solver == "daqp"
    Scenario(qp_solver="daqp").to_toml(tmp_path / "climb.toml")
    assert Scenario.from_toml(tmp_path / "climb.toml").qp_solver == "daqp"


def test_recording_the_qps_or_the_python_engine_runs_the_reference_loop() -> None:
    run = simulate(record_qp=True, duration=0.5)
    assert run.qps is not None and len(run.qps) == 50
    assert _same_log(run.log, simulate(duration=0.5).log) == []


def test_without_progress_the_loop_returns_to_python_every_chunk_and_logs_the_same() -> None:
    long = {"duration": 25.0, "linearise_about": "state"}
    assert _same_log(simulate(**long).log, simulate(loop="python", **long).log) == []


def test_a_subclass_divergence_rule_runs_in_the_python_loop() -> None:
    """A scenario whose ``diverged`` is its own is not run by the C loop, which has the base rule."""

    class Strict(Scenario):
        def diverged(self, x: float, xdot: float, x_ref: float, xdot_ref: float) -> str:
            return "too far" if x > 0.5 else super().diverged(x, xdot, x_ref, xdot_ref)

    run = simulate(Strict())
    assert run.summary["steps"] < 1000 and not run.summary["completed"]
    assert _same_log(run.log, simulate(Strict(), loop="python").log) == []


def test_a_patched_rule_or_a_wrapped_solve_runs_in_the_python_loop(monkeypatch: pytest.MonkeyPatch) -> None:
    """What the C loop has of its own (the divergence rule, the MPC's step) patched or wrapped is
    run by the Python loop, as the caller asked."""
    monkeypatch.setattr(
        Scenario, "diverged", lambda self, x, xdot, x_ref, xdot_ref: "patched" if x > 0.01 else ""
    )
    assert len(simulate(duration=0.5).log["t"]) == len(simulate(duration=0.5, loop="python").log["t"]) < 50
    monkeypatch.undo()
    calls = []
    original = Scenario.mpc

    def wrapped(self, vlip):
        mpc = original(self, vlip)
        solve = mpc.solve
        mpc.solve = lambda *a: calls.append(1) or solve(*a)
        return mpc

    monkeypatch.setattr(Scenario, "mpc", wrapped)
    simulate(duration=0.5)
    assert len(calls) == 50


def test_an_unknown_loop_is_refused() -> None:
    with pytest.raises(ValueError, match=r"loop: expected one of \('compiled', 'python'\), got 'fast'"):
        simulate(loop="fast")


@pytest.mark.parametrize("stride", [0.2, 0.01, 0.37, 10.0])
def test_the_c_cop_rule_is_the_python_rule_bit_for_bit(stride: float) -> None:
    rng = np.random.default_rng(7)
    x_cop = rng.uniform(-50.0, 50.0, 3000)
    ahead = np.concatenate(
        [
            rng.uniform(-3, 3, 1000) * stride,
            rng.normal(0.0, 1e3, 1000),
            (rng.integers(-8, 8, 1000) + 0.5) * stride,
        ]
    )
    for x, c in zip((x_cop + ahead).tolist(), x_cop.tolist(), strict=True):
        assert _loop.cop_rule(x, c, stride) == cop_rule(x, c, stride)
    edges = [
        0.5 * stride,
        -0.5 * stride,
        0.5 * stride * (1 + 1e-9) + 1e-12,
        math.nextafter(0.5 * stride, 1.0),
    ]
    for edge in edges:
        assert _loop.cop_rule(1.0 + edge, 1.0, stride) == cop_rule(1.0 + edge, 1.0, stride)


def _loop_arguments(**changes) -> list:
    s = Scenario(duration=0.1)
    vlip = Vlip(s.husky_params())
    core = s.mpc(vlip).compiled.core
    caps = [vlip.kernel(n).capsule for n in ("vlip_com_accel", "vlip_thrust", "vlip_com_accel_rk4")]
    args = {
        "step": core, "accel": caps[0], "thrust": caps[1], "rk4": caps[2], "p": vlip.parameter_vector,
        "ref": s.reference_states(), "steps": s.steps, "horizon": s.horizon, "dt": s.dt, "h": s.dt / 10,
        "substeps": 10.0, "slope": s.slope, "stride": s.stride, "divergence_bound": 0.5,
        "speed_error_max": 4.0, "x0": 0.0, "xdot0": 0.2,
    }  # fmt: skip
    args.update(changes)
    return list(args.values())


def test_the_loop_binding_refuses_what_it_cannot_run() -> None:
    """Each argument is checked against what the loop will read: no misuse reads or writes out of
    bounds, and a refused call leaves the object as new."""
    assert isinstance(_loop.VlipLoop(*_loop_arguments()), _loop.VlipLoop)
    refused = [
        ({"ref": np.zeros((14, 2))}, r"ref: expected \(15 or more, 2\) reference states, got \(14, 2\)"),
        ({"ref": np.zeros((2, 40))}, r"ref: expected \(15 or more, 2\)"),
        ({"steps": 0}, "expected steps from 1 to"),
        ({"steps": 2**62}, "expected steps from 1 to"),
        ({"horizon": 40}, "horizon: the MPC's is 5, got 40"),
        ({"accel": _mpc.API}, "accel: expected the capsule 'wair.kernel.vlip_com_accel'"),
        ({"thrust": Vlip().kernel("vlip_com_accel_rk4").capsule}, "thrust: expected the capsule"),
        ({"p": np.zeros(1)}, "p: vlip_com_accel takes"),
        ({"step": object()}, "handle"),
    ]
    for change, match in refused:
        with pytest.raises((ValueError, AttributeError), match=match):
            _loop.VlipLoop(*_loop_arguments(**change))
    loop = _loop.VlipLoop.__new__(_loop.VlipLoop)
    with pytest.raises(ValueError):
        loop.__init__(*_loop_arguments(ref=np.zeros((3, 2))))
    loop.__init__(*_loop_arguments())  # a refused init leaves the object as new
    with pytest.raises(ValueError, match="no step awaits a rescue"):
        loop.resume("solved", np.zeros(10), 1)
    assert loop.run(10**9) == _loop.END and loop.state()[:2] == (10, 0)
    with pytest.raises(TypeError, match="already initialised"):
        loop.__init__(*_loop_arguments())
    bare = _loop.VlipLoop.__new__(_loop.VlipLoop)
    calls = (bare.log, bare.linear_term, bare.request, bare.model_key, bare.state)
    for call in (lambda: bare.run(1), lambda: bare.resume("solved", np.zeros(10), 1), *calls):
        with pytest.raises(RuntimeError, match="not initialised"):
            call()
    assert _loop.STATUS_NAMES[0] == "solved" and _loop.FALLBACK_NAMES[2] == "plan"


def test_the_loop_keeps_its_mpc_alive_whoever_hands_it_over() -> None:
    """The MPC's handle holds the compiled step: a loop given it through another object runs after
    the step's own owners are gone."""
    import gc

    class Courier:
        def __init__(self, core) -> None:
            self.capsule = core.handle()

        def handle(self):
            return self.capsule

    args = _loop_arguments()
    args[0] = Courier(args[0])
    loop = _loop.VlipLoop(*args)
    del args
    gc.collect()
    assert loop.run(10) == _loop.END


def test_the_loop_module_imports_first() -> None:
    """``wair.sim._loop`` imports ``wair.control._mpc`` itself (its API capsule)."""
    import subprocess
    import sys

    code = "import wair.sim._loop as m; print(m.END)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == str(_loop.END)


def test_an_mpc_of_another_horizon_or_more_reference_rows_runs_as_the_reference_does() -> None:
    from wair.control.mpc import Mpc

    class OtherHorizon(Scenario):
        def mpc(self, vlip):
            return Mpc(vlip, 40, self.dt, self.mu)

    for loop in ("compiled", "python"):
        with pytest.raises(ValueError, match="x_ref"):
            simulate(OtherHorizon(duration=0.5), loop=loop)

    class MoreRows(Scenario):
        def reference_states(self):
            return np.column_stack(self.reference(self.dt * np.arange(self.steps + self.horizon + 5)))

    assert (
        _same_log(simulate(MoreRows(duration=0.5)).log, simulate(MoreRows(duration=0.5), loop="python").log)
        == []
    )

    class JustEnoughRows(Scenario):  # the rows the loops read: k dt, k = 0 .. steps + horizon - 1
        def reference_states(self):
            return super().reference_states()[:-1]

    short = JustEnoughRows(duration=0.5)
    assert _same_log(simulate(short).log, simulate(short, loop="python").log) == []
