"""The QP solvers of the package, set up once: ProxSuite with its settings, warm -> cold retry
and a certificate of its answers; DAQP, exact; one status vocabulary.

Every QP here (the VLIP MPC in its dense and sparse forms, the force distribution, the thrust
allocation) has the form::

    min_x  1/2 x' H x + g' x    s.t.  A x = b,   l <= C x <= u,   l_box <= x <= u_box

and is built once as a :class:`ProxQp` (ProxSuite's Python binding) or :class:`CompiledQp` (the
same ProxSuite compiled from its headers, dense only; the VLIP MPC's compiled step runs the same
policy in C++), and each step passes only what changed (``update``) and calls ``solve``, which does:

1. A warm-started ProxSuite solve from the previous solution, except for the first solve and
   the one after a failed call, which start cold (the previous iterate is no start then; and a
   warm-started solve before any solve crashes ProxSuite 0.8.0).
2. If that does not solve, a cold ProxSuite solve (``QpSettings.cold_guess``, and the
   proximal parameters and penalties reset to their defaults: left where a failed solve
   stopped them, they made the cold retry fail too, measured).
3. If that does not solve either and ``QpSettings.rescue`` is on, an exact solve of the same
   data by DAQP, a dual active-set method (Arnstrom et al. 2022; MIT licence, a small C
   library with wheels for every platform, hence a runtime dependency): on these small
   strictly convex QPs it terminates with the exact optimum, to rounding, where ProxSuite's
   absolute tolerance cannot be met in double precision (the condensed MPC QP at long
   horizons: Hessian eigenvalues in [0.1, 1e8], measured) or where its stopping tests
   misfire. ``ProxQp.exact`` tells which method gave ``ProxQp.x``.

A ProxSuite "solved" counts only if the duality gap recomputed from its multipliers is small
(``_Certificate``): ProxSuite's own gap test misses multipliers of the wrong sign (measured:
about 1 solve in 10^4 after warm starts from distant states, u_0 of the MPC off by up to
0.09 N).

Settings common to every QP: ``eps_rel = 0`` (absolute tolerances only, the data are in N
and N m), ProxSuite's infeasibility tests off in effect (``eps_primal_inf = eps_dual_inf =
1e-12``): every QP of the package is feasible and bounded by construction (elastic slacks) or
checked before the solve (the MPC's bounds), and with the default 1e-4 the test misfires
(measured: "primal_infeasible" on every step of the MPC with ``lambda_x_max = 0``, and on the
elastic QPs after a warm start from a distant solution). Per-QP settings are a
:class:`QpSettings`.

Status vocabulary (:data:`STATUSES`): "solved" (ProxSuite to tolerance with its duality gap
recomputed here, see ``_Certificate``, or the active-set method exactly), "max_iter",
"primal_infeasible", "dual_infeasible", "closest_primal_feasible", "not_run", "uncertified"
(ProxSuite said solved but its multipliers do not certify the optimum), and from the
active-set method "cycling", "nonconvex"; "unknown" for anything else. The users add their
own failure names before or after a solve (the MPC: "not_finite", "overflow",
"infeasible_bounds", "constraint_violation", "unsolved").
"""

from __future__ import annotations

import enum
import math
import types
from collections.abc import Mapping
from dataclasses import dataclass, field

import daqp
import numpy as np
import scipy.sparse as sps
from proxsuite import proxqp

from . import _mpc

SOLVED = "solved"
_PROXSUITE = {
    proxqp.PROXQP_SOLVED: SOLVED,
    proxqp.PROXQP_MAX_ITER_REACHED: "max_iter",
    proxqp.PROXQP_PRIMAL_INFEASIBLE: "primal_infeasible",
    proxqp.PROXQP_DUAL_INFEASIBLE: "dual_infeasible",
    proxqp.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: "closest_primal_feasible",
    proxqp.PROXQP_NOT_RUN: "not_run",
}
# DAQP's exit flags: 1 optimal, 2 optimal with soft constraints relaxed (none here), -1
# infeasible, -2 cycling, -3 unbounded, -4 iteration limit, -5 non-convex.
_DAQP = {1: SOLVED, 2: SOLVED, -1: "primal_infeasible", -2: "cycling", -3: "dual_infeasible"}
_DAQP |= {-4: "max_iter", -5: "nonconvex"}
STATUSES = (*_PROXSUITE.values(), "uncertified", "cycling", "nonconvex", "unknown")
_DAQP_INF = 1e30  # DAQP's infinity: bounds beyond it are absent
_GUESSES = {
    "equality_constrained": proxqp.EQUALITY_CONSTRAINED_INITIAL_GUESS,
    "none": proxqp.NO_INITIAL_GUESS,
}
_COLD_GUESS_CODES = {"none": 0, "equality_constrained": 1}  # wair_mpc.h's enum wair_cold_guess
_WARM = proxqp.WARM_START_WITH_PREVIOUS_RESULT
_PROXSUITE_SOLVED = proxqp.PROXQP_SOLVED
_PROBE = proxqp.dense.QP(1, 0, 0).settings  # the names ProxSuite knows
_CONSTRAINTS = frozenset(("C", "l", "u", "l_box", "u_box"))  # what the certificate reads


@dataclass(frozen=True)
class QpSettings:
    """ProxSuite settings of one QP (see the module docstring for those every QP shares).

    ``eps_abs``: absolute tolerance on the residuals (units of the QP's rows). ``max_iter``
    (``max_iter_in``: ProxSuite's default if None): the iteration budget of a cold solve, and
    of a warm one unless ``warm_max_iter`` is set. ``duality_gap_rel``: if set, the
    duality-gap test is on, with ``eps_abs`` absolute and this relative. ``cold_guess``:
    "equality_constrained" or "none". ``rescue``: the exact active-set solve after two failed
    ProxSuite solves. ``extra``: any other ProxSuite setting, applied last (the warm/cold
    policy owns ``initial_guess``).
    """

    eps_abs: float = 1e-9
    max_iter: int = 1000
    max_iter_in: int | None = None
    warm_max_iter: int | None = None
    duality_gap_rel: float | None = None
    cold_guess: str = "equality_constrained"
    rescue: bool = True
    extra: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (isinstance(self.eps_abs, float | int) and math.isfinite(self.eps_abs) and self.eps_abs > 0):
            raise ValueError(f"eps_abs: expected a positive finite tolerance, got {self.eps_abs!r}")
        if self.cold_guess not in _GUESSES:
            raise ValueError(f"cold_guess: expected one of {tuple(_GUESSES)}, got {self.cold_guess!r}")
        if not isinstance(self.extra, Mapping):
            raise ValueError(f"solver_settings: expected a dict of ProxSuite settings, got {self.extra!r}")
        for name in self.extra:
            if name == "initial_guess":
                raise ValueError("solver_settings: 'initial_guess' is set by the warm/cold policy")
            if not (isinstance(name, str) and hasattr(_PROBE, name)):
                raise ValueError(f"solver_settings: ProxSuite has no setting {name!r}")
        object.__setattr__(self, "extra", types.MappingProxyType(dict(self.extra)))

    def proxsuite(self) -> dict[str, object]:
        """ProxSuite's settings by name, to be applied in this order to its defaults: those every QP
        shares (module docstring), the tolerances and budgets, then ``extra``."""
        out = {"eps_abs": self.eps_abs, "eps_rel": 0.0, "eps_primal_inf": 1e-12, "eps_dual_inf": 1e-12}
        out |= {"verbose": False, "compute_timings": False}
        if self.duality_gap_rel is not None:
            # Without the gap test, primal and dual residuals can pass on the wrong active set
            # (the MPC's u_0 off by 0.4 N measured at eps 1e-7).
            out |= {"check_duality_gap": True, "eps_duality_gap_abs": self.eps_abs}
            out["eps_duality_gap_rel"] = self.duality_gap_rel
        out["max_iter"] = self.max_iter
        if self.max_iter_in is not None:
            out["max_iter_in"] = self.max_iter_in
        return out | dict(self.extra)

    def compiled(self) -> tuple[int, int, int, float, list[tuple[str, float]]]:
        """These settings for the compiled solver (``compiled/wair_mpc.h``): its policy (cold guess
        0 "none" or 1 "equality_constrained", max_iter, warm_max_iter or 0, the certificate's
        tolerance) and ProxSuite's settings as (name, number); ValueError on a value that is not a
        number, a bool or a ProxSuite enum, or that the compiled solver's setting cannot hold."""
        settings = []
        for name, value in self.proxsuite().items():
            number = value.value if isinstance(value, enum.Enum) else value
            ok = isinstance(number, bool | int | float | np.bool_ | np.integer | np.floating)
            if not (ok and _mpc.setting_valid(name, float(number))):
                raise ValueError(f"solver_settings: ProxSuite's {name} cannot take {value!r}")
            settings.append((name, float(number)))
        policy = _COLD_GUESS_CODES[self.cold_guess], self.max_iter, self.warm_max_iter or 0, self.eps_abs
        return *policy, settings


class ProxQp:
    """One ProxSuite QP of ``n`` variables, ``n_eq`` equalities and ``n_in`` inequality rows,
    built once; ``sparse`` selects ``proxqp.sparse`` (scipy CSC matrices), ``box`` the box
    constraints of the dense solver. See the module docstring for :meth:`solve`.

    After a solve: ``x`` (the solution; ProxSuite's is a view that the next solve overwrites,
    copy what you keep), ``iterations`` (of every pass of the call), ``exact`` (whether ``x`` is
    the active-set rescue's). ``update`` takes ProxSuite's keywords.
    """

    def __init__(
        self, n: int, n_eq: int, n_in: int, settings: QpSettings, sparse: bool = False, box: bool = False
    ):
        self.settings = settings
        if sparse:
            self._qp = proxqp.sparse.QP(n, n_eq, n_in)
        else:
            self._qp = proxqp.dense.QP(n, n_eq, n_in, box)
        s = self._qp.settings
        for name, value in settings.proxsuite().items():
            setattr(s, name, value)
        self._cold = _GUESSES[settings.cold_guess]
        s.initial_guess = self._cold
        # Live references into the ProxSuite object (hot path: one lookup each, not three).
        self._settings, self._results, self._info = s, self._qp.results, self._qp.results.info
        self._warm = False
        self._data: dict = {}
        self.x = self._x_view = self._results.x
        self.iterations = 0
        self.exact = False
        self._fresh = True  # no solve since init: ProxSuite's proximal parameters are its defaults
        self._certificate = None
        self._constraints: dict = {}

    def init(self, H, g, A, b, C, l, u, l_box=None, u_box=None) -> None:  # noqa: E741 (ProxSuite's names)
        """The whole QP (ProxSuite's ``init``); ``l_box``, ``u_box`` only with ``box``."""
        box = () if l_box is None else (l_box, u_box)
        self._qp.init(H, g, A, b, C, l, u, *box)
        self._data = {"H": H, "g": g, "A": A, "b": b, "C": C, "l": l, "u": u, "l_box": l_box, "u_box": u_box}
        # Views of ProxSuite's solution and multipliers, taken once: its result vectors keep their
        # storage for the life of the QP object (checked in the tests); a view costs 0.3 us a take.
        self._x_view = self._results.x
        self._constraints = {"C": C, "l": l, "u": u, "l_box": l_box, "u_box": u_box}
        self._certificate = _Certificate(
            **self._constraints, x=self._x_view, z=self._results.z, settings=self.settings
        )
        self._fresh = True
        self.forget()

    def update(self, **data) -> None:
        """The parts that changed (ProxSuite's ``update`` keywords); new constraints renew the
        certificate. The data are kept for the rescue with ``QpSettings.rescue`` only."""
        self._qp.update(**data)
        if self.settings.rescue:
            self._data |= data
        if self._certificate is not None and not _CONSTRAINTS.isdisjoint(data):
            self._constraints |= {k: v for k, v in data.items() if k in _CONSTRAINTS}
            c = self._constraints
            rows_only = data.keys() & _CONSTRAINTS <= {"C", "l", "u"}
            if not (rows_only and self._certificate.refresh(c["C"], c["l"], c["u"])):
                self._certificate = _Certificate(
                    **c, x=self._x_view, z=self._results.z, settings=self.settings
                )

    def forget(self) -> None:
        """Start the next solve cold (the caller rejected this solution)."""
        self._settings.initial_guess = self._cold
        self._warm = False

    def solve(self) -> str:
        """Warm, then cold, then (``rescue``) exact; returns the status of the last pass."""
        self.exact = False
        if not self._warm:
            return self._cold_solve(0)
        if self.settings.warm_max_iter is not None:
            self._settings.max_iter = self.settings.warm_max_iter
        self._qp.solve()
        info = self._info
        self.x = self._x_view
        self._fresh = False
        if info.status == _PROXSUITE_SOLVED and self._certified():
            self.iterations = info.iter
            return SOLVED
        self.forget()
        return self._cold_solve(info.iter)

    def _cold_solve(self, iterations: int) -> str:
        st, info, s = self.settings, self._info, self._settings
        if st.warm_max_iter is not None:
            s.max_iter = st.max_iter
        if not self._fresh:
            # Cold in every respect: a failed solve leaves ProxSuite's penalties where it stopped
            # (mu_in 100x its default, measured), and a cold start from there can fail too.
            self._qp.update(rho=s.default_rho, mu_eq=s.default_mu_eq, mu_in=s.default_mu_in)
        self._fresh = False
        self._qp.solve()
        self.x = self._x_view
        self.iterations = iterations + info.iter
        certified = self._certified()
        if info.status == _PROXSUITE_SOLVED and certified:
            self._settings.initial_guess = _WARM
            self._warm = True
            return SOLVED
        if st.rescue:
            return self.solve_exact()
        return _PROXSUITE.get(info.status, "unknown") if certified else "uncertified"

    def _certified(self) -> bool:
        return self._certificate is None or self._certificate.holds()

    def solve_exact(self) -> str:
        """The exact active-set solve (:func:`solve_exact`) of the current data; the next ProxSuite
        solve is cold. The data are kept with ``QpSettings.rescue`` only."""
        if not self.settings.rescue:
            name = type(self).__name__
            raise RuntimeError(
                f"{name}.solve_exact: the QP's data are kept with QpSettings(rescue=True) only"
            )
        self.x, status, iterations = solve_exact(self._data, self.settings.eps_abs)
        self.forget()
        self.exact = True
        self.iterations += iterations
        return status


class CompiledQp:
    """A dense QP as :class:`ProxQp` (the same settings, warm -> cold policy, certificate and
    rescue, and the same interface) solved by ProxSuite compiled from its headers
    (``compiled/wair_mpc.h``'s ``wair_qp``): no Python between the update and the answer, for QPs
    whose data all change every step (the HROM MPC's). Dense only (``sparse`` is refused).
    ``update`` takes the data by ProxSuite's names (H, g, A, b, C, l, u, l_box, u_box; scipy
    sparse matrices are made dense) and ``update_preconditioner`` (False: the first QP's scaling
    stays, as ProxSuite's default)."""

    _PARTS = ("H", "g", "A", "b", "C", "l", "u", "l_box", "u_box")

    def __init__(
        self, n: int, n_eq: int, n_in: int, settings: QpSettings, sparse: bool = False, box: bool = False
    ):
        if sparse:
            raise ValueError(
                "sparse: CompiledQp is ProxSuite's dense solver; ProxQp(sparse=True) is the sparse"
            )
        self.settings = settings
        self._core = _mpc.DenseQp(n, n_eq, n_in, box, *settings.compiled())
        self._data: dict = {}
        # The QP's own storage (read-only): the next solve overwrites it.
        self.x = self._x_view = self._core.x()
        self.iterations = 0
        self.exact = False

    def init(self, H, g, A, b, C, l, u, l_box=None, u_box=None) -> None:  # noqa: E741 (ProxSuite's names)
        """The whole QP (ProxSuite's ``init``); ``l_box``, ``u_box`` only with ``box``."""
        parts = (H, g, A, b, C, l, u, l_box, u_box)
        self._core.init(*map(_dense, parts))
        if self.settings.rescue:
            self._data = dict(zip(self._PARTS, parts, strict=True))

    def update(self, update_preconditioner: bool = False, **data) -> None:
        """The parts that changed, by ProxSuite's names; the data are kept for the rescue with
        ``QpSettings.rescue`` only."""
        if unknown := sorted(data.keys() - set(self._PARTS)):
            raise ValueError(
                f"update: CompiledQp takes {self._PARTS} and update_preconditioner, got {unknown}"
            )
        self._core.update(*(_dense(data.get(k)) for k in self._PARTS), bool(update_preconditioner))
        if self.settings.rescue:
            self._data |= data

    def update_b(self, b: np.ndarray) -> None:
        """``update(b=b)`` (the same checks of ``b``) without the keywords' handling: a hot path."""
        self._core.update(None, None, None, b, None, None, None, None, None, False)
        if self.settings.rescue:
            self._data["b"] = b

    def forget(self) -> None:
        """Start the next solve cold (the caller rejected this solution)."""
        self._core.forget()

    def solve(self) -> str:
        """Warm, then cold (compiled), then (``rescue``) exact; returns the status of the last pass."""
        self.exact = False
        status = self._core.solve()
        self.x, self.iterations = self._x_view, self._core.iterations()
        if status != SOLVED and self.settings.rescue:
            return self.solve_exact()
        return status

    solve_exact = ProxQp.solve_exact


def solve_exact(qp: Mapping[str, object], eps: float = 1e-9) -> tuple[np.ndarray, str, int]:
    """(x, status, iterations) by DAQP (dual active set, exact to rounding) of the QP whose parts
    ``qp`` maps by ProxSuite's names, "H", "g", "A", "b", "C", "l", "u", "l_box", "u_box"
    (dense or scipy sparse; absent or None: no such part); ``eps`` is DAQP's primal tolerance
    (units of the rows)."""
    h = np.ascontiguousarray(_dense(qp["H"]), dtype=float)
    return _daqp(h, np.asarray(qp["g"], dtype=float), _daqp_rows(qp, len(qp["g"])), eps)


def _daqp_rows(qp: Mapping[str, object], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """DAQP's constraint data of ``qp``: rows [A; C], upper and lower bounds (simple bounds first,
    then the rows) and the sense of each (5: equality)."""
    rows, lower, upper, n_eq = [], [_bound(qp.get("l_box"), n, -1)], [_bound(qp.get("u_box"), n, 1)], 0
    a_eq, c_in = _dense(qp.get("A")), _dense(qp.get("C"))
    if a_eq is not None and a_eq.shape[0]:
        b = np.asarray(qp["b"], dtype=float)
        rows.append(a_eq)
        lower.append(b)
        upper.append(b)
        n_eq = len(b)
    if c_in is not None and c_in.shape[0]:
        rows.append(c_in)
        lower.append(_bound(qp["l"], len(c_in), -1))
        upper.append(_bound(qp["u"], len(c_in), 1))
    a = np.ascontiguousarray(np.vstack(rows)) if rows else np.zeros((0, n))
    sense = np.zeros(n + a.shape[0], dtype=np.int32)
    sense[n : n + n_eq] = 5
    return a, np.concatenate(upper), np.concatenate(lower), sense


def _daqp(h: np.ndarray, g: np.ndarray, rows: tuple, eps: float) -> tuple[np.ndarray, str, int]:
    a, upper, lower, sense = rows
    x, _, flag, info = daqp.solve(h, g, a, upper, lower, sense, primal_tol=eps)  # cold: sense is read only
    return np.asarray(x, dtype=float), _DAQP.get(int(flag), "unknown"), int(info["iterations"])


class _Certificate:
    """The duality gap of ProxSuite's (x, z), computed here: ProxSuite's own test misses wrong
    multiplier signs (measured on the MPC after warm starts from distant states: a cone
    multiplier < 0 on a row with an infinite lower bound, a box multiplier > 0 at the lower
    bound, u_0 off by up to 0.09 N with status "solved" and a reported gap of 1e-10).

    With stationarity (ProxSuite's dual residual), x is optimal iff every row i, of value v_i
    in [l_i, u_i], has ``max(z_i, 0) (u_i - v_i) + min(z_i, 0) (l_i - v_i) = 0``: the gap is
    ``z . (a - v) + |z| . r`` with ``a, r = (u + l) / 2, (u - l) / 2`` on two-sided rows, and on
    one-sided rows ``a`` the finite bound, ``r = 0`` and z of the sign that bound allows. It is
    held to ``gap_tol`` (1e-6 in cost units: a wrong multiplier z then moves u by ~z / lambda_min(H),
    below 1e-7 N for the MPC). A few vector operations: part of the hot path.
    """

    gap_tol = 1e-6

    def __init__(self, C, l, u, l_box, u_box, x: np.ndarray, z: np.ndarray, settings: QpSettings):  # noqa: E741
        c = _dense(C)
        rows, lower, upper = [c], [np.asarray(l, dtype=float)], [np.asarray(u, dtype=float)]
        if l_box is not None:
            rows.append(np.eye(len(x)))
            lower.append(np.asarray(l_box, dtype=float))
            upper.append(np.asarray(u_box, dtype=float))
        self._r = np.vstack(rows)
        self._n_c = len(c)
        self._lo, self._hi = lo, hi = np.concatenate(lower), np.concatenate(upper)
        self._ok = lo_ok, hi_ok = _finite_bounds(lo, hi)
        self._set_bounds()
        self._x, self._z, self._v = x, z, np.empty(len(lo))
        self._pos = _rows(hi_ok & ~lo_ok)  # rows whose z must be >= 0 (upper bound only)
        self._neg = _rows(lo_ok & ~hi_ok)  # z <= 0
        self._free = _rows(~lo_ok & ~hi_ok)  # z = 0
        self._tol = settings.eps_abs

    def _set_bounds(self) -> None:
        (lo_ok, hi_ok), lo, hi = self._ok, self._lo, self._hi
        both = lo_ok & hi_ok
        self._a = np.where(both, 0.5 * (hi + lo), np.where(hi_ok, hi, np.where(lo_ok, lo, 0.0)))
        self._half = np.where(both, 0.5 * (hi - lo), 0.0)

    def refresh(self, C, l, u) -> bool:  # noqa: E741
        """Take new rows ``C`` and bounds ``l``, ``u`` (the box unchanged) in place; False if their
        shape or which bounds are finite changed (then a new certificate is needed). Hot path of
        the HROM MPC, whose angle rows change every step."""
        n_c = self._n_c
        if sps.issparse(C) or np.shape(C) != (n_c, self._r.shape[1]):
            return False
        lo, hi = self._lo.copy(), self._hi.copy()
        lo[:n_c], hi[:n_c] = l, u
        ok = _finite_bounds(lo, hi)
        if not (np.array_equal(ok[0], self._ok[0]) and np.array_equal(ok[1], self._ok[1])):
            return False
        self._r[:n_c] = C
        self._lo, self._hi = lo, hi
        self._set_bounds()
        return True

    def holds(self) -> bool:
        z, tol = self._z, self._tol
        if self._pos is not None and min(z[self._pos].tolist()) < -tol:
            return False
        if self._neg is not None and max(z[self._neg].tolist()) > tol:
            return False
        if self._free is not None and max(np.abs(z[self._free]).tolist()) > tol:
            return False
        np.matmul(self._r, self._x, out=self._v)
        gap = z @ (self._a - self._v) + np.abs(z) @ self._half
        return gap <= self.gap_tol


def _finite_bounds(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Which lower and upper bounds are present (finite and within ProxSuite's 1e19 infinity)."""
    return np.isfinite(lo) & (lo > -1e19), np.isfinite(hi) & (hi < 1e19)


def _rows(mask: np.ndarray) -> slice | np.ndarray | None:
    """The rows of ``mask``: None if none, a slice if contiguous (cheaper to take), else indices."""
    rows = np.flatnonzero(mask)
    if rows.size == 0:
        return None
    if rows[-1] - rows[0] + 1 == rows.size:
        return slice(int(rows[0]), int(rows[-1]) + 1)
    return rows


def _dense(m) -> np.ndarray | None:
    if m is None:
        return None
    return m.toarray() if sps.issparse(m) else np.asarray(m, dtype=float)


def _bound(v, n: int, sign: int) -> np.ndarray:
    """Bounds for DAQP: absent or beyond its infinity -> +-1e30."""
    if v is None:
        return np.full(n, sign * _DAQP_INF)
    return np.clip(np.asarray(v, dtype=float), -_DAQP_INF, _DAQP_INF)


@dataclass
class QpData:
    """A QP: min 1/2 U'HU + g'U s.t. A U = b, l <= C U <= u, lb <= U <= ub (dense arrays).

    The MPC's (``Mpc.qp``): dense form, U is the inputs and A, b are empty; sparse form,
    U = [inputs, states], the dynamics are A U = b and the force bounds are rows of C (lb, ub
    are +-inf). ``n_inputs``: the first n_inputs entries of U are the forces.
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 (the solvers' name)
    u: np.ndarray
    lb: np.ndarray
    ub: np.ndarray
    n_inputs: int
