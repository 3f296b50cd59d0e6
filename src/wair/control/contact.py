"""Contact and thrust: the foot forces and thruster forces that realise the VLIP MPC's wrench.

1. ``ForceDistribution``: a QP that splits the MPC's total ground force between the stance
   feet so that their COP is the planned one, each foot inside its friction pyramid;
2. ``ThrustAllocator``: the four thruster force vectors for a desired generalised force u_e
   within the per-thruster thrust limit (closed form, else a QP); ``min_norm_allocation``: the
   unconstrained thrust the task needs.

Both QPs are ``wair.control.qp.ProxQp`` (ProxSuite with its warm -> cold retry, its answers
certified, and the exact active-set rescue); their statuses are that module's vocabulary.
Frames: slope frame S for the foot forces (``(-lambda_x, 0, lambda_y)`` in S is the VLIP's
ground force of eq. 10 on the robot), world frame W for the thruster forces; see
``wair.geometry``. SI units.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..geometry import cone_margin
from .qp import ProxQp, QpSettings

# ----------------------------------------------------------------------------- friction


def _pyramid_rows(mu: float) -> np.ndarray:
    """Rows c with c . f <= 0: the regular eight-sided pyramid around the cone |f_t| <= mu f_n.

    Faces at every 45 degrees, each tangent to the cone: exact along the slope axes (so every
    sagittal force the MPC admits, |lambda_x| <= mu lambda_y, is realisable with no lateral
    force) and at most 1/cos(22.5 deg) - 1 = 8.2 % outside the cone between the faces. The
    exact cone is checked on the result (``cone_margin``).
    """
    rows = []
    for k in range(8):
        a = k * math.pi / 4
        rows.append([math.cos(a), math.sin(a), -mu])
    return np.array(rows)


# ----------------------------------------------------------------------------- force distribution


@dataclass
class Distribution:
    """Result of ``ForceDistribution.solve``.

    ``forces`` (n_feet, 3): foot forces on the robot, N, slope frame S. ``residual`` (4): the
    part of [F_x, F_y, F_z (N), COP moment (N m)] not realised (0 when feasible).
    ``cone_margin`` (n_feet): ``mu f_n - |f_t|``, N, of the exact cone. ``status`` the ProxSuite
    status name, ``iterations``, ``solve_time_us`` (wall time of the whole call).
    """

    forces: np.ndarray
    residual: np.ndarray
    cone_margin: np.ndarray
    status: str
    iterations: int
    solve_time_us: float

    @property
    def feasible(self) -> bool:
        """The commanded total force and COP are realised to 1e-6 and every foot is in its cone."""
        return bool(np.max(np.abs(self.residual)) <= 1e-6 and np.min(self.cone_margin) >= -1e-6)


class ForceDistribution:
    """Split a total ground force between stance feet: a QP on ProxSuite, built once.

    Decision variables: the foot forces f_i (3 each, N, slope frame S, on the robot) and
    elastic slacks s+, s- >= 0 (4 each) of the four equalities

        sum_i f_i = F                                   (total force, 3 rows)
        sum_i f_z,i (x_i - x_cop) = 0                   (the feet's COP along S-x is x_cop)

    with ``F = [-lambda_x, 0, lambda_y]`` from the VLIP MPC. Inequalities: each f_i in the
    eight-sided friction pyramid (``_pyramid_rows``) and ``f_z,i >= f_min``. Cost:

        sum_i (|f_t,i|^2 / n_i + eps f_z,i^2) + rho . (s+ + s-)

    where n_i is the share of the normal force the two equalities of f_z imply for a pair of
    feet (for any other count, equal shares): tangential forces in proportion to the normal
    ones, the split that keeps every foot equally far from slipping. The shares depend on the
    footholds and the COP only, so within a gait step only the right-hand side changes and
    ProxSuite keeps its factorisation. The slacks carry an exact (L1) penalty: when
    the commanded force and COP are realisable they are realised exactly (to the solver
    tolerance, 1e-9), and when they are not the QP returns the closest realisable forces and
    the unrealised part in ``residual``, in the order: the normal force is kept first (penalty
    1e5 per N), then the COP (1e4 per N m), then the tangential force (1e3 per N): the body is
    not dropped to keep the COP, and traction is what gives way at the friction limit. The
    lateral COP is not constrained: for two feet it follows from the normal split.
    """

    def __init__(self, mu: float, n_feet: int = 2, f_min: float = 0.0) -> None:
        if not (np.isfinite(mu) and mu > 0):
            raise ValueError(f"mu: expected a positive friction coefficient, got {mu!r}")
        if not (isinstance(n_feet, int) and n_feet >= 1):
            raise ValueError(f"n_feet: expected a positive int, got {n_feet!r}")
        if not (np.isfinite(f_min) and f_min >= 0):
            raise ValueError(f"f_min: expected a non-negative force in N, got {f_min!r}")
        self.mu, self.n_feet, self.f_min = float(mu), n_feet, float(f_min)
        nf = 3 * n_feet
        self._n = nf + 8
        pyramid = _pyramid_rows(self.mu)
        n_in = 9 * n_feet + 8
        c = np.zeros((n_in, self._n))
        for i in range(n_feet):
            c[8 * i : 8 * i + 8, 3 * i : 3 * i + 3] = pyramid
            c[8 * n_feet + i, 3 * i + 2] = 1.0
        c[9 * n_feet :, nf:] = np.eye(8)
        self._c = c
        self._l = np.concatenate([np.full(8 * n_feet, -1e20), np.full(n_feet, self.f_min), np.zeros(8)])
        self._u = np.concatenate([np.zeros(8 * n_feet), np.full(n_feet, 1e20), np.full(8, 1e20)])
        rho = np.array([1e3, 1e3, 1e5, 1e4])  # per N, per N m for the COP row
        self._g = np.concatenate([np.zeros(nf), rho, rho])
        self._a = np.zeros((4, self._n))
        self._a[:, nf : nf + 4] = np.eye(4)
        self._a[:, nf + 4 :] = -np.eye(4)
        for i in range(n_feet):
            self._a[0:3, 3 * i : 3 * i + 3] = np.eye(3)
        self._h = np.zeros((self._n, self._n))
        self._h[nf:, nf:] = 1e-8 * np.eye(8)
        # Feasible and bounded by construction (elastic); its cold start is from no guess.
        self._qp = ProxQp(self._n, 4, n_in, QpSettings(max_iter=1000, cold_guess="none"))
        self._initialised = False
        self._key = None
        self._lock = threading.Lock()

    def normal_split(self, feet_x: np.ndarray, normal: float, x_cop: float) -> np.ndarray:
        """Normal forces (N) that the total ``normal`` and the COP ``x_cop`` (m, S-x) imply."""
        if self.n_feet == 2 and abs(feet_x[1] - feet_x[0]) > 1e-9:
            w = (feet_x[1] - x_cop) / (feet_x[1] - feet_x[0])
            return normal * np.array([w, 1.0 - w])
        return np.full(self.n_feet, normal / self.n_feet)

    def solve(self, feet: np.ndarray, force: np.ndarray, x_cop: float) -> Distribution:
        """Foot forces realising the total ``force`` (3, N, S) with the COP at ``x_cop`` (m, S-x).

        ``feet`` (n_feet, 2 or 3): foot positions in S (m); only S-x enters the COP row.
        """
        feet = np.asarray(feet, dtype=float)
        force = np.asarray(force, dtype=float)
        if feet.shape[0] != self.n_feet or feet.ndim != 2 or feet.shape[1] < 1:
            raise ValueError(f"feet: expected shape ({self.n_feet}, 2 or 3), got {feet.shape}")
        if force.shape != (3,) or not np.all(np.isfinite(force)):
            raise ValueError(f"force: expected 3 finite numbers (N, slope frame), got {force!r}")
        if not np.isfinite(x_cop) or not np.all(np.isfinite(feet)):
            raise ValueError("feet and x_cop: expected finite positions in m")
        with self._lock:  # one QP object: calls from several threads take turns
            return self._solve(feet, force, float(x_cop))

    def _solve(self, feet: np.ndarray, force: np.ndarray, x_cop: float) -> Distribution:
        t0 = time.perf_counter_ns()
        nf = 3 * self.n_feet
        a = self._a
        qp = self._qp
        b = np.array([force[0], force[1], force[2], 0.0])
        key = (tuple(feet[:, 0].tolist()), float(x_cop))
        if key != self._key:  # new stance: new weights and COP row; else only b changes
            self._key = key
            shares = np.maximum(self.normal_split(feet[:, 0], 1.0, x_cop), 1e-3)
            h = self._h
            for i in range(self.n_feet):
                w = 2.0 / shares[i]
                h[3 * i, 3 * i] = h[3 * i + 1, 3 * i + 1] = w
                h[3 * i + 2, 3 * i + 2] = 2e-6 * w
            a[3, 2:nf:3] = feet[:, 0] - x_cop
            if self._initialised:
                qp.update(H=h, A=a, b=b, update_preconditioner=False)
            else:
                qp.init(h, self._g, a, b, self._c, self._l, self._u)
                self._initialised = True
        else:
            qp.update(b=b, update_preconditioner=False)
        status = qp.solve()
        z = qp.x
        forces = z[:nf].reshape(self.n_feet, 3).copy()
        residual = b - a[:, :nf] @ z[:nf]
        return Distribution(
            forces=forces,
            residual=residual,
            cone_margin=cone_margin(forces, self.mu),
            status=status,
            iterations=qp.iterations,
            solve_time_us=(time.perf_counter_ns() - t0) * 1e-3,
        )


# ----------------------------------------------------------------------------- thrust allocation


@dataclass
class Allocation:
    """Result of ``ThrustAllocator.solve``.

    ``forces`` (4, 3): thruster forces, N, world frame, rows FR, HR, FL, HL, each within the
    limit. ``residual`` (6): the part of the desired generalised force not realised (N, N m).
    ``norms`` (4): |f_i|, N. ``saturated``: the desired force could not be realised within
    the limit. ``status`` ("min_norm" when the closed form sufficed, else ProxSuite's),
    ``iterations`` (all QP passes), ``solve_time_us`` (wall time of the whole call);
    ``needed``: the largest thruster force of the minimum-norm allocation, N, whatever the
    limit (what the task asks of the thrusters).
    """

    forces: np.ndarray
    residual: np.ndarray
    norms: np.ndarray
    saturated: bool
    status: str
    iterations: int
    solve_time_us: float
    needed: float


class ThrustAllocator:
    """Thruster forces f_t (4 x 3, world) with ``B_t(q) f_t = u_e`` within the thrust limit.

    ``B_t`` is the generated thruster map (6 x 12, ``Hrom.thruster_map``), ``u_e`` the desired
    generalised force. Each thruster is modelled as a force vector of free direction (Husky
    points its fans by posture manipulation, which this model does not resolve) and magnitude
    ``|f_i| <= f_max``.

    1. The minimum-norm allocation ``f = B' (B B')^-1 u`` (thrust shared as evenly as the
       wrench allows) in closed form. If every |f_i| <= f_max it is the answer: exact, and
       the optimum of the QP below.
    2. Otherwise a QP on ProxSuite in f and elastic slacks s+, s- >= 0 of the six equalities
       ``B f + s+ - s- = u``, cost ``|f|^2 / 2 + rho . (s+ + s-)``: an exact (L1) penalty, so
       the wrench is realised exactly whenever some allocation within the limits realises it
       (not only the minimum-norm one), and otherwise the closest one is returned, the moment
       rows weighted 100x (per N m against per N): the attitude is kept before the
       translation. The 2-norm ball of each thruster is replaced by an outer polytope, the box
       ``|f_i,k| <= f_max`` (ProxSuite's box constraints) and two supporting planes
       ``n . f_i <= f_max``, at the direction of the previous step's force and at that of the
       minimum-norm force; what the QP's solution has outside a ball (a few percent at most,
       where its direction turned away from both) is scaled back onto it, so the returned
       forces never exceed the limit, at the cost of a small residual. Warm-started from the
       previous saturated step.

    The result is marked saturated when the residual exceeds ``tol`` (N, or N m x 10: at a
    0.1 m lever). (A cheaper fallback that gives up force along its own direction was tried
    and dropped: in the paper's climb the COM then lags, the MPC answers with more traction,
    whose moment needs yet more thrust, and the loop runs away.)
    """

    def __init__(self, f_max: float, tol: float = 1e-3) -> None:
        if not (np.isfinite(f_max) and f_max > 0):
            raise ValueError(f"f_max: expected a positive thrust limit in N, got {f_max!r}")
        self.f_max = float(f_max)
        self.tol = float(tol)
        n = 24
        self._h = np.zeros((n, n))
        self._h[:12, :12] = np.eye(12)
        self._h[12:, 12:] = 1e-8 * np.eye(12)
        rho = np.array([1e2, 1e2, 1e2, 1e4, 1e4, 1e4])
        self._g = np.concatenate([np.zeros(12), rho, rho])
        self._a = np.zeros((6, n))
        self._a[:, 12:18] = np.eye(6)
        self._a[:, 18:24] = -np.eye(6)
        self._c = np.zeros((8, n))
        self._l, self._u = np.full(8, -1e20), np.full(8, self.f_max)
        self._previous = np.tile([0.0, 0.0, 1.0], (4, 1))  # last step's force directions
        self._lb = np.concatenate([np.full(12, -self.f_max), np.zeros(12)])
        self._ub = np.concatenate([np.full(12, self.f_max), np.full(12, 1e20)])
        self._qp = None
        self._lock = threading.Lock()

    def solve(self, thruster_map: np.ndarray, u_des: np.ndarray, fast_path: bool = True) -> Allocation:
        """Thruster forces (4, 3, N, world) for the generalised force ``u_des`` (6, N and N m).

        ``fast_path=False`` skips step 1 (for tests: the QP alone).
        """
        t0 = time.perf_counter_ns()
        b_t = np.asarray(thruster_map, dtype=float)
        u_des = np.asarray(u_des, dtype=float)
        if b_t.shape != (6, 12) or u_des.shape != (6,):
            raise ValueError(f"thruster_map (6, 12) and u_des (6,) expected, got {b_t.shape}, {u_des.shape}")
        if not (np.isfinite(b_t).all() and np.isfinite(u_des).all()):
            raise ValueError("thruster_map and u_des: expected finite numbers")
        with self._lock:  # one QP object and the previous directions: calls take turns
            return self._allocate(b_t, u_des, fast_path, t0)

    def _allocate(self, b_t: np.ndarray, u_des: np.ndarray, fast_path: bool, t0: int) -> Allocation:
        f_max = self.f_max
        need = (b_t.T @ np.linalg.solve(b_t @ b_t.T, u_des)).reshape(4, 3)
        need_norms = np.sqrt((need * need).sum(axis=1))
        needed = float(need_norms.max())
        iterations = 0
        if fast_path and needed <= f_max:
            forces, status = need, "min_norm"
        else:
            forces, status, iterations = self._qp_solve(b_t, u_des, need, need_norms)
        norms = np.sqrt((forces * forces).sum(axis=1))
        over = norms > f_max
        if over.any():
            forces[over] *= (f_max / norms[over])[:, None]
            norms = np.minimum(norms, f_max)
        big = norms > 1e-6 * f_max
        self._previous[big] = forces[big] / norms[big, None]
        residual = u_des - b_t @ forces.ravel()
        scale = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])  # N m -> N at a 0.1 m lever
        saturated = bool(np.abs(residual * scale).max() > self.tol)
        return Allocation(
            forces=forces,
            residual=residual,
            norms=norms,
            saturated=saturated,
            status=status,
            iterations=iterations,
            solve_time_us=(time.perf_counter_ns() - t0) * 1e-3,
            needed=needed,
        )

    def _qp_solve(self, b_t, u_des, need, need_norms) -> tuple[np.ndarray, str, int]:
        self._a[:, :12] = b_t
        c = self._c
        c[:] = 0.0
        for i in range(4):  # supporting planes at the previous and the minimum-norm directions
            c[2 * i, 3 * i : 3 * i + 3] = self._previous[i]
            if need_norms[i] > 1e-9:
                c[2 * i + 1, 3 * i : 3 * i + 3] = need[i] / need_norms[i]
        qp = self._qp
        if qp is None:
            # Warm-started from the previous saturated step it usually takes a few iterations;
            # after a jump (a gait step) that start can stall, so a short warm attempt (40) is
            # followed, if needed, by a cold one (300).
            qp = self._qp = ProxQp(24, 6, 8, QpSettings(max_iter=300, warm_max_iter=40), box=True)
            qp.init(self._h, self._g, self._a, u_des, c, self._l, self._u, self._lb, self._ub)
        else:
            qp.update(A=self._a, b=u_des, C=c, update_preconditioner=False)
        status = qp.solve()
        return qp.x[:12].reshape(4, 3).copy(), status, qp.iterations


def min_norm_allocation(thruster_map: np.ndarray, u_des: np.ndarray) -> np.ndarray:
    """The unconstrained minimum-norm thruster forces (4, 3, N, world) for ``u_des``: the thrust
    the task needs, whatever the limit."""
    f, *_ = np.linalg.lstsq(np.asarray(thruster_map, dtype=float), np.asarray(u_des, dtype=float), rcond=None)
    return f.reshape(4, 3)
