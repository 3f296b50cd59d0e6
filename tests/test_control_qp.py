"""ProxSuite once (wair.control.qp): settings, the status vocabulary, warm -> cold retry, the exact
rescue; and the same policy compiled (CompiledQp) against ProxQp."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sps
from proxsuite import proxqp

from wair.control.contact import ForceDistribution, ThrustAllocator
from wair.control.qp import STATUSES, CompiledQp, ProxQp, QpSettings, solve_exact

quadprog = pytest.importorskip("quadprog")


def _box_qp(seed: int = 0, n: int = 6):
    """A strictly convex QP with inequality rows and a box, some of them active at the optimum."""
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, n))
    h = m @ m.T + 0.1 * np.eye(n)
    g = rng.normal(scale=10.0, size=n)
    c = rng.normal(size=(n, n))
    return h, g, c, np.full(n, -np.inf), np.ones(n), -np.ones(n), np.ones(n)


def _quadprog(h, g, c, u, lb, ub, a=None, b=None):
    n = len(g)
    rows = [-c, np.eye(n), -np.eye(n)]
    rhs = [-u, lb, -ub]
    meq = 0
    if a is not None:
        rows.insert(0, a)
        rhs.insert(0, b)
        meq = len(b)
    return quadprog.solve_qp(h, -g, np.vstack(rows).T, np.concatenate(rhs), meq)[0]


def test_statuses_are_one_vocabulary():
    assert "solved" in STATUSES and "max_iter" in STATUSES
    assert not any(s.startswith("PROXQP") for s in STATUSES)
    d = ForceDistribution(0.5).solve(
        np.array([[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]), np.array([1.0, 0.0, 20.0]), 0.0
    )
    assert d.status == "solved"
    b = np.hstack([np.eye(6), np.eye(6)])
    a = ThrustAllocator(20.0).solve(b, np.array([60.0, 0.0, 0.0, 0.0, 0.0, 0.0]), fast_path=False)
    assert a.status == "solved"


def test_solves_and_warm_starts():
    h, g, c, lo, hi, lb, ub = _box_qp()
    qp = ProxQp(6, 0, 6, QpSettings(), box=True)
    qp.init(h, g, None, None, c, lo, hi, lb, ub)
    assert qp.solve() == "solved" and not qp.exact
    np.testing.assert_allclose(qp.x, _quadprog(h, g, c, hi, lb, ub), atol=1e-7)
    first = qp.iterations
    qp.update(g=g * 1.001)
    assert qp.solve() == "solved"
    assert qp.iterations <= first  # warm-started from the previous solution


@pytest.mark.parametrize("sparse", [False, True])
def test_a_failed_warm_solve_is_repeated_cold(sparse):
    """warm_max_iter too small for the warm attempt: the cold retry (full budget, penalties reset:
    without the reset it failed too) solves it."""
    h, g, c, lo, hi, lb, ub = _box_qp(1)
    if sparse:  # the box as rows
        qp = ProxQp(6, 0, 12, QpSettings(max_iter=1000, warm_max_iter=1, rescue=False), sparse=True)
        rows = sps.csc_matrix(np.vstack([c, np.eye(6)]))
        qp.init(sps.csc_matrix(h), g, None, None, rows, np.concatenate([lo, lb]), np.concatenate([hi, ub]))
    else:
        qp = ProxQp(6, 0, 6, QpSettings(max_iter=1000, warm_max_iter=1, rescue=False), box=True)
        qp.init(h, g, None, None, c, lo, hi, lb, ub)
    assert qp.solve() == "solved"
    qp.update(g=-3.0 * g)  # far away: one warm iteration does not get there
    assert qp.solve() == "solved" and not qp.exact
    assert qp.iterations > 1
    np.testing.assert_allclose(qp.x, _quadprog(h, -3.0 * g, c, hi, lb, ub), atol=1e-7)


def test_rescue_is_exact_where_proxsuite_gives_up():
    h, g, c, lo, hi, lb, ub = _box_qp(2)
    want = _quadprog(h, g, c, hi, lb, ub)
    off = ProxQp(6, 0, 6, QpSettings(max_iter=1, max_iter_in=1, rescue=False), box=True)
    off.init(h, g, None, None, c, lo, hi, lb, ub)
    assert off.solve() == "max_iter"
    on = ProxQp(6, 0, 6, QpSettings(max_iter=1, max_iter_in=1), box=True)
    on.init(h, g, None, None, c, lo, hi, lb, ub)
    assert on.solve() == "solved" and on.exact
    np.testing.assert_allclose(on.x, want, atol=1e-9)
    on.update(g=g + 1.0)  # the rescue sees the updated data
    assert on.solve() == "solved" and on.exact
    np.testing.assert_allclose(on.x, _quadprog(h, g + 1.0, c, hi, lb, ub), atol=1e-9)


def test_rescue_with_equalities_and_sparse_matrices():
    h, g, c, lo, hi, lb, ub = _box_qp(3)
    a = np.ones((1, 6))
    b = np.array([0.5])
    qp = ProxQp(6, 1, 6, QpSettings(max_iter=1, max_iter_in=1), sparse=True)
    qp.init(sps.csc_matrix(h), g, sps.csc_matrix(a), b, sps.csc_matrix(c), lo, hi)
    assert qp.solve() == "solved" and qp.exact
    np.testing.assert_allclose(
        qp.x, _quadprog(h, g, c, hi, np.full(6, -1e9), np.full(6, 1e9), a, b), atol=1e-9
    )


def test_solve_exact_reports_infeasible_data():
    h, g, *_ = _box_qp(4)
    x, status, _ = solve_exact({"H": h, "g": g, "l_box": np.ones(6), "u_box": -np.ones(6)})
    assert status == "primal_infeasible"
    x, status, _ = solve_exact({"H": h, "g": g})  # unconstrained
    assert status == "solved"
    np.testing.assert_allclose(x, np.linalg.solve(h, -g), rtol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"extra": {"no_such_setting": 1}}, "no setting"), ({"extra": {"initial_guess": 0}}, "initial_guess"),
     ({"cold_guess": "hot"}, "cold_guess"), ({"eps_abs": 0.0}, "eps_abs"), ({"extra": [1]}, "dict")],
)  # fmt: skip
def test_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        QpSettings(**kwargs)


def test_settings_are_frozen():
    s = QpSettings(extra={"verbose": False})
    with pytest.raises(TypeError):
        s.extra["verbose"] = True


def test_solution_views_stay_live():
    """ProxQp keeps one view of ProxSuite's x and z: their storage must not move between solves."""
    h, g, c, lo, hi, lb, ub = _box_qp(5)
    qp = ProxQp(6, 0, 6, QpSettings(), box=True)
    qp.init(h, g, None, None, c, lo, hi, lb, ub)
    for k in range(4):
        qp.update(g=g * (1 + k))
        qp.solve()
        assert np.shares_memory(qp.x, qp._qp.results.x)
        np.testing.assert_array_equal(qp.x, qp._qp.results.x)
    with pytest.raises(RuntimeError, match="rescue"):
        ProxQp(6, 0, 6, QpSettings(rescue=False), box=True).solve_exact()


def test_certificate_rejects_a_wrong_sign():
    """A multiplier of the wrong sign on a one-sided row is no optimum, whatever ProxSuite says."""
    for seed in range(50):  # a QP with an active row of C x <= u (lower bound -inf)
        h, g, c, lo, hi, lb, ub = _box_qp(seed)
        qp = ProxQp(6, 0, 6, QpSettings(rescue=False), box=True)
        qp.init(h, g, None, None, c, lo, hi, lb, ub)
        assert qp.solve() == "solved" and qp._certificate.holds()
        z = qp._qp.results.z  # the same storage the certificate reads
        active = int(np.argmax(z[:6]))
        if z[active] > 1e-3:
            break
    assert z[active] > 1e-3
    z[active] = -z[active]
    assert not qp._certificate.holds()


# ---------------------------------------------------------------------------------- CompiledQp
def _sequence(qp, h, g, c, lo, hi, lb, ub) -> list:
    """(status, iterations, exact, x) of a warm-started sequence: init, then g, H and the rows change."""
    out = []
    qp.init(h, g, None, None, c, lo, hi, lb, ub)
    for k in range(6):
        if k:
            qp.update(
                H=h + 0.1 * k * np.eye(6), g=g * (1 + 0.3 * k), C=c * (1 + 0.01 * k), u=hi * (1 + 0.1 * k)
            )
        out.append((qp.solve(), qp.iterations, qp.exact, np.array(qp.x)))
    return out


@pytest.mark.parametrize(
    "settings",
    [QpSettings(), QpSettings(max_iter=1, max_iter_in=1),
     QpSettings(max_iter=1000, warm_max_iter=1, rescue=False),
     QpSettings(duality_gap_rel=1e-12, cold_guess="none", extra={"default_mu_in": 1e-2})],
)  # fmt: skip
def test_compiled_qp_is_proxqp(settings):
    """The same statuses, iterations, rescues and solutions (to rounding) as ProxQp, and exact ones."""
    for seed in range(4):
        data = h, g, c, lo, hi, lb, ub = _box_qp(seed)
        want = _sequence(ProxQp(6, 0, 6, settings, box=True), *data)
        got = _sequence(CompiledQp(6, 0, 6, settings, box=True), *data)
        for (s1, i1, e1, x1), (s2, i2, e2, x2) in zip(want, got, strict=True):
            assert (s2, i2, e2) == (s1, i1, e1)
            np.testing.assert_allclose(x2, x1, rtol=0, atol=1e-9)
        assert got[0][0] == "solved"
        np.testing.assert_allclose(got[0][3], _quadprog(h, g, c, hi, lb, ub), atol=1e-7)


def test_compiled_qp_with_equalities_and_its_certificate():
    h, g, c, lo, hi, lb, ub = _box_qp(3)
    a, b = np.ones((1, 6)), np.array([0.5])
    qp = CompiledQp(6, 1, 6, QpSettings(), box=True)
    qp.init(h, g, a, b, c, lo, hi, lb, ub)
    assert qp.solve() == "solved" and not qp.exact
    np.testing.assert_allclose(qp.x, _quadprog(h, g, c, hi, lb, ub, a, b), atol=1e-7)
    # ProxSuite stopping early (a loose tolerance, large penalties) says solved; the certificates do not
    loose = QpSettings(eps_abs=1.0, rescue=False, extra={"default_mu_in": 1.0, "default_rho": 1.0})
    for seed, want in ((0, "uncertified"), (1, "uncertified"), (2, "solved")):
        h, g, c, lo, hi, lb, ub = _box_qp(seed)
        for cls in (ProxQp, CompiledQp):
            q = cls(6, 0, 6, loose, box=True)
            q.init(h, 100.0 * g, None, None, c, lo, hi, lb, ub)
            assert q.solve() == want, (cls.__name__, seed)


def test_compiled_qp_update_b_is_update_of_b_and_a_bad_b_is_refused():
    """``update_b`` (the force distribution's hot path) solves what ``update(b=...)`` solves, bit for
    bit, and a ``b`` of the wrong shape is a ValueError through either (not a crash)."""
    h, g, c, lo, hi, lb, ub = _box_qp(3)
    a = np.ones((1, 6))
    qps = [CompiledQp(6, 1, 6, QpSettings(), box=True) for _ in range(2)]
    for qp in qps:
        qp.init(h, g, a, np.array([0.5]), c, lo, hi, lb, ub)
        qp.solve()
    for b in (0.25, -0.75, 1.5):
        qps[0].update(b=np.array([b]))
        qps[1].update_b(np.array([b]))
        assert qps[0].solve() == qps[1].solve() == "solved"
        assert qps[0].x.tobytes() == qps[1].x.tobytes()
    for update in (lambda b: qps[0].update(b=b), qps[1].update_b):
        with pytest.raises(ValueError):
            update(np.zeros(3))


def test_compiled_qp_keeps_one_read_only_view():
    h, g, c, lo, hi, lb, ub = _box_qp(5)
    qp = CompiledQp(6, 0, 6, QpSettings(rescue=False), box=True)
    qp.init(h, g, None, None, c, lo, hi, lb, ub)
    view = qp.x
    for k in range(3):
        qp.update(g=g * (1 + k))
        assert qp.solve() == "solved" and qp.x is view
        np.testing.assert_allclose(view, _quadprog(h, g * (1 + k), c, hi, lb, ub), atol=1e-7)
    assert not view.flags.writeable
    with pytest.raises(RuntimeError, match="CompiledQp.solve_exact"):
        qp.solve_exact()


@pytest.mark.parametrize(
    ("make", "match"),
    [(lambda: CompiledQp(6, 0, 6, QpSettings(), sparse=True), "sparse"),
     (lambda: CompiledQp(6, 0, 6, QpSettings(extra={"max_iter_in": 2.5})), "max_iter_in"),
     (lambda: CompiledQp(6, 0, 6, QpSettings(extra={"verbose": "no"})), "verbose"),
     (lambda: CompiledQp(6, 0, 6, QpSettings(), box=True).update(rho=1.0), "rho")],
)  # fmt: skip
def test_compiled_qp_refuses(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_settings_for_proxsuite_and_for_the_compiled_solver():
    extra = {"merit_function_type": proxqp.MeritFunctionType.PDAL, "eps_abs": 1e-7}
    s = QpSettings(eps_abs=1e-8, max_iter=7, max_iter_in=3, warm_max_iter=2, duality_gap_rel=1e-12,
                   cold_guess="none", extra=extra)  # fmt: skip
    names = s.proxsuite()
    assert names["eps_abs"] == 1e-7 and names["eps_duality_gap_abs"] == 1e-8 and names["max_iter_in"] == 3
    probe = proxqp.dense.QP(1, 0, 0).settings
    for name, value in names.items():
        setattr(probe, name, value)  # every name is ProxSuite's, every value one it takes
    cold, max_iter, warm, tol, pairs = s.compiled()
    assert (cold, max_iter, warm, tol) == (0, 7, 2, 1e-8)
    assert dict(pairs)["merit_function_type"] == 1.0 and dict(pairs)["check_duality_gap"] == 1.0
