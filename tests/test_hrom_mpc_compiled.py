"""The compiled HROM MPC step (``engine="compiled"``, ``compiled/wair_hrom_mpc.h``) equals the Python
reference (``engine="python"``) on the same inputs: recorded sequences of the paper's climb on the
HROM plant (``--controller hrom-mpc``), hostile inputs, the rescue and fallback paths, the QP data,
and the closed loop's log.

Tolerances. The two steps compute the same QP in a different order of rounding (NumPy's BLAS, Eigen),
so its data agree to ~1e-14 relative, not to the bit, and ProxSuite stops each solve anywhere within
its tolerance: with the default ``eps_abs`` 1e-8 the reference's own u is up to 7e-8 N from the exact
optimum (measured against DAQP; median 2e-9), and the two steps' u agree to 1e-12 N on most steps and
to 8e-8 N at worst (10 s of the climb). With ``eps_abs`` 1e-11 both solves converge past that, and the
two agree to 1e-9 N on every step (measured: 9e-12 N at worst): the test of the step's arithmetic.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from wair.control import _mpc
from wair.control.hrom import HromSettings
from wair.control.hrom_mpc import HromMpc
from wair.control.hrom_mpc_config import HromMpcSettings
from wair.sim.hrom import closed_loop
from wair.sim.hrom_mpc import MpcLoop
from wair.sim.scenario import Scenario

TIGHT = 1e-11  # eps_abs at which the solves converge past the two steps' rounding (module docstring)
U_TOL = 1e-9  # N, u of the two engines at TIGHT
U_TOL_DEFAULT = 2e-7  # N, u at the default eps_abs: the solver's tolerance (module docstring)


def _record(duration: float, settings: HromMpcSettings) -> tuple[MpcLoop, list]:
    """A climb of ``duration`` s under the reference step: the loop and every step's (x, refs, stances,
    feet, result)."""
    scenario = Scenario(duration=duration)
    loop = MpcLoop(scenario, HromSettings(controller="hrom-mpc", mpc=settings))
    mpc, steps = loop.hmpc, []
    solve = mpc.solve

    def recording(x, refs, stances, feet):
        res = solve(x, refs, stances, feet)
        steps.append((np.array(x), np.array(refs), [tuple(s) for s in stances], np.array(feet), res))
        return res

    mpc.solve = recording
    for k in range(scenario.steps):
        assert loop.step(k) is None
    return loop, steps


def _twin(loop: MpcLoop, **changes) -> HromMpc:
    """A new HROM MPC of the loop's robot, slope, horizon and posture, its settings with ``changes``."""
    m = loop.hmpc
    s = dataclasses.replace(m.settings, **changes)
    return HromMpc(m.model, loop.scenario.slope, m.mu, m.horizon, m.dt, m.pitch_range, m.pitch_target, s)


def _replay(mpc: HromMpc, steps: list) -> list:
    return [mpc.solve(x, refs, stances, feet) for x, refs, stances, feet, _ in steps]


def _assert_equal(expected: list, got: list, tol: float) -> np.ndarray:
    """Same statuses, fallbacks, u within ``tol`` N, plans and predictions within ``tol``; the u errors."""
    errors = []
    for k, (a, b) in enumerate(zip(expected, got, strict=True)):
        assert (b.status, b.fallback) == (a.status, a.fallback), f"step {k}"
        errors.append(np.abs(a.u - b.u).max())
        assert errors[-1] <= tol, f"step {k}: u differs by {errors[-1]:.3g} N"
        np.testing.assert_allclose(b.plan, a.plan, rtol=0, atol=tol, equal_nan=True, err_msg=f"step {k}")
        np.testing.assert_allclose(
            b.predicted, a.predicted, rtol=0, atol=tol, equal_nan=True, err_msg=f"step {k}"
        )
    return np.array(errors)


@pytest.fixture(scope="module")
def climb():
    """3 s of the climb (two stance switches) at the default settings."""
    return _record(3.0, HromMpcSettings())


@pytest.fixture(scope="module")
def climb_tight():
    return _record(3.0, HromMpcSettings(eps_abs=TIGHT))


def test_equal_on_the_climb_to_the_solvers_tolerance(climb):
    loop, steps = climb
    errors = _assert_equal(
        [s[-1] for s in steps], _replay(_twin(loop, engine="compiled"), steps), U_TOL_DEFAULT
    )
    assert np.median(errors) <= 1e-11  # where both solves stop alike, to rounding


def test_equal_on_the_climb_to_1e9_newton(climb_tight):
    loop, steps = climb_tight
    _assert_equal([s[-1] for s in steps], _replay(_twin(loop, engine="compiled"), steps), U_TOL)


def test_the_qp_data_are_the_references(climb):
    loop, steps = climb
    ref, comp = _twin(loop), _twin(loop, engine="compiled")
    for x, refs, stances, feet, _ in steps[:: len(steps) // 20]:
        ref.solve(x, refs, stances, feet)
        comp.solve(x, refs, stances, feet)
        a, b = ref.qp(), comp.qp()
        for name in ("H", "g", "C", "l", "u", "lb", "ub"):
            pa, pb = getattr(a, name), getattr(b, name)
            scale = max(np.abs(pa[np.abs(pa) < 1e19]).max(), 1.0)
            np.testing.assert_allclose(pb, pa, rtol=0, atol=1e-12 * scale, err_msg=name)


def _hostile(steps: list) -> list:
    """The climb's first steps with NaN, inf, huge values and the singular pitch put in, then clean."""
    x, refs, stances, feet, _ = steps[5]
    bad = []
    for where, value in (("x", math.nan), ("x", math.inf), ("refs", -math.inf), ("feet", math.nan),
                         ("x", 1e150), ("x", 1e300), ("refs", 1e250), ("pitch", 0.5 * math.pi),
                         ("pitch", -0.5 * math.pi + 1e-4), ("rate", 1e200)):  # fmt: skip
        xs, rs, fs = x.copy(), refs.copy(), feet.copy()
        if where == "x":
            xs[0] = value
        elif where == "refs":
            rs[2, 7] = value
        elif where == "feet":
            fs[1, 4] = value
        elif where == "pitch":
            xs[4] = value
        else:
            xs[10] = value
        bad.append((xs, rs, stances, fs, None))
    return steps[:5] + bad[:4] + steps[5:8] + bad[4:] + steps[8:20]


@pytest.mark.parametrize("rescue", [True, False])
def test_equal_on_hostile_inputs(climb_tight, rescue):
    loop, steps = climb_tight
    seq = _hostile(steps)
    ref, comp = _twin(loop, rescue=rescue), _twin(loop, rescue=rescue, engine="compiled")
    expected, got = _replay(ref, seq), _replay(comp, seq)
    statuses = {r.status for r in expected}
    assert {"not_finite", "singular"} <= statuses, statuses
    assert {"plan", "hold"} <= {r.fallback for r in expected}
    _assert_equal(expected, got, U_TOL)


@pytest.mark.parametrize("rescue", [True, False])
def test_equal_where_proxsuite_fails(climb_tight, rescue):
    """One ProxSuite iteration: the solves fail; with rescue DAQP answers ("active_set"), without it
    the last input is held (no plan ever solved)."""
    loop, steps = climb_tight
    seq = steps[:40]
    ref = _twin(loop, max_iter=1, rescue=rescue)
    expected, got = _replay(ref, seq), _replay(_twin(loop, max_iter=1, rescue=rescue, engine="compiled"), seq)
    fallbacks = {r.fallback for r in expected}
    assert ("active_set" in fallbacks) if rescue else (fallbacks == {"hold"})
    _assert_equal(expected, got, U_TOL)


def test_equal_with_the_stage_terminal_weight_and_after_reset(climb_tight):
    loop, steps = climb_tight
    ref, comp = _twin(loop, terminal="stage"), _twin(loop, terminal="stage", engine="compiled")
    _assert_equal(_replay(ref, steps[:30]), _replay(comp, steps[:30]), U_TOL)
    ref, comp = _twin(loop), _twin(loop, engine="compiled")
    first = _replay(ref, steps[:10]), _replay(comp, steps[:10])
    ref.reset()
    comp.reset()
    _assert_equal(first[0] + _replay(ref, steps[10:30]), first[1] + _replay(comp, steps[10:30]), U_TOL)


def test_arguments_are_converted_or_refused(climb_tight):
    loop, steps = climb_tight
    x, refs, stances, feet, res = steps[0]
    comp = _twin(loop, engine="compiled")
    out = comp.solve(x.tolist(), refs.tolist(), [list(s) for s in stances], np.asfortranarray(feet))
    assert out.status == res.status and np.abs(out.u - res.u).max() <= U_TOL
    legs = [(0, 7)] * len(refs)
    for args, name in (((x[:6], refs, stances, feet), "x"), ((x, refs[:2], stances, feet), "refs"),
                       ((x, refs, stances, feet.T), "feet"), ((x, refs, legs, feet), "stances"),
                       ((x, refs, stances[:1], feet), "stances")):  # fmt: skip
        with pytest.raises(ValueError, match=name):
            comp.solve(*args)
    with pytest.raises(ValueError, match="engine"):
        HromMpcSettings(engine="compiled", qp_form="sparse")
    with pytest.raises(ValueError, match="engine"):
        HromMpcSettings(engine="fast")


def test_closed_loop_log_equal():
    """2 s of the climb closed by each engine (eps_abs TIGHT): every float column within 1e-9 (a fan's
    thrust angle where its thrust is above 1e-6 N: the angle of a vanishing thrust is arbitrary), the
    text columns equal (measured: 1e-10 at worst, on the foot forces)."""
    scenario, logs = Scenario(duration=2.0), []
    for engine in ("python", "compiled"):
        settings = HromSettings(controller="hrom-mpc", mpc=HromMpcSettings(eps_abs=TIGHT, engine=engine))
        run = closed_loop(scenario, settings)
        assert run.stop is None
        logs.append(run.log)
    for name, a in logs[0].items():
        b = logs[1][name]
        if name in ("solve_us", "dist_solve_us", "iterations"):
            continue
        if a.dtype.kind in "OUS":
            assert (a == b).all(), name
        elif name.endswith("_angle"):
            seen = logs[0][name.replace("_angle", "_norm")] > 1e-6
            np.testing.assert_allclose(b[seen], a[seen], rtol=0, atol=1e-9, err_msg=name)
        else:
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-9, equal_nan=True, err_msg=name)


def test_the_riccati_solve_is_scipys_on_the_climbs_models(climb):
    """``wair_dare`` (the compiled step's terminal weight) against SciPy's ``solve_discrete_are`` (the
    reference's) on the last step's model of every 10th step of the climb: relative 1e-9 of |P|
    (measured: 2e-14 at worst, 10 doublings)."""
    loop, steps = climb
    ref = _twin(loop)
    pred = ref.prediction
    for x, _, stances, feet, res in steps[::10]:
        ref._last = res.plan[0]
        f, g, _ = ref.models(x, stances, feet)[-1]
        expected = solve_discrete_are(f, g, pred.q_stage, np.diag(pred.r_step))
        p, doublings = _mpc.dare(f, g, pred.q_stage, pred.r_step)
        scale = np.abs(expected).max()
        np.testing.assert_allclose(p, 0.5 * (expected + expected.T), rtol=0, atol=1e-9 * scale)
        assert (p == p.T).all() and doublings <= 20


def test_the_riccati_solve_fails_where_scipys_does():
    """No stabilising solution: an unstable mode no input reaches (SciPy raises), and a non-finite
    model; the step then takes the stage weight (``PredictionQp.terminal_weight``'s rule)."""
    f, g, q, r = 1.5 * np.eye(2), np.array([[1.0], [0.0]]), np.eye(2), np.ones(1)
    with pytest.raises(np.linalg.LinAlgError):
        solve_discrete_are(f, g, q, np.diag(r))
    assert _mpc.dare(f, g, q, r) is None
    assert _mpc.dare(np.full((2, 2), np.nan), g, q, r) is None
    p, _ = _mpc.dare(
        np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [0.1]]), q, r
    )  # a double integrator
    expected = solve_discrete_are(np.array([[1.0, 0.1], [0.0, 1.0]]), np.array([[0.0], [0.1]]), q, np.eye(1))
    np.testing.assert_allclose(p, expected, rtol=1e-12)
    with pytest.raises(ValueError, match="dare"):
        _mpc.dare(f, g.T, q, r)
