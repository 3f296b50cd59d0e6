"""QP model-predictive control of the VLIP (paper section "MPC with QP", eqs. 14-18).

Frames and units. Inputs and outputs of :meth:`Mpc.solve` are in the slope frame: x along
the slope (m, up), forces u = [lambda_x, lambda_y] (N) with the signs of eq. 10. Inside, the
state is written in the COP frame, xi = [x_com - x_cop, xdot_com], so the prediction model
depends on where the COM is relative to the COP only (eq. 11) and a COP step is a jump of xi.

The QP (decision variable U = [u_0, ..., u_{N-1}], N = ``horizon``)::

    min_U  ||Z - Z_ref||_Q^2 + ||U - U_hold||_R^2
    s.t.   Z = H U + W xi_0 + V                        (condensed prediction, eq. 15)
           -lambda_x_max <= lambda_x,k <= lambda_x_max
           lambda_min    <= lambda_y,k <= lambda_y_max
           |lambda_x,k|  <= mu lambda_y,k              (both sides; the paper prints one)

- Model: ``vlip.linearise`` (the generated C) about (xi_lin, u_lin) gives xdot ~ A x + B u + c,
  discretised by ``discretisation``: "euler" (the paper's F = I + A dt, G = B dt, g = c dt) or
  "zoh" (exact for forces held over a step). The affine term is kept: V stacks its
  contribution sum_{j<k} F^j g, so the prediction is exact at the linearisation point.
- Linearisation rule: the QP Hessian depends on the linearisation only, so it is rebuilt (and
  passed to the solver) only when the model is re-linearised. The point is the COP-frame origin,
  xi = 0, at a normal force lambda_y,lin on a grid of ``lambda_grid`` (1 N) nearest the last
  applied one (``linearise_about="cop"``; A, B and c do not depend on xdot or lambda_x). The
  COP rule of the simulator keeps the COM swinging symmetrically about the COP, so xi = 0 is
  the centre of every swing, a COP step leaves the COP-frame model unchanged, and the only
  model error is the bilinear remainder xi (lambda_y - lambda_y,lin) / (m y0) of eq. 12, zero
  while the normal force stays at the point. The model is re-linearised at the first solve and
  whenever the applied lambda_y has drifted by more than ``relinearise_dlambda`` (5 N) from the
  point (by 1e-9 N more: a force on its bound exactly that far from a grid point, as lambda_min
  is from lambda_min + 5 N, is a tie that rounding would decide); for a stride s the remainder
  is then at most (s/2)(dlambda + grid/2)/(m y0), 0.17 m/s^2 with the defaults (measured: the
  tracking is the same as re-linearising every step).
  As the model is a function of lambda_y,lin alone, the condensed QP of every grid point is
  built once (at construction for horizons up to ``SMALL_HORIZON``, about 1 ms, in one batch; else on first
  use) and re-linearising costs a Hessian update in the solver only. ``linearise_about="state"``
  linearises about the current state and last force instead, without a cache, and also
  re-linearises when the COM has moved ``relinearise_dx`` (m) from the point (measured on the
  paper's run: 65 rebuilds instead of 8, and 4.0 mm position RMSE instead of 2.9 mm).
  ``relinearise_dlambda=inf`` is the paper's LTI model about the first point (3.1 mm).
- Cost: Q = diag(q_position, q_velocity) on every predicted state X_1..X_N (no separate
  terminal weight); R = diag(r_lambda_x, r_lambda_y) on every input. The input term is
  measured from U_hold: lambda_y from 0 (as the paper: the optimizer takes the smallest normal
  force it may, so lambda_y sits on lambda_min with a strictly positive multiplier, fixed by
  the constraint rather than by the regulariser) and lambda_x from the tangential force that
  holds the reference still in eq. 12 at the minimum normal force,
  lambda_x,hold,k = lambda_min (x_ref - x_cop - dt xdot_ref / 2)_k / y0 (the reference state
  at mid-step). A constant-velocity reference therefore costs nothing in steady state and is
  tracked without offset. Defaults: q = (1e6 1/m^2, 3e4 1/(m/s)^2), r = (1, 0.1) 1/N^2, so 1 mm
  of position error, 6 mm/s of velocity error and 1 N of lambda_x cost alike and lambda_y is
  bought readily when the cone needs room (velocity settles within 0.2 s of the step). The
  Hessian's eigenvalues then lie in [0.1, 1.6]: the QP is well conditioned and lambda_y is fixed
  by the active bound lambda_y >= lambda_min with a multiplier of 2 r_y lambda_min = 1 N, not by
  a tiny regulariser, so forces come out accurate to the solver tolerance (checked against
  exact solves in the tests).
- Bounds (defaults): lambda_min = 5 N, |lambda_x| <= 200 N, lambda_y <= 200 N.
- Solver (``wair.control.qp``): ProxSuite, ``proxsuite.proxqp.dense`` on the condensed QP
  (``qp_form="dense"``) or ``proxsuite.proxqp.sparse`` on the uncondensed QP with the states as
  variables and the dynamics as equalities (``qp_form="sparse"``, cost linear in the horizon).
  Built once; each step passes only the new linear term (and, sparse, the initial-state
  equality), the Hessian (sparse: the dynamics) only after re-linearising, and warm-starts from
  the previous solution; a warm solve that fails is repeated cold within the step, and the first
  solve after construction or after a failed step is cold. Its "solved" is checked by a duality
  gap recomputed from its multipliers (``wair.control.qp``): ProxSuite's own test misses wrong
  multiplier signs, measured wrong by up to 0.09 N in about one solve in 1e4 after warm starts
  from distant states (the check costs about 3 us a step). Tolerances: eps_abs 1e-9 on the
  residuals and on the duality gap (abs 1e-9, rel 1e-12): without the gap test ProxSuite stops
  on the wrong active set more often. Up to ``SMALL_HORIZON`` it gets a tiny proximal weight and
  penalties (one Newton step per warm solve, measured); beyond, its defaults, which converge
  more reliably there. ``solver_settings`` overrides any ProxSuite setting but ``initial_guess``.
- Rescue: where ProxSuite cannot solve the QP (its absolute tolerance is out of reach of
  double precision on the condensed QP at long horizons, e.g. horizon 100 at dt = 0.05 s,
  Hessian eigenvalues in [0.1, 8e7]; its u_0 violates a bound; or its multipliers do not
  certify the optimum), the condensed QP is solved exactly by DAQP (``active_set_rescue``, on
  by default): status "solved", fallback "active_set". The QP is feasible whenever
  lambda_min <= lambda_y_max (lambda_x = 0, lambda_y = lambda_min is admissible), so the
  rescue has a solution to find; it fails ("unsolved") only on data beyond what double
  precision resolves (a state 1e15 m from the COP, measured).
- Failures: a step with no admissible u_0 (the status is not "solved": the QP could not be
  solved, or u_0 is not finite or violates a constraint by more than ``check_tol`` (N)) is
  counted as a failure and u_0 is replaced by a fallback, reported in the result: "plan" (the
  next input of the last successful plan, while it lasts, i.e. for up to horizon - 1
  consecutive failures) or "hold" (the last applied force). Either is then projected onto the
  bounds and the cone (lambda_y first, so a lower bound above an upper bound yields
  lambda_min, the only bound it then violates), so the applied force is always finite and
  inside the cone and the |lambda_x| bound. The QP is infeasible only if lambda_min >
  lambda_y_max; that is accepted (a run with it is a run of failures) and detected before
  calling a solver (ProxSuite does not detect it and would spend its whole iteration budget):
  status "infeasible_bounds". Non-finite data (NaN, inf in x0, x_ref or x_cop) gives
  "not_finite" without a solve; finite data whose QP would overflow float64 (|QP data| beyond
  1e300) gives "overflow". ProxSuite's iteration budget is ``max_iter`` outer times
  ``max_iter`` inner iterations. Data of the wrong type or shape (complex, text, bool, object, a
  string or None for x_cop) is refused with a ValueError naming the argument.
- Engines (``engine``): "compiled", the default of the dense form, runs the whole step (the
  checks, re-linearising, g = M w, ProxSuite's warm-started solve and cold retry, the
  certificate, admissibility, the fallback) in C++ (``compiled/wair_mpc.h``, ProxSuite compiled
  from the headers of its wheel: the C API a robot's controller links), and only the models and
  the DAQP rescue, when the step asks for them, in Python; "python" (the only one of the sparse
  form) is the reference, the same rules in Python over ProxSuite's Python binding. They agree
  to rounding: u_0 within 1e-9 N, the same statuses and fallbacks (tests/test_mpc_compiled.py).
- Threads: an ``Mpc`` is one controller's state (warm start, last force, last plan).
  :meth:`Mpc.solve`, :meth:`Mpc.reset`, :meth:`Mpc.qp` and :meth:`Mpc.predict` hold a lock,
  so calls from several threads are serialised and each returns the right answer for the
  state it found; but a plan or force of one caller is then the fallback of the next, so give
  each control loop its own ``Mpc``.
- Results: ``MpcResult.u0`` and ``plan`` are the caller's own arrays, never views of the
  controller's buffers.
- Timing: ``solve_time_us`` is the wall time of the whole :meth:`Mpc.solve` call (checks, QP
  data update, the solve and the extraction of u_0, not the wait for the lock), not a
  solver's internal timer.
"""

from __future__ import annotations  # noqa: I001 (the settings import below is packed by hand)

import dataclasses
import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from ..dynamics.vlip import Vlip
from . import _mpc
from .condensing import Condensing, ForceLimits, Model, PredictionModels, rollout
from .mpc_config import (
    ENGINES, LAMBDA_GRID, LAMBDA_MIN, LAMBDA_X_MAX, LAMBDA_Y_MAX, LINEARISE_ABOUT, MAX_HORIZON,
    Q_POSITION, Q_VELOCITY, QP_FORMS, R_LAMBDA_X, R_LAMBDA_Y, RELINEARISE_DLAMBDA, RELINEARISE_DX,
    SMALL_HORIZON, QP_SOLVERS, MpcConfig, real_array, real_number, solve_arguments,
)  # fmt: skip
from .qp import SOLVED, ProxQp, QpData

# The settings' names are re-exported: a scenario builds its defaults from them.
__all__ = [
    "ENGINES", "LAMBDA_GRID", "LAMBDA_MIN", "LAMBDA_X_MAX", "LAMBDA_Y_MAX", "LINEARISE_ABOUT",
    "MAX_HORIZON", "Q_POSITION", "Q_VELOCITY", "QP_FORMS", "R_LAMBDA_X", "R_LAMBDA_Y",
    "RELINEARISE_DLAMBDA", "RELINEARISE_DX", "SMALL_HORIZON", "QP_SOLVERS", "Mpc", "MpcConfig", "MpcResult",
    "QpData",
]  # fmt: skip
_HUGE = 1e300  # QP data beyond it would overflow float64 in the solvers' products: "overflow"
_DRIFT_TIE = 1e-9  # N: a drift of lambda_y within it of relinearise_dlambda is none (module docstring)
Step = tuple[
    np.ndarray, str, int, np.ndarray, str, bool
]  # (u0, status, iterations, plan, fallback, relinearised)


@dataclass
class MpcResult:
    """One MPC step. Forces in N, slope frame, [lambda_x, lambda_y]; arrays are the caller's own."""

    u0: np.ndarray  # (2,) the force to apply (the QP's u_0, or the fallback)
    status: str  # "solved", or why not: "max_iter", "not_finite", "infeasible_bounds", ... (module docstring)
    iterations: int  # QP iterations of this step (every solver pass, the active-set rescue's too)
    solve_time_us: float  # wall time of the whole step, us
    plan: np.ndarray  # (horizon, 2) the QP's U (NaN when the step has no solution)
    fallback: str  # "" (the solver's u_0), "active_set" (the exact rescue's), else "plan" or "hold"
    relinearised: bool  # whether the model (and the Hessian) was rebuilt this step

    @property
    def success(self) -> bool:
        return self.status == SOLVED


class Mpc:
    """QP-MPC of the VLIP over ``horizon`` steps of ``dt`` (s), friction ``mu``; the other
    keywords are those of :class:`MpcConfig` (``Mpc.from_config`` takes one).

    ``solve(x0, x_ref, x_cop)`` takes the current state [x_com, xdot_com] (m, m/s, slope frame),
    the reference states X_ref,1..N of the horizon (shape (horizon, 2)) and the COP position
    x_cop (m), and returns an :class:`MpcResult` whose ``u0`` is the force to apply over the
    next ``dt``. See the module docstring for the cost, the constraints and the rules.
    """

    def __init__(self, vlip: Vlip, horizon: int = 5, dt: float = 0.01, mu: float = 0.5, **keywords) -> None:
        if not isinstance(vlip, Vlip):
            raise ValueError(f"vlip: expected a wair.Vlip, got {type(vlip).__name__}")
        self.config = c = MpcConfig(horizon, dt, mu, **keywords)
        self.vlip, self.horizon = vlip, c.horizon
        n = c.horizon
        k_hold = c.lambda_min / vlip.params.vlip_height
        q, r = (c.q_position, c.q_velocity), (c.r_lambda_x, c.r_lambda_y)
        condensing = Condensing(n, c.dt, q, r, k_hold)
        limits = ForceLimits.build(n, c.mu, c.lambda_min, c.lambda_x_max, c.lambda_y_max)
        models = PredictionModels(
            vlip, condensing, c.discretisation, c.dt, c.qp_form == "dense", c.lambda_grid
        )
        cop = c.linearise_about == "cop"
        # In "cop" mode the models of up to 400 grid points from lambda_min are built at once
        # (about 1 ms, one batch) for horizons up to SMALL_HORIZON, else on first use.
        prebuild = cop and n <= SMALL_HORIZON and not c.infeasible
        top = min(c.lambda_y_max, c.lambda_min + 400 * c.lambda_grid) if prebuild else None
        if not models.start(c.lambda_min, top, cop).finite:
            raise ValueError(
                f"horizon, dt: the prediction over {n} steps of {c.dt:g} s overflows float64 "
                "(the pendulum diverges over it); shorten the horizon or the step"
            )
        self._engine = (_Compiled if c.engine == "compiled" else _Reference)(c, condensing, limits, models)
        self._step = self._engine.step
        self._lock = threading.Lock()
        self.reset()

    @classmethod
    def from_config(cls, vlip: Vlip, config: MpcConfig) -> Mpc:
        if not isinstance(config, MpcConfig):
            raise ValueError(f"config: expected a wair.control.mpc.MpcConfig, got {type(config).__name__}")
        return cls(vlip, **config.keywords())

    def reset(self, last_force=None) -> None:
        """Forget the warm start, the linearisation point and the last plan; the last applied force
        becomes ``last_force`` ([lambda_x, lambda_y], N, finite; None: [0, lambda_min])."""
        force = (0.0, self.config.lambda_min)
        if last_force is not None:
            f = real_array("last_force", last_force, (2,), "[lambda_x, lambda_y] (N)").astype(float)
            if not np.isfinite(f).all():
                raise ValueError(f"last_force: expected finite forces (N), got {last_force!r}")
            force = (float(f[0]), float(f[1]))
        with self._lock:
            self._engine.reset(force)

    def solve(self, x0: np.ndarray, x_ref: np.ndarray, x_cop: float) -> MpcResult:
        """One MPC step from state ``x0`` (m, m/s) toward ``x_ref`` ((horizon, 2)) about ``x_cop`` (m)."""
        with self._lock:
            t0 = time.perf_counter_ns()
            u0, status, iterations, plan, fallback, relinearised = self._step(x0, x_ref, x_cop)
            t = (time.perf_counter_ns() - t0) * 1e-3
        return MpcResult(u0, status, iterations, t, plan, fallback, relinearised)

    @property
    def compiled(self) -> _Compiled | None:
        """The compiled engine (its ``core``, the C step, and ``serve``/``sync`` for a caller that
        steps the core itself, as the compiled closed loop does); None for engine "python"."""
        return self._engine if isinstance(self._engine, _Compiled) else None

    @property
    def model(self) -> Model | None:
        """The current linearisation (its point, discrete model and QP data); None before a solve."""
        return self._engine.model

    def qp(self) -> QpData:
        """Copies of the QP data of the last solve (for reference solves and benchmarks)."""
        with self._lock:
            return self._engine.qp()

    def predict(self, x0: np.ndarray, plan: np.ndarray, x_cop: float) -> np.ndarray:
        """States X_1..X_N (slope frame, (horizon, 2)) that the current model predicts for ``plan``
        ((horizon, 2), N) from ``x0`` (m, m/s) about ``x_cop`` (m)."""
        x = real_array("x0", x0, (2,), "[x_com, xdot_com] (m, m/s)").astype(float)
        plan = real_array("plan", plan, (self.horizon, 2), "a force [lambda_x, lambda_y] (N) per step")
        x_cop = real_number("x_cop", x_cop, "the COP (m)")
        with self._lock:
            if self._engine.model is None:
                raise RuntimeError("Mpc.predict: no model yet; call solve first")
            fggd = self._engine.model.fggd
        out = rollout(fggd, x - [x_cop, 0.0], plan.astype(float))
        out[:, 0] += x_cop
        return out


class _Reference:
    """The step in Python over ProxSuite's Python binding (``engine="python"``): the reference."""

    def __init__(
        self, config: MpcConfig, condensing: Condensing, limits: ForceLimits, models: PredictionModels
    ):
        self.config, self._condensing, self._limits, self._models = config, condensing, limits, models
        n = config.horizon
        self._cop, self._dense = config.linearise_about == "cop", config.qp_form == "dense"
        self._dx = config.relinearise_dx if not self._cop else math.inf
        self._qp_settings = config.qp_settings()
        self._w = np.empty(2 * n + 4)  # the linear term is g = M w, w = [x_0, Z_ref, x_cop, 1]
        self._w[-1] = 1.0
        self._shape = (n, 2)

    def reset(self, last_force: tuple[float, float]) -> None:
        self._qp = None
        self._xi_lin = math.nan  # COP-frame position of the linearisation point, m
        self._ly_lin = math.nan  # lambda_y of the linearisation point, N
        self._u_last = last_force  # last applied force
        self._plan = None  # last successful plan, (horizon, 2)
        self._plan_age = 0  # steps since that plan was computed
        self._g = None
        self.model = None  # the current linearisation (condensing.Model)

    def step(self, x0, x_ref, x_cop) -> Step:
        x0, x_ref, x_cop = solve_arguments(x0, x_ref, x_cop, self._shape)
        w, nu = self._w, 2 * self.config.horizon
        w[0:2], w[2 : 2 + nu], w[2 + nu] = x0, x_ref.reshape(nu), x_cop
        status, iterations, relin, plan, fallback = self._solve(w)
        if status == SOLVED:
            self._plan, self._plan_age = plan, 0
            lx, ly = float(plan[0, 0]), float(plan[0, 1])
            plan = plan.copy()
        else:
            lx, ly, fallback = self._fallback()
            plan = np.full(self._shape, np.nan)
        self._u_last = (lx, ly)
        return np.array([lx, ly]), status, iterations, plan, fallback, relin

    def _solve(self, w: np.ndarray) -> tuple[str, int, bool, np.ndarray | None, str]:
        """(status, iterations, relinearised, plan or None, "" or "active_set") of the QP of ``w``."""
        c = self.config
        if c.infeasible:
            return "infeasible_bounds", 0, False, None, ""
        # NaN or inf anywhere in the data (a solver would spin on it). hypot neither overflows
        # nor warns (w @ w overflows beyond ~1e154 m); this is the hot path, hence no np.isfinite.
        size = math.hypot(*w.tolist())
        if not math.isfinite(size) and not np.isfinite(w).all():
            return "not_finite", 0, False, None, ""
        nu = 2 * c.horizon
        xi0 = float(w[0]) - float(w[2 + nu])
        # The point is NaN before the first solve, so "not <=" is True then.
        relin = not (
            abs(self._u_last[1] - self._ly_lin) <= c.relinearise_dlambda + _DRIFT_TIE
            and (self._dx == math.inf or abs(xi0 - self._xi_lin) <= self._dx)
        )
        if relin and not self._relinearise(xi0):
            return "overflow", 0, True, None, ""
        if not size * self._m_norm < _HUGE:  # |g| <= |M| |w|: the QP's data would overflow float64
            return "overflow", 0, relin, None, ""
        self._g = g = self._M @ w
        qp = self._qp
        if not self._dense:
            self._b_eq[0:2] = self._Mb @ w
        if qp is None:
            self._qp = qp = self._new_qp()
        elif self._dense:
            qp.update(H=self._H, g=g) if relin else qp.update(g=g)
        else:
            qp.update(g=g, A=self._A_csc, b=self._b_eq) if relin else qp.update(g=g, b=self._b_eq)
        status = qp.solve()
        x, iterations, fallback = qp.x, qp.iterations, ""
        ok = status == SOLVED and self._admissible(float(x[0]), float(x[1]))
        if not ok:
            qp.forget()  # the next solve starts cold: a failed iterate is no warm start
            if c.active_set_rescue and not qp.exact:  # (a rescued solve has nothing left to rescue)
                g = self._g if self._dense else None
                status, x, more = self._models.rescue(self.model, self._limits, w, g, c.eps_abs)
                iterations += more
                ok = status == SOLVED and self._admissible(float(x[0]), float(x[1]))
                fallback = "active_set"
        if status == SOLVED and not ok:
            status = "not_finite" if not math.isfinite(float(x[0]) + float(x[1])) else "constraint_violation"
        plan = x[:nu].reshape(self._shape).copy() if ok else None  # ProxSuite's x is a view
        return status, iterations, relin, plan, fallback if ok else ""

    def _relinearise(self, xi0: float) -> bool:
        """Switch to the model about the current point (the module docstring's rule); False if
        that model overflows float64 (the current one is kept)."""
        ly = self._u_last[1]
        model = self._models.on_grid(ly) if self._cop else self._models.at(xi0, ly)
        if not model.finite:
            return False
        self.model = model
        self._xi_lin, self._ly_lin = model.xi, model.ly
        if self._dense:
            self._H, self._M = model.hess, model.m
            self._m_norm = float(np.linalg.norm(model.m))
        else:
            self._M = self._condensing.sparse_map
            self._A_csc, self._Mb = model.a_csc, model.mb
            self._b_eq = model.b.copy()
            self._m_norm = max(float(np.linalg.norm(self._M)), float(np.linalg.norm(model.mb)))
        return True

    def _new_qp(self) -> ProxQp:
        nu, lim = 2 * self.config.horizon, self._limits
        if self._dense:
            qp = ProxQp(nu, 0, nu, self._qp_settings, box=True)
            qp.init(self._H, self._g, None, None, lim.cone, lim.cone_l, lim.cone_u, lim.lb, lim.ub)
        else:
            c, lo, hi = lim.rows()
            qp = ProxQp(2 * nu, nu, 2 * nu, self._qp_settings, sparse=True)
            qp.init(
                self._condensing.sparse_hessian, self._g, self._A_csc, self._b_eq, sps.csc_matrix(c), lo, hi
            )
        return qp

    def _admissible(self, lx: float, ly: float) -> bool:
        return self._limits.admissible(lx, ly, self.config.check_tol)

    def _fallback(self) -> tuple[float, float, str]:
        """The defined action when the step has no admissible u_0 (see the module docstring)."""
        self._plan_age += 1
        if self._plan is not None and self._plan_age < self.config.horizon:
            u, kind = self._plan[self._plan_age], "plan"
        else:
            u, kind = self._u_last, "hold"
        return (*self._limits.project(float(u[0]), float(u[1])), kind)

    def qp(self) -> QpData:
        if self._g is None:
            raise RuntimeError("Mpc.qp: no QP yet; call solve first")
        if self._dense:
            return self._limits.condensed(self._H.copy(), self._g.copy())
        h = np.diag(np.concatenate([self._condensing.r, self._condensing.q]))
        return self._limits.uncondensed(h, self._g.copy(), self.model.a.copy(), self._b_eq.copy())


class _Compiled:
    """The step in C++ (``engine="compiled"``: ``wair.control._mpc.VlipStep`` over
    ``compiled/wair_mpc.h``); here, only what the step asks for: the arguments checked and
    converted when they are not float64 arrays and a float, the models (built by
    ``PredictionModels``: the grid built at construction given at once, the others on first use)
    and the exact rescue (DAQP)."""

    def __init__(
        self, config: MpcConfig, condensing: Condensing, limits: ForceLimits, models: PredictionModels
    ):
        self.config, self._limits, self._models = config, limits, models
        self._cop, self._shape = config.linearise_about == "cop", (config.horizon, 2)
        self.core = _mpc.VlipStep(*config.compiled())  # the C step (compiled/wair_mpc.h)
        self._given: dict[int, Model] = {}  # the models given to the core, by key
        self._serial = 0  # the key of the last model about a state (linearise_about="state")
        for key, model in models.grid_models.items():  # the grid built so far: no request on the hot path
            self._give(key, model)

    def reset(self, last_force: tuple[float, float]) -> None:
        self.core.reset(*last_force)
        self._key, self.model = -1, None

    def step(self, x0, x_ref, x_cop) -> Step:
        out = self.core.step(x0, x_ref, x_cop)
        if type(out) is not tuple:
            return self._answer(out, x0, x_ref, x_cop)
        if out[5]:  # re-linearised: the model in use may have changed
            self.sync(self.core)
        return out

    def _answer(self, request: int | None, x0, x_ref, x_cop) -> Step:
        """The step after answering ``request``: None (the arguments to check and convert), a
        model to give (NEED_MODEL), then an exact solve (NEED_RESCUE)."""
        if request is None:
            x0 = real_array("x0", x0, (2,), "[x_com, xdot_com] (m, m/s)").astype(float)
            x_ref = real_array("x_ref", x_ref, self._shape, "a state [x_com, xdot_com] per step").astype(
                float
            )
            x_cop = x_cop if type(x_cop) is float else real_number("x_cop", x_cop, "the COP (m)")
            request = self.core.step(x0, x_ref, x_cop)
        if request == _mpc.NEED_MODEL:
            self.serve(request, self.core)
            request = self.core.step(x0, x_ref, x_cop)
        if request == _mpc.NEED_RESCUE:
            request = self.core.resume(*self.serve(request, self.core))
        self.sync(self.core)
        if type(request) is not tuple:
            raise RuntimeError(f"Mpc.solve: the compiled step asked again ({request}) after its answer")
        return request

    def serve(self, request: int, source) -> tuple | None:
        """Answer the ``request`` of a step of this engine's core made by ``source`` (the core, or a
        compiled loop stepping it: ``request()``, ``model_key()``, ``linear_term()``): NEED_MODEL
        gives the model asked for (None: step again), NEED_RESCUE returns the exact solve
        (status, U, iterations) to resume the step with."""
        if request == _mpc.NEED_MODEL:
            key, xi, ly = source.request()
            if self._cop:
                return self._give(key, self._models.on_grid(ly))
            self._serial += 1
            self._given = {k: m for k, m in self._given.items() if k == self._key}
            return self._give(self._serial, self._models.at(xi, ly))
        self.sync(source)
        g, c = source.linear_term(), self.config
        return self._models.rescue(self.model, self._limits, None, g, c.eps_abs)

    def _give(self, key: int, model: Model) -> None:
        hess, m = (model.hess, model.m) if model.finite else (np.full_like(model.hess, np.nan), model.m)
        self.core.set_model(key, model.xi, model.ly, hess, m)
        self._given[key] = model

    def sync(self, source) -> None:
        """Follow the model in use after a step of ``source`` (see ``serve``)."""
        key = source.model_key()
        if key != self._key:
            self._key, self.model = key, self._given.get(key)

    def qp(self) -> QpData:
        g = self.core.linear_term()
        if g is None:
            raise RuntimeError("Mpc.qp: no QP yet; call solve first")
        return self._limits.condensed(self.model.hess.copy(), g)


def replay_text(mpc: Mpc, steps) -> str:
    """What ``compiled/wair_mpc_replay.c`` reads: the settings of ``mpc`` (an engine "compiled"
    one; rescue off, the C program has no exact solver), the models it has given its compiled step
    so far and the ``steps``, (x0, x_ref, x_cop) each (as :meth:`Mpc.solve` takes them)."""
    if mpc.config.engine != "compiled":
        raise ValueError(f"mpc: expected an Mpc of engine 'compiled', got {mpc.config.engine!r}")
    *config, settings = dataclasses.replace(mpc.config, active_set_rescue=False).compiled()
    lines = ["config " + " ".join(repr(float(v)) for v in config), f"settings {len(settings)}"]
    lines += [f"{name} {value!r}" for name, value in settings]
    given = mpc._engine._given
    lines.append(f"models {len(given)}")
    for key, m in given.items():
        lines.append(" ".join(map(repr, [key, m.xi, m.ly, *m.hess.ravel().tolist(), *m.m.ravel().tolist()])))
    lines.append(f"steps {len(steps)}")
    for x0, x_ref, x_cop in steps:
        lines.append(" ".join(map(repr, [*np.ravel(x0).tolist(), *np.ravel(x_ref).tolist(), float(x_cop)])))
    return "\n".join(lines) + "\n"
