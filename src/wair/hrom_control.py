"""The controllers that carry the VLIP MPC's forces onto the HROM: frames, legs, QPs, attitude.

Everything below the VLIP MPC (``wair.Mpc``) in the stack of ``wair.hrom_sim``:

1. frames: the slope frame S and the rotations between W, S and the body B;
2. ``leg_ik``: the analytic inverse of the leg kinematics of eq. 3;
3. ``ForceDistribution``: a ProxSuite QP that splits the MPC's total ground force between the
   stance feet so that their COP is the planned one, each foot inside its friction pyramid;
4. ``ThrustAllocator``: a ProxSuite QP that maps a desired generalised force u_e to the four
   thruster force vectors within the per-thruster thrust limit;
5. ``AttitudeLaw``: the PD that holds the body aligned with the slope.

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

# ----------------------------------------------------------------------------- rotations


def rot_x(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about x."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about z."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_zyx(euler: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of ``euler = [roll, pitch, yaw]`` (rad), body to world."""
    roll, pitch, yaw = float(euler[0]), float(euler[1]), float(euler[2])
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def world_angular_velocity(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """omega (rad/s, world) = R E(Phi) Phidot of ZYX angles ``euler`` and their ``rates``:
    yawdot e_z + pitchdot Rz e_y + rolldot Rz Ry e_x."""
    pitch, yaw = float(euler[1]), float(euler[2])
    dr, dp, dy = float(rates[0]), float(rates[1]), float(rates[2])
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([cy * cp * dr - sy * dp, sy * cp * dr + cy * dp, dy - sp * dr])


def euler_zyx(rotation: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] (rad) of a rotation matrix, the inverse of ``rotation_zyx``.

    At pitch = +-pi/2 (gimbal lock) roll and yaw are not unique; roll is then set to 0.
    """
    r = rotation
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        return np.array([math.atan2(r[2, 1], r[2, 2]), pitch, math.atan2(r[1, 0], r[0, 0])])
    return np.array([0.0, pitch, math.atan2(-r[0, 1], r[1, 1])])


def euler_rate_matrix(euler: np.ndarray) -> np.ndarray:
    """E(Phi) with omega_B^B = E Phidot for ZYX angles (eq. 6), body frame."""
    cr, sr = math.cos(euler[0]), math.sin(euler[0])
    cp, sp = math.cos(euler[1]), math.sin(euler[1])
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle, rad) of a rotation matrix; angle in [0, pi]."""
    r = rotation
    cos_angle = max(-1.0, min(1.0, 0.5 * (r[0, 0] + r[1, 1] + r[2, 2] - 1.0)))
    angle = math.acos(cos_angle)
    axis_sin = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if angle < 1e-6:
        return axis_sin  # sin(angle) ~ angle
    if angle < math.pi - 1e-6:
        return axis_sin * (angle / math.sin(angle))
    # Near pi: the axis from the symmetric part, sign from the skew part.
    sym = 0.5 * (r + np.eye(3))
    axis = np.sqrt(np.clip(np.diag(sym), 0.0, None))
    k = int(np.argmax(axis))
    axis = sym[k] / axis[k]
    if axis_sin @ axis < 0:
        axis = -axis
    return axis / np.linalg.norm(axis) * angle


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (NumPy's cross costs ~20 us on them)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _moment(points: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """sum_i points_i x forces_i of (n, 3) arrays."""
    m0 = m1 = m2 = 0.0
    for (a0, a1, a2), (b0, b1, b2) in zip(points.tolist(), forces.tolist()):
        m0 += a1 * b2 - a2 * b1
        m1 += a2 * b0 - a0 * b2
        m2 += a0 * b1 - a1 * b0
    return np.array([m0, m1, m2])


def slope_rotation(slope: float) -> np.ndarray:
    """``R_WS = Ry(-slope)``: slope frame S to world W, ``slope`` = alpha in rad."""
    return rot_y(-slope)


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


# ----------------------------------------------------------------------------- friction


def cone_margin(forces: np.ndarray, mu: float) -> np.ndarray:
    """Margin of the exact friction cone, N: ``mu f_n - |f_t|`` per force (>= 0 inside).

    ``forces`` (..., 3) in a frame whose z axis is the contact normal (the slope frame S).
    """
    forces = np.asarray(forces, dtype=float)
    return mu * forces[..., 2] - np.hypot(forces[..., 0], forces[..., 1])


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
    qp.settings.compute_timings = True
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
    """Thruster forces f_t (4 x 3, world) with ``B_t(q) f_t = u_e``: a QP on ProxSuite.

    ``B_t`` is the generated thruster map (6 x 12, ``Hrom.thruster_map``), ``u_e`` the desired
    generalised force. Each thruster is modelled as a force vector of free direction (Husky
    points its fans by posture manipulation, which this model does not resolve) and magnitude
    ``|f_i| <= f_max``. That 2-norm ball is replaced in the QP by an outer polytope: the box
    ``|f_i,k| <= f_max`` and two supporting planes ``n . f_i <= f_max`` per thruster, one at the
    direction of the previous step's force and one at the direction of the latest iterate; when
    an iterate leaves the ball, its direction becomes a new plane and the QP is solved again
    (at most ``max_passes`` times). This converges to the exact ball constraint along the
    directions the forces take; whatever is still outside after the last pass is scaled back
    onto the ball, so the returned forces never exceed the limit.

    Cost ``|f|^2 / 2 + rho . (s+ + s-)`` with elastic slacks of the six equalities: the
    minimum-norm allocation (thrust shared evenly) when realisable, exact to the solver
    tolerance; otherwise the closest realisable force, with the moment rows weighted 100x
    (per N m against per N): attitude is kept before the translational force.
    """

    def __init__(self, f_max: float, max_passes: int = 4) -> None:
        if not (np.isfinite(f_max) and f_max > 0):
            raise ValueError(f"f_max: expected a positive thrust limit in N, got {f_max!r}")
        self.f_max = float(f_max)
        self.max_passes = int(max_passes)
        n = 24
        n_in = 8 + 12 + 12
        self._h = np.zeros((n, n))
        self._h[:12, :12] = np.eye(12)
        self._h[12:, 12:] = 1e-8 * np.eye(12)
        rho = np.array([1e2, 1e2, 1e2, 1e4, 1e4, 1e4])
        self._g = np.concatenate([np.zeros(12), rho, rho])
        self._a = np.zeros((6, n))
        self._a[:, 12:18] = np.eye(6)
        self._a[:, 18:24] = -np.eye(6)
        self._c = np.zeros((n_in, n))
        self._c[8:20, :12] = np.eye(12)
        self._c[20:, 12:] = np.eye(12)
        self._l = np.concatenate([np.full(8, -1e20), np.full(12, -self.f_max), np.zeros(12)])
        self._u = np.concatenate([np.full(8, self.f_max), np.full(12, self.f_max), np.full(12, 1e20)])
        self._planes = np.tile(np.array([0.0, 0.0, 1.0]), (4, 1))
        self._qp, self._proxqp = _proxqp(n, 6, n_in)
        self._initialised = False

    def reset(self, direction: np.ndarray | None = None) -> None:
        """Forget the previous step: planes along ``direction`` (3, world; default +z)."""
        d = np.array([0.0, 0.0, 1.0]) if direction is None else np.asarray(direction, dtype=float)
        n = np.linalg.norm(d)
        self._planes = np.tile(d / n if n > 1e-9 else np.array([0.0, 0.0, 1.0]), (4, 1))

    def _set_planes(self, first: np.ndarray, second: np.ndarray) -> None:
        c = self._c
        c[:8, :12] = 0.0
        for i in range(4):
            c[2 * i, 3 * i : 3 * i + 3] = first[i]
            c[2 * i + 1, 3 * i : 3 * i + 3] = second[i]

    def solve(self, thruster_map: np.ndarray, u_des: np.ndarray, fast_path: bool = True) -> Allocation:
        """Thruster forces (4, 3, N, world) for the generalised force ``u_des`` (6, N and N m).

        ``fast_path``: first try the minimum-norm solution ``B' (B B')^-1 u`` in closed form;
        when every thruster is within the limit it is the QP's optimum (the cost's unconstrained
        minimiser on the equality, inside every constraint) and no QP is solved.
        """
        t0 = time.perf_counter_ns()
        b_t = np.asarray(thruster_map, dtype=float)
        u_des = np.asarray(u_des, dtype=float)
        if b_t.shape != (6, 12) or u_des.shape != (6,):
            raise ValueError(f"thruster_map (6, 12) and u_des (6,) expected, got {b_t.shape}, {u_des.shape}")
        if not (np.all(np.isfinite(b_t)) and np.all(np.isfinite(u_des))):
            raise ValueError("thruster_map and u_des: expected finite numbers")
        f_max = self.f_max
        need = (b_t.T @ np.linalg.solve(b_t @ b_t.T, u_des)).reshape(4, 3)
        need_norms = np.sqrt((need * need).sum(axis=1))
        needed = float(need_norms.max())
        if fast_path and needed <= f_max:
            big = need_norms > 1e-6 * f_max
            self._planes[big] = need[big] / need_norms[big, None]
            return Allocation(
                forces=need,
                residual=u_des - b_t @ need.ravel(),
                norms=need_norms,
                saturated=False,
                status="min_norm",
                iterations=0,
                solve_time_us=(time.perf_counter_ns() - t0) * 1e-3,
                needed=needed,
            )
        self._a[:, :12] = b_t
        first = self._planes.copy()
        second = first.copy()
        qp = self._qp
        iterations, status = 0, "PROXQP_NOT_RUN"
        forces = np.zeros((4, 3))
        for _ in range(self.max_passes):
            self._set_planes(first, second)
            if self._initialised:
                qp.update(A=self._a, b=u_des, C=self._c, update_preconditioner=False)
            else:
                qp.init(self._h, self._g, self._a, u_des, self._c, self._l, self._u)
                self._initialised = True
            _solve(qp, self._proxqp)
            info = qp.results.info
            iterations += int(info.iter)
            status = _status_name(info.status)
            forces = qp.results.x[:12].reshape(4, 3).copy()
            norms = np.sqrt((forces * forces).sum(axis=1))
            outside = norms > f_max * (1.0 + 1e-6)
            if not np.any(outside):
                break
            second[outside] = forces[outside] / norms[outside, None]
        norms = np.sqrt((forces * forces).sum(axis=1))
        over = norms > f_max
        if np.any(over):
            forces[over] *= (f_max / norms[over])[:, None]
            norms = np.minimum(norms, f_max)
        big = norms > 1e-6 * f_max
        self._planes[big] = forces[big] / norms[big, None]
        residual = u_des - b_t @ forces.ravel()
        scale = np.array([1.0, 1.0, 1.0, 10.0, 10.0, 10.0])  # N m -> N at a 0.1 m lever
        saturated = bool(np.max(np.abs(residual * scale)) > 1e-6 * max(1.0, f_max))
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

    def torque(self, r_wb: np.ndarray, r_target: np.ndarray, omega: np.ndarray, inertia_b: np.ndarray):
        """(torque (3, N m, world), error (3, rad, world rotation vector))."""
        e = rotation_log(r_wb @ r_target.T)
        inertia_w = r_wb @ inertia_b @ r_wb.T
        tau = inertia_w @ (-self.kp * e - self.kd * omega) + _cross(omega, inertia_w @ omega)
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


# ----------------------------------------------------------------------------- the controller


@dataclass(frozen=True)
class HromSettings:
    """Settings of the HROM controller and of the checks of a run. SI units, rad.

    ``posture``: the attitude target. "thrust" (default): the slope-aligned pose pitched about
    S-y by ``posture_pitch`` so that evenly shared thrust also cancels the feet's moment about
    the COM (thrust vectoring by posture, low-pass filtered with ``posture_time_constant`` and
    limited to +-``posture_pitch_max``); "slope": the slope-aligned pose itself.
    """

    posture: str = "thrust"
    posture_pitch_max: float = math.radians(45.0)
    posture_time_constant: float = 0.2  # s
    attitude_frequency: float = 25.0  # rad/s, natural frequency of the attitude PD
    attitude_damping: float = 1.0
    com_frequency: float = 10.0  # rad/s, PD of the COM's normal height and lateral offset
    com_damping: float = 1.0
    foot_force_min: float = 0.0  # N, least normal force of a stance foot
    swing_height: float = 0.05  # m, swing-foot lift (drawing and leg limits only)
    attitude_bound: float = math.radians(5.0)  # rad, |attitude - target| beyond it: "attitude"
    tracking_bound: float = 0.05  # m, |COM - reference| along the slope beyond it: "tracking"
    offset_bound: float = 0.02  # m, |normal height - y0| or |lateral| beyond it: "tracking"
    divergence_attitude: float = math.radians(60.0)  # rad: the run stops, the body is lost
    divergence_offset: float = 0.5  # m: the run stops
    backend: str = "sympy"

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

    def __init__(self, model, params, slope: float, mu: float, settings: HromSettings | None = None) -> None:
        self.model = model
        self.params = params
        self.slope = float(slope)
        self.settings = s = HromSettings() if settings is None else settings
        self.r_ws = slope_rotation(self.slope)
        self.g_s = self.r_ws.T @ np.array([0.0, 0.0, -params.gravity])
        self.distribution = ForceDistribution(mu, 2, s.foot_force_min)
        self.allocator = ThrustAllocator(params.thruster_max_thrust)
        self.allocator.reset(self.r_ws @ (-self.g_s))
        w = s.attitude_frequency
        self.attitude = AttitudeLaw(kp=w * w, kd=2.0 * s.attitude_damping * w)
        self._kp, self._kd = s.com_frequency**2, 2.0 * s.com_damping * s.com_frequency
        self.centroid = np.asarray(params.thruster_offsets, dtype=float).mean(axis=0)
        self.pitch = 0.0  # filtered posture pitch, rad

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
        tau_feet = _moment(feet_s @ r_ws.T - p_b, lam_w)
        if self.settings.posture == "thrust":
            raw = posture_pitch(self.centroid, f_s, -float(tau_feet[1]), self.pitch)
            limit = self.settings.posture_pitch_max
            raw = min(max(raw, -limit), limit)
        else:
            raw = 0.0
        return d, lam_w, f_s, tau_feet, raw

    def start(self, p_b, pdot, u0, x_cop: float, xddot: float, feet_s: np.ndarray) -> np.ndarray:
        """Settle the posture filter for a start at rest in the posture; returns R_target."""
        self.pitch = 0.0
        self.pitch = self.forces(p_b, pdot, u0, x_cop, xddot, feet_s)[4]
        self.allocator.reset(self.r_ws @ (-self.g_s))
        return self.r_ws @ rot_y(self.pitch)

    def step(
        self, q, p_b, pdot, r_wb, omega, u0, x_cop: float, xddot: float, feet_s, dt: float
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
