"""DAQP compiled (third_party/daqp, ``qp_solver="daqp"`` of the compiled steps, ``wair_daqp`` of
``compiled/wair_mpc.h``): the same answers as the Python ``daqp`` (the exact rescue's solve,
``wair.control.qp.solve_exact``) on the same QPs, to 1e-9 N; the ProxSuite path's within ProxSuite's
tolerance, with the same statuses and fallbacks on recorded and hostile sequences; DAQP's exit flags
under the names of ``wair.control.qp``.

Tolerances: DAQP's active-set answer is exact to rounding (measured 2e-11 N from the Python solve of
the HROM QP, 1e-14 N on the VLIP's); ProxSuite's is within its eps_abs (the HROM MPC's 1e-8: 1.3e-7 N
at worst on u, measured; the VLIP MPC's 1e-9: 2.4e-10 N).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_hrom_mpc_compiled import (
    TIGHT,
    U_TOL,
    U_TOL_DEFAULT,
    _assert_equal,
    _hostile,
    _record,
    _replay,
    _twin,
)
from test_mpc_compiled import _hostile as _vlip_hostile
from test_mpc_compiled import _replayed, replay  # noqa: F401 (replay: the C program, a fixture)

import wair
from wair.control import _mpc
from wair.control.hrom_mpc_config import HromMpcSettings
from wair.control.mpc import Mpc
from wair.control.mpc_config import MpcConfig
from wair.control.qp import solve_exact

EXACT_TOL = 1e-9  # N: DAQP compiled against DAQP through Python, the same QP


def _exact(d, eps: float) -> tuple[np.ndarray, str, int]:
    """The Python DAQP solve of the QpData ``d``."""
    data = {
        "H": d.H,
        "g": d.g,
        "A": None,
        "b": None,
        "C": d.C,
        "l": d.l,
        "u": d.u,
        "l_box": d.lb,
        "u_box": d.ub,
    }
    return solve_exact(data, eps)


def _first_answer(results: list) -> list:
    """``results`` with the rescue's fallback "active_set" as "": what DAQP answers as the solver."""
    return [dataclasses.replace(r, fallback="") if r.fallback == "active_set" else r for r in results]


@pytest.fixture(scope="module")
def climb():
    return _record(3.0, HromMpcSettings())


@pytest.fixture(scope="module")
def climb_tight():
    return _record(3.0, HromMpcSettings(eps_abs=TIGHT))


@pytest.fixture(scope="module")
def vlip_run():
    run = wair.simulate()
    sc, log = run.scenario, run.log
    steps = [
        (np.array([log["x"][k], log["xdot"][k]]), sc.reference_window(k), float(log["x_cop"][k]))
        for k in range(len(log["t"]))
    ]
    return wair.Vlip(), steps


def test_hrom_step_is_the_exact_solve_and_proxsuites_within_its_tolerance(climb):
    loop, steps = climb
    daqp = _twin(loop, qp_solver="daqp")
    got = []
    for x, refs, stances, feet, _ in steps:
        got.append(daqp.solve(x, refs, stances, feet))
        w, status, _ = _exact(daqp.qp(), daqp.settings.eps_abs)
        assert status == got[-1].status == "solved"
        np.testing.assert_allclose(got[-1].plan[0], w[:18], rtol=0, atol=EXACT_TOL)
    errors = []
    for k, (a, b) in enumerate(zip(_first_answer([s[-1] for s in steps]), got, strict=True)):
        assert (a.status, a.fallback) == (b.status, b.fallback), k
        errors.append(np.abs(a.u - b.u).max())
        # ProxSuite's answer within its eps_abs 1e-8: u to 2e-7 N, the held block's inputs (less
        # determined) to 1e-6 N (measured: 1.3e-7 and 2.4e-7)
        assert errors[-1] <= U_TOL_DEFAULT, k
        np.testing.assert_allclose(b.plan, a.plan, rtol=0, atol=1e-6, err_msg=str(k))
    assert np.median(errors) < 1e-8
    assert np.median([r.iterations for r in got]) <= 3  # warm: the last step's working set


def test_hrom_step_on_hostile_inputs_as_the_proxsuite_path(climb_tight):
    loop, steps = climb_tight
    seq = _hostile(steps)
    expected = _first_answer(_replay(_twin(loop, engine="compiled"), seq))
    got = _replay(_twin(loop, qp_solver="daqp"), seq)
    assert {"not_finite", "singular"} <= {r.status for r in got}
    assert {"plan", "hold"} <= {r.fallback for r in got}
    _assert_equal(expected, got, U_TOL)


def test_hrom_daqp_needs_no_rescue_and_resets(climb_tight):
    """With one ProxSuite iteration the ProxSuite path needs DAQP's rescue ("active_set"); the DAQP
    path ignores ProxSuite's budget and answers alike; after a reset it starts cold, alike."""
    loop, steps = climb_tight
    rescued = _replay(_twin(loop, max_iter=1), steps[:30])
    assert {r.fallback for r in rescued} == {"active_set"}
    daqp = _twin(loop, max_iter=1, qp_solver="daqp")
    got = _replay(daqp, steps[:30])
    assert {r.fallback for r in got} == {""}
    for a, b in zip(rescued, got, strict=True):
        assert a.status == b.status and np.abs(a.u - b.u).max() <= U_TOL
    daqp.reset()
    again = _replay(daqp, steps[:30])
    assert all(np.array_equal(a.u, b.u) for a, b in zip(got, again, strict=True))


def test_vlip_step_is_the_exact_solve_and_proxsuites(vlip_run):
    vlip, steps = vlip_run
    prox, daqp = Mpc(vlip), Mpc(vlip, qp_solver="daqp")
    for k, s in enumerate(steps):
        a, b = prox.solve(*s), daqp.solve(*s)
        x, status, _ = _exact(daqp.qp(), daqp.config.eps_abs)
        assert (
            (a.status, a.fallback, a.relinearised)
            == (b.status, b.fallback, b.relinearised)
            == (status, "", a.relinearised)
        ), k
        np.testing.assert_allclose(b.u0, x[:2], rtol=0, atol=EXACT_TOL, err_msg=str(k))
        np.testing.assert_allclose(b.u0, a.u0, rtol=0, atol=EXACT_TOL, err_msg=str(k))


@pytest.mark.parametrize("horizon", [5, 12])
def test_vlip_step_on_hostile_inputs_as_the_reference(vlip, horizon):
    """The reference (ProxSuite, the Python DAQP rescue where it fails: "active_set", or "unsolved"
    where that fails too) and the DAQP step: the same statuses and forces; where the reference needed
    its rescue DAQP answered first, and where the rescue failed DAQP names its own failure (the 1e200 m
    states: "primal_infeasible", as the Python DAQP finds)."""
    steps = _vlip_hostile(horizon)
    ref, daqp = Mpc(vlip, engine="python", horizon=horizon), Mpc(vlip, horizon=horizon, qp_solver="daqp")
    unsolved = 0
    for k, s in enumerate(steps):
        a, b = ref.solve(*s), daqp.solve(*s)
        fallback = "" if a.fallback == "active_set" else a.fallback
        if a.status == "unsolved":
            unsolved += 1
            assert b.status == _exact(ref.qp(), ref.config.eps_abs)[1] == "primal_infeasible", k
        else:
            assert a.status == b.status, k
        assert (fallback, a.relinearised) == (b.fallback, b.relinearised), k
        np.testing.assert_allclose(b.u0, a.u0, rtol=0, atol=1e-8, err_msg=str(k))  # ProxSuite's eps 1e-9
    assert unsolved >= 5


@pytest.fixture(scope="module")
def vlip():
    return wair.Vlip()


_TWO = {"H": np.eye(2), "g": np.zeros(2), "C": None, "l": None, "u": None}
_STATUS_CASES = {
    "primal_infeasible": _TWO | {"C": np.array([[1.0, 0.0], [1.0, 0.0]]), "l": np.array([1.0, -np.inf]),
                                "u": np.array([np.inf, 0.0])},
    "nonconvex": _TWO | {"H": np.diag([1.0, -1.0])},
    "dual_infeasible": _TWO | {"H": np.zeros((2, 2)), "g": np.array([1.0, 0.0])},
}  # fmt: skip


@pytest.mark.parametrize("expected", list(_STATUS_CASES))
def test_daqp_statuses_are_the_python_solves(expected):
    case = _STATUS_CASES[expected]
    box = (
        (np.full(2, -1e30), np.full(2, 1e30))
        if expected == "dual_infeasible"
        else (np.full(2, -1.0), np.ones(2))
    )
    data = case | {"A": None, "b": None, "l_box": box[0], "u_box": box[1]}
    _, status, _ = solve_exact(data, 1e-9)
    qp = _mpc.DaqpQp(2, 0 if case["C"] is None else len(case["C"]), 1e-9)
    assert status == expected
    assert qp.solve(case["H"], case["g"], case["C"], case["l"], case["u"], *box)[0] == expected
    # then a solvable QP on the same workspace (every part given): it starts cold and solves
    rows = None if case["C"] is None else np.full(len(case["C"]), np.inf)
    assert qp.solve(np.eye(2), np.ones(2), case["C"], -rows if rows is not None else None, rows,
                    -np.ones(2), np.ones(2))[0] == "solved"  # fmt: skip
    np.testing.assert_array_equal(qp.x(), [-1.0, -1.0])


def test_daqp_warm_and_cold_agree_on_the_recorded_qps(climb):
    loop, steps = climb
    mpc = _twin(loop)
    qps = []
    for x, refs, stances, feet, _ in steps[:100]:
        mpc.solve(x, refs, stances, feet)
        qps.append(mpc.qp())
    d0 = qps[0]
    warm, cold = _mpc.DaqpQp(len(d0.g), len(d0.C), 1e-8), _mpc.DaqpQp(len(d0.g), len(d0.C), 1e-8)
    iterations = []
    for d in qps:
        for qp in (warm, cold):
            cold.forget()
            assert qp.solve(d.H, d.g, d.C, d.l, d.u, d.lb, d.ub)[0] == "solved"
        np.testing.assert_allclose(warm.x(), cold.x(), rtol=0, atol=EXACT_TOL)
        iterations.append(warm.solve(None, d.g, None, None, None, None, None)[1])
        np.testing.assert_allclose(warm.x(), cold.x(), rtol=0, atol=EXACT_TOL)
    assert max(iterations) <= 1  # the same QP again, warm: its optimum's working set at once


def test_bad_arguments_and_settings_are_refused():
    with pytest.raises(ValueError, match="DaqpQp"):
        _mpc.DaqpQp(0, 1, 1e-9)
    with pytest.raises(ValueError, match="size"):
        _mpc.DaqpQp(2, 0, 1e-9).solve(np.eye(3), np.zeros(2), None, None, None, -np.ones(2), np.ones(2))
    assert _mpc.DaqpQp(2, 0, 1e-9).solve(None, np.zeros(2), None, None, None, None, None)[0] == "unknown"
    for make in (lambda: HromMpcSettings(qp_solver="osqp"), lambda: MpcConfig(qp_solver="osqp"),
                 lambda: HromMpcSettings(engine="python", qp_solver="daqp"),
                 lambda: MpcConfig(engine="python", qp_solver="daqp")):  # fmt: skip
        with pytest.raises(ValueError, match="qp_solver"):
            make()
    assert dataclasses.replace(MpcConfig(), qp_solver="daqp").compiled()[-3:-1] == (1, 1e-9)


def test_a_c_program_with_daqp_replays_the_python_step(vlip_run, replay, tmp_path):  # noqa: F811
    """The C99 replay (wair_mpc.h's C API only) with qp_solver DAQP gives what the compiled DAQP step
    gives through Python, to the bit, on the recorded run and the hostile sequence."""
    vlip, steps = vlip_run
    for seq in (steps[:300], _vlip_hostile(5)):
        mpc = Mpc(vlip, qp_solver="daqp", active_set_rescue=False)
        got = [mpc.solve(*s) for s in seq]
        rows = _replayed(replay, tmp_path, mpc, seq)
        for k, (row, res) in enumerate(zip(rows, got, strict=True)):
            fallback = "" if row[1] == "-" else row[1]
            assert (row[0], fallback, int(row[2])) == (res.status, res.fallback, res.iterations), k
            np.testing.assert_array_equal([float(v) for v in row[4:6]], res.u0, err_msg=str(k))
