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
  point; for a stride s the remainder is then at most (s/2)(dlambda + grid/2)/(m y0), 0.17
  m/s^2 with the defaults (measured: the tracking is the same as re-linearising every step).
  As the model is a function of lambda_y,lin alone, the condensed QP of every grid point is
  built once (at construction for horizons up to ``SMALL_HORIZON``, about 4 ms; else on first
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

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps

from ..dynamics.vlip import Vlip
from .condensing import Condensing, ForceLimits, Model, PredictionModels, rollout
from .mpc_config import (
    LAMBDA_GRID,
    LAMBDA_MIN,
    LAMBDA_X_MAX,
    LAMBDA_Y_MAX,
    LINEARISE_ABOUT,
    MAX_HORIZON,
    Q_POSITION,
    Q_VELOCITY,
    QP_FORMS,
    R_LAMBDA_X,
    R_LAMBDA_Y,
    RELINEARISE_DLAMBDA,
    RELINEARISE_DX,
    SMALL_HORIZON,
    MpcConfig,
)  # fmt: skip
from .qp import SOLVED, ProxQp, QpData

# The settings' names are re-exported: a scenario builds its defaults from them.
__all__ = [
    "LAMBDA_GRID", "LAMBDA_MIN", "LAMBDA_X_MAX", "LAMBDA_Y_MAX", "LINEARISE_ABOUT", "MAX_HORIZON",
    "Q_POSITION", "Q_VELOCITY", "QP_FORMS", "R_LAMBDA_X", "R_LAMBDA_Y", "RELINEARISE_DLAMBDA",
    "RELINEARISE_DX", "SMALL_HORIZON", "Mpc", "MpcConfig", "MpcResult", "QpData",
]  # fmt: skip
_HUGE = 1e300  # QP data beyond it would overflow float64 in the solvers' products: "overflow"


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
        n, nu = c.horizon, 2 * c.horizon
        k_hold = c.lambda_min / vlip.params.vlip_height
        q, r = (c.q_position, c.q_velocity), (c.r_lambda_x, c.r_lambda_y)
        self._condensing = Condensing(n, c.dt, q, r, k_hold)
        self._limits = ForceLimits.build(n, c.mu, c.lambda_min, c.lambda_x_max, c.lambda_y_max)
        self._models = models = PredictionModels(
            vlip, self._condensing, c.discretisation, c.dt, c.qp_form == "dense", c.lambda_grid
        )
        self._cop, self._dense = c.linearise_about == "cop", c.qp_form == "dense"
        self._infeasible = c.infeasible
        self._dx = c.relinearise_dx if not self._cop else math.inf
        # In "cop" mode the models of up to 400 grid points from lambda_min are built at once
        # (about 4 ms) for horizons up to SMALL_HORIZON, else on first use.
        prebuild = self._cop and n <= SMALL_HORIZON and not c.infeasible
        top = min(c.lambda_y_max, c.lambda_min + 400 * c.lambda_grid) if prebuild else None
        if not models.start(c.lambda_min, top, self._cop).finite:
            raise ValueError(
                f"horizon, dt: the prediction over {n} steps of {c.dt:g} s overflows float64 "
                "(the pendulum diverges over it); shorten the horizon or the step"
            )
        self._qp_settings = c.qp_settings()
        self._w = np.empty(nu + 4)  # the linear term is g = M w, w = [x_0, Z_ref, x_cop, 1]
        self._w[-1] = 1.0
        self._ref_shape = (n, 2)
        self._lock = threading.Lock()
        self.reset()

    @classmethod
    def from_config(cls, vlip: Vlip, config: MpcConfig) -> Mpc:
        if not isinstance(config, MpcConfig):
            raise ValueError(f"config: expected a wair.control.mpc.MpcConfig, got {type(config).__name__}")
        return cls(vlip, **config.keywords())

    def reset(self) -> None:
        """Forget the warm start, the linearisation point, the last plan and the last force."""
        with self._lock:
            self._qp = None
            self._xi_lin = math.nan  # COP-frame position of the linearisation point, m
            self._ly_lin = math.nan  # lambda_y of the linearisation point, N
            self._u_last = (0.0, self.config.lambda_min)  # last applied force
            self._plan = None  # last successful plan, (horizon, 2)
            self._plan_age = 0  # steps since that plan was computed
            self._g = None
            self._model = None  # the current linearisation (condensing.Model)

    # ------------------------------------------------------------------ step
    def solve(self, x0: np.ndarray, x_ref: np.ndarray, x_cop: float) -> MpcResult:
        """One MPC step from state ``x0`` (m, m/s) toward ``x_ref`` ((horizon, 2)) about ``x_cop`` (m)."""
        with self._lock:
            t0 = time.perf_counter_ns()
            w = _load(self._w, x0, x_ref, x_cop, self._ref_shape)
            status, iterations, relin, plan, fallback = self._step(w)
            if status == SOLVED:
                self._plan, self._plan_age = plan, 0
                lx, ly = float(plan[0, 0]), float(plan[0, 1])
                plan = plan.copy()
            else:
                lx, ly, fallback = self._fallback()
                plan = np.full(self._ref_shape, np.nan)
            self._u_last = (lx, ly)
            t = (time.perf_counter_ns() - t0) * 1e-3
        return MpcResult(np.array([lx, ly]), status, iterations, t, plan, fallback, relin)

    def _step(self, w: np.ndarray) -> tuple[str, int, bool, np.ndarray | None, str]:
        """(status, iterations, relinearised, plan or None, "" or "active_set") of the QP of ``w``."""
        c = self.config
        if self._infeasible:
            return "infeasible_bounds", 0, False, None, ""
        # NaN or inf anywhere in the data (a solver would spin on it). hypot neither overflows
        # nor warns (w @ w overflows beyond ~1e154 m); this is the hot path, hence no np.isfinite.
        size = math.hypot(*w.tolist())
        if not math.isfinite(size) and not np.isfinite(w).all():
            return "not_finite", 0, False, None, ""
        nu = 2 * self.horizon
        xi0 = float(w[0]) - float(w[2 + nu])
        # The point is NaN before the first solve, so "not <=" is True then.
        relin = not (
            abs(self._u_last[1] - self._ly_lin) <= c.relinearise_dlambda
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
                status, x, more = _rescue(self._models, self._model, self._limits, w, g, self.config.eps_abs)
                iterations += more
                ok = status == SOLVED and self._admissible(float(x[0]), float(x[1]))
                fallback = "active_set"
        if status == SOLVED and not ok:
            status = "not_finite" if not math.isfinite(float(x[0]) + float(x[1])) else "constraint_violation"
        plan = x[:nu].reshape(self._ref_shape).copy() if ok else None  # ProxSuite's x is a view
        return status, iterations, relin, plan, fallback if ok else ""

    def _relinearise(self, xi0: float) -> bool:
        """Switch to the model about the current point (the module docstring's rule); False if
        that model overflows float64 (the current one is kept)."""
        ly = self._u_last[1]
        model = self._models.on_grid(ly) if self._cop else self._models.at(xi0, ly)
        if not model.finite:
            return False
        self._model = model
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
        nu, lim = 2 * self.horizon, self._limits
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
        if self._plan is not None and self._plan_age < self.horizon:
            u, kind = self._plan[self._plan_age], "plan"
        else:
            u, kind = self._u_last, "hold"
        return (*self._limits.project(float(u[0]), float(u[1])), kind)

    # ------------------------------------------------------------------ introspection
    def qp(self) -> QpData:
        """Copies of the QP data of the last solve (for reference solves and benchmarks)."""
        with self._lock:
            if self._g is None:
                raise RuntimeError("Mpc.qp: no QP yet; call solve first")
            if self._dense:
                return self._limits.condensed(self._H.copy(), self._g.copy())
            h = np.diag(np.concatenate([self._condensing.r, self._condensing.q]))
            return self._limits.uncondensed(h, self._g.copy(), self._model.a.copy(), self._b_eq.copy())

    def predict(self, x0: np.ndarray, plan: np.ndarray, x_cop: float) -> np.ndarray:
        """States X_1..X_N (slope frame, (horizon, 2)) that the current model predicts for ``plan``
        ((horizon, 2), N) from ``x0`` (m, m/s) about ``x_cop`` (m)."""
        x = _real_array("x0", x0, (2,), "[x_com, xdot_com] (m, m/s)").astype(float)
        plan = _real_array("plan", plan, self._ref_shape, "a force [lambda_x, lambda_y] (N) per step")
        x_cop = _real_number("x_cop", x_cop, "the COP (m)")
        with self._lock:
            if self._model is None:
                raise RuntimeError("Mpc.predict: no model yet; call solve first")
            fggd = self._model.fggd
        out = rollout(fggd, x - [x_cop, 0.0], plan.astype(float))
        out[:, 0] += x_cop
        return out


def _rescue(
    models: PredictionModels,
    model: Model,
    limits: ForceLimits,
    w: np.ndarray,
    g: np.ndarray | None,
    eps: float,
) -> tuple[str, np.ndarray, int]:
    """(status, U, iterations) of the exact active-set solve of the condensed QP of ``model``
    (either form; ``g`` its linear term if known, else M w); "unsolved" if that fails too (the QP
    is feasible: only data beyond double precision's reach get here)."""
    condensed = models.condensed(model)
    nan = np.full(len(limits.lb), np.nan)
    if condensed is None:
        return "unsolved", nan, 0
    hess, m = condensed
    if g is None:
        with np.errstate(over="ignore", invalid="ignore"):
            g = m @ w
    if not np.isfinite(g).all():
        return "overflow", nan, 0
    x, status, iterations = limits.solve_exact(hess, g, eps)
    return (status if status == SOLVED else "unsolved"), x, iterations


# ---------------------------------------------------------------------- argument checks
def _load(w: np.ndarray, x0, x_ref, x_cop, shape: tuple) -> np.ndarray:
    """``w`` = [x0, x_ref (flattened), x_cop, 1] from checked arguments (ValueError naming the
    bad one). The checks' fast path (float arrays of the right shape, a float) is inline: hot path."""
    nu = 2 * shape[0]
    if not (type(x0) is np.ndarray and x0.dtype.kind == "f" and x0.shape == (2,)):
        x0 = _real_array("x0", x0, (2,), "[x_com, xdot_com] (m, m/s)")
    if not (type(x_ref) is np.ndarray and x_ref.dtype.kind == "f" and x_ref.shape == shape):
        x_ref = _real_array("x_ref", x_ref, shape, "a state [x_com, xdot_com] per step")
    w[0:2] = x0
    w[2 : 2 + nu] = x_ref.reshape(nu)
    w[2 + nu] = x_cop if type(x_cop) is float else _real_number("x_cop", x_cop, "the COP (m)")
    return w


def _real_array(name: str, value, shape: tuple, what: str) -> np.ndarray:
    """``value`` as an array of real numbers (integer or floating dtype, not bool) of ``shape``."""
    try:
        a = np.asarray(value)
    except (ValueError, TypeError) as e:
        raise ValueError(
            f"{name}: expected real numbers of shape {shape}, {what}; got {value!r} ({e})"
        ) from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{name}: expected real numbers of shape {shape}, {what}; got dtype {a.dtype}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, {what}; got {a.shape}")
    return a


def _real_number(name: str, value, what: str) -> float:
    """``value`` as a float: a Python or NumPy real number or a 0-d real array, not bool."""
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if not ok and isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "fiu":
        ok = True
    if not ok:
        raise ValueError(f"{name}: expected a real number, {what}; got {value!r} ({type(value).__name__})")
    return float(value)
