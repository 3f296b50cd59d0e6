"""The MPC's answers to the hostile review (issue 8: items 3, 4, 5, 10) and its configuration.

Each test failed before its fix: threads sharing one Mpc got wrong forces marked "solved";
results were live views of the controller's buffers; feasible QPs failed (dense form at long
horizons, lambda_x_max = 0, "primal_infeasible"); malformed inputs were coerced.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import threading

import numpy as np
import pytest

import wair
from wair.control.mpc import Mpc, MpcConfig

FORCE_TOL = 1e-6  # N


@pytest.fixture(scope="module")
def vlip():
    return wair.Vlip()


def _ref(x0: float, v: float, n: int, dt: float) -> np.ndarray:
    t = dt * np.arange(1, n + 1)
    return np.column_stack([x0 + v * t, np.full(n, v)])


def _exact_u0(mpc: Mpc) -> np.ndarray:
    """u_0 of the last QP by quadprog (dense or sparse form), independent of both solvers."""
    quadprog = pytest.importorskip("quadprog")
    qp = mpc.qp()
    n = len(qp.g)
    box, lower = np.isfinite(qp.lb), np.isfinite(qp.l)  # (the sparse form has its bounds as rows of C)
    rows = [qp.A, -qp.C, qp.C[lower], np.eye(n)[box], -np.eye(n)[box]]
    rhs = [qp.b, -qp.u, qp.l[lower], qp.lb[box], -qp.ub[box]]
    x = quadprog.solve_qp(qp.H, -qp.g, np.vstack(rows).T, np.concatenate(rhs), len(qp.b))[0]
    return x[:2]


# ---------------------------------------------------------------------------------- 3. threads
def test_one_mpc_shared_by_threads_gives_every_caller_the_right_force(vlip):
    """Calls are serialised by a lock: each thread's u_0 is the exact solution of its own QP.

    The model is LTI after the first solve (``relinearise_dlambda=inf``), so every QP depends
    on its own inputs only and a single-thread reference solves the same ones."""
    rng = np.random.default_rng(3)
    jobs = [
        (
            np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.5)]),
            rng.uniform(0.1, 0.5),
            rng.uniform(-0.1, 0.1),
        )
        for _ in range(800)
    ]
    shared = Mpc(vlip, relinearise_dlambda=math.inf)
    reference = Mpc(vlip, relinearise_dlambda=math.inf)
    start = (np.zeros(2), _ref(0.0, 0.2, 5, 0.01), 0.0)
    shared.solve(*start)
    reference.solve(*start)
    want = [reference.solve(x, _ref(x[0], v, 5, 0.01), c).u0 for x, v, c in jobs]
    got: dict[int, np.ndarray] = {}

    def work(part: range) -> None:
        for i in part:
            x, v, c = jobs[i]
            res = shared.solve(x, _ref(x[0], v, 5, 0.01), c)
            assert res.status == "solved"
            got[i] = res.u0

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)  # switch threads as often as the interpreter can
    try:
        threads = [threading.Thread(target=work, args=(range(k, len(jobs), 4),)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    assert len(got) == len(jobs)
    worst = max(float(np.abs(got[i] - want[i]).max()) for i in range(len(jobs)))
    assert worst < FORCE_TOL


@pytest.mark.parametrize(
    "kwargs", [{}, {"qp_form": "sparse"}, {"horizon": 12}, {"qp_form": "sparse", "mu": 0.1}]
)
def test_distant_warm_starts_are_solved_or_rescued(vlip, kwargs):
    """Jumping between unrelated states, ProxSuite returned wrong active sets marked "solved"
    (u_0 off by up to 0.09 N: multipliers of the wrong sign) about once in 10^4 solves: the dense
    form is now solved by the active-set method, and ProxSuite's answers are certified."""
    rng = np.random.default_rng(9)
    mpc = Mpc(vlip, relinearise_dlambda=math.inf, **kwargs)
    for _ in range(300):
        x = np.array([rng.uniform(-0.1, 0.1), rng.uniform(0.0, 0.5)])
        res = mpc.solve(x, _ref(x[0], rng.uniform(0.1, 0.5), mpc.horizon, 0.01), rng.uniform(-0.1, 0.1))
        assert res.status == "solved"
        np.testing.assert_allclose(res.u0, _exact_u0(mpc), atol=FORCE_TOL)


# ---------------------------------------------------------------------------------- 4. views
def test_results_are_the_callers_own_arrays(vlip):
    mpc, other = Mpc(vlip), Mpc(vlip)
    x, x_ref = np.array([0.0, 0.2]), _ref(0.0, 0.2, 5, 0.01)
    r = mpc.solve(x, x_ref, 0.1)
    other.solve(x, x_ref, 0.1)
    r.u0[:] = [-999.0, -999.0]  # mutating a result must not reach the controller
    r.plan[:] = 1e6
    np.testing.assert_array_equal(mpc.solve(x, x_ref, 0.1).u0, other.solve(x, x_ref, 0.1).u0)
    # nor the plan the fallback follows
    bad = x_ref.copy()
    bad[0, 0] = np.nan
    good = mpc.solve(x, x_ref, 0.1)
    good.plan[:] = 0.0
    fb = mpc.solve(x, bad, 0.1)
    assert fb.fallback == "plan" and fb.u0[1] >= 5.0


# ---------------------------------------------------------------------------------- 5. feasible QPs
def test_dense_form_at_horizon_100_and_dt_005_solves(vlip):
    """ProxSuite's absolute tolerance is out of reach there (Hessian eigenvalues up to 8e7): the
    exact active-set rescue solves every step, and agrees with quadprog and with the sparse form."""
    dense = Mpc(vlip, horizon=100, dt=0.05)
    sparse = Mpc(vlip, horizon=100, dt=0.05, qp_form="sparse")
    x, x_cop = np.array([0.0, 0.2]), 0.1
    for k in range(3):
        x_ref = _ref(x[0], 0.2 if k < 2 else 0.4, 100, 0.05)
        a, b = dense.solve(x, x_ref, x_cop), sparse.solve(x, x_ref, x_cop)
        assert a.status == b.status == "solved"
        assert a.fallback in ("", "active_set")
        np.testing.assert_allclose(a.u0, _exact_u0(dense), atol=FORCE_TOL)
        np.testing.assert_allclose(a.u0, b.u0, atol=1e-5)
        x = x + 0.05 * np.array([x[1], float(vlip.com_accel(x, a.u0, x_cop))])
    assert a.fallback == "active_set"  # the test bites: ProxSuite alone fails here


@pytest.mark.parametrize("qp_form", ["dense", "sparse"])
def test_lambda_x_max_zero_is_solved(vlip, qp_form):
    """(0, 5 N) is admissible: ProxSuite's infeasibility test misfired on every step."""
    run = wair.simulate(lambda_x_max=0.0, duration=0.3, qp_form=qp_form)
    assert set(run.log["status"]) == {"solved"}
    assert np.all(run.log["lambda_x"] == 0.0) or np.abs(run.log["lambda_x"]).max() < 1e-9


def test_sparse_form_far_from_the_cop_is_rescued(vlip):
    """100 m from the COP ProxSuite's sparse form stops short; the rescue agrees with the dense form."""
    dense, sparse = Mpc(vlip), Mpc(vlip, qp_form="sparse")
    for mpc in (dense, sparse):
        mpc.solve(np.array([0.0, 0.2]), _ref(0.0, 0.2, 5, 0.01), 0.1)
    x_ref = _ref(0.0, 0.2, 5, 0.01)
    a, b = dense.solve(np.array([100.0, 0.2]), x_ref, 0.1), sparse.solve(np.array([100.0, 0.2]), x_ref, 0.1)
    assert a.status == b.status == "solved"
    np.testing.assert_allclose(b.u0, a.u0, atol=FORCE_TOL)
    np.testing.assert_allclose(
        a.u0, [100.0, 200.0], atol=FORCE_TOL
    )  # on the bounds: the cone and lambda_y_max


@pytest.mark.parametrize("kwargs", [{"qp_form": "sparse"}, {"horizon": 12}])
def test_iteration_limit_is_rescued(vlip, kwargs):
    """ProxSuite (the sparse form, or the dense form beyond SMALL_HORIZON) held to one iteration."""
    mpc = Mpc(vlip, max_iter=1, **kwargs)
    n = mpc.horizon
    x = np.array([0.0, 0.2])
    kinds = set()
    for k in range(20):
        res = mpc.solve(x, _ref(x[0], 0.2 if k < 10 else 0.6, n, 0.01), 0.1)
        assert res.status == "solved"
        kinds.add(res.fallback)
        np.testing.assert_allclose(res.u0, _exact_u0(mpc), atol=FORCE_TOL)
        x = x + 0.01 * np.array([x[1], float(vlip.com_accel(x, res.u0, 0.1))])
    assert "active_set" in kinds


# ---------------------------------------------------------------------------------- 10. inputs
X_REF = _ref(0.0, 0.2, 5, 0.01)


@pytest.mark.parametrize(
    ("x0", "x_ref", "x_cop", "name"),
    [
        (np.array([0.0 + 1j, 0.2]), X_REF, 0.1, "x0"),
        (np.array(["0", "0.2"]), X_REF, 0.1, "x0"),
        (np.array([True, False]), X_REF, 0.1, "x0"),
        (np.array([0, 0.2], dtype=object), X_REF, 0.1, "x0"),
        ([[0.0], [0.2, 0.3]], X_REF, 0.1, "x0"),
        (np.zeros(3), X_REF, 0.1, "x0"),
        (np.zeros(2), X_REF.astype(complex), 0.1, "x_ref"),
        (np.zeros(2), X_REF > 0, 0.1, "x_ref"),
        (np.zeros(2), X_REF[:4], 0.1, "x_ref"),
        (np.zeros(2), X_REF, "0.1", "x_cop"),
        (np.zeros(2), X_REF, True, "x_cop"),
        (np.zeros(2), X_REF, None, "x_cop"),
        (np.zeros(2), X_REF, np.array([0.1]), "x_cop"),
        (np.zeros(2), X_REF, 0.1 + 0j, "x_cop"),
    ],
)
def test_solve_refuses_malformed_inputs(vlip, x0, x_ref, x_cop, name):
    with pytest.raises(ValueError, match=f"^{name}: expected"):
        Mpc(vlip).solve(x0, x_ref, x_cop)


def test_solve_takes_real_numbers_of_any_kind(vlip):
    a = Mpc(vlip).solve(np.array([0.0, 0.2]), X_REF, 0.1)
    b = Mpc(vlip).solve([0, 0.2], X_REF.astype(np.float32).astype(np.float64).tolist(), np.float32(0.1))
    c = Mpc(vlip).solve(np.array([0.0, 0.2]), X_REF, np.array(0.1))
    assert a.status == b.status == c.status == "solved"
    np.testing.assert_allclose(b.u0, a.u0, atol=1e-6)
    np.testing.assert_array_equal(c.u0, a.u0)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", ["x0", "x_ref", "x_cop"])
def test_non_finite_data_is_a_counted_failure_not_an_error(vlip, bad, where):
    mpc = Mpc(vlip)
    mpc.solve(np.array([0.0, 0.2]), X_REF, 0.1)
    x0, x_ref, x_cop = np.array([0.0, 0.2]), X_REF.copy(), 0.1
    if where == "x0":
        x0[1] = bad
    elif where == "x_ref":
        x_ref[3, 0] = bad
    else:
        x_cop = bad
    res = mpc.solve(x0, x_ref, x_cop)
    assert res.status == "not_finite" and res.fallback == "plan"
    assert np.all(np.isfinite(res.u0)) and np.isnan(res.plan).all()


@pytest.mark.parametrize("x", [1e3, 1e12, 1e155, -1e155, 1e300])
def test_huge_finite_states_are_not_called_non_finite(vlip, x):
    import warnings

    mpc = Mpc(vlip)
    mpc.solve(np.array([0.0, 0.2]), X_REF, 0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and nothing overflows on the way
        res = mpc.solve(np.array([x, 0.2]), X_REF, 0.1)
    assert res.status != "not_finite"
    if abs(x) <= 1e12:
        assert res.status == "solved"
        np.testing.assert_allclose(res.u0, [100.0 * np.sign(x), 200.0], atol=FORCE_TOL)
    assert np.all(np.isfinite(res.u0)) and abs(res.u0[0]) <= 0.5 * res.u0[1] + 1e-12


def test_predict_checks_its_arguments(vlip):
    mpc = Mpc(vlip)
    with pytest.raises(RuntimeError, match="solve first"):
        mpc.predict(np.zeros(2), np.zeros((5, 2)), 0.0)
    res = mpc.solve(np.array([0.0, 0.2]), X_REF, 0.1)
    with pytest.raises(ValueError, match=r"^plan: expected shape \(5, 2\)"):
        mpc.predict(np.zeros(2), res.plan[:3], 0.1)
    with pytest.raises(ValueError, match="^x_cop"):
        mpc.predict(np.zeros(2), res.plan, None)
    with pytest.raises(ValueError, match="^x0"):
        mpc.predict(np.array([1j, 0.0]), res.plan, 0.1)
    assert mpc.predict(np.zeros(2), res.plan, 0.1).shape == (5, 2)


# ---------------------------------------------------------------------------------- fallback
def test_contradicting_bounds_fall_back_inside_the_cone(vlip):
    """lambda_min > lambda_y_max is accepted (a run of failures); the fallback violates only the
    upper normal bound (lambda_min takes precedence, as documented), never the cone or |lambda_x|."""
    mpc = Mpc(vlip, lambda_min=250.0, lambda_y_max=200.0, lambda_x_max=30.0, mu=0.1)
    for k in range(6):
        res = mpc.solve(np.array([0.01 * k, 0.2]), _ref(0.01 * k, 0.5, 5, 0.01), 0.1)
        assert res.status == "infeasible_bounds" and res.fallback == "hold"
        lx, ly = res.u0
        assert ly == 250.0 and abs(lx) <= min(30.0, 0.1 * ly)


# ---------------------------------------------------------------------------------- configuration
def test_config_is_frozen_validated_and_round_trips(vlip):
    c = MpcConfig(horizon=7, qp_form="sparse", solver_settings={"verbose": False})
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.horizon = 3
    with pytest.raises(TypeError):
        c.solver_settings["verbose"] = True
    mpc = Mpc.from_config(vlip, c)
    assert mpc.config == c and hash(mpc.config) == hash(c) and mpc.horizon == 7
    assert isinstance(MpcConfig(horizon=np.int64(5)).horizon, int)
    with pytest.raises(ValueError, match="config"):
        Mpc.from_config(vlip, {"horizon": 5})


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"horizon": True}, "horizon"), ({"horizon": 1001}, "horizon"), ({"mu": True}, "mu"),
     ({"dt": "0.01"}, "dt"), ({"solver_settings": {"initial_guess": 1}}, "solver_settings"),
     ({"solver_settings": {"nonsense": 1}}, "solver_settings"),
     ({"active_set_rescue": 1}, "active_set_rescue"), ({"relinearise_dx": -1.0}, "relinearise_dx"),
     ({"check_tol": math.inf}, "check_tol")],
)  # fmt: skip
def test_config_refuses(kwargs, name):
    with pytest.raises(ValueError, match=f"^{name}"):
        MpcConfig(**kwargs)


def test_a_prediction_that_overflows_is_refused(vlip):
    with pytest.raises(ValueError, match="dt"):  # one step already overflows (wair.dynamics refuses it)
        Mpc(vlip, dt=1e3, discretisation="zoh")
    with pytest.raises(ValueError, match="^horizon, dt: the prediction over 250 steps"):
        Mpc(vlip, horizon=250, dt=3.0)  # finite steps, but F^250 overflows
