"""QP model-predictive control of the VLIP (paper section "MPC with QP", eqs. 14-18), ProxSuite.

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
  passed to ProxSuite) only when the model is re-linearised. The point is the COP-frame origin,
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
  use) and re-linearising costs a Hessian update in ProxSuite only. ``linearise_about="state"``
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
- Solver: ``proxsuite.proxqp.dense`` on the condensed QP (``qp_form="dense"``), or
  ``proxsuite.proxqp.sparse`` on the uncondensed QP with the states as variables and the
  dynamics as equalities (``qp_form="sparse"``, cost linear in the horizon). The QP object is
  built once; each step passes only the new linear term (and, sparse, the initial-state
  equality), the Hessian (sparse: the dynamics) only after re-linearising, and warm-starts from
  the previous solution. The first solve after construction or after a failure is cold (a
  warm-started solve before any solve crashes ProxSuite 0.8.0). Tolerances: eps_abs 1e-9 on
  the residuals and on the duality gap (abs 1e-9, rel 1e-12), which is what makes the forces
  exact: without the gap test ProxSuite can stop on the wrong active set. Up to a horizon of
  ``SMALL_HORIZON`` it gets a tiny proximal weight and penalties (one Newton step per warm
  solve, measured); beyond, its defaults, which converge more reliably there.
  ``solver_settings`` overrides any ProxSuite setting.
- Failures: a solve whose status is not "solved", or whose u_0 is not finite or violates a
  constraint by more than ``check_tol`` (N), is counted as a failure and u_0 is replaced by a
  fallback, reported in the result: "plan" (the next input of the last successful plan, while
  it lasts, i.e. for up to horizon - 1 consecutive failures) or "hold" (the last applied
  force). Either is then projected onto the bounds and the cone (lambda_y first, so a lower
  bound above an upper bound yields lambda_min), so the applied force is always finite. The QP
  is infeasible only if lambda_min > lambda_y_max; that is detected before calling ProxSuite
  (which does not detect it and would spend its whole iteration budget): status
  "infeasible_bounds". Non-finite data (NaN, inf) gives "not_finite" without a solve. The
  iteration budget is ``max_iter`` outer times ``max_iter`` inner ProxSuite iterations.
- Timing: ``solve_time_us`` is the wall time of the whole :meth:`Mpc.solve` call (QP data
  update, ProxSuite solve, checks and extraction of u_0), not ProxSuite's internal timer.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sps
from proxsuite import proxqp

from ..dynamics.vlip import DISCRETISATIONS, Vlip, discretise_affine, zoh

QP_FORMS = ("dense", "sparse")
SMALL_HORIZON = 10  # up to this horizon, ProxSuite gets the one-step settings (see _new_qp)

# Defaults (SI units); the module docstring says why.
LAMBDA_MIN = 5.0  # N, minimum normal force (eq. 18)
MAX_HORIZON = 1000  # steps; the condensed QP's dense matrices grow with its square
LAMBDA_X_MAX = 200.0  # N, |lambda_x| bound
LAMBDA_Y_MAX = 200.0  # N, lambda_y upper bound
Q_POSITION = 1e6  # 1/m^2
Q_VELOCITY = 3e4  # 1/(m/s)^2
R_LAMBDA_X = 1.0  # 1/N^2
R_LAMBDA_Y = 0.1  # 1/N^2
RELINEARISE_DLAMBDA = 5.0  # N, drift of the applied normal force that triggers re-linearising
RELINEARISE_DX = 0.05  # m, drift of the COM that triggers it (linearise_about="state" only)
LAMBDA_GRID = 1.0  # N, spacing of the normal forces the "cop" model is linearised about
LINEARISE_ABOUT = ("cop", "state")

_STATUS = {
    proxqp.PROXQP_SOLVED: "solved",
    proxqp.PROXQP_MAX_ITER_REACHED: "max_iter",
    proxqp.PROXQP_PRIMAL_INFEASIBLE: "primal_infeasible",
    proxqp.PROXQP_DUAL_INFEASIBLE: "dual_infeasible",
    proxqp.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE: "closest_primal_feasible",
    proxqp.PROXQP_NOT_RUN: "not_run",
}


@dataclass
class MpcResult:
    """One MPC step. Forces in N, slope frame, [lambda_x, lambda_y]."""

    u0: np.ndarray  # (2,) the force to apply (the QP's u_0, or the fallback)
    status: str  # "solved", or why not: "max_iter", "primal_infeasible", "not_finite", ...
    iterations: int  # ProxSuite iterations of this solve
    solve_time_us: float  # wall time of the whole step, us
    plan: np.ndarray  # (horizon, 2) the QP's U (NaN where the solve gave none)
    fallback: str  # "" when u0 is the QP's, else "plan" or "hold"
    relinearised: bool  # whether the model (and the Hessian) was rebuilt this step

    @property
    def success(self) -> bool:
        return self.status == "solved"


@dataclass
class QpData:
    """The QP of the last solve: min 1/2 U'HU + g'U s.t. A U = b, l <= C U <= u, lb <= U <= ub.

    Dense form: U is the inputs, A and b are empty. Sparse form: U = [inputs, states],
    the dynamics are A U = b and the force bounds are rows of C (lb, ub are +-inf).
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
    n_inputs: int  # the first n_inputs entries of U are the forces


class Mpc:
    """Condensed QP-MPC of the VLIP over ``horizon`` steps of ``dt`` (s), friction ``mu``.

    ``solve(x0, x_ref, x_cop)`` takes the current state [x_com, xdot_com] (m, m/s, slope frame),
    the reference states X_ref,1..N of the horizon (shape (horizon, 2)) and the COP position
    x_cop (m), and returns an :class:`MpcResult` whose ``u0`` is the force to apply over the
    next ``dt``. See the module docstring for the cost, the constraints and the rules.
    """

    def __init__(
        self,
        vlip: Vlip,
        horizon: int = 5,
        dt: float = 0.01,
        mu: float = 0.5,
        *,
        discretisation: str = "euler",
        lambda_min: float = LAMBDA_MIN,
        lambda_x_max: float = LAMBDA_X_MAX,
        lambda_y_max: float = LAMBDA_Y_MAX,
        q_position: float = Q_POSITION,
        q_velocity: float = Q_VELOCITY,
        r_lambda_x: float = R_LAMBDA_X,
        r_lambda_y: float = R_LAMBDA_Y,
        linearise_about: str = "cop",
        relinearise_dlambda: float = RELINEARISE_DLAMBDA,
        relinearise_dx: float = RELINEARISE_DX,
        lambda_grid: float = LAMBDA_GRID,
        qp_form: str = "dense",
        eps_abs: float = 1e-9,
        max_iter: int = 50,
        check_tol: float = 1e-6,
        solver_settings: dict | None = None,
    ) -> None:
        if not isinstance(vlip, Vlip):
            raise ValueError(f"vlip: expected a wair.Vlip, got {type(vlip).__name__}")
        _check_int("horizon", horizon, 1)
        if horizon > MAX_HORIZON:
            raise ValueError(f"horizon: expected at most {MAX_HORIZON} steps, got {horizon}")
        _check_int("max_iter", max_iter, 1)
        if discretisation not in DISCRETISATIONS:
            raise ValueError(f"discretisation: expected one of {DISCRETISATIONS}, got {discretisation!r}")
        if linearise_about not in LINEARISE_ABOUT:
            raise ValueError(f"linearise_about: expected one of {LINEARISE_ABOUT}, got {linearise_about!r}")
        if qp_form not in QP_FORMS:
            raise ValueError(f"qp_form: expected one of {QP_FORMS}, got {qp_form!r}")
        for name, value in {
            "dt": dt, "mu": mu, "q_position": q_position, "q_velocity": q_velocity,
            "r_lambda_x": r_lambda_x, "r_lambda_y": r_lambda_y, "eps_abs": eps_abs, "check_tol": check_tol,
            "lambda_grid": lambda_grid,
        }.items():  # fmt: skip
            _check_real(name, value, positive=True)
        for name, value in {
            "lambda_min": lambda_min, "lambda_x_max": lambda_x_max, "lambda_y_max": lambda_y_max,
        }.items():  # fmt: skip
            _check_real(name, value, positive=False)
        _check_real("relinearise_dx", relinearise_dx, positive=False, allow_inf=True)
        _check_real("relinearise_dlambda", relinearise_dlambda, positive=False, allow_inf=True)
        # A lower bound above an upper one is accepted on purpose: the QP is then infeasible
        # and every step is a counted failure with a fallback, which is what a run reports.
        # It is the only way this QP can be infeasible (lambda_x = 0, lambda_y = lambda_min is
        # admissible otherwise), and ProxSuite does not detect contradicting box bounds (it
        # runs to its iteration limit, 0.1 s a step measured), so it is detected here.
        self.infeasible = lambda_min > lambda_y_max
        self.vlip = vlip
        self.horizon = n = int(horizon)
        self.dt = float(dt)
        self.mu = float(mu)
        self.discretisation = discretisation
        self.qp_form = qp_form
        self.lambda_min = float(lambda_min)
        self.lambda_x_max = float(lambda_x_max)
        self.lambda_y_max = float(lambda_y_max)
        self.weights = {"q_position": float(q_position), "q_velocity": float(q_velocity)}
        self.weights |= {"r_lambda_x": float(r_lambda_x), "r_lambda_y": float(r_lambda_y)}
        self.linearise_about = linearise_about
        self.relinearise_dlambda = float(relinearise_dlambda)
        self.relinearise_dx = float(relinearise_dx) if linearise_about == "state" else math.inf
        self.lambda_grid = float(lambda_grid)
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)
        self.check_tol = float(check_tol)
        self.solver_settings = dict(solver_settings or {})  # ProxSuite settings, applied last
        probe = proxqp.dense.QP(1, 0, 0).settings
        for name in self.solver_settings:
            if not hasattr(probe, name):
                raise ValueError(f"solver_settings: ProxSuite has no setting {name!r}")

        nu = 2 * n
        self._q = np.tile([float(q_position), float(q_velocity)], n)
        self._r = np.tile([float(r_lambda_x), float(r_lambda_y)], n)
        # U_hold = P Z_ref (COP frame): lambda_x,hold,k = lambda_min (x - dt xdot / 2)_ref,k / y0.
        k_hold = self.lambda_min / vlip.params.vlip_height
        p_hold = np.zeros((nu, nu))
        for k in range(n):
            p_hold[2 * k, 2 * k] = k_hold
            p_hold[2 * k, 2 * k + 1] = -0.5 * self.dt * k_hold
        self._p_hold = p_hold
        self._rp = self._r[:, None] * p_hold
        # Constant constraint data: force bounds as box constraints, the cone as 2 rows per step.
        self._lb = np.tile([-self.lambda_x_max, self.lambda_min], n)
        self._ub = np.tile([self.lambda_x_max, self.lambda_y_max], n)
        self._cone = np.zeros((nu, nu))
        for k in range(n):
            self._cone[2 * k, 2 * k : 2 * k + 2] = [1.0, -self.mu]  # lambda_x - mu lambda_y <= 0
            self._cone[2 * k + 1, 2 * k : 2 * k + 2] = [-1.0, -self.mu]  # -lambda_x - mu lambda_y <= 0
        self._cone_l = np.full(nu, -np.inf)
        self._cone_u = np.zeros(nu)
        # Condensing work arrays. Block (i, j) of the condensed H is F^(i-j) G for j <= i.
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        self._block_index = np.where(j <= i, i - j + 1, 0)  # 0 picks the zero block
        self._eye2 = np.eye(2)
        self._lower = np.kron(np.tril(np.ones((n, n))), np.eye(2))  # block lower-triangular ones
        self._neg_rp = -self._rp
        # d(w)/d(x_cop) on the COP-frame quantities: -1 on x_0's position and on each reference position.
        self._cop_shift = np.zeros(nu + 2)
        self._cop_shift[0 : nu + 2 : 2] = -1.0
        # The linear term is g = M w with w = [x_0, Z_ref (flattened), x_cop, 1], slope frame.
        self._w = np.empty(nu + 4)
        self._w[-1] = 1.0
        if qp_form == "sparse":
            # U = [inputs, states]; g = [-R U_hold, -Q Z_ref] in the COP frame, constant in w.
            e = np.zeros(nu)
            e[0::2] = 1.0
            m = np.zeros((2 * nu, nu + 4))
            m[:nu, 2 : 2 + nu] = -self._rp
            m[:nu, 2 + nu] = self._rp @ e
            m[nu:, 2 : 2 + nu] = -np.diag(self._q)
            m[nu:, 2 + nu] = self._q * e
            self._M_sparse = m
        # Models by linearisation point; in "cop" mode the point is lambda_y alone, on a grid.
        self._models: dict = {}
        if linearise_about == "cop" and n <= SMALL_HORIZON and not self.infeasible:
            top = min(self.lambda_y_max, self.lambda_min + 400 * self.lambda_grid)
            self._build_grid(range(self._grid_key(self.lambda_min), self._grid_key(top) + 1))
        self._ref_shape = (n, 2)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the warm start, the linearisation point, the last plan and the last force."""
        self._qp = None
        self._cold = True
        self._xi_lin = math.nan  # COP-frame position of the linearisation point, m
        self._ly_lin = math.nan  # lambda_y of the linearisation point, N
        self._u_last = np.array([0.0, self.lambda_min])  # last applied force
        self._plan = None  # last successful plan, (horizon, 2)
        self._plan_age = 0  # steps since that plan was computed
        self._H = self._g = None
        self._model = None  # (F, G, gd) of the current linearisation

    # ------------------------------------------------------------------ model
    def _discretise(self, xi: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b, c = self.vlip.linearise(xi, u, 0.0)  # COP frame: x_cop = 0
        if self.discretisation == "zoh":
            return zoh(a, b, c, self.dt)
        return discretise_affine(a, b, c, self.dt, "euler")

    def _condense(self, f: np.ndarray, g: np.ndarray, gd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hessian and linear-term map (H, M) of the condensed QP of x_{k+1} = F x_k + G u_k + gd.

        Works on one model or on a stack of K (leading axis: F (K, 2, 2), G (K, 2, 2), gd (K, 2)).
        """
        n = self.horizon
        nu = 2 * n
        # Powers of the 2x2 F by Cayley-Hamilton, F^2 = tr F F - det F I, so F^k = a_k I + b_k F
        # with a scalar recursion: O(N) scalars instead of N matrix products.
        tr = f[..., 0, 0] + f[..., 1, 1]
        det = f[..., 0, 0] * f[..., 1, 1] - f[..., 0, 1] * f[..., 1, 0]
        ab = np.empty((2, n + 1, *np.shape(tr)))
        a, b = np.ones_like(tr), np.zeros_like(tr)
        for k in range(n + 1):
            ab[0, k], ab[1, k] = a, b
            a, b = -det * b, a + tr * b
        ab = np.moveaxis(ab, 1, -1)[..., None, None]  # (2, [K,] n+1, 1, 1)
        pw = ab[0] * self._eye2 + ab[1] * f[..., None, :, :]  # F^0 .. F^N
        ga = np.concatenate([g, gd[..., :, None]], axis=-1)  # [G, gd]
        fga = (f @ ga)[..., None, :, :]
        fg = ab[0, ..., :n, :, :] * ga[..., None, :, :] + ab[1, ..., :n, :, :] * fga  # F^k [G, gd]
        blocks = np.zeros((*fg.shape[:-3], n + 1, 2, 2))
        blocks[..., 1:, :, :] = fg[..., :2]  # block 0 stays zero
        lead = blocks.shape[:-3]
        hc = np.moveaxis(blocks[..., self._block_index, :, :], -3, -2).reshape(*lead, nu, nu)
        v = fg[..., 2].reshape(*lead, nu, 1)
        v = (self._lower @ v)[..., 0]  # V_k = sum_{j<k} F^j gd
        hq = np.swapaxes(hc, -1, -2) * self._q  # H' Q
        hess = hq @ hc
        hess += np.diag(self._r)
        # g = H'Q (W xi_0 + V - Z_ref) - R U_hold(Z_ref) with xi_0 = x_0 - [x_cop, 0] and the
        # COP-frame Z_ref = Z_ref - x_cop [1, 0, 1, 0, ...]: g = M [x_0, Z_ref, x_cop, 1].
        m = np.empty((*lead, nu, nu + 4))
        m[..., 0:2] = hq @ pw[..., 1:, :, :].reshape(*lead, nu, 2)  # H'Q W, W = [F; F^2; ...; F^N]
        m[..., 2 : 2 + nu] = self._neg_rp - hq
        m[..., 2 + nu] = m[..., : 2 + nu] @ self._cop_shift
        m[..., 3 + nu] = (hq @ v[..., None])[..., 0]
        return hess, m

    def _uncondensed(self, f: np.ndarray, g: np.ndarray, gd: np.ndarray) -> tuple[np.ndarray, ...]:
        """Dynamics of the uncondensed QP, X_{k+1} - F X_k - G u_k = gd and X_1 - G u_0 = F xi_0 + gd:
        (A_eq, b_eq with b_0 to be filled, Mb with b_0 = Mb w)."""
        n = self.horizon
        nu = 2 * n
        a = np.zeros((nu, 2 * nu))
        for k in range(n):
            a[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = -g
            a[2 * k : 2 * k + 2, nu + 2 * k : nu + 2 * k + 2] = self._eye2
            if k > 0:
                a[2 * k : 2 * k + 2, nu + 2 * k - 2 : nu + 2 * k] = -f
        b_eq = np.tile(gd, n)
        mb = np.zeros((2, nu + 4))
        mb[:, 0:2] = f
        mb[:, 2 + nu] = -f[:, 0]
        mb[:, 3 + nu] = gd
        return a, b_eq, mb

    def _grid_key(self, lambda_y: float) -> int:
        return int(round(lambda_y / self.lambda_grid))

    def _build_grid(self, keys) -> None:
        """Models of the "cop" linearisation at the grid points ``keys``, condensed in one batch."""
        keys = list(keys)
        if not keys:
            return
        fggd = [self._discretise(np.zeros(2), np.array([0.0, k * self.lambda_grid])) for k in keys]
        if self.qp_form == "dense":
            f, g, gd = (np.array([m[i] for m in fggd]) for i in range(3))
            hs, ms = self._condense(f, g, gd)
        for i, key in enumerate(keys):
            model = {"fggd": fggd[i], "xi": 0.0, "ly": key * self.lambda_grid}
            if self.qp_form == "dense":
                model["H"], model["M"] = hs[i], ms[i]
            else:
                model["A"], model["b"], model["Mb"] = self._uncondensed(*fggd[i])
                model["A_csc"] = sps.csc_matrix(model["A"])
            self._models[key] = model

    def _model_at(self, xi_lin: float, ly_lin: float, key=None) -> dict:
        """The model linearised about xi = xi_lin (COP frame), lambda_y = ly_lin, and its QP data;
        cached under ``key`` (the grid index of ly_lin in "cop" mode)."""
        model = self._models.get(key) if key is not None else None
        if model is None:
            f, g, gd = self._discretise(np.array([xi_lin, 0.0]), np.array([0.0, ly_lin]))
            model = {"fggd": (f, g, gd), "xi": xi_lin, "ly": ly_lin}
            if self.qp_form == "dense":
                model["H"], model["M"] = self._condense(f, g, gd)
            else:
                model["A"], model["b"], model["Mb"] = self._uncondensed(f, g, gd)
                model["A_csc"] = sps.csc_matrix(model["A"])
            if key is not None:
                self._models[key] = model
        return model

    def _relinearise(self, xi0: float, xdot0: float) -> None:
        """Switch to the model about the current point (see the module docstring's rule)."""
        ly = float(self._u_last[1])
        if self.linearise_about == "cop":
            key = self._grid_key(ly)
            model = self._model_at(0.0, key * self.lambda_grid, key)
        else:
            model = self._model_at(xi0, ly)
        self._model = model["fggd"]
        if self.qp_form == "dense":
            self._H, self._M = model["H"], model["M"]
        else:
            self._M = self._M_sparse
            self._A_eq, self._Mb = model["A"], model["Mb"]
            self._A_csc = model["A_csc"]
            self._b_eq = model["b"].copy()
        self._xi_lin, self._ly_lin = model["xi"], ly if self.linearise_about == "state" else model["ly"]

    # ------------------------------------------------------------------ solver
    def _new_qp(self):
        nu = 2 * self.horizon
        if self.qp_form == "dense":
            qp = proxqp.dense.QP(nu, 0, nu, True)
        else:
            qp = proxqp.sparse.QP(2 * nu, nu, 2 * nu)
        s = qp.settings
        s.eps_abs = self.eps_abs
        s.eps_rel = 0.0
        # Without the duality-gap test, primal and dual residuals can pass with the wrong
        # active set (u_0 off by 0.4 N measured at eps 1e-7); with it, one iteration mostly.
        s.check_duality_gap = True
        s.eps_duality_gap_abs = self.eps_abs
        s.eps_duality_gap_rel = 1e-12
        if self.horizon <= SMALL_HORIZON:
            # The Hessian is positive definite (R > 0): a tiny primal proximal weight and small
            # penalties let one warm-started Newton step land on the solution. Measured on longer
            # horizons, ProxSuite's defaults converge more reliably, so they are kept there.
            s.default_rho = 1e-9
            s.refactor_rho_threshold = 1e-10
            s.default_mu_in = 1e-6
            s.mu_min_in = 1e-9
            s.default_mu_eq = 1e-6
            s.mu_min_eq = 1e-9
        s.max_iter = self.max_iter
        s.max_iter_in = self.max_iter
        for name, value in self.solver_settings.items():
            setattr(s, name, value)
        s.initial_guess = proxqp.EQUALITY_CONSTRAINED_INITIAL_GUESS
        if self.qp_form == "dense":
            qp.init(self._H, self._g, None, None, self._cone, self._cone_l, self._cone_u, self._lb, self._ub)
        else:
            c, lo, hi = self._sparse_constraints()
            h = sps.diags(np.concatenate([self._r, self._q])).tocsc()
            qp.init(h, self._g, self._A_csc, self._b_eq, sps.csc_matrix(c), lo, hi)
        return qp

    def _sparse_constraints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        nu = 2 * self.horizon
        c = np.zeros((2 * nu, 2 * nu))
        c[:nu, :nu] = self._cone
        c[nu:, :nu] = np.eye(nu)
        return c, np.concatenate([self._cone_l, self._lb]), np.concatenate([self._cone_u, self._ub])

    # ------------------------------------------------------------------ step
    def solve(self, x0: np.ndarray, x_ref: np.ndarray, x_cop: float) -> MpcResult:
        """One MPC step from state ``x0`` (m, m/s) toward ``x_ref`` ((horizon, 2)) about ``x_cop`` (m)."""
        t0 = time.perf_counter_ns()
        x0 = np.asarray(x0, dtype=float)
        x_ref = np.asarray(x_ref, dtype=float)
        if x0.shape != (2,):
            raise ValueError(f"x0: expected shape (2,) [x_com, xdot_com], got {x0.shape}")
        if x_ref.shape != self._ref_shape:
            raise ValueError(f"x_ref: expected shape {self._ref_shape} (a state per step), got {x_ref.shape}")
        nu = 2 * self.horizon
        w = self._w
        w[0:2] = x0
        w[2 : 2 + nu] = x_ref.reshape(nu)
        w[2 + nu] = x_cop
        status, iterations, relin = "not_finite", 0, False
        plan = None
        if self.infeasible:
            status = "infeasible_bounds"
        elif math.isfinite(w @ w):  # NaN or inf anywhere in the data (ProxSuite would spin on it)
            xi0 = float(w[0]) - float(w[2 + nu])
            # The point is NaN before the first solve, so "not <=" is True then.
            relin = not (
                abs(float(self._u_last[1]) - self._ly_lin) <= self.relinearise_dlambda
                and (self.relinearise_dx == math.inf or abs(xi0 - self._xi_lin) <= self.relinearise_dx)
            )
            if relin:
                self._relinearise(xi0, float(w[1]))
            self._g = g = self._M @ w
            qp = self._qp
            if self.qp_form == "sparse":
                self._b_eq[0:2] = self._Mb @ w
            if qp is None:
                self._qp = qp = self._new_qp()
            elif self.qp_form == "dense":
                if relin:
                    qp.update(H=self._H, g=g)
                else:
                    qp.update(g=g)
            elif relin:
                qp.update(g=g, A=self._A_csc, b=self._b_eq)
            else:
                qp.update(g=g, b=self._b_eq)
            if self._cold:
                qp.settings.initial_guess = proxqp.EQUALITY_CONSTRAINED_INITIAL_GUESS
            qp.solve()
            res = qp.results
            info = res.info
            status = _STATUS.get(info.status, "unknown")
            iterations = info.iter
            plan = res.x[:nu].reshape(self._ref_shape).copy()  # res.x is a view into ProxSuite
            lx, ly = float(plan[0, 0]), float(plan[0, 1])
            if status == "solved" and not self._admissible(lx, ly):
                status = "not_finite" if not math.isfinite(lx + ly) else "constraint_violation"
        if status == "solved":
            u0, fallback = plan[0], ""
            self._plan, self._plan_age = plan, 0
            if self._cold:
                self._qp.settings.initial_guess = proxqp.WARM_START_WITH_PREVIOUS_RESULT
                self._cold = False
        else:
            u0, fallback = self._fallback()
            self._cold = True  # the next solve starts cold: the failed iterate is no warm start
            if plan is None:
                plan = np.full(self._ref_shape, np.nan)
        self._u_last = u0
        return MpcResult(u0, status, iterations, (time.perf_counter_ns() - t0) * 1e-3, plan, fallback, relin)

    def _admissible(self, lx: float, ly: float) -> bool:
        """Whether a force satisfies the bounds and the cone to ``check_tol`` (False for NaN)."""
        tol = self.check_tol
        return (
            self.lambda_min - tol <= ly <= self.lambda_y_max + tol
            and abs(lx) <= self.lambda_x_max + tol
            and abs(lx) <= self.mu * ly + tol
        )

    def _fallback(self) -> tuple[np.ndarray, str]:
        """The defined action when the QP gives no admissible u_0 (see the module docstring)."""
        self._plan_age += 1
        if self._plan is not None and self._plan_age < self.horizon:
            u, kind = self._plan[self._plan_age], "plan"
        else:
            u, kind = self._u_last, "hold"
        lx, ly = float(u[0]), float(u[1])
        if not math.isfinite(lx + ly):
            lx, ly = 0.0, self.lambda_min
        ly = max(min(ly, self.lambda_y_max), self.lambda_min)
        lx_max = min(self.lambda_x_max, self.mu * ly)
        return np.array([min(max(lx, -lx_max), lx_max), ly]), kind

    # ------------------------------------------------------------------ introspection
    def qp(self) -> QpData:
        """Copies of the QP data of the last solve (for reference solves and benchmarks)."""
        if self._g is None:
            raise RuntimeError("Mpc.qp: no QP yet; call solve first")
        nu = 2 * self.horizon
        if self.qp_form == "dense":
            return QpData(
                self._H.copy(), self._g.copy(), np.zeros((0, nu)), np.zeros(0), self._cone.copy(),
                self._cone_l.copy(), self._cone_u.copy(), self._lb.copy(), self._ub.copy(), nu,
            )  # fmt: skip
        c, lo, hi = self._sparse_constraints()
        h = np.diag(np.concatenate([self._r, self._q]))
        inf = np.full(2 * nu, np.inf)
        return QpData(h, self._g.copy(), self._A_eq.copy(), self._b_eq.copy(), c, lo, hi, -inf, inf, nu)

    def predict(self, x0: np.ndarray, plan: np.ndarray, x_cop: float) -> np.ndarray:
        """States X_1..X_N (slope frame, (horizon, 2)) that the current model predicts for ``plan``."""
        if self._model is None:
            raise RuntimeError("Mpc.predict: no model yet; call solve first")
        f, g, gd = self._model
        x = np.asarray(x0, dtype=float) - [x_cop, 0.0]
        out = np.empty((self.horizon, 2))
        for k in range(self.horizon):
            x = f @ x + g @ np.asarray(plan[k], dtype=float) + gd
            out[k] = x
        out[:, 0] += x_cop
        return out


def _check_int(name: str, value, low: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{name}: expected an integer >= {low}, got {value!r}")


def _check_real(name: str, value, positive: bool, allow_inf: bool = False) -> None:
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    ok = ok and not math.isnan(value) and (allow_inf or math.isfinite(value))
    ok = ok and (value > 0 if positive else value >= 0)
    if not ok:
        kind = ("positive" if positive else "non-negative") + ("" if allow_inf else " finite")
        raise ValueError(f"{name}: expected a {kind} number, got {value!r}")
