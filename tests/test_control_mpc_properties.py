"""Property-based tests of the MPC (Hypothesis): for random admissible states, references and
feasible configurations, u_0 is finite, inside the bounds and the cone, and a "solved" u_0 is
the QP's exact solution (quadprog, independent of both solvers) to 1e-6 N."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wair
from wair.control.mpc import Mpc

quadprog = pytest.importorskip("quadprog")
FORCE_TOL = 1e-6  # N
VLIP = wair.Vlip()
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _exact_u0(mpc: Mpc) -> np.ndarray | None:
    """quadprog's u_0 of the last QP; None where quadprog refuses degenerate bounds (lb = ub:
    "constraints are inconsistent"), there only the bounds and the cone are checked."""
    qp = mpc.qp()
    n = len(qp.g)
    box, lower = np.isfinite(qp.lb), np.isfinite(qp.l)
    rows = [qp.A, -qp.C, qp.C[lower], np.eye(n)[box], -np.eye(n)[box]]
    rhs = [qp.b, -qp.u, qp.l[lower], qp.lb[box], -qp.ub[box]]
    try:
        return quadprog.solve_qp(qp.H, -qp.g, np.vstack(rows).T, np.concatenate(rhs), len(qp.b))[0][:2]
    except ValueError:
        return None


def _check(mpc: Mpc, res) -> None:
    c = mpc.config
    lx, ly = (float(v) for v in res.u0)
    assert math.isfinite(lx) and math.isfinite(ly)
    tol = c.check_tol
    assert c.lambda_min - tol <= ly <= c.lambda_y_max + tol
    assert abs(lx) <= c.lambda_x_max + tol and abs(lx) <= c.mu * ly + tol
    if res.status == "solved":
        exact = _exact_u0(mpc)
        if exact is not None:
            np.testing.assert_allclose(res.u0, exact, rtol=0, atol=FORCE_TOL)
        assert np.isfinite(res.plan).all()
    else:
        assert res.fallback in ("plan", "hold") and np.isnan(res.plan).all()


finite = {"allow_nan": False, "allow_infinity": False}
states = st.tuples(st.floats(-1.0, 1.0, **finite), st.floats(-2.0, 2.0, **finite))
steps = st.tuples(
    st.floats(-0.5, 0.5, **finite), st.floats(-2.0, 2.0, **finite), st.floats(-1.0, 1.0, **finite)
)


def _problem(horizon: int, dt: float, state, step):
    """(x0, x_ref, x_cop) from a COP-frame state and a reference (offset, velocity) about x_cop."""
    x_cop = step[2]
    x0 = np.array([x_cop + state[0], state[1]])
    t = dt * np.arange(1, horizon + 1)
    x_ref = np.column_stack([x0[0] + step[0] + step[1] * t, np.full(horizon, step[1])])
    return x0, x_ref, x_cop


@pytest.mark.parametrize("kwargs", [{}, {"qp_form": "sparse"}, {"horizon": 12}, {"discretisation": "zoh"}])
@SETTINGS
@given(sequence=st.lists(st.tuples(states, steps), min_size=1, max_size=6))
def test_u0_admissible_and_truthful_along_random_sequences(kwargs, sequence):
    """One controller, warm-started from state to unrelated state."""
    mpc = Mpc(VLIP, relinearise_dlambda=math.inf, **kwargs)
    for state, step in sequence:
        res = mpc.solve(*_problem(mpc.horizon, mpc.config.dt, state, step))
        _check(mpc, res)


@st.composite
def configurations(draw):
    lambda_min = draw(st.floats(0.0, 50.0, **finite))
    return {
        "horizon": draw(st.integers(1, 12)),
        "dt": draw(st.floats(0.002, 0.05, **finite)),
        "mu": draw(st.floats(0.05, 2.0, **finite)),
        "lambda_min": lambda_min,
        "lambda_x_max": draw(st.floats(0.0, 300.0, **finite)),
        "lambda_y_max": lambda_min + draw(st.floats(0.0, 300.0, **finite)),
        "discretisation": draw(st.sampled_from(["euler", "zoh"])),
        "qp_form": draw(st.sampled_from(["dense", "sparse"])),
        "linearise_about": draw(st.sampled_from(["cop", "state"])),
        "lambda_grid": 5.0,  # fewer prebuilt grid models: cheaper examples
    }


@SETTINGS
@given(config=configurations(), sequence=st.lists(st.tuples(states, steps), min_size=1, max_size=3))
def test_u0_admissible_and_truthful_for_random_configurations(config, sequence):
    mpc = Mpc(VLIP, **config)
    for state, step in sequence:
        res = mpc.solve(*_problem(mpc.horizon, mpc.config.dt, state, step))
        assert res.status == "solved"  # every configuration here is feasible
        _check(mpc, res)


@SETTINGS
@given(
    config=configurations(),
    state=states,
    step=steps,
    bad=st.sampled_from([math.nan, math.inf, -math.inf]),
    where=st.integers(0, 3),
)
def test_non_finite_data_never_passes_on(config, state, step, bad, where):
    mpc = Mpc(VLIP, **config)
    x0, x_ref, x_cop = _problem(mpc.horizon, mpc.config.dt, state, step)
    mpc.solve(x0, x_ref, x_cop)
    if where == 0:
        x0[0] = bad
    elif where == 1:
        x0[1] = bad
    elif where == 2:
        x_ref[-1, 0] = bad
    else:
        x_cop = bad
    res = mpc.solve(x0, x_ref, x_cop)
    assert res.status == "not_finite"
    _check(mpc, res)
