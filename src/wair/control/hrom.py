"""The controllers that carry the VLIP MPC's forces onto the HROM: frames, legs, QPs, attitude.

Everything below the VLIP MPC (``wair.Mpc``) in the stack of ``wair.hrom_sim``:

1. frames: the slope frame S and the rotations between W, S and the body B;
2. ``leg_ik``: the analytic inverse of the leg kinematics of eq. 3;
3. ``ForceDistribution``: a ProxSuite QP that splits the MPC's total ground force between the
   stance feet so that their COP is the planned one, each foot inside its friction pyramid;
4. ``ThrustAllocator``: the four thruster force vectors for a desired generalised force u_e
   within the per-thruster thrust limit (closed form, else a ProxSuite QP);
5. ``AttitudeLaw``: a PD on SO(3) to a target attitude, and ``posture_pitch`` /
   ``footholds`` / ``posture_limits``: the target (thrust vectoring by posture) and the leg
   geometry that bounds it;
6. ``HromController``: 3-5 put together under the MPC, one call per MPC step.

Frames (SI units, radians):

- World W: z up, gravity ``-g e_z``. Slope S: W rotated by the slope angle alpha about the
  world y axis, ``R_WS = Ry(-alpha)``, so S-x = [cos a, 0, sin a] points up the slope and
  S-z = [-sin a, 0, cos a] is the slope normal (the VLIP's y). S-y = W-y is lateral. The slope
  surface is the plane S-z = 0 through the world origin.
- Body B: ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)``; the slope-aligned pose is ``R_WB = R_WS``,
  i.e. roll = yaw = 0 and pitch = -alpha.
- The VLIP's ground force (lambda_x, lambda_y) of eq. 10 is the physical force
  ``(-lambda_x, 0, lambda_y)`` in S on the robot (eq. 10: m xddot = -lambda_x - m g sin a + F_x).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..geometry import cone_margin, cross, moment, rot_y, rotation_log, slope_rotation

# ----------------------------------------------------------------------------- legs


def leg_ik(d: np.ndarray) -> np.ndarray:
    """[phi, gamma, l] with ``Ry(phi) Rx(gamma) [0, 0, -l] = d`` (eq. 3 solved for the leg).

    ``d`` (m) is the foot relative to the hip, in the body frame: ``d = R_B' (p_f - p_B) - l_h``.
    Since ``Ry(phi) Rx(gamma) [0, 0, -l] = [-l cos(gamma) sin(phi), l sin(gamma),
    -l cos(gamma) cos(phi)]``: ``l = |d|``, ``gamma = asin(d_y / l)`` in [-pi/2, pi/2] and
    ``phi = atan2(-d_x, -d_z)`` in (-pi, pi]; unique except for d along the body y axis. Takes
    (3,) or (N, 3); returns (3,) or (N, 3), rad and m.
    """
    d = np.asarray(d, dtype=float)
    length = np.linalg.norm(d, axis=-1)
    gamma = np.arcsin(np.clip(d[..., 1] / np.where(length > 0, length, 1.0), -1.0, 1.0))
    phi = np.arctan2(-d[..., 0], -d[..., 2])
    return np.stack([phi, gamma, length], axis=-1)


def leg_limit_margins(
    q_leg: np.ndarray, length_min: float, length_max: float, angle_max: float
) -> np.ndarray:
    """Margins to the leg limits, m and rad, >= 0 inside: [l - l_min, l_max - l, a_max - |phi|,
    a_max - |gamma|] per leg; ``q_leg`` is (..., 3) rows [phi, gamma, l]."""
    q_leg = np.asarray(q_leg, dtype=float)
    return np.stack(
        [
            q_leg[..., 2] - length_min,
            length_max - q_leg[..., 2],
            angle_max - np.abs(q_leg[..., 0]),
            angle_max - np.abs(q_leg[..., 1]),
        ],
        axis=-1,
    )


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


# ----------------------------------------------------------------------------- QP helpers


def _proxqp(n: int, n_eq: int, n_in: int):
    from proxsuite import proxqp

    qp = proxqp.dense.QP(n, n_eq, n_in)
    qp.settings.eps_abs = 1e-9
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = 1000
    # The elastic QPs below are feasible and bounded by construction; ProxSuite's default
    # infeasibility test (1e-4) misfires on them after a warm start from a distant solution.
    qp.settings.eps_primal_inf = 1e-12
    qp.settings.eps_dual_inf = 1e-12
    qp.settings.verbose = False
    qp.settings.compute_timings = False
    qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    return qp, proxqp


def _status_name(status) -> str:
    return str(status).rsplit(".", 1)[-1]


def _solve(qp, proxqp) -> None:
    """Solve warm-started; if that fails, once more from no initial guess."""
    qp.solve()
    if qp.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
        qp.settings.initial_guess = proxqp.InitialGuess.NO_INITIAL_GUESS
        qp.solve()
        qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT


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
        self._qp, self._proxqp = _proxqp(self._n, 4, n_in)
        self._initialised = False
        self._key = None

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
        _solve(qp, self._proxqp)
        z = qp.results.x
        forces = z[:nf].reshape(self.n_feet, 3).copy()
        residual = b - a[:, :nf] @ z[:nf]
        info = qp.results.info
        return Distribution(
            forces=forces,
            residual=residual,
            cone_margin=cone_margin(forces, self.mu),
            status=_status_name(info.status),
            iterations=int(info.iter),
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
        self._warm = False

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
        from proxsuite import proxqp

        self._a[:, :12] = b_t
        c = self._c
        c[:] = 0.0
        for i in range(4):  # supporting planes at the previous and the minimum-norm directions
            c[2 * i, 3 * i : 3 * i + 3] = self._previous[i]
            if need_norms[i] > 1e-9:
                c[2 * i + 1, 3 * i : 3 * i + 3] = need[i] / need_norms[i]
        qp = self._qp
        if qp is None:
            qp = self._qp = proxqp.dense.QP(24, 6, 8, True)
            st = qp.settings
            st.eps_abs, st.eps_rel = 1e-9, 0.0
            st.eps_primal_inf = st.eps_dual_inf = 1e-12  # feasible by construction
            qp.init(self._h, self._g, self._a, u_des, c, self._l, self._u, self._lb, self._ub)
        else:
            qp.update(A=self._a, b=u_des, C=c, update_preconditioner=False)
        # Warm-started from the previous saturated step it usually takes a few iterations;
        # after a jump (a gait step) that start can stall, so a short warm attempt is followed,
        # if needed, by a cold one. (A warm start before any solve crashes ProxSuite 0.8.0.)
        st = qp.settings
        iterations = 0
        if self._warm:
            st.initial_guess, st.max_iter = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT, 40
            qp.solve()
            iterations = int(qp.results.info.iter)
        if not self._warm or qp.results.info.status != proxqp.QPSolverOutput.PROXQP_SOLVED:
            st.initial_guess, st.max_iter = proxqp.InitialGuess.EQUALITY_CONSTRAINED_INITIAL_GUESS, 300
            qp.solve()
            iterations += int(qp.results.info.iter)
        self._warm = True
        return qp.results.x[:12].reshape(4, 3).copy(), _status_name(qp.results.info.status), iterations


def min_norm_allocation(thruster_map: np.ndarray, u_des: np.ndarray) -> np.ndarray:
    """The unconstrained minimum-norm thruster forces (4, 3, N, world) for ``u_des``: the thrust
    the task needs, whatever the limit."""
    f, *_ = np.linalg.lstsq(np.asarray(thruster_map, dtype=float), np.asarray(u_des, dtype=float), rcond=None)
    return f.reshape(4, 3)


# ----------------------------------------------------------------------------- attitude


@dataclass
class AttitudeLaw:
    """World torque that holds the body at a target attitude: a PD on SO(3), scaled by inertia.

    ``tau = I_W (-kp e - kd (omega - omega_ref)) + omega x I_W omega`` with ``e`` the rotation
    vector of ``R_WB R_target'`` (world frame, rad), ``omega`` the world angular velocity
    (rad/s) and ``I_W = R_WB I_B R_WB'``. With the rest of the moments cancelled, the closed
    loop is ``edot ~ omega``, ``omegadot = -kp e - kd omega`` per axis: natural frequency
    ``sqrt(kp)`` rad/s, damping ratio ``kd / (2 sqrt(kp))``. Defaults: 25 rad/s (4 Hz),
    critically damped, well inside the 100 Hz control rate.
    """

    kp: float = 625.0  # 1/s^2
    kd: float = 50.0  # 1/s

    def torque(
        self,
        r_wb: np.ndarray,
        r_target: np.ndarray,
        omega: np.ndarray,
        inertia_b: np.ndarray,
        omega_ref: np.ndarray | None = None,
    ):
        """(torque (3, N m, world), error (3, rad, world rotation vector)); ``omega_ref``
        (rad/s, world) is the target's angular velocity (default 0)."""
        e = rotation_log(r_wb @ r_target.T)
        inertia_w = r_wb @ inertia_b @ r_wb.T
        rate = omega if omega_ref is None else omega - omega_ref
        tau = inertia_w @ (-self.kp * e - self.kd * rate) + cross(omega, inertia_w @ omega)
        return tau, e


# ----------------------------------------------------------------------------- posture


def posture_pitch(centroid: np.ndarray, force_s: np.ndarray, moment_y: float, near: float) -> float:
    """Body pitch psi (rad, about S-y, from the slope-aligned pose) that makes thrust shared
    evenly among the thrusters produce the moment ``moment_y`` (N m, about S-y) about the COM.

    Evenly shared thrust ``F`` (``force_s``, N, slope frame) acts at the thrusters' centroid
    ``c`` (``centroid``, m, body frame), at ``Ry(psi) c`` in S when the body is pitched by psi
    from the slope. Its moment about S-y is ``A cos(psi) - B sin(psi)`` with
    ``A = c_z F_x - c_x F_z`` and ``B = c_x F_x + c_z F_z``; of the two solutions the one nearest
    ``near`` (rad) is returned. If the moment is out of reach of the lever (``|moment_y| >
    |c| |F|``) the pitch of the largest moment of that sign is returned.
    """
    cx, cz = float(centroid[0]), float(centroid[2])
    fx, fz = float(force_s[0]), float(force_s[2])
    a, b = cz * fx - cx * fz, cx * fx + cz * fz
    r = math.hypot(a, b)
    if r < 1e-12:
        return near
    delta = math.atan2(b, a)
    c = math.acos(max(-1.0, min(1.0, moment_y / r)))
    roots = [-delta + c, -delta - c]
    roots = [math.remainder(x - near, 2 * math.pi) + near for x in roots]
    return min(roots, key=lambda x: abs(x - near))


def footholds(hips: np.ndarray, y0: float, pitch: float, stride: float, x_cop: float, pair) -> np.ndarray:
    """Footholds (2, 3, m, slope frame) of a stance ``pair`` (two leg indices) around ``x_cop``.

    ``hips`` (4, 3): hip offsets l_h (body frame, m); the body at COM height ``y0`` over the
    slope, pitched by ``pitch`` (rad) about S-y from the slope-aligned pose. Each foot starts
    under its hip along the slope normal, the pair's midpoint at ``x_cop``; then the front foot
    moves by ``delta`` and the hind one by ``-delta`` (the midpoint stays),
    ``delta = (stride / 2) (H_f - H_h) / (H_f + H_h)`` with H the hips' heights over the
    slope: the COM swings +-stride/2 about the COP, and this gives the lower (pitched-down)
    hip the shorter swing, so that both legs sweep the same angle.
    """
    c, s = math.cos(pitch), math.sin(pitch)
    h = hips[list(pair)]
    hx = h[:, 0] * c + h[:, 2] * s  # (Ry(pitch) l_h)_x
    hz = -h[:, 0] * s + h[:, 2] * c
    heights = y0 + hz
    front, hind = (0, 1) if hx[0] >= hx[1] else (1, 0)
    delta = 0.5 * stride * (heights[front] - heights[hind]) / (heights[front] + heights[hind])
    x = x_cop + hx - hx.mean()
    x[front] += delta
    x[hind] -= delta
    return np.column_stack([x, h[:, 1], np.zeros(2)])


def stance_extremes(params, pitch: float, stride: float) -> tuple[float, float, float]:
    """(largest |hip angle| (rad), shortest and longest leg (m)) of the stance legs over a step
    with the body in ``pitch`` (rad) and the COM swinging +-stride/2 about the COP
    (``footholds``, the PAIRS of ``wair.hrom_sim``)."""
    hips, y0 = params.hip_offsets, params.vlip_height
    r_sb = rot_y(pitch)  # body to slope frame
    worst_a, l_min, l_max = 0.0, math.inf, 0.0
    for pair in ((0, 3), (2, 1)):
        feet = footholds(hips, y0, pitch, stride, 0.0, pair)
        for offset in (-0.5 * stride, 0.0, 0.5 * stride):
            com = np.array([offset, 0.0, y0])
            d = (feet - com) @ r_sb - hips[list(pair)]  # body frame, foot - hip
            q = leg_ik(d)
            worst_a = max(worst_a, float(np.abs(q[:, :2]).max()))
            l_min, l_max = min(l_min, float(q[:, 2].min())), max(l_max, float(q[:, 2].max()))
    return worst_a, l_min, l_max


def posture_limits(
    params, stride: float, angle_margin: float = math.radians(5.0), length_margin: float = 0.01
):
    """(lowest, highest) posture pitch (rad) that keeps the stance legs of a step inside the
    hip-angle and leg-length limits with the margins (``stance_extremes``), by bisection.
    (0, 0) if even the slope-aligned pose does not fit."""

    def fits(pitch: float) -> bool:
        a, lo, hi = stance_extremes(params, pitch, stride)
        return (
            a <= params.hip_angle_max - angle_margin
            and lo >= params.leg_length_min + length_margin
            and hi <= params.leg_length_max - length_margin
        )

    if not fits(0.0):
        return 0.0, 0.0
    out = []
    for sign in (-1.0, 1.0):
        lo, hi = 0.0, params.hip_angle_max
        if fits(sign * hi):
            out.append(sign * hi)
            continue
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(sign * mid) else (lo, mid)
        out.append(sign * lo)
    return out[0], out[1]


# ----------------------------------------------------------------------------- the controller


@dataclass(frozen=True)
class HromSettings:
    """Settings of the HROM controller and of the checks of a run. SI units, rad.

    ``posture``: the attitude target. "thrust" (default): the slope-aligned pose pitched about
    S-y by the pitch (``posture_pitch``) at which evenly shared thrust also cancels the feet's
    moment about the point over the COP (the mid-step COM): thrust vectoring by posture. The
    gait-periodic rest of the feet's moment, (x_cop - x_com) lambda_y, is left to differential
    thrust: a posture that followed it would have to jump at every touchdown. The pitch is
    low-pass filtered (``posture_time_constant``) and bounded by the legs: the legs' mean
    direction over a step is the slope normal (the COM swings symmetrically about the COP),
    so a leg's hip angle is about -pitch plus its swing, and the default bounds are those of
    ``posture_limits`` (every stance leg 5 deg and 1 cm inside its limits over a step);
    ``posture_pitch_max`` (rad), if set, replaces them by +-that. "slope": the slope-aligned
    pose itself.
    """

    posture: str = "thrust"
    posture_pitch_max: float | None = None  # rad; None: from the leg limits (posture_limits)
    posture_time_constant: float = 0.4  # s
    attitude_frequency: float = 25.0  # rad/s, natural frequency of the attitude PD
    attitude_damping: float = 1.0
    com_frequency: float = 10.0  # rad/s, PD of the COM's normal height and lateral offset
    com_damping: float = 1.0
    foot_force_min: float = 0.0  # N, least normal force of a stance foot
    swing_height: float = 0.05  # m, swing-foot lift (drawing and leg limits only)
    attitude_bound: float = math.radians(15.0)  # rad, |attitude - target| beyond it: "attitude"
    tracking_bound: float = 0.05  # m, |COM - reference| along the slope beyond it: "tracking"
    offset_bound: float = 0.03  # m, |normal height - y0| or |lateral| beyond it: "tracking"
    divergence_attitude: float = math.radians(60.0)  # rad: the run stops, the body is lost
    divergence_offset: float = 0.5  # m: the run stops
    emitter: str = "sympy"

    def __post_init__(self) -> None:
        if self.posture not in ("thrust", "slope"):
            raise ValueError(f"posture: expected 'thrust' or 'slope', got {self.posture!r}")
        for name in ("posture_time_constant", "attitude_frequency", "attitude_damping", "com_frequency"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")


@dataclass
class ControlStep:
    """What ``HromController.step`` decides for one control interval (held over it).

    ``foot_forces`` (n_stance, 3): foot forces on the robot, N, world; ``distribution``: the
    force-distribution result (forces in S); ``thrust_force_s`` (3): the thrusters' total
    force, N, S; ``wrench`` (6): the thrusters' desired [force, moment about the COM], world;
    ``allocation``: the thruster forces; ``thrust_needed``: the largest thruster force the
    minimum-norm allocation of the desired wrench needs, N (whatever the limit);
    ``attitude_error`` (3): rotation vector of R_WB R_target', rad, world; ``pitch``: the
    posture pitch of the target about S-y, rad.
    """

    foot_forces: np.ndarray
    distribution: Distribution
    thrust_force_s: np.ndarray
    wrench: np.ndarray
    allocation: Allocation
    thrust_needed: float
    attitude_error: np.ndarray
    pitch: float


class HromController:
    """Steps 2 and 3 of the stack under the VLIP MPC, for one robot on one slope.

    Given the MPC's force u0 = [lambda_x, lambda_y] and COP, and the VLIP's COM acceleration
    of eq. 12 under it:

    - the ``ForceDistribution`` QP splits the ground force ``(-lambda_x, 0, lambda_y)`` (S)
      between the stance feet with their COP at x_cop;
    - the thrusters' force is eq. 10's, ``F = m a - m g - sum_i f_i`` in S with ``a =
      [xddot_VLIP, a_lat, a_n]`` and the realised foot forces (equal to eq. 10's F_x, F_y when
      the distribution is exact), where ``a_lat``, ``a_n`` are a PD (``com_frequency``,
      ``com_damping``) holding the COM on the VLIP's plane and at its height y0: zero in the
      nominal motion;
    - the thrusters' moment about the COM is ``-sum_i (p_f,i - p_B) x lambda_i`` (cancelling
      the feet's) plus ``AttitudeLaw`` (a PD on SO(3) to the posture target);
    - the generalised force of that world wrench (``Hrom.wrench_generalized_force``) is
      allocated to the thrusters by ``ThrustAllocator`` with the generated ``thruster_map``.

    ``model`` is the plant's ``Hrom`` (its parameters in the plant's chart, see
    ``HromPlant``): the wrench and thruster maps take the plant's coordinates ``q``.
    """

    def __init__(
        self,
        model,
        params,
        slope: float,
        mu: float,
        settings: HromSettings | None = None,
        stride: float = 0.2,
    ) -> None:
        self.model = model
        self.params = params
        self.slope = float(slope)
        self.settings = s = HromSettings() if settings is None else settings
        self.r_ws = slope_rotation(self.slope)
        self.g_s = self.r_ws.T @ np.array([0.0, 0.0, -params.gravity])
        self.distribution = ForceDistribution(mu, 2, s.foot_force_min)
        self.allocator = ThrustAllocator(params.thruster_max_thrust)
        w = s.attitude_frequency
        self.attitude = AttitudeLaw(kp=w * w, kd=2.0 * s.attitude_damping * w)
        self._kp, self._kd = s.com_frequency**2, 2.0 * s.com_damping * s.com_frequency
        self.centroid = np.asarray(params.thruster_offsets, dtype=float).mean(axis=0)
        self.pitch = 0.0  # filtered posture pitch, rad
        if s.posture_pitch_max is None:
            self.pitch_min, self.pitch_max = posture_limits(params, stride)
        else:
            self.pitch_min, self.pitch_max = -float(s.posture_pitch_max), float(s.posture_pitch_max)

    def forces(self, p_b, pdot, u0, x_cop: float, xddot: float, feet_s: np.ndarray):
        """(distribution, foot forces world (n, 3), thrust force S (3), feet's moment world (3),
        raw posture pitch (rad)) for the COM at ``p_b`` moving at ``pdot`` (m, m/s, world)."""
        m, y0 = self.params.mass, self.params.vlip_height
        r_ws = self.r_ws
        s_pos, s_vel = r_ws.T @ p_b, r_ws.T @ pdot
        d = self.distribution.solve(feet_s, np.array([-u0[0], 0.0, u0[1]]), x_cop)
        lam_w = d.forces @ r_ws.T
        kp, kd = self._kp, self._kd
        a_s = np.array([xddot, -kp * s_pos[1] - kd * s_vel[1], -kp * (s_pos[2] - y0) - kd * s_vel[2]])
        f_s = m * a_s - m * self.g_s - d.forces.sum(axis=0)
        feet_w = feet_s @ r_ws.T
        tau_feet = moment(feet_w - p_b, lam_w)
        if self.settings.posture == "thrust":
            mid = r_ws @ np.array([x_cop, s_pos[1], s_pos[2]])  # the point over the COP
            tau_mid = moment(feet_w - mid, lam_w)
            raw = posture_pitch(self.centroid, f_s, -float(tau_mid[1]), self.pitch)
            raw = min(max(raw, self.pitch_min), self.pitch_max)
        else:
            raw = 0.0
        return d, lam_w, f_s, tau_feet, raw

    def start(self, p_b, pdot, u0, x_cop: float, xddot: float, feet_s: np.ndarray) -> float:
        """Settle the posture filter for a start at rest in the posture; returns its pitch (rad)."""
        self.pitch = 0.0
        self.pitch = self.forces(p_b, pdot, u0, x_cop, xddot, feet_s)[4]
        return self.pitch

    def step(
        self,
        q,
        p_b,
        pdot,
        r_wb,
        omega,
        u0,
        x_cop: float,
        xddot: float,
        feet_s,
        dt: float,
    ) -> ControlStep:
        """One control interval of ``dt`` (s): plant coordinates ``q``, COM ``p_b``, ``pdot``
        (world), body rotation ``r_wb`` and angular velocity ``omega`` (world), the MPC's
        ``u0`` and ``x_cop``, the VLIP's ``xddot`` (m/s^2) and the stance feet ``feet_s``
        (n, 3, S)."""
        d, lam_w, f_s, tau_feet, raw = self.forces(p_b, pdot, u0, x_cop, xddot, feet_s)
        self.pitch += min(1.0, dt / self.settings.posture_time_constant) * (raw - self.pitch)
        r_target = self.r_ws @ rot_y(self.pitch)
        tau_att, err = self.attitude.torque(r_wb, r_target, omega, self.params.inertia)
        wrench = np.concatenate([self.r_ws @ f_s, tau_att - tau_feet])
        u_des = self.model.wrench_generalized_force(q, wrench)
        b_t = self.model.thruster_map(q)
        a = self.allocator.solve(b_t, u_des)
        return ControlStep(lam_w, d, f_s, wrench, a, a.needed, err, self.pitch)
