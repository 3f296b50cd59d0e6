"""The MPC on the full 3D HROM (``wair.control.hrom_mpc``, ``--controller hrom-mpc``) is right.

References: the condensed prediction against the step-by-step rollout of its own step models;
each step model against SciPy's ``expm`` of the zero-order-hold block matrix of
``Hrom.linearise``; the first predicted state against the plant's RK4; every recorded QP's
solution against its constraints and against Clarabel, quadprog and DAQP on its own data; the
closed-loop logs re-integrated by the Newton-Euler model ``wair.dynamics.numeric``; the paper's
climb against the statics' least thrust and the VLIP stack. The tolerances are in each test,
with the agreement measured.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import clarabel
import numpy as np
import pytest
import scipy.sparse as sps
from scipy.linalg import expm

import wair
from wair.control.hrom import HromSettings
from wair.control.hrom_mpc import HromMpc
from wair.control.hrom_mpc_config import HromMpcSettings
from wair.control.hrom_mpc_qp import N_STEP
from wair.control.qp import solve_exact
from wair.dynamics.numeric import NumericHrom, body_rotation, euler_rate_matrix
from wair.geometry import slope_rotation
from wair.sim.hrom import run_hrom
from wair.sim.hrom_mpc import MpcLoop
from wair.sim.scenario import Scenario, rk4_first_order

MPC = HromSettings(controller="hrom-mpc")
PUSH = Scenario(push_force=(0.0, 20.0, 0.0))  # 20 N lateral (slope frame) over [3.0, 3.1) s
FORCE_TOL = 1e-6  # N


class _Recorder:
    """Stands in for ``HromMpc.solve``: keeps each call's arguments, the step models about the
    same point (``models`` before the solve), the input they are linearised about (the last
    applied step variables, v = E' u), the result and the QP (``HromMpc.qp``)."""

    def __init__(self, mpc: HromMpc) -> None:
        self.mpc, self.solve, self.records = mpc, mpc.solve, []
        self.last = np.zeros(N_STEP)
        self.last[[2, 5]] = mpc.settings.foot_force_min  # ``HromMpc.reset``'s first input

    def __call__(self, x, refs, stances, feet):
        x = np.array(x, dtype=float)
        models = self.mpc.models(x, stances, feet)
        res = self.solve(x, refs, stances, feet)
        stances = [tuple(s) for s in stances]
        rec = {"x": x, "refs": np.array(refs), "stances": stances, "feet": np.array(feet), "res": res}
        self.records.append(rec | {"models": models, "v_lin": self.last, "qp": self.mpc.qp()})
        self.last = self.mpc.selection(stances[0]).T @ res.u  # E has orthonormal columns
        return res


@pytest.fixture(scope="module")
def recorded():
    """2.5 s of the paper's climb under the HROM MPC (two stance switches), every step recorded."""
    scenario = Scenario(duration=2.5)
    loop = MpcLoop(scenario, MPC)
    rec = _Recorder(loop.hmpc)
    loop.hmpc.solve = rec
    for k in range(scenario.steps):
        assert loop.step(k) is None
    return SimpleNamespace(loop=loop, mpc=loop.hmpc, records=rec.records, scenario=scenario)


def _fresh(recorded, settings: HromMpcSettings | None = None) -> HromMpc:
    """A new ``HromMpc`` of the recorded loop's robot, slope, horizon and posture."""
    s, m = recorded.scenario, recorded.mpc
    return HromMpc(
        recorded.loop.plant.model, s.slope, s.mu, s.horizon, s.dt, m.pitch_range, m.pitch_target, settings
    )


def _block_inputs(mpc: HromMpc, plan: np.ndarray) -> np.ndarray:
    """W (18 per block): the plan's rows at the blocks' first steps."""
    return plan[np.cumsum([0, *mpc.blocks[:-1]])].ravel()


@pytest.fixture(scope="module")
def climb():
    return run_hrom(Scenario(), MPC, compare_vlip=False)


@pytest.fixture(scope="module")
def pushed():
    return run_hrom(PUSH, MPC, compare_vlip=False)


@pytest.fixture(scope="module")
def vlip_climb():
    return run_hrom(Scenario(), compare_vlip=False)


@pytest.fixture(scope="module")
def vlip_pushed():
    return run_hrom(PUSH, compare_vlip=False)


# ----------------------------------------------------------------------------- the model


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_the_condensed_prediction_is_the_step_by_step_rollout(recorded) -> None:
    """X = Gamma W + z of ``PredictionQp.condense`` and the result's ``predicted`` are the rollout
    x_(k+1) = F_k x_k + G_k v_k + g_k of the step models under the plan, on every step of the
    run, among them 8 with a stance switch inside the horizon: to 1e-12 relative (measured 1e-15)."""
    mpc, switches = recorded.mpc, 0
    for rec in recorded.records:
        res, x, rollout = rec["res"], rec["x"], []
        for (f, g, c), v in zip(rec["models"], res.plan, strict=True):
            x = f @ x + g @ v + c
            rollout.append(x)
        rollout = np.concatenate(rollout)
        gamma, z = mpc.prediction.condense(rec["x"], rec["models"])
        assert _relative(gamma @ _block_inputs(mpc, res.plan) + z, rollout) <= 1e-12
        assert _relative(res.predicted.ravel(), rollout) <= 1e-12
        switches += len(set(rec["stances"])) == 2
    assert switches >= 4


def test_each_step_model_is_the_exact_zoh_of_the_linearisation(recorded) -> None:
    """(F, G, g) of every distinct stance of the horizon (every fifth step and every step with a
    switch inside the horizon) are expm([[A, B E, c], [0, 0, 0]] dt) of ``Hrom.linearise`` (the
    plant's chart model) about the state and the last applied input, to 1e-12 relative per
    matrix (measured 5e-15)."""
    mpc, model = recorded.mpc, recorded.loop.plant.model
    checked = 0
    for k, rec in enumerate(recorded.records):
        if k % 5 and len(set(rec["stances"])) == 1:
            continue
        for j in sorted({rec["stances"].index(s) for s in rec["stances"]}):
            e = mpc.selection(rec["stances"][j])
            a, b, c = model.linearise(rec["x"], e @ rec["v_lin"], rec["feet"][j])
            m = np.zeros((12 + N_STEP + 1, 12 + N_STEP + 1))
            m[:12, :12], m[:12, 12:-1], m[:12, -1] = a, b @ e, c
            zoh = expm(m * mpc.dt)[:12]
            for got, want in zip(rec["models"][j], (zoh[:, :12], zoh[:, 12:-1], zoh[:, -1]), strict=True):
                assert _relative(got, want) <= 1e-12
            checked += 1
    assert checked > 60


def _plant_step(recorded, rec, v: np.ndarray, h: float, n: int) -> np.ndarray:
    """The plant's state after ``h`` (s, ``n`` RK4 steps) from the record's state under the step
    variables ``v`` of its first stance held, thrusts in the fan frames."""
    stance = rec["stances"][0]
    u = recorded.mpc.selection(stance) @ v
    return recorded.loop.plant.integrate(
        rec["x"], u[12:], u[:12], rec["feet"][0].reshape(4, 3), stance, h / n, n, "fan"
    )


def test_the_first_predicted_state_is_the_plants(recorded) -> None:
    """Over one MPC step (10 ms) the plant's RK4 under the plan's first input lands on the first
    predicted state to 1e-6 m and 1e-4 rad (measured 4.5e-7 m, 3.3e-5 rad, at the stance
    switches, where the input jumps by ~30 N from the one linearised about). The error is that of
    linearising at the step's start: with the linearisation input held it is the state's motion
    alone (< 1e-8 m, measured 3.1e-9); the part due to the input's change du = v - v_lin is
    linear in du (the dynamics are affine in the forces, whose map moves with the state: a
    term ~ |du| |xdot| dt^3), so halving du halves it (ratio 1.5-2.5, measured 1.65-2.18), not
    quadratically."""
    s = recorded.scenario
    pos = att = held = 0.0
    for k, rec in enumerate(recorded.records):
        res = rec["res"]
        x1 = _plant_step(recorded, rec, res.plan[0], s.dt, s.substeps) - res.predicted[0]
        pos, att = max(pos, np.abs(x1[:3]).max()), max(att, np.abs(x1[3:6]).max())
        if k % 10:
            continue
        f, g, c = rec["models"][0]
        d_v = res.plan[0] - rec["v_lin"]
        err = []
        for scale in (0.25, 0.125, 0.0):
            v = rec["v_lin"] + scale * d_v
            err.append(_plant_step(recorded, rec, v, s.dt, s.substeps) - (f @ rec["x"] + g @ v + c))
        held = max(held, np.abs(err[2][:3]).max())
        ratio = np.linalg.norm(err[0][:6] - err[2][:6]) / np.linalg.norm(err[1][:6] - err[2][:6])
        assert 1.5 <= ratio <= 2.5, (k, ratio)
    assert pos <= 1e-6 and att <= 1e-4 and held <= 1e-8, (pos, att, held)


def test_the_one_step_error_is_third_order_in_the_step(recorded) -> None:
    """The linearisation is exact to first order: the exact ZOH (expm) of ``Hrom.linearise`` over
    h against the plant's RK4 over h, the position error shrinks by 8 (h^3) when h halves from 5
    to 2.5 ms: by >= 6 at the median of the records and > 4.5 at each (measured 7.8 and 5.3 at
    the least, where the error is 1e-9 m and rounding shows). An error in A or B would leave an
    h^2 term (ratio 4)."""
    mpc, model = recorded.mpc, recorded.loop.plant.model
    ratios = []
    for rec in recorded.records[::10]:
        e, v = mpc.selection(rec["stances"][0]), rec["res"].plan[0]
        a, b, c = model.linearise(rec["x"], e @ rec["v_lin"], rec["feet"][0])
        m = np.zeros((31, 31))
        m[:12, :12], m[:12, 12:30], m[:12, 30] = a, b @ e, c
        err = []
        for h in (0.005, 0.0025):
            zoh = expm(m * h)[:12]
            pred = zoh[:, :12] @ rec["x"] + zoh[:, 12:30] @ v + zoh[:, 30]
            err.append(np.abs(_plant_step(recorded, rec, v, h, 5) - pred)[:3].max())
        ratios.append(err[0] / err[1])
    assert np.median(ratios) >= 6.0 and min(ratios) > 4.5, ratios


# ----------------------------------------------------------------------------- the QP


def test_every_solve_satisfies_its_constraints(recorded) -> None:
    """Every recorded QP's solution (the plan's block rows) is within its rows and box to 1e-6
    (measured 6e-9); every applied input has each stance foot inside its exact friction cone
    and at least ``foot_force_min`` (1e-6 N), the swing feet exactly zero, each fan within its
    exact cone (1e-9 rad) and ``thruster_max_thrust``; the predicted chart roll and pitch stay
    within ``roll_bound`` and the pitch range (widened to the state where it starts outside)."""
    mpc, tol = recorded.mpc, 1e-6
    p, s = recorded.loop.params, mpc.settings
    r_ws, (lo_p, hi_p), rb = mpc.r_ws, mpc.pitch_range, s.roll_bound
    for rec in recorded.records:
        qp, res, x = rec["qp"], rec["res"], rec["x"]
        assert res.status == "solved" and res.fallback in ("", "active_set")  # ProxSuite, or DAQP exactly
        w = _block_inputs(mpc, res.plan)
        assert np.all(qp.C @ w >= qp.l - tol) and np.all(qp.C @ w <= qp.u + tol)
        assert np.all(w >= qp.lb - tol) and np.all(w <= qp.ub + tol)
        lam, thrust = res.u[:12].reshape(4, 3), res.u[12:].reshape(4, 3)
        for leg in range(4):
            if leg not in rec["stances"][0]:
                assert np.all(lam[leg] == 0.0)
                continue
            f = r_ws.T @ lam[leg]
            assert mpc.mu * f[2] >= math.hypot(f[0], f[1]) - tol and f[2] >= s.foot_force_min - tol
        angles = np.arctan2(np.hypot(thrust[:, 0], thrust[:, 1]), thrust[:, 2])
        assert np.all(angles <= p.thruster_deflection + 1e-9)
        assert np.all(np.linalg.norm(thrust, axis=1) <= p.thruster_max_thrust * (1 + 1e-12))
        roll, pitch = res.predicted[:, 3], res.predicted[:, 4]
        assert np.all(roll >= min(-rb, x[3]) - tol) and np.all(roll <= max(rb, x[3]) + tol)
        assert np.all(pitch >= min(lo_p, x[4]) - tol) and np.all(pitch <= max(hi_p, x[4]) + tol)


def _clarabel(qp) -> np.ndarray:
    """Clarabel's solution of the dense QpData: l <= C W <= u and the box as one nonnegative cone
    (A W + s = b, s >= 0), its tolerances 1e-12 (at 1e-10 W is off by 1e-5 N: the Hessian's
    least eigenvalue is r_force = 1e-3; at 1e-13 one QP in 50 ends "AlmostSolved", 0.01 N off)."""
    n = len(qp.g)
    lower, upper = qp.l > -1e19, qp.u < 1e19
    a = sps.csc_matrix(np.vstack([qp.C[upper], -qp.C[lower], np.eye(n), -np.eye(n)]))
    b = np.concatenate([qp.u[upper], -qp.l[lower], qp.ub, -qp.lb])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    cones = [clarabel.NonnegativeConeT(len(b))]
    sol = clarabel.DefaultSolver(sps.csc_matrix(np.triu(qp.H)), qp.g, a, b, cones, settings).solve()
    assert sol.status == clarabel.SolverStatus.Solved
    return np.array(sol.x)


def test_u0_is_the_qps_exact_solution(recorded) -> None:
    """On every fifth recorded QP, the first block's 18 inputs (N, the MPC's own variables: feet
    in S, fans in their frames) are Clarabel's (interior point) and DAQP's (dual active set,
    ``solve_exact``) solution of the same data to 1e-6 N (measured 2.8e-7 N and 6.4e-8 N)."""
    for rec in recorded.records[::5]:
        qp, w0 = rec["qp"], rec["res"].plan[0]
        assert qp.n_inputs == len(qp.g) == 2 * N_STEP and qp.A.shape[0] == 0
        np.testing.assert_allclose(_clarabel(qp)[:N_STEP], w0, rtol=0, atol=FORCE_TOL)
        data = {"H": qp.H, "g": qp.g, "C": qp.C, "l": qp.l, "u": qp.u, "l_box": qp.lb, "u_box": qp.ub}
        x, status, _ = solve_exact(data)
        assert status == "solved"
        np.testing.assert_allclose(x[:N_STEP], w0, rtol=0, atol=FORCE_TOL)


def test_u0_is_quadprogs_solution(recorded) -> None:
    """quadprog (Goldfarb-Idnani; min 1/2 W'GW - a'W s.t. C'W >= b) on every recorded QP: the
    first block to 1e-6 N (measured 6.4e-8 N)."""
    quadprog = pytest.importorskip("quadprog")
    for rec in recorded.records:
        qp, n = rec["qp"], len(rec["qp"].g)
        lower, upper = qp.l > -1e19, qp.u < 1e19
        rows = np.vstack([-qp.C[upper], qp.C[lower], np.eye(n), -np.eye(n)])
        rhs = np.concatenate([-qp.u[upper], qp.l[lower], qp.lb, -qp.ub])
        w = quadprog.solve_qp(qp.H, -qp.g, rows.T, rhs, 0)[0]
        np.testing.assert_allclose(w[:N_STEP], rec["res"].plan[0], rtol=0, atol=FORCE_TOL)


@pytest.mark.parametrize(("eps", "tol"), [(1e-10, FORCE_TOL), (1e-8, 2e-5)])
def test_the_sparse_form_gives_the_dense_u0(recorded, eps: float, tol: float) -> None:
    """On every tenth recorded state, a new sparse MPC and a new dense one (each from its first
    solve: the same linearisation input and terminal cost) apply the same u to ``tol``: at
    ``eps_abs`` 1e-10 to 1e-6 N (measured 5e-8); at the default 1e-8 the sparse form is off by up
    to 7.4e-6 N (its dual residual over the least curvature, r_force = 1e-3: ~1e-5 N), the dense
    one by 6e-8 N."""
    for rec in recorded.records[::10]:
        sparse = _fresh(recorded, HromMpcSettings(qp_form="sparse", eps_abs=eps))
        dense = _fresh(recorded, HromMpcSettings(eps_abs=eps))
        a = sparse.solve(rec["x"], rec["refs"], rec["stances"], rec["feet"])
        b = dense.solve(rec["x"], rec["refs"], rec["stances"], rec["feet"])
        assert a.status == b.status == "solved"
        assert sparse.qp().A.shape == (60, 96)
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=tol)


def test_the_sparse_form_along_the_run_is_the_dense(recorded) -> None:
    """The sparse MPC fed the run's states in order (updates, warm starts) applies the dense
    run's u to 1e-5 N: Gamma's block triangle is stored with its zeros, so its pattern does not
    change when the body moves (ProxSuite's sparse update ignores an A of another pattern: before,
    1464 nonzeros at rest and 2004 after, 4.1 N apart at step 1 and 62 N over the 2.5 s)."""
    sparse = _fresh(recorded, HromMpcSettings(qp_form="sparse"))
    for rec in recorded.records[:20]:
        res = sparse.solve(rec["x"], rec["refs"], rec["stances"], rec["feet"])
        np.testing.assert_allclose(res.u, rec["res"].u, rtol=0, atol=1e-5)


# ----------------------------------------------------------------------------- the closed loop


def _replay(run, push: bool = True) -> dict[str, float]:
    """Each logged row re-integrated to the next by ``NumericHrom`` (Newton-Euler, body ZYX angles,
    body parameters): the logged foot forces (S, to world) at the logged footholds, the logged
    world fan forces turned back into the fan frames at the logged pose and held there, and the
    scenario's push (if ``push``) at the COM, RK4 with the plant's steps; the largest difference
    to the next row (m, rotation matrix entries, m/s, rad/s)."""
    log, s = run.log, run.scenario
    p, r_ws, n = s.husky_params(), slope_rotation(s.slope), len(log["t"]) - 1
    model = NumericHrom(p)

    def cols(names, rows=slice(0, n)):
        return np.column_stack([log[c][rows] for c in names])

    def pose(rows):
        euler = cols(("roll", "pitch", "yaw"), rows)
        return np.hstack([cols(("p_x", "p_y", "p_z"), rows), euler]), body_rotation(
            euler
        ) @ euler_rate_matrix(euler)

    q, rate_map = pose(slice(0, n))
    rates = np.linalg.solve(rate_map, cols(("omega_x", "omega_y", "omega_z"))[..., None])[..., 0]
    x = np.hstack([q, cols(("v_x", "v_y", "v_z")), rates])
    lam = np.hstack([cols([f"f_{leg}_{a}" for a in "xyz"]) @ r_ws.T for leg in wair.LEGS])
    forces = np.stack([cols([f"thrust_{leg}_{a}" for a in "xyz"]) for leg in wair.LEGS], axis=1)
    t_fan = np.einsum("nkji,nkj->nki", model.fan_rotations(q), forces).reshape(n, 12)
    u, feet = np.hstack([lam, t_fan]), cols([f"foot_{leg}_{a}" for leg in wair.LEGS for a in "xyz"])
    extra = np.zeros((n, 12))
    for k in range(n):
        if push and s.push(k) is not None:
            extra[k, 6:9] = r_ws @ s.push(k) / p.mass
    x1 = rk4_first_order(
        lambda y: model.foothold_state_derivative(y, u, feet) + extra, x, s.dt / s.substeps, s.substeps
    )
    q1, rate_map1 = pose(slice(1, n + 1))
    omega = np.einsum("nij,nj->ni", body_rotation(x1[:, 3:6]) @ euler_rate_matrix(x1[:, 3:6]), x1[:, 9:12])
    return {
        "position": np.abs(x1[:, :3] - q1[:, :3]).max(),
        "rotation": np.abs(body_rotation(x1[:, 3:6]) - body_rotation(q1[:, 3:6])).max(),
        "velocity": np.abs(x1[:, 6:9] - cols(("v_x", "v_y", "v_z"), slice(1, n + 1))).max(),
        "omega": np.abs(omega - cols(("omega_x", "omega_y", "omega_z"), slice(1, n + 1))).max(),
    }


@pytest.mark.parametrize("name", ["climb", "pushed"])
def test_the_log_reintegrates(request, name: str) -> None:
    """Every row of the 10 s climb, without and with the 20 N lateral push, re-integrated from the
    log alone by the independent Newton-Euler model lands on the next row: positions 1e-9 m,
    rotation 1e-9, velocity 1e-9 m/s, angular velocity 1e-8 rad/s (measured 1e-13 m, 4e-12,
    5e-12 m/s, 2e-10 rad/s; the VLIP log re-integrates to 1e-9). Leaving the push out of the
    replay misses by 0.1 mm: it is in the plant, where the scenario says."""
    run = request.getfixturevalue(name)
    err = _replay(run)
    assert err["position"] <= 1e-9 and err["rotation"] <= 1e-9, err
    assert err["velocity"] <= 1e-9 and err["omega"] <= 1e-8, err
    if name == "pushed":
        assert _replay(run, push=False)["position"] > 1e-4


def _mean_total_thrust(run) -> float:
    """Mean over the rows of the sum of the four fans' thrust magnitudes, N."""
    return float(np.mean(sum(run.log[f"thrust_{leg}_norm"] for leg in wair.LEGS)))


def test_the_climb_takes_the_grounds_help(recorded, climb, vlip_climb) -> None:
    """The paper's climb (40 deg, mu 0.5, 10 s, 20 degree vanes, 30 N fans) succeeds, every QP
    solved (by ProxSuite, but for at most 1 % by the exact DAQP rescue), on 1.17 times the
    statics' least total thrust in the MPC's pitch range (40.1 N against 34.4 N, with the feet
    using 90 % of mu; bound 1.3) and 1.86 times less than the VLIP stack (74.5 N; bound 1.5).
    Not 2.5 times less: the least thrust that holds the robot on this slope at all is above
    74.5 / 2.5 = 29.8 N."""
    s = climb.summary
    assert s["success"] and s["completed"], s["failure"]
    assert set(climb.log["status"]) == {"solved"} and set(climb.log["fallback"]) <= {"", "active_set"}
    assert np.mean(climb.log["fallback"] == "active_set") <= 0.01
    least = recorded.loop.static_minimum  # the same robot, slope, mu and pitch range
    mpc, vlip = _mean_total_thrust(climb), _mean_total_thrust(vlip_climb)
    assert least == pytest.approx(34.43, abs=0.01)
    assert least <= mpc <= 1.3 * least
    assert vlip >= 1.5 * mpc
    assert least > vlip / 2.5


def test_a_lateral_push_is_rejected(climb, pushed, vlip_climb, vlip_pushed) -> None:
    """20 N lateral for 0.1 s at 3 s (2 N s on 8 kg): the climb succeeds; the lateral offset peaks
    at 5.0 mm (bound 30 mm), twice the unpushed run's sway (2.4 mm: the diagonal gait's moments,
    which the MPC's lateral and roll weights hold to that and to 0.9 deg of roll), and from 1 s
    after the push the push's own trace (pushed minus unpushed run) is below 0.2 mm (measured
    0.01 mm). The VLIP stack holds the plane to 1e-12 m without a push; under the same push it
    peaks higher (9.1 mm) and is back on the plane (< 0.05 mm) within the same second."""
    t, y = pushed.log["t"], np.abs(pushed.log["com_s_y"])
    after = t >= PUSH.push_time + PUSH.push_duration + 1.0
    assert pushed.summary["success"], pushed.summary["failure"]
    sway = np.abs(climb.log["com_s_y"])[climb.log["t"] >= 1.0]
    assert sway.max() < 5e-3 and np.abs(climb.log["roll"]).max() < math.radians(2.0)
    assert 1.5 * sway.max() < y.max() < 0.03
    assert np.abs(pushed.log["com_s_y"] - climb.log["com_s_y"])[after].max() < 2e-4
    assert np.abs(vlip_climb.log["com_s_y"]).max() < 1e-9
    y_vlip = np.abs(vlip_pushed.log["com_s_y"])
    assert vlip_pushed.summary["success"] and y_vlip.max() > y.max()
    assert y_vlip[after].max() < 5e-5


# ----------------------------------------------------------------------------- refusals


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("q_position", (1e6, -1.0, 1e6)),
        ("q_rate", (10.0, 10.0)),
        ("r_force", -1e-3),
        ("r_thrust", 0.0),
        ("w_thrust", -10.0),
        ("qp_form", "banded"),
        ("terminal", "none"),
        ("input_blocks", ()),
        ("input_blocks", (1, 0)),
        ("input_blocks", (1.0, 4)),
        ("input_blocks", (True, 4)),
        ("foot_force_min", 200.0),
        ("foot_force_min", 250.0),
        ("foot_force_min", -1.0),
        ("pitch_target", math.pi / 2),
        ("pitch_target", -2.0),
        ("pitch_target", math.nan),
        ("roll_bound", math.pi / 2),
        ("eps_abs", 0.0),
        ("max_iter", 0),
    ],
)
def test_bad_settings_are_refused(field: str, value) -> None:
    """A ValueError naming the field (foot_force_min >= foot_force_max names both)."""
    with pytest.raises(ValueError, match=field):
        HromMpcSettings(**{field: value})


def test_a_state_the_model_cannot_predict_falls_back(recorded) -> None:
    """At the chart's Euler singularity (pitch pi/2 from the slope-aligned pose) there is no model:
    status "singular" (before, ProxSuite and DAQP spent 7.6 s on the ill-posed QP); with a speed of
    1e200 m/s the prediction overflows: "overflow" (or "not_finite" where the generated
    linearisation refuses the point). A finite fallback input, no exception, no NumPy warning."""
    import warnings

    mpc, rec = _fresh(recorded), recorded.records[40]
    args = (rec["refs"], rec["stances"], rec["feet"])
    assert mpc.solve(rec["x"], *args).success
    for index, value in ((4, 0.5 * math.pi), (6, 1e200)):
        bad = rec["x"].copy()
        bad[index] = value
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            res = mpc.solve(bad, *args)
        expected = ("singular",) if index == 4 else ("overflow", "not_finite")
        assert res.status in expected and res.fallback == "plan"
        assert np.isfinite(res.u).all()


def test_a_non_finite_state_falls_back(recorded) -> None:
    """No QP before the first solve (RuntimeError from ``qp``). A NaN in the state or an inf in
    the reference: status "not_finite", no exception, no NaN in u: the last plan's next input
    for the rest of the horizon ("plan", into the fans' exact cones: 1e-6 N), then the last
    input held ("hold"); NaN plan and prediction."""
    mpc, rec = _fresh(recorded), recorded.records[40]
    with pytest.raises(RuntimeError, match="no QP yet"):
        mpc.qp()
    bad = rec["x"].copy()
    bad[4] = math.nan
    args = (rec["refs"], rec["stances"], rec["feet"])
    first = mpc.solve(bad, *args)
    assert (first.status, first.fallback, first.iterations) == ("not_finite", "hold", 0)
    assert np.isfinite(first.u).all() and np.isnan(first.plan).all() and np.isnan(first.predicted).all()
    good = mpc.solve(rec["x"], *args)
    assert good.success
    e = mpc.selection(rec["stances"][0])
    for k in range(1, mpc.horizon):
        res = mpc.solve(bad, *args)
        assert (res.status, res.fallback) == ("not_finite", "plan")
        np.testing.assert_allclose(res.u, e @ good.plan[k], rtol=0, atol=FORCE_TOL)
    refs = rec["refs"].copy()
    refs[-1, 0] = math.inf
    held = mpc.solve(rec["x"], refs, rec["stances"], rec["feet"])
    assert (held.status, held.fallback) == ("not_finite", "hold") and np.isfinite(held.u).all()
    np.testing.assert_allclose(held.u, res.u, rtol=0, atol=0)
