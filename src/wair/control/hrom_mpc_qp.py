"""The QP of the HROM MPC (``wair.control.hrom_mpc``): its input constraints, the condensed
prediction, the cost and the ProxSuite solve, dense (condensed) or sparse. SI units, rad.

Variables: the inputs of each input block, 18 per block (two stance feet, 3 each, N, slope frame;
four fans, 3 each, N, fan frames). Prediction: X = Gamma W + z over the horizon (``condense``).
Cost: ``1/2 sum_k (X_k - R_k)' Q_k (X_k - R_k) + 1/2 W' R W + w' W`` (``HromMpcSettings``; Q_N the
terminal weight). Constraints: ``InputLimits`` on W; the chart roll and pitch rows of X.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sps
from scipy.linalg import solve_discrete_are

from .fans import FanCone
from .hrom_mpc_config import HromMpcSettings
from .qp import CompiledQp, ProxQp, QpData, QpSettings

#: Variables per step: two stance feet (3 each, S) and four fans (3 each, fan frames).
N_STEP = 18
#: Faces of the friction pyramid inscribed in each foot's cone, and of each fan's (``FanCone``):
#: four, vertices on the axes (exact along them, cos 45 deg = 0.71 of the cone between). Eight
#: faces cost the QP twice the rows for 8 % more reach between the axes (README, "The HROM MPC").
FOOT_FACES = 4
FAN_FACES = 4
_INF = 1e20
#: Rows of the chart roll and pitch in a state x = [p, Phi, pdot, Phidot].
_ANGLES = np.array([3, 4])


def foot_rows(mu: float) -> np.ndarray:
    """Rows c (FOOT_FACES, 3) with c . f <= 0: the pyramid inscribed in |f_t| <= mu f_z, with its
    vertices at azimuths 2 pi k / FOOT_FACES (on S-x and S-y)."""
    mid = [2.0 * math.pi * (k + 0.5) / FOOT_FACES for k in range(FOOT_FACES)]
    reach = mu * math.cos(math.pi / FOOT_FACES)
    return np.array([[math.cos(b), math.sin(b), -reach] for b in mid])


def fan_bounds(deflection: float, t_max: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows C (k, 3) with C t <= 0, box lower (3), box upper (3)) of one fan's thrust in its frame:
    ``FanCone``'s pyramid with t_z <= T_max cos(deflection) (|t| <= T_max at its vertices); a cone
    of pi/2 or wider: the half-space t_z >= 0; pi (free direction): the cube inscribed in the ball."""
    if deflection >= math.pi:
        side = t_max / math.sqrt(3.0)
        return np.zeros((0, 3)), np.full(3, -side), np.full(3, side)
    cone = FanCone(deflection, t_max, FAN_FACES)
    rows, _, _, _ = cone.rows(False)
    if cone.modelled >= 0.5 * math.pi:
        side = t_max / math.sqrt(3.0)
        return rows, np.array([-side, -side, 0.0]), np.full(3, side)
    side = t_max * math.sin(cone.modelled)
    return rows, np.array([-side, -side, 0.0]), np.array([side, side, t_max * math.cos(cone.modelled)])


def blocks(lengths: tuple[int, ...], horizon: int) -> list[int]:
    """The input blocks' lengths (steps) over ``horizon``: ``lengths`` cut, or its last stretched,
    to sum to the horizon."""
    out, left = [], horizon
    for length in lengths:
        if left == 0:
            break
        out.append(min(length, left))
        left -= out[-1]
    if left:
        out[-1] += left
    return out


class InputLimits:
    """The input constraints of ``n_blocks`` blocks, constant: rows ``C W <= 0`` and a box."""

    def __init__(self, n_blocks: int, mu: float, deflection: float, t_max: float, f_min: float, f_max: float):
        feet, (fan_c, fan_lo, fan_hi) = foot_rows(mu), fan_bounds(deflection, t_max)
        k_f, k_t = len(feet), len(fan_c)
        c = np.zeros((2 * k_f + 4 * k_t, N_STEP))
        for j in range(2):
            c[k_f * j : k_f * (j + 1), 3 * j : 3 * j + 3] = feet
        for i in range(4):
            c[2 * k_f + k_t * i : 2 * k_f + k_t * (i + 1), 6 + 3 * i : 9 + 3 * i] = fan_c
        lo = np.concatenate([np.tile([-mu * f_max, -mu * f_max, f_min], 2), np.tile(fan_lo, 4)])
        hi = np.concatenate([np.tile([mu * f_max, mu * f_max, f_max], 2), np.tile(fan_hi, 4)])
        self.step_rows, self.step_lo, self.step_hi = c, lo, hi  # one step's (the compiled step's data)
        self.rows = np.kron(np.eye(n_blocks), c)
        self.lo, self.hi = np.tile(lo, n_blocks), np.tile(hi, n_blocks)
        self.n_rows = len(self.rows)

    def admissible(self, w: np.ndarray, tol: float) -> bool:
        """Whether the inputs ``w`` (18 per block) satisfy every input constraint to ``tol``."""
        box = max(np.maximum(self.lo - w, w - self.hi).max(), (self.rows @ w).max())
        return bool(box <= tol)


class PredictionQp:
    """The QP of ``horizon`` steps with inputs held over ``block_lengths`` (module docstring),
    built once and warm-started; ``q_stage`` (12, 12) the state weight, world coordinates.
    ``axial``: the fans' cones are narrower than a half-space, so a fan's axial thrust t_z bounds
    its magnitude (|t| <= t_z / cos(deflection)) and the linear economy term charges t_z; for wider
    cones (free direction) t_z can be negative and would be rewarded: only the quadratic term."""

    def __init__(
        self,
        horizon: int,
        block_lengths: list[int],
        limits: InputLimits,
        q_stage: np.ndarray,
        pitch_range: tuple[float, float],
        settings: HromMpcSettings,
        axial: bool = True,
    ) -> None:
        self.horizon, self.blocks, self.limits, self.settings = horizon, block_lengths, limits, settings
        n, nb = horizon, len(block_lengths)
        self.q_stage, self.pitch_range = q_stage, pitch_range
        self.r_step = np.concatenate([np.full(6, settings.r_force), np.full(12, settings.r_thrust)])
        w_step = np.zeros(N_STEP)
        w_step[8::3] = settings.w_thrust if axial else 0.0
        self.w_step = w_step
        lengths = np.repeat(block_lengths, N_STEP)
        self._r = np.diag(np.tile(self.r_step, nb) * lengths)
        self._w = np.tile(w_step, nb) * lengths
        self.weights = np.repeat(q_stage[None], n, axis=0)  # Q_1..Q_N; Q_N set by the caller
        self._block_of = np.repeat(np.arange(nb), block_lengths).tolist()  # step -> its block
        nv, n_rows = N_STEP * nb, limits.n_rows
        self._angle_rows = (12 * np.arange(n)[:, None] + _ANGLES).ravel()
        self._c = np.vstack([limits.rows, np.zeros((2 * n, nv))])  # the dense QP's rows
        self._lo = np.concatenate([np.full(n_rows, -_INF), np.zeros(2 * n)])
        self._hi = np.zeros(n_rows + 2 * n)
        self._a0, self._b0 = np.zeros((0, nv)), np.zeros(0)
        # The sparse form's pattern of Gamma, zeros kept: ProxSuite's sparse update ignores a matrix
        # whose pattern changed (measured: an exact zero of Gamma at rest drops from scipy's CSC).
        mask = np.zeros((12 * n, nv), dtype=bool)
        for k, b in enumerate(self._block_of):
            mask[12 * k : 12 * k + 12, : N_STEP * (b + 1)] = True
        self._pattern = np.nonzero(mask)
        self.qp_settings = QpSettings(
            eps_abs=settings.eps_abs, max_iter=settings.max_iter, rescue=settings.rescue
        )
        self.reset()

    def reset(self) -> None:
        """Forget the ProxSuite workspace (the next solve starts cold) and the terminal costs."""
        self.qp: CompiledQp | ProxQp | None = None
        self.data: QpData | None = None
        self._terminal: dict = {}

    @property
    def n_variables(self) -> int:
        return N_STEP * len(self.blocks)

    def condense(self, x0: np.ndarray, models: list) -> tuple[np.ndarray, np.ndarray]:
        """(Gamma (12 N, 18 B), z (12 N)): the predicted states X = Gamma W + z of the step
        ``models`` [(F, G, g)] * N from ``x0``: row block k of Gamma is F_k times row block k - 1
        plus G_k in the columns of step k's block, z_k = F_k z_(k-1) + g_k."""
        n = self.horizon
        gamma, z = np.zeros((12 * n, self.n_variables)), np.empty(12 * n)
        prev_rows, prev = None, x0
        for k, (f, g, c) in enumerate(models):
            rows = gamma[12 * k : 12 * k + 12]
            if prev_rows is not None:
                np.matmul(f, prev_rows, out=rows)
            col = N_STEP * self._block_of[k]
            rows[:, col : col + N_STEP] += g
            prev = z[12 * k : 12 * k + 12] = f @ prev + c
            prev_rows = rows
        return gamma, z

    def terminal_weight(self, key, model) -> np.ndarray:
        """The discrete Riccati cost-to-go of ``model`` (F, G, g) with the stage weights, kept per
        ``key`` (a stance); the stage weight with ``terminal="stage"`` or where it fails."""
        if self.settings.terminal == "stage":
            return self.q_stage
        if key not in self._terminal:
            f, g, _ = model
            try:
                p = solve_discrete_are(f, g, self.q_stage, np.diag(self.r_step))
                ok = bool(np.all(np.isfinite(p)))
            except (ValueError, np.linalg.LinAlgError):
                ok = False
            self._terminal[key] = 0.5 * (p + p.T) if ok else self.q_stage
        return self._terminal[key]

    def state_bounds(self, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the chart roll and pitch rows of Gamma W on every step: the bounds,
        widened to the current value where the body is already outside them."""
        lo_p, hi_p = self.pitch_range
        rb = self.settings.roll_bound
        lo = np.array([min(-rb, float(x[3])), min(lo_p, float(x[4]))] * self.horizon)
        hi = np.array([max(rb, float(x[3])), max(hi_p, float(x[4]))] * self.horizon)
        zs = z[self._angle_rows]
        return lo - zs, hi - zs

    def solve(self, x: np.ndarray, gamma: np.ndarray, z: np.ndarray, refs: np.ndarray) -> str:
        """Build or update the QP of the prediction (``gamma``, ``z``) from ``x`` to ``refs``
        (horizon, 12) and solve it; its status (``wair.control.qp``). The solution: ``self.qp.x``."""
        n = self.horizon
        e0 = z - refs.reshape(-1)
        s_lo, s_hi = self.state_bounds(x, z)
        if self.settings.qp_form == "sparse":
            return self._solve_sparse(gamma, z, refs.reshape(-1), s_lo, s_hi)
        lim = self.limits
        wg = np.matmul(self.weights, gamma.reshape(n, 12, -1)).reshape(12 * n, -1)  # W Gamma
        we = np.matmul(self.weights, e0.reshape(n, 12, 1)).reshape(-1)
        h = gamma.T @ wg
        h += self._r
        g = gamma.T @ we
        g += self._w
        c, lo, hi = self._c, self._lo, self._hi
        c[lim.n_rows :] = gamma[self._angle_rows]
        lo[lim.n_rows :], hi[lim.n_rows :] = s_lo, s_hi
        self.data = QpData(h, g, self._a0, self._b0, c, lo, hi, lim.lo, lim.hi, len(g))
        if self.qp is None:
            self.qp = CompiledQp(len(g), 0, len(c), self.qp_settings, box=True)
            self.qp.init(h, g, None, None, c, lo, hi, lim.lo, lim.hi)
        else:
            # The first QP's preconditioner serves every later one: re-equilibrating costs ~40 % of
            # the solve and gives the same answers (to 2e-10 N over the paper's climb, measured).
            self.qp.update(H=h, g=g, C=c, l=lo, u=hi, update_preconditioner=False)
        return self.qp.solve()

    def _solve_sparse(self, gamma, z, refs, s_lo, s_hi) -> str:
        """The same QP with the states kept: variables [W, X], X - Gamma W = z as equalities, the
        input box and the angle bounds as rows (ProxSuite's sparse solver has no box)."""
        n, lim = self.horizon, self.limits
        nv, nx = self.n_variables, 12 * n
        w_blocks = sps.block_diag(list(self.weights))
        h = sps.block_diag([sps.csc_matrix(self._r), w_blocks]).tocsc()
        g = np.concatenate([self._w, -(w_blocks @ refs)])
        r, k = self._pattern
        rows, cols = np.concatenate([r, np.arange(nx)]), np.concatenate([k, nv + np.arange(nx)])
        a = sps.csc_matrix((np.concatenate([-gamma[r, k], np.ones(nx)]), (rows, cols)), shape=(nx, nv + nx))
        idx = self._angle_rows
        sel = sps.csc_matrix((np.ones(2 * n), (np.arange(2 * n), nv + idx)), shape=(2 * n, nv + nx))
        c = sps.vstack(
            [
                sps.hstack([sps.csc_matrix(lim.rows), sps.csc_matrix((lim.n_rows, nx))]),
                sps.hstack([sps.identity(nv), sps.csc_matrix((nv, nx))]),
                sel,
            ]
        ).tocsc()
        lo = np.concatenate([np.full(lim.n_rows, -_INF), lim.lo, s_lo + z[idx]])
        hi = np.concatenate([np.zeros(lim.n_rows), lim.hi, s_hi + z[idx]])
        free = np.full(nv + nx, np.inf)
        self.data = QpData(h.toarray(), g, a.toarray(), z, c.toarray(), lo, hi, -free, free, nv)
        if self.qp is None:
            self.qp = ProxQp(nv + nx, nx, c.shape[0], self.qp_settings, sparse=True)
            self.qp.init(h, g, a, z, c, lo, hi)
        else:
            self.qp.update(H=h, g=g, A=a, b=z, C=c, l=lo, u=hi)
        return self.qp.solve()
