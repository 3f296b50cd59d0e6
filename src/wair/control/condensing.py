"""The VLIP MPC's prediction over the horizon as QP data (paper eqs. 14-16, 18).

The model over one step, in the COP frame xi = [x_com - x_cop, xdot_com] (m, m/s), is the
affine ``xi_{k+1} = F xi_k + G u_k + gd`` (``PredictionModels``: ``Vlip.linearise`` discretised
by Euler or zero-order hold), u = [lambda_x, lambda_y] (N). Over the horizon N the states
Z = [xi_1, ..., xi_N] and inputs U = [u_0, ..., u_{N-1}] give two QP forms
(``Condensing``):

- condensed (``qp_form="dense"``): Z = H U + W xi_0 + V, eq. 15 with the affine term
  V = [gd, (F + I) gd, ...] (row k of H holds F^(k-j) G in column j, the paper's last row has
  a typo), and the cost ||Z - Z_ref||_Q^2 + ||U - U_hold||_R^2 as 1/2 U' Hess U + g' U;
- uncondensed (``qp_form="sparse"``): U and Z both variables, the dynamics as equalities,
  cost diagonal: linear in the horizon.

In both the linear term is g = M w with w = [x_0, Z_ref (flattened), x_cop, 1] in the slope
frame: the COP shift and the hold-force reference U_hold = P Z_ref (lambda_x,hold,k =
lambda_min (x_ref - x_cop - dt xdot_ref / 2)_k / y0, see ``wair.control.mpc``) are folded
into M, so a step costs one matrix-vector product.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from itertools import repeat

import numpy as np
import scipy.sparse as sps

from ..dynamics.vlip import Vlip, discretise_affine, discretise_stack, zoh
from .qp import SOLVED, QpData, solve_exact


@dataclass
class ForceLimits:
    """The force constraints over the horizon (eq. 18, both sides of the cone), N.

    Box: ``lb <= U <= ub`` (|lambda_x| <= lambda_x_max, lambda_min <= lambda_y <= lambda_y_max);
    cone: ``cone_l <= cone U <= cone_u``, two rows a step, lambda_x - mu lambda_y <= 0 and
    -lambda_x - mu lambda_y <= 0.
    """

    mu: float
    lambda_min: float
    lambda_x_max: float
    lambda_y_max: float
    lb: np.ndarray
    ub: np.ndarray
    cone: np.ndarray
    cone_l: np.ndarray
    cone_u: np.ndarray

    @classmethod
    def build(
        cls, horizon: int, mu: float, lambda_min: float, lambda_x_max: float, lambda_y_max: float
    ) -> ForceLimits:
        nu = 2 * horizon
        cone = np.zeros((nu, nu))
        for k in range(horizon):
            cone[2 * k, 2 * k : 2 * k + 2] = [1.0, -mu]
            cone[2 * k + 1, 2 * k : 2 * k + 2] = [-1.0, -mu]
        lb = np.tile([-lambda_x_max, lambda_min], horizon)
        ub = np.tile([lambda_x_max, lambda_y_max], horizon)
        return cls(
            mu, lambda_min, lambda_x_max, lambda_y_max, lb, ub, cone, np.full(nu, -np.inf), np.zeros(nu)
        )

    def admissible(self, lx: float, ly: float, tol: float) -> bool:
        """Whether the force (lx, ly) satisfies the bounds and the cone to ``tol`` (False for NaN)."""
        return (
            self.lambda_min - tol <= ly <= self.lambda_y_max + tol
            and abs(lx) <= self.lambda_x_max + tol
            and abs(lx) <= self.mu * ly + tol
        )

    def project(self, lx: float, ly: float) -> tuple[float, float]:
        """(lx, ly) onto the bounds and the cone, lambda_y first: with lambda_min > lambda_y_max
        it is lambda_min, the one bound then violated; the cone and |lambda_x| always hold."""
        if not (math.isfinite(lx) and math.isfinite(ly)):
            lx, ly = 0.0, self.lambda_min
        ly = max(min(ly, self.lambda_y_max), self.lambda_min)
        lx_max = min(self.lambda_x_max, self.mu * ly)
        return min(max(lx, -lx_max), lx_max), ly

    def condensed(self, hess: np.ndarray, g: np.ndarray) -> QpData:
        """The condensed QP of Hessian ``hess`` and linear term ``g`` under these limits (copies)."""
        nu, copy = len(g), np.copy
        return QpData(
            hess, g, np.zeros((0, nu)), np.zeros(0), copy(self.cone), copy(self.cone_l), copy(self.cone_u),
            copy(self.lb), copy(self.ub), nu,
        )  # fmt: skip

    def solve_exact(self, hess: np.ndarray, g: np.ndarray, eps: float) -> tuple[np.ndarray, str, int]:
        """(U, status, iterations) of the condensed QP by the exact active-set method (DAQP)."""
        qp = {"H": hess, "g": g, "C": self.cone, "l": self.cone_l, "u": self.cone_u}
        return solve_exact(qp | {"l_box": self.lb, "u_box": self.ub}, eps)

    def uncondensed(self, h: np.ndarray, g: np.ndarray, a: np.ndarray, b: np.ndarray) -> QpData:
        """The uncondensed QP (U = [inputs, states]) of the dynamics ``a U = b``: the bounds as rows."""
        c, lo, hi = self.rows()
        inf = np.full(len(g), np.inf)
        return QpData(h, g, a, b, c, lo, hi, -inf, inf, len(self.lb))

    def rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(C, l, u) of the uncondensed QP (inputs first): the cone rows, then the box as rows."""
        nu = len(self.lb)
        c = np.zeros((2 * nu, 2 * nu))
        c[:nu, :nu] = self.cone
        c[nu:, :nu] = np.eye(nu)
        return c, np.concatenate([self.cone_l, self.lb]), np.concatenate([self.cone_u, self.ub])


def rollout(fggd: tuple[np.ndarray, np.ndarray, np.ndarray], xi: np.ndarray, plan: np.ndarray) -> np.ndarray:
    """States xi_1..xi_N ((N, 2), COP frame) of x_{k+1} = F x_k + G u_k + gd from ``xi`` under ``plan``."""
    f, g, gd = fggd
    out = np.empty((len(plan), 2))
    for k in range(len(plan)):
        xi = f @ xi + g @ plan[k] + gd
        out[k] = xi
    return out


class Condensing:
    """QP data of the horizon for one model (F, G, gd) or a stack of them.

    ``q`` = (q_position, q_velocity) (1/m^2, 1/(m/s)^2) and ``r`` = (r_lambda_x, r_lambda_y)
    (1/N^2) weight every predicted state and input; ``k_hold`` = lambda_min / y0 (N/m) and
    ``dt`` (s) make U_hold. Hand-written (no library condenses an affine LTI horizon) and
    batched: every grid model of the MPC is condensed in one call.
    """

    def __init__(
        self, horizon: int, dt: float, q: tuple[float, float], r: tuple[float, float], k_hold: float
    ):
        n = self.horizon = horizon
        nu = 2 * n
        self.q = np.tile([float(q[0]), float(q[1])], n)
        self.r = np.tile([float(r[0]), float(r[1])], n)
        # U_hold = P Z_ref (COP frame): lambda_x,hold,k = k_hold (x - dt xdot / 2)_ref,k.
        p_hold = np.zeros((nu, nu))
        for k in range(n):
            p_hold[2 * k, 2 * k] = k_hold
            p_hold[2 * k, 2 * k + 1] = -0.5 * dt * k_hold
        self._rp = rp = self.r[:, None] * p_hold
        self._neg_rp = -rp
        # Block (i, j) of the condensed H is F^(i-j) G for j <= i, taken from the flat stack of the
        # 2x3 blocks [0, 0], F^0 [G, gd], F^1 [G, gd], ... by entry (block 0: the zero block).
        i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
        block = np.where(j <= i, i - j + 1, 0)[:, None, :, None]
        row, col = np.arange(2)[None, :, None, None], np.arange(2)[None, None, None, :]
        self._h_entries = (6 * block + 3 * row + col).reshape(nu, nu)
        self._eye2 = np.eye(2)
        self._diag_r = np.diag(self.r)
        self._lower = np.kron(np.tril(np.ones((n, n))), np.eye(2))  # block lower-triangular ones
        # d(w)/d(x_cop) on the COP-frame quantities: -1 on x_0's position and on each reference position.
        self._cop_shift = np.zeros(nu + 2)
        self._cop_shift[0 : nu + 2 : 2] = -1.0

    @cached_property
    def sparse_map(self) -> np.ndarray:
        """Uncondensed: U = [inputs, states]; g = [-R U_hold, -Q Z_ref] in the COP frame = M w, M
        constant in w (2 nu x (nu + 4)); built on first use, like the other pieces of that form."""
        nu = 2 * self.horizon
        e = np.zeros(nu)
        e[0::2] = 1.0
        m = np.zeros((2 * nu, nu + 4))
        m[:nu, 2 : 2 + nu] = -self._rp
        m[:nu, 2 + nu] = self._rp @ e
        m[nu:, 2 : 2 + nu] = -np.diag(self.q)
        m[nu:, 2 + nu] = self.q * e
        return m

    @cached_property
    def sparse_hessian(self) -> sps.csc_matrix:
        """The uncondensed QP's Hessian, diag(R, Q) (CSC)."""
        return sps.diags(np.concatenate([self.r, self.q])).tocsc()

    @cached_property
    def _structure(self) -> tuple[np.ndarray, np.ndarray]:
        """(rows, columns) of the dynamics rows' structure (every entry of their 2x2 blocks, zero or
        not), so that every model's A_eq has one sparsity pattern: ProxSuite's sparse update keeps the
        pattern of its init and drops entries outside it (measured: a re-linearised model whose B
        gained a nonzero was solved with the old one, u_0 off by 0.4 N, status "solved")."""
        n = self.horizon
        nu = 2 * n
        structure = np.zeros((nu, 2 * nu), dtype=bool)
        for k in range(n):
            structure[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] = True
            structure[2 * k : 2 * k + 2, nu + 2 * k : nu + 2 * k + 2] = True
            if k > 0:
                structure[2 * k : 2 * k + 2, nu + 2 * k - 2 : nu + 2 * k] = True
        return np.nonzero(structure)

    def dense(self, f: np.ndarray, g: np.ndarray, gd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hessian and linear-term map (Hess, M) of the condensed QP of x_{k+1} = F x_k + G u_k + gd.

        Works on one model or on a stack of K (leading axis: F (K, 2, 2), G (K, 2, 2), gd (K, 2)),
        a model's the same bits either way (elementwise operations, and NumPy's stacked matmul is
        one BLAS call per matrix).
        """
        n = self.horizon
        nu = 2 * n
        lead = np.shape(f)[:-2]
        # Powers of the 2x2 F by Cayley-Hamilton, F^2 = tr F F - det F I, so F^k = a_k I + b_k F
        # with a scalar recursion: O(N) scalars instead of N matrix products.
        tr = f[..., 0, 0] + f[..., 1, 1]
        neg_det = -(f[..., 0, 0] * f[..., 1, 1] - f[..., 0, 1] * f[..., 1, 0])
        ab = np.empty((2, *lead, n + 1, 1, 1))
        a, b = np.ones_like(tr), np.zeros_like(tr)
        for k in range(n + 1):
            ab[0, ..., k, 0, 0], ab[1, ..., k, 0, 0] = a, b
            a, b = neg_det * b, a + tr * b
        w = ab[0, ..., 1:, :, :] * self._eye2 + ab[1, ..., 1:, :, :] * f[..., None, :, :]  # F^1 .. F^N
        ga = np.concatenate([g, gd[..., :, None]], axis=-1)  # [G, gd]
        fga = (f @ ga)[..., None, :, :]
        fg = ab[0, ..., :n, :, :] * ga[..., None, :, :] + ab[1, ..., :n, :, :] * fga  # F^k [G, gd]
        fg = np.concatenate([np.zeros((*lead, 1, 2, 3)), fg], axis=-3)  # after the zero block
        hc = np.take(fg.reshape(*lead, 6 * n + 6), self._h_entries, axis=-1)
        v = fg[..., 1:, :, 2].reshape(*lead, nu, 1)
        v = (self._lower @ v)[..., 0]  # V_k = sum_{j<k} F^j gd
        hq = np.swapaxes(hc, -1, -2) * self.q  # H' Q
        hess = hq @ hc
        hess += self._diag_r
        # g = H'Q (W xi_0 + V - Z_ref) - R U_hold(Z_ref) with xi_0 = x_0 - [x_cop, 0] and the
        # COP-frame Z_ref = Z_ref - x_cop [1, 0, 1, 0, ...]: g = M [x_0, Z_ref, x_cop, 1].
        m = np.empty((*lead, nu, nu + 4))
        m[..., 0:2] = hq @ w.reshape(*lead, nu, 2)  # H'Q W, W = [F; F^2; ...; F^N]
        np.subtract(self._neg_rp, hq, out=m[..., 2 : 2 + nu])
        m[..., 2 + nu] = m[..., : 2 + nu] @ self._cop_shift
        m[..., 3 + nu] = (hq @ v[..., None])[..., 0]
        return hess, m

    def csc(self, a_eq: np.ndarray) -> sps.csc_matrix:
        """``a_eq`` (from ``uncondensed``) as CSC with the one pattern of every model, zeros kept."""
        rows, cols = self._structure
        return sps.csc_matrix((a_eq[rows, cols], (rows, cols)), shape=a_eq.shape)

    def uncondensed(self, f: np.ndarray, g: np.ndarray, gd: np.ndarray) -> tuple[np.ndarray, ...]:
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


@dataclass
class Model:
    """One linearisation point (xi, lambda_y) = (``xi`` m, ``ly`` N) and its QP data: the
    discrete model ``fggd`` = (F, G, gd); dense: ``hess``, ``m``; sparse: ``a``, ``a_csc``,
    ``b``, ``mb`` (``Condensing``)."""

    fggd: tuple[np.ndarray, np.ndarray, np.ndarray]
    xi: float
    ly: float
    hess: np.ndarray | None = None
    m: np.ndarray | None = None
    a: np.ndarray | None = None
    a_csc: sps.csc_matrix | None = None
    b: np.ndarray | None = None
    mb: np.ndarray | None = None
    finite: bool = True  # whether all of it is finite (a long horizon of a fast pendulum overflows)


class PredictionModels:
    """The prediction models by linearisation point, with their QP data, cached on a grid.

    ``vlip.linearise`` (the generated C) about xi (COP frame, x_cop = 0) and u = [0, lambda_y]
    (A, B and c do not depend on xdot or lambda_x), discretised over ``dt`` (s) by
    ``discretisation``. ``grid`` (N): the spacing of the normal forces of the "cop" rule, whose
    models depend on lambda_y alone and are built once per grid point.
    """

    def __init__(
        self, vlip: Vlip, condensing: Condensing, discretisation: str, dt: float, dense: bool, grid: float
    ):
        self.vlip, self.condensing = vlip, condensing
        self.discretisation, self.dt, self.dense, self.grid = discretisation, dt, dense, grid
        self._grid: dict[int, Model] = {}

    def discretise(self, xi: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        a, b, c = self.vlip.linearise(xi, u, 0.0)  # COP frame: x_cop = 0
        if self.discretisation == "zoh":
            return zoh(a, b, c, self.dt)
        return discretise_affine(a, b, c, self.dt, "euler")

    @property
    def grid_models(self) -> dict[int, Model]:
        """The "cop" grid's models built so far, by grid index (a copy of the mapping)."""
        return dict(self._grid)

    def key(self, lambda_y: float) -> int:
        """The grid index nearest ``lambda_y`` (N)."""
        return int(round(lambda_y / self.grid))

    def build_grid(self, keys) -> None:
        """The models of the grid points ``keys``, linearised, discretised and condensed in one batch:
        bit for bit those of ``at(0.0, key * grid)``."""
        keys = list(keys)
        if not keys:
            return
        ly = np.array(keys, dtype=float) * self.grid
        with np.errstate(over="ignore", invalid="ignore"):
            f, g, gd = self._discretise_stack(ly)
            if not self.dense:
                for key, ly_k, *fggd in zip(keys, ly.tolist(), f, g, gd):
                    model = Model(tuple(fggd), 0.0, ly_k)
                    self._fill_sparse(model)
                    self._grid[key] = _checked(model)
                return
            hs, ms = self.condensing.dense(f, g, gd)
            finite = _finite_rows(f, g, gd, hs, ms)
        models = list(map(Model, zip(f, g, gd), repeat(0.0), ly.tolist(), hs, ms))
        for i in np.flatnonzero(~finite):
            models[i].finite = False
        self._grid.update(zip(keys, models))

    def _discretise_stack(self, ly: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``discretise`` about the COP-frame origin at each normal force of ``ly`` (N), stacked."""
        u = np.zeros((len(ly), 2))
        u[:, 1] = ly
        a, b, c = self.vlip.linearise(np.zeros((len(ly), 2)), u, 0.0)  # COP frame: x_cop = 0
        return discretise_stack(a, b, c, self.dt, self.discretisation)

    def start(self, lambda_min: float, top: float | None, cop: bool) -> Model:
        """The first model (about the COP-frame origin at ``lambda_min``, N); with ``top`` (N), the
        "cop" grid from ``lambda_min`` to it is built first, in one batch."""
        if top is not None:
            self.build_grid(range(self.key(lambda_min), self.key(top) + 1))
        return self.on_grid(lambda_min) if cop else self.at(0.0, lambda_min)

    def on_grid(self, lambda_y: float) -> Model:
        """The model about the COP-frame origin at the grid point nearest ``lambda_y`` (N)."""
        key = self.key(lambda_y)
        model = self._grid.get(key)
        if model is None:
            model = self._grid[key] = self.at(0.0, key * self.grid)
        return model

    def at(self, xi: float, lambda_y: float) -> Model:
        """The model about xi = ``xi`` (m, COP frame), lambda_y = ``lambda_y`` (N), not cached."""
        with np.errstate(over="ignore", invalid="ignore"):
            f, g, gd = self.discretise(np.array([xi, 0.0]), np.array([0.0, lambda_y]))
            model = Model((f, g, gd), xi, lambda_y)
            if self.dense:
                model.hess, model.m = self.condensing.dense(f, g, gd)
            else:
                self._fill_sparse(model)
        return _checked(model)

    def condensed(self, model: Model) -> tuple[np.ndarray, np.ndarray] | None:
        """(Hess, M) of the condensed QP of ``model`` (built on first use for a sparse-form model),
        None if it overflows float64."""
        if model.hess is None:
            with np.errstate(over="ignore", invalid="ignore"):
                model.hess, model.m = self.condensing.dense(*model.fggd)
        if not (np.isfinite(model.hess).all() and np.isfinite(model.m).all()):
            return None
        return model.hess, model.m

    def rescue(
        self, model: Model, limits: ForceLimits, w: np.ndarray | None, g: np.ndarray | None, eps: float
    ) -> tuple[str, np.ndarray, int]:
        """(status, U, iterations) of the exact active-set solve of the condensed QP of ``model``
        (either form) under ``limits``; ``g`` its linear term if known, else M w; ``eps`` DAQP's
        tolerance (N). "unsolved" if that fails too (the QP is feasible: only data beyond double
        precision's reach get here), "overflow" if g is not finite."""
        condensed = self.condensed(model)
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

    def _fill_sparse(self, model: Model) -> None:
        model.a, model.b, model.mb = self.condensing.uncondensed(*model.fggd)
        model.a_csc = self.condensing.csc(model.a)


def _checked(model: Model) -> Model:
    parts = (*model.fggd, model.hess, model.m, model.a, model.b, model.mb)
    model.finite = all(np.isfinite(p).all() for p in parts if p is not None)
    return model


def _finite_rows(*stacks: np.ndarray) -> np.ndarray:
    """Whether each model of the ``stacks`` (leading axis: the model) is finite in all of them."""
    finite = np.ones(len(stacks[0]), dtype=bool)
    for stack in stacks:
        finite &= np.isfinite(stack).reshape(len(stack), -1).all(axis=1)
    return finite
