"""The QP-MPC (wair.control.mpc): condensing, exactness of u_0, constraints, failures and fallbacks."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wair
from wair.control.mpc import Mpc
from wair.dynamics.vlip import zoh

FORCE_TOL = 1e-6  # N, the accuracy asked of u_0 against an exact solve


@pytest.fixture(scope="module")
def vlip():
    return wair.Vlip()


@pytest.fixture(scope="module")
def recorded():
    """The paper's 10 s run with the QP of every step (and its applied force) recorded."""
    return wair.simulate(record_qp=True)


def _ref(x0: float, v: float, n: int, dt: float) -> np.ndarray:
    t = dt * np.arange(1, n + 1)
    return np.column_stack([x0 + v * t, np.full(n, v)])


# ---------------------------------------------------------------------------------- model
@pytest.mark.parametrize(
    ("x", "u", "dt"),
    [((0.05, 0.2), (1.0, 5.0), 0.01), ((-0.1, 0.3), (-3.0, 200.0), 0.01), ((0.1, 0.0), (2.0, 50.0), 0.3),
     ((0.0, 0.0), (0.0, 0.0), 0.01), ((0.2, -0.4), (10.0, 120.0), 2.0)],
)  # fmt: skip
def test_zoh_matches_discretise_affine(vlip, x, u, dt):
    a, b, c = vlip.linearise(np.array(x), np.array(u), 0.03)
    ref = wair.discretise_affine(a, b, c, dt, "zoh")
    for got, want in zip(zoh(a, b, c, dt), ref, strict=True):
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(want).max()))


def _cost(mpc: Mpc, x0, x_ref, x_cop, plan) -> float:
    """||Z - Z_ref||_Q^2 + ||U - U_hold||_R^2 by stepping the discrete model, written independently."""
    f, g, gd = mpc.model.fggd
    c = mpc.config
    q = np.array([c.q_position, c.q_velocity])
    r = np.array([c.r_lambda_x, c.r_lambda_y])
    y0 = mpc.vlip.params.vlip_height
    xi = np.array(x0, dtype=float) - [x_cop, 0.0]
    j = 0.0
    for k in range(mpc.horizon):
        xi = f @ xi + g @ plan[k] + gd
        zr = x_ref[k] - [x_cop, 0.0]
        hold = np.array([c.lambda_min * (zr[0] - 0.5 * c.dt * zr[1]) / y0, 0.0])
        j += q @ (xi - zr) ** 2 + r @ (plan[k] - hold) ** 2
    return j


@pytest.mark.parametrize("discretisation", ["euler", "zoh"])
@pytest.mark.parametrize("about", ["cop", "state"])
@pytest.mark.parametrize("horizon", [1, 5, 12])
def test_condensed_qp_is_the_cost(vlip, discretisation, about, horizon):
    """U'HU + 2 g'U equals the stepped cost minus its value at U = 0, for any U: the condensed
    H, W, the stacked affine term V, the COP shift and the hold-force reference are right."""
    mpc = Mpc(vlip, horizon=horizon, discretisation=discretisation, linearise_about=about)
    x0, x_cop = np.array([1.234, 0.31]), 1.3
    x_ref = _ref(1.24, 0.35, horizon, mpc.config.dt)
    mpc.reset(last_force=(2.0, 17.0))  # a linearisation point with lambda_y != lambda_min
    mpc.solve(x0, x_ref, x_cop)
    qp = mpc.qp()
    rng = np.random.default_rng(1)
    j0 = _cost(mpc, x0, x_ref, x_cop, np.zeros((horizon, 2)))
    for _ in range(3):
        u = rng.normal(0.0, 20.0, 2 * horizon)
        want = _cost(mpc, x0, x_ref, x_cop, u.reshape(horizon, 2)) - j0
        np.testing.assert_allclose(u @ qp.H @ u + 2 * qp.g @ u, want, rtol=1e-9)


def test_model_is_the_generated_linearisation(vlip):
    """The prediction model is Vlip.discretise at the stated point (COP frame origin, last force)."""
    mpc = Mpc(vlip)
    x0 = np.array([0.52, 0.2])
    res = mpc.solve(x0, _ref(0.52, 0.2, 5, 0.01), 0.5)
    f, g, gd = vlip.discretise(0.01, "euler", x0=np.array([0.0, 0.2]), u0=np.array([0.0, 5.0]), x_cop=0.0)
    for got, want in zip(mpc.model.fggd, (f, g, gd), strict=True):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)
    # and the plan's predicted states follow the same recursion
    pred = mpc.predict(x0, res.plan, 0.5)
    x = x0 - [0.5, 0.0]
    for k in range(5):
        x = f @ x + g @ res.plan[k] + gd
        np.testing.assert_allclose(pred[k], x + [0.5, 0.0], rtol=0, atol=1e-14)


def test_hessian_well_conditioned(recorded):
    """The input term keeps the QP well posed: eigenvalues of H in [0.09, 10] on every step."""
    for qp in recorded.qps[::50]:
        ev = np.linalg.eigvalsh(qp.H)
        assert 0.09 < ev.min() and ev.max() < 10


# ---------------------------------------------------------------------------------- exactness
def _exact(qp) -> tuple[np.ndarray, np.ndarray]:
    """Exact solve by an active-set certificate, independent of the solvers: take the constraints
    active at a candidate, solve the KKT equalities exactly, and certify optimality (multipliers
    >= 0, every constraint satisfied); on failure add violated / drop negative rows and repeat."""
    n = len(qp.g)
    rows = np.vstack([qp.C, np.eye(n), -np.eye(n)])
    rhs = np.concatenate([qp.u, qp.ub, -qp.lb])
    keep = np.isfinite(rhs)
    rows, rhs = rows[keep], rhs[keep]
    x = np.linalg.solve(qp.H, -qp.g)
    active = set(np.nonzero(rows @ x > rhs + 1e-12)[0])
    for _ in range(100):
        a = sorted(active)
        kkt = np.zeros((n + len(a), n + len(a)))
        kkt[:n, :n] = qp.H
        kkt[:n, n:] = rows[a].T
        kkt[n:, :n] = rows[a]
        sol = np.linalg.lstsq(kkt, np.concatenate([-qp.g, rhs[a]]), rcond=None)[0]
        x, z = sol[:n], sol[n:]
        viol = rows @ x - rhs
        neg = [a[i] for i in np.nonzero(z < -1e-12)[0]]
        if neg:
            active.discard(neg[int(np.argmin(z[[a.index(i) for i in neg]]))])
        elif viol.max() > 1e-10:
            active.add(int(np.argmax(viol)))
        else:
            return x, viol
    raise AssertionError("active-set reference did not converge")


def test_u0_matches_exact_solve_on_recorded_sequence(recorded):
    log = recorded.log
    errs = []
    for k, qp in enumerate(recorded.qps):
        x, _ = _exact(qp)
        errs.append(np.abs(x[:2] - [log["lambda_x"][k], log["lambda_y"][k]]).max())
    assert max(errs) < FORCE_TOL, f"worst u_0 error {max(errs):.2e} N at step {int(np.argmax(errs))}"


def test_u0_matches_quadprog(recorded):
    quadprog = pytest.importorskip("quadprog")
    log = recorded.log
    worst = 0.0
    for k, qp in enumerate(recorded.qps[::7]):
        n = len(qp.g)
        c = np.vstack([-qp.C, np.eye(n), -np.eye(n)])
        b = np.concatenate([-qp.u, qp.lb, -qp.ub])
        x = quadprog.solve_qp(qp.H, -qp.g, c.T, b)[0]
        worst = max(worst, np.abs(x[:2] - [log["lambda_x"][7 * k], log["lambda_y"][7 * k]]).max())
    assert worst < FORCE_TOL


def test_constraints_hold_on_every_solve(recorded):
    """Every solve's whole plan (not only u_0) satisfies the bounds and both sides of the cone."""
    sc = recorded.scenario
    for qp in recorded.qps:
        assert qp.n_inputs == 2 * sc.horizon
    plans = []
    mpc = sc.mpc(wair.Vlip())
    log = recorded.log
    for k in range(len(log["t"])):
        res = mpc.solve(np.array([log["x"][k], log["xdot"][k]]), sc.reference_window(k), log["x_cop"][k])
        assert res.status == "solved"
        # the replay repeats the run (to rounding: ProxSuite's SIMD sums are not bit-reproducible)
        np.testing.assert_allclose(res.u0, [log["lambda_x"][k], log["lambda_y"][k]], rtol=0, atol=1e-9)
        plans.append(res.plan)
    p = np.array(plans)
    lx, ly = p[..., 0], p[..., 1]
    tol = 1e-8
    assert np.all(ly >= sc.lambda_min - tol) and np.all(ly <= sc.lambda_y_max + tol)
    assert np.all(np.abs(lx) <= sc.lambda_x_max + tol)
    assert np.all(lx <= sc.mu * ly + tol) and np.all(-lx <= sc.mu * ly + tol)
    assert np.any(lx < -0.99 * sc.mu * ly)  # the cone is active at the velocity step (the test bites)


def test_iterations_bounded(recorded):
    assert recorded.log["iterations"].max() <= 10


def test_dense_and_sparse_agree(vlip):
    dense, sparse = Mpc(vlip, qp_form="dense"), Mpc(vlip, qp_form="sparse")
    x, x_cop = np.array([0.0, 0.2]), 0.1
    for k in range(60):
        v = 0.2 if k < 30 else 0.4  # a velocity step: the cone and the re-linearisation act
        x_ref = _ref(x[0], v, 5, 0.01)
        a, b = dense.solve(x, x_ref, x_cop), sparse.solve(x, x_ref, x_cop)
        assert a.status == b.status == "solved"
        np.testing.assert_allclose(a.u0, b.u0, rtol=0, atol=FORCE_TOL)
        x = x + 0.01 * np.array([x[1], float(vlip.com_accel(x, a.u0, x_cop))])


def test_results_are_not_views_into_the_solver(vlip):
    """ProxSuite's results.x is a view that the next solve overwrites: plans must be copies."""
    mpc = Mpc(vlip)
    r1 = mpc.solve(np.array([0.0, 0.2]), _ref(0.0, 0.2, 5, 0.01), 0.1)
    keep_u0, keep_plan = r1.u0.copy(), r1.plan.copy()
    mpc.solve(np.array([0.05, 0.5]), _ref(0.1, 0.5, 5, 0.01), 0.1)
    np.testing.assert_array_equal(r1.u0, keep_u0)
    np.testing.assert_array_equal(r1.plan, keep_plan)


def test_relinearisation_rule(vlip):
    """Re-linearised at the first solve, when lambda_y drifts past the threshold, never at a COP
    step alone (the COP-frame model does not change); LTI with an infinite threshold."""
    run = wair.simulate()
    relin = run.log["relinearised"].astype(bool)
    assert relin[0]
    cop_steps = np.nonzero(np.diff(run.log["x_cop"]) != 0)[0] + 1
    assert len(cop_steps) > 10
    assert not relin[cop_steps[run.log["t"][cop_steps] < 4.9]].any()
    assert 1 < relin.sum() < 0.02 * len(relin)
    lti = wair.simulate(relinearise_dlambda=math.inf)
    assert lti.log["relinearised"].sum() == 1
    every = wair.simulate(relinearise_dlambda=0.0, duration=1.0)
    assert every.log["relinearised"].sum() >= 1  # constant lambda_y: no drift, no rebuild
    state = wair.simulate(linearise_about="state")
    assert state.log["relinearised"].sum() > relin.sum()  # COP steps rebuild it


def test_lti_and_relinearised_track_alike():
    a = wair.simulate().summary["tracking"]["position_rmse_m"]
    b = wair.simulate(relinearise_dlambda=math.inf).summary["tracking"]["position_rmse_m"]
    assert abs(a - b) < 0.5 * max(a, b)


# ---------------------------------------------------------------------------------- failures
def test_contradicting_bounds_fail_and_fall_back(vlip):
    mpc = Mpc(vlip, lambda_min=250.0, lambda_y_max=200.0)
    x = np.array([0.0, 0.2])
    for _ in range(8):
        res = mpc.solve(x, _ref(x[0], 0.2, 5, 0.01), 0.1)
        assert res.status != "solved"
        assert res.fallback == "hold"  # no successful plan to follow
        assert np.all(np.isfinite(res.u0))
        assert res.u0[1] == 250.0  # lambda_y projected on the lower bound first
        assert abs(res.u0[0]) <= 0.5 * res.u0[1]
        x = x + 0.01 * np.array([x[1], 0.0])


def test_failure_after_success_follows_the_plan_then_holds(vlip):
    mpc = Mpc(vlip)
    x, x_cop = np.array([0.0, 0.2]), 0.1
    good = mpc.solve(x, _ref(0.0, 0.2, 5, 0.01), x_cop)
    assert good.status == "solved"
    bad_ref = _ref(0.0, 0.2, 5, 0.01)
    bad_ref[2, 0] = np.nan
    kinds = []
    for k in range(6):
        res = mpc.solve(x, bad_ref, x_cop)
        assert res.status == "not_finite"
        assert np.all(np.isfinite(res.u0))
        kinds.append(res.fallback)
        if k < 4:
            np.testing.assert_allclose(res.u0, good.plan[k + 1], atol=1e-12)
    assert kinds == ["plan"] * 4 + ["hold"] * 2
    again = mpc.solve(x, _ref(0.0, 0.2, 5, 0.01), x_cop)  # recovers, cold-started
    assert again.status == "solved"
    np.testing.assert_allclose(again.u0, good.u0, atol=FORCE_TOL)


def test_iteration_limit_is_a_counted_failure(vlip):
    """Without the active-set rescue, ProxSuite's iteration limit is a counted failure with a fallback
    (the sparse form: the dense one is solved by the active-set method at this horizon)."""
    mpc = Mpc(vlip, max_iter=1, active_set_rescue=False, qp_form="sparse")
    statuses = set()
    x = np.array([0.0, 0.2])
    for k in range(30):
        v = 0.2 if k < 10 else 0.6
        res = mpc.solve(x, _ref(x[0], v, 5, 0.01), 0.1)
        statuses.add(res.status)
        assert np.all(np.isfinite(res.u0))
        x = x + 0.01 * np.array([x[1], float(vlip.com_accel(x, res.u0, 0.1))])
    assert "max_iter" in statuses


def test_infeasible_scenario_runs_to_the_end():
    run = wair.simulate(lambda_min=250.0, lambda_y_max=200.0, duration=0.5)
    s = run.summary
    assert s["qp_failures"] == s["steps"] == 50
    assert set(run.log["status"]) == {"infeasible_bounds"}
    for name in ("x", "xdot", "lambda_x", "lambda_y", "F_x", "F_y"):
        assert np.all(np.isfinite(run.log[name]))
    assert set(run.log["fallback"]) == {"hold"}


def test_tiny_mu_on_a_steep_slope_stays_feasible_and_finite():
    """mu = 0.01 cannot hold the pendulum on its stride: tracking suffers, nothing breaks."""
    run = wair.simulate(mu=0.01, slope_deg=80.0, duration=3.0, t_step=1.0)
    s = run.summary
    assert s["friction_cone"]["violations"] == 0
    assert s["friction_cone"]["max_ratio"] <= 0.01 + 1e-6
    assert all(np.all(np.isfinite(run.log[c])) for c in ("x", "xdot", "lambda_x", "lambda_y"))
    assert (
        s["tracking"]["position_rmse_m"]
        > 10 * wair.simulate(duration=3.0, t_step=1.0).summary["tracking"]["position_rmse_m"]
    )


# ---------------------------------------------------------------------------------- arguments
@pytest.mark.parametrize(
    "kwargs",
    [{"horizon": 0}, {"horizon": 2.5}, {"dt": 0.0}, {"dt": -0.01}, {"mu": 0.0}, {"mu": float("nan")},
     {"discretisation": "rk4"}, {"qp_form": "osqp"}, {"lambda_min": -1.0}, {"r_lambda_y": 0.0},
     {"linearise_about": "com"}, {"max_iter": 0}],
)  # fmt: skip
def test_bad_arguments(vlip, kwargs):
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        Mpc(vlip, **kwargs)


def test_bad_solve_inputs(vlip):
    mpc = Mpc(vlip)
    with pytest.raises(ValueError, match="x0"):
        mpc.solve(np.zeros(3), np.zeros((5, 2)), 0.0)
    with pytest.raises(ValueError, match="x_ref"):
        mpc.solve(np.zeros(2), np.zeros((4, 2)), 0.0)


def test_reset_and_resolve(vlip):
    mpc = Mpc(vlip)
    x_ref = _ref(0.0, 0.2, 5, 0.01)
    a = mpc.solve(np.array([0.0, 0.2]), x_ref, 0.1)
    mpc.reset()
    b = mpc.solve(np.array([0.0, 0.2]), x_ref, 0.1)
    np.testing.assert_allclose(a.u0, b.u0, atol=1e-9)
    assert b.relinearised
