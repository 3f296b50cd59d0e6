"""The VLIP MPC closing the loop on the generated 3D HROM (plant part, drafted first)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .hrom import Hrom
from .hrom_control import (
    HromController,
    HromSettings,
    euler_rate_matrix,
    euler_zyx,
    leg_ik,
    world_angular_velocity,
    leg_limit_margins,
    rot_y,
    rotation_zyx,
    slope_rotation,
)
from .params import LEGS, HuskyParams


class HromPlant:
    """The HROM rigid body (eq. 7, generated C) with massless legs on fixed footholds, RK4.

    The body state is integrated in ZYX Euler angles of a chart frame C fixed to the body,
    ``R_WC = R_WB Ry(slope)``: C coincides with the world frame when the body is aligned with
    the slope, so the chart angles are the attitude relative to the slope-aligned pose and
    stay far from the Euler singularity at every slope, a vertical wall included (the body's
    own ZYX angles would sit exactly on it there: pitch = -90 deg). The generated model is the
    same; only its parameters are expressed in C (inertia ``R_BC' I_B R_BC``, hip and thruster
    offsets ``R_BC' l``), since ``HuskyParams`` is a runtime input of every generated function.

    State ``x = [p_B (m, world), Phi_C (rad), pdot_B (m/s), Phidot_C (rad/s)]`` (12). Inputs
    over a step: thruster forces ``f_t`` (12, N, world, held) applied at the thrusters
    (u_e = B_t(q) f_t at every RK4 stage), foot forces ``lam`` (12, N, world, held) applied at
    the fixed footholds ``feet`` (4, 3, m, world) of the legs in ``stance``. The leg states
    q_L (of the chart model) follow from the pose and the footholds by the inverse kinematics
    of eq. 3 at every stage, so the foot Jacobians J_i(q_d) of ``forward_dynamics`` act at the
    footholds. Swing legs carry no force.
    """

    def __init__(self, params: HuskyParams | None = None, slope: float = 0.0, backend: str = "sympy") -> None:
        self.params = HuskyParams() if params is None else params
        if not (isinstance(slope, int | float | np.floating) and np.isfinite(slope)):
            raise ValueError(f"slope: expected a finite angle in rad, got {slope!r}")
        self.slope = float(slope)
        self.r_bc = rot_y(self.slope)
        p = self.params
        chart = replace(
            p,
            inertia=self.r_bc.T @ p.inertia @ self.r_bc,
            hip_offsets=p.hip_offsets @ self.r_bc,
            thruster_offsets=p.thruster_offsets @ self.r_bc,
        )
        self.model = Hrom(chart, backend)
        self._hips_c = [tuple(float(c) for c in row) for row in chart.hip_offsets]
        self._nominal_leg = np.tile([0.0, 0.0, p.vlip_height], 4)

    # ------------------------------------------------------------------ state conversion

    def chart_rotation(self, x: np.ndarray) -> np.ndarray:
        """R_WC of the state ``x``."""
        return rotation_zyx(x[3:6])

    def body_rotation(self, x: np.ndarray) -> np.ndarray:
        """R_WB = R_WC R_BC' of the state ``x`` (body to world)."""
        return rotation_zyx(x[3:6]) @ self.r_bc.T

    def angular_velocity(self, x: np.ndarray) -> np.ndarray:
        """omega (rad/s, world) = R_WC E(Phi_C) Phidot_C."""
        return world_angular_velocity(x[3:6], x[9:12])

    def state(self, p_b: np.ndarray, r_wb: np.ndarray, pdot_b: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Plant state of a pose (m, world; body to world rotation) and rates (m/s, rad/s, world)."""
        r_wc = np.asarray(r_wb, dtype=float) @ self.r_bc
        phi = euler_zyx(r_wc)
        rates = np.linalg.solve(r_wc @ euler_rate_matrix(phi), np.asarray(omega, dtype=float))
        return np.concatenate([np.asarray(p_b, dtype=float), phi, np.asarray(pdot_b, dtype=float), rates])

    def body_euler(self, x: np.ndarray) -> np.ndarray:
        """The body's own ZYX angles [roll, pitch, yaw] (rad), the paper's Phi_B."""
        return euler_zyx(self.body_rotation(x))

    def leg_states(self, x: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """Physical leg states (4, 3) [phi_i, gamma_i (rad), l_i (m)] reaching ``feet`` (4, 3, world)."""
        r_wb = self.body_rotation(x)
        d = (np.asarray(feet, dtype=float) - x[:3]) @ r_wb - self.params.hip_offsets
        out = []
        for dx, dy, dz in d.tolist():  # leg_ik, on floats: NumPy is slow on 4 x 3
            length = math.sqrt(dx * dx + dy * dy + dz * dz)
            out.append((math.atan2(-dx, -dz), math.asin(max(-1.0, min(1.0, dy / length))), length))
        return np.array(out)

    def chart_leg_states(self, x: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """Leg states (12) of the chart model that put the feet at ``feet`` (4, 3, world)."""
        r_wc = self.chart_rotation(x)
        d = (np.asarray(feet, dtype=float) - x[:3]) @ r_wc - self.model.params.hip_offsets
        return leg_ik(d).ravel()

    # ------------------------------------------------------------------ physics

    def energy(self, x: np.ndarray) -> float:
        """Kinetic plus potential energy, J (eq. 5 with the 1/2 on the rotational term)."""
        m = self.model.mass_matrix(x[:6])
        return float(0.5 * x[6:] @ m @ x[6:] + self.params.mass * self.params.gravity * x[2])

    def momentum(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(linear momentum, kg m/s; angular momentum about the COM, kg m^2/s), world frame."""
        r_wb = self.body_rotation(x)
        omega = self.angular_velocity(x)
        return self.params.mass * x[6:9], r_wb @ self.params.inertia @ r_wb.T @ omega

    def derivative(self, x: np.ndarray, f_t: np.ndarray, lam: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """xdot (12) with thruster forces ``f_t`` (12) and foot forces ``lam`` (12) at ``feet``."""
        q, v = x[:6], x[6:]
        u_e = self.model.thrust_generalized_force(q, np.asarray(f_t, dtype=float))
        q_l = self.chart_leg_states(x, feet)
        return np.concatenate([v, self.model.forward_dynamics(q, v, u_e, q_l, np.asarray(lam, dtype=float))])

    def integrate(
        self,
        x: np.ndarray,
        f_t: np.ndarray,
        lam: np.ndarray,
        feet: np.ndarray,
        stance: tuple[int, ...],
        dt: float,
        n_steps: int,
    ) -> np.ndarray:
        """``n_steps`` RK4 steps of ``dt`` (s) with ``f_t`` and ``lam`` held; returns the new state.

        Only the legs in ``stance`` (indices 0-3, FR, HR, FL, HL) are solved for; the others
        keep a nominal q_L and must have zero force in ``lam``. Written for speed: the inverse
        kinematics runs on Python floats, the dynamics in the generated C.
        """
        model = self.model
        thrust = model.thrust_generalized_force
        fdyn = model.forward_dynamics
        f_t = np.ascontiguousarray(f_t, dtype=float)
        lam = np.ascontiguousarray(lam, dtype=float)
        q_l = self._nominal_leg.copy()
        legs = [(3 * i, *(float(c) for c in feet[i]), *self._hips_c[i]) for i in stance]
        sin, cos, sqrt, asin, atan2 = math.sin, math.cos, math.sqrt, math.asin, math.atan2

        def accel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            px, py, pz, roll, pitch, yaw = q.tolist()
            cr, sr, cp, sp, cy, sy = cos(roll), sin(roll), cos(pitch), sin(pitch), cos(yaw), sin(yaw)
            r00, r01, r02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
            r10, r11, r12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
            r20, r21, r22 = -sp, cp * sr, cp * cr
            for k, fx, fy, fz, hx, hy, hz in legs:
                dx, dy, dz = fx - px, fy - py, fz - pz
                bx = r00 * dx + r10 * dy + r20 * dz - hx
                by = r01 * dx + r11 * dy + r21 * dz - hy
                bz = r02 * dx + r12 * dy + r22 * dz - hz
                length = sqrt(bx * bx + by * by + bz * bz)
                q_l[k] = atan2(-bx, -bz)
                q_l[k + 1] = asin(by / length)
                q_l[k + 2] = length
            return fdyn(q, v, thrust(q, f_t), q_l, lam)

        h, hh = float(dt), 0.5 * float(dt)
        h6 = h / 6.0
        q, v = np.array(x[:6], dtype=float), np.array(x[6:], dtype=float)
        for _ in range(n_steps):
            a1 = accel(q, v)
            v2 = v + hh * a1
            a2 = accel(q + hh * v, v2)
            v3 = v + hh * a2
            a3 = accel(q + hh * v2, v3)
            v4 = v + h * a3
            a4 = accel(q + h * v3, v4)
            q = q + h6 * (v + 2.0 * (v2 + v3) + v4)
            v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        return np.concatenate([q, v])


# ============================================================================= gait

#: Stance pairs of the two-point-contact gait, leg indices (FR, HR, FL, HL = 0-3): FR+HL, FL+HR.
PAIRS = ((0, 3), (2, 1))


class DiagonalGait:
    """Diagonal two-point-contact gait with fixed footholds on the slope.

    Step j has the pair ``PAIRS[j % 2]`` in stance on footholds placed so that their midpoint
    is the step's COP ``c`` (S-x, m) and each foot sits under its hip when the COM is over the
    COP: foot i at ``(c + l_h,i,x - mean_pair(l_h,x), l_h,i,y, 0)`` in S. The legs are
    symmetric about the sagittal plane, so the feet's lateral COP is 0. When the COP moves to
    a new value (the VLIP's heuristic), the other pair touches down at the new COP and the
    old pair lifts off. A swing foot moves from its last foothold towards the next one
    predicted with the last step length, on a straight line lifted by ``4 h s (1 - s)`` along
    the slope normal, ``s`` the phase of the COM over the step, ``(x_com - c) / step + 1/2``
    clipped to [0, 1]. Swing feet carry no force; they are drawn and checked against the leg
    limits but do not enter the dynamics.
    """

    def __init__(self, params: HuskyParams, x_cop: float, step: float, swing_height: float = 0.05) -> None:
        self.hips = np.asarray(params.hip_offsets, dtype=float)
        self.swing_height = float(swing_height)
        self.pair_index = 0
        self.steps = 0
        self.x_cop = float(x_cop)
        self.step_length = float(step) if abs(step) > 1e-9 else 0.1
        self.feet = np.zeros((4, 3))  # slope frame; stance feet fixed, swing feet = liftoff point
        self.targets = np.zeros((4, 3))
        for i in self.stance:
            self.feet[i] = self.targets[i] = self.foothold(i, self.x_cop)
        for i in self.swing:
            self.feet[i] = self.foothold(i, self.x_cop - self.step_length)
            self.targets[i] = self.foothold(i, self.x_cop + self.step_length)

    @property
    def stance(self) -> tuple[int, int]:
        return PAIRS[self.pair_index]

    @property
    def swing(self) -> tuple[int, int]:
        return PAIRS[1 - self.pair_index]

    def foothold(self, leg: int, x_cop: float) -> np.ndarray:
        """Foothold of ``leg`` (S, m) in a step with COP ``x_cop``."""
        pair = PAIRS[0] if leg in PAIRS[0] else PAIRS[1]
        mean_x = self.hips[list(pair), 0].mean()
        return np.array([x_cop + self.hips[leg, 0] - mean_x, self.hips[leg, 1], 0.0])

    def update(self, x_cop: float) -> bool:
        """Move to the COP ``x_cop`` (m, S-x); returns True when that is a step (pair switch)."""
        if abs(x_cop - self.x_cop) < 1e-12:
            return False
        step = x_cop - self.x_cop
        self.step_length = step
        self.pair_index = 1 - self.pair_index
        self.steps += 1
        self.x_cop = float(x_cop)
        for i in self.stance:
            self.feet[i] = self.targets[i] = self.foothold(i, x_cop)
        for i in self.swing:
            self.targets[i] = self.foothold(i, x_cop + step)
        return True

    def foot_positions(self, x_com: float) -> np.ndarray:
        """All four feet (4, 3, m, slope frame) with the COM at ``x_com`` (S-x)."""
        s = min(1.0, max(0.0, (x_com - self.x_cop) / self.step_length + 0.5))
        out = self.feet.copy()
        for i in self.swing:
            out[i] = (1 - s) * self.feet[i] + s * self.targets[i]
            out[i, 2] += 4.0 * self.swing_height * s * (1.0 - s)
        return out


# ============================================================================= closed loop

#: Constraints checked at every control step, in the order ties are reported.
CONSTRAINTS = ("mpc", "friction", "thrust", "leg_length", "hip_angle", "attitude", "tracking")

#: The VLIP columns of the log (the same names as the VLIP run's), then ``hrom_columns()``.
VLIP_COLUMNS = ("t", "x_com", "xdot_com", "x_ref", "xdot_ref", "x_cop", "lambda_x", "lambda_y", "F_x", "F_y")


def hrom_columns() -> list[str]:
    """Names of the HROM columns of the log, in order (units and frames in ``COLUMN_DOC``)."""
    cols = ["mpc_iterations", "mpc_solve_time_us"]
    cols += ["p_x", "p_y", "p_z", "roll", "pitch", "yaw", "att_x", "att_y", "att_z", "posture_pitch"]
    cols += ["v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"]
    cols += ["com_s_x", "com_s_y", "com_s_z", "comdot_s_x", "comdot_s_y", "comdot_s_z", "stance_pair"]
    for leg in LEGS:
        cols += [f"contact_{leg}", f"f_{leg}_x", f"f_{leg}_y", f"f_{leg}_z", f"cone_margin_{leg}"]
    cols += ["dist_residual", "dist_iterations", "dist_solve_time_us"]
    for leg in LEGS:
        cols += [f"phi_{leg}", f"gamma_{leg}", f"l_{leg}"]
    cols += [f"leg_margin_{leg}" for leg in LEGS]
    for k in LEGS:
        cols += [f"thrust_{k}_x", f"thrust_{k}_y", f"thrust_{k}_z", f"thrust_{k}_norm"]
    cols += [
        "thrust_needed_max",
        "thrust_saturated",
        "alloc_residual",
        "alloc_iterations",
        "alloc_solve_time_us",
    ]
    cols += ["thrust_F_s_x", "thrust_F_s_y", "thrust_F_s_z"]
    cols += ["wrench_F_x", "wrench_F_y", "wrench_F_z", "wrench_tau_x", "wrench_tau_y", "wrench_tau_z"]
    cols += ["vlip_pred_x_com", "vlip_pred_error"]
    return cols


#: Units and frames of the HROM log columns (by name or prefix).
COLUMN_DOC = {
    "mpc_iterations, mpc_solve_time_us": "ProxSuite iterations and wall time of the MPC step (us)",
    "p_": "body COM position, m, world",
    "roll, pitch, yaw": "body ZYX Euler angles (the paper's Phi_B), rad",
    "att_": "attitude error, rotation vector of R_WB R_target', rad, world",
    "posture_pitch": "attitude target: pitch about S-y from the slope-aligned pose, rad",
    "v_": "COM velocity, m/s, world",
    "omega_": "body angular velocity, rad/s, world",
    "com_s_, comdot_s_": "COM position, velocity in the slope frame S (x up, y lateral, z normal), m, m/s",
    "stance_pair": "0: FR+HL in stance, 1: FL+HR",
    "contact_<leg>": "1 if the leg is in stance",
    "f_<leg>_": "foot force on the robot, N, slope frame (x along, y lateral, z normal); 0 in swing",
    "cone_margin_<leg>": "mu f_z - |f_t| of the exact friction cone, N (NaN in swing)",
    "dist_": "force-distribution QP: max |residual| (N, N m), iterations, solve time (us)",
    "phi_, gamma_, l_": "leg states (eq. 2): rad, rad, m",
    "leg_margin_<leg>": "least margin to the leg limits, min(l - l_min, l_max - l, a_max - |phi|,"
    " a_max - |gamma|), m or rad (< 0: violated)",
    "thrust_<k>_x/y/z, _norm": "thruster force, N, world, and its magnitude",
    "thrust_needed_max": "largest thruster force the minimum-norm allocation of the desired wrench needs, N",
    "thrust_saturated": "1 if the desired wrench was beyond the thrust limit",
    "alloc_": "thrust-allocation QP: max |residual| (N, N m), iterations (all passes), solve time (us)",
    "thrust_F_s_": "thrusters' total desired force, N, slope frame (x, z: eq. 10's F_x, F_y)",
    "wrench_": "thrusters' desired wrench about the COM, N and N m, world",
    "vlip_pred_x_com": "VLIP prediction of x_com at the next row from this row's HROM state and input, m",
    "vlip_pred_error": "the HROM's x_com at the next row minus that prediction, m",
}


@dataclass
class LoopResult:
    """What ``closed_loop`` returns.

    ``log``: column -> array, one row per control step (state at t, input held over [t, t +
    dt]); ``mpc_status`` is a column of strings. ``first_violation``: constraint -> first
    time (s) it was violated, or None; ``violations``: constraint -> number of control steps
    violating it; ``diverged``: the time the run was stopped because the body was lost (None
    if it ran to the end), ``diverged_reason``; ``steps``: gait steps taken; ``wall_time_s``;
    ``timings``: wall time (s) spent in the MPC, the controller (distribution, wrench,
    allocation), the plant (RK4) and the rest (gait, legs, checks, log).
    """

    log: dict[str, np.ndarray]
    first_violation: dict[str, float | None]
    violations: dict[str, int]
    diverged: float | None
    diverged_reason: str
    steps: int
    wall_time_s: float
    timings: dict[str, float]


def closed_loop(
    plant: HromPlant,
    mpc,
    vlip,
    reference,
    cop_rule,
    *,
    mu: float,
    duration: float,
    control_dt: float,
    plant_dt: float,
    x0: np.ndarray,
    x_cop0: float,
    stride: float,
    settings: HromSettings | None = None,
    mpc_ok=None,
    progress=None,
) -> LoopResult:
    """The HROM closed loop: VLIP MPC -> ``HromController`` -> RK4 of the plant.

    ``mpc.solve(x, x_ref, x_cop)`` gives ``u0 = [lambda_x, lambda_y]`` (N, eq. 10 signs);
    ``reference(t)`` gives ``(x_ref for the MPC, [x_ref, xdot_ref] at t)``; ``cop_rule(t, x,
    x_cop)`` the COP (m, S-x) for the VLIP state ``x = [x_com, xdot_com]`` and the current
    COP; ``mpc_ok(result)`` whether an MPC result counts as solved. ``x0`` is the initial VLIP
    state: the COM starts at ``(x0[0], 0, y0)`` in S moving at ``x0[1]`` along S-x, the body at
    rest in its posture target. Inputs are computed every ``control_dt`` and held over
    ``round(control_dt / plant_dt)`` RK4 steps. ``progress(t)`` is called every simulated second.
    """
    import time

    settings = HromSettings() if settings is None else settings
    p = plant.params
    y0 = p.vlip_height
    r_ws = slope_rotation(plant.slope)
    r_sw = r_ws.T
    n_sub = int(round(control_dt / plant_dt))
    if n_sub < 1 or abs(n_sub * plant_dt - control_dt) > 1e-9 * control_dt:
        raise ValueError(f"control_dt {control_dt} s must be a whole number of plant steps of {plant_dt} s")
    n_ctrl = int(round(duration / control_dt))
    gait = DiagonalGait(p, x_cop0, stride, settings.swing_height)
    ctrl = HromController(plant.model, p, plant.slope, mu, settings)
    mpc_ok = (lambda r: True) if mpc_ok is None else mpc_ok
    limits = (p.leg_length_min, p.leg_length_max, p.hip_angle_max)

    cols = list(VLIP_COLUMNS) + hrom_columns()
    c_ = {c: i for i, c in enumerate(cols)}
    data = np.full((n_ctrl, len(cols)), np.nan)
    first = dict.fromkeys(CONSTRAINTS)
    counts = dict.fromkeys(CONSTRAINTS, 0)
    diverged, reason = None, ""
    statuses: list[str] = []
    lam = np.zeros(12)
    i_mpc, i_pose, i_feet = c_["mpc_iterations"], c_["p_x"], c_["contact_FR"]
    i_dist, i_legs, i_thr = c_["dist_residual"], c_["phi_FR"], c_["thrust_FR_x"]
    i_need, i_pred = c_["thrust_needed_max"], c_["vlip_pred_x_com"]
    p_start = r_ws @ [x0[0], 0.0, y0]
    v_start = r_ws @ [x0[1], 0.0, 0.0]
    x = plant.state(p_start, r_ws, v_start, np.zeros(3))
    clock = time.perf_counter
    t_mpc = t_ctrl = t_plant = 0.0
    t_wall = clock()
    next_report = 1.0
    rows = 0
    for k in range(n_ctrl):
        t = k * control_dt
        p_b, pdot = x[:3], x[6:9]
        s_pos, s_vel = r_sw @ p_b, r_sw @ pdot
        xv = np.array([s_pos[0], s_vel[0]])
        x_cop = float(cop_rule(t, xv, gait.x_cop))
        gait.update(x_cop)
        x_ref_mpc, x_ref_now = reference(t)
        t1 = clock()
        res = mpc.solve(xv, x_ref_mpc, x_cop)
        t2 = clock()
        t_mpc += t2 - t1
        u0 = np.asarray(res.u0, dtype=float)
        xdd = float(vlip.com_accel(xv, u0, x_cop))
        stance = gait.stance
        feet_s = gait.feet[list(stance)]
        if k == 0:  # start at rest in the posture target
            x = plant.state(p_start, ctrl.start(p_b, pdot, u0, x_cop, xdd, feet_s), v_start, np.zeros(3))
        r_wb = plant.body_rotation(x)
        omega = plant.angular_velocity(x)
        t1 = clock()
        out = ctrl.step(x[:6], p_b, pdot, r_wb, omega, u0, x_cop, xdd, feet_s, control_dt)
        t_ctrl += clock() - t1
        d, a = out.distribution, out.allocation
        lam[:] = 0.0
        for j, i in enumerate(stance):
            lam[3 * i : 3 * i + 3] = out.foot_forces[j]
        feet_now = gait.foot_positions(s_pos[0]) @ r_sw  # stance on footholds, swing on its path
        legs = plant.leg_states(x, feet_now)
        margins = leg_limit_margins(legs, *limits)

        row = data[k]
        row[0:8] = (t, xv[0], xv[1], x_ref_now[0], x_ref_now[1], x_cop, u0[0], u0[1])
        row[8:10] = vlip.thrust(xv, u0, x_cop, plant.slope)
        statuses.append(str(res.status))
        row[i_mpc] = float(getattr(res, "iterations", np.nan))
        row[i_mpc + 1] = float(getattr(res, "solve_time_us", np.nan))
        row[i_pose : i_pose + 3] = p_b
        row[i_pose + 3 : i_pose + 6] = euler_zyx(r_wb)
        row[i_pose + 6 : i_pose + 9] = out.attitude_error
        row[i_pose + 9] = out.pitch
        row[i_pose + 10 : i_pose + 13] = pdot
        row[i_pose + 13 : i_pose + 16] = omega
        row[i_pose + 16 : i_pose + 19] = s_pos
        row[i_pose + 19 : i_pose + 22] = s_vel
        row[i_pose + 22] = gait.pair_index
        row[i_feet : i_feet + 20] = 0.0
        row[i_feet + 4 : i_feet + 20 : 5] = np.nan
        for j, i in enumerate(stance):
            c = i_feet + 5 * i
            row[c] = 1.0
            row[c + 1 : c + 4] = d.forces[j]
            row[c + 4] = d.cone_margin[j]
        row[i_dist : i_dist + 3] = (np.max(np.abs(d.residual)), d.iterations, d.solve_time_us)
        row[i_legs : i_legs + 12] = legs.ravel()
        row[i_legs + 12 : i_legs + 16] = margins.min(axis=1)
        for j in range(4):
            c = i_thr + 4 * j
            row[c : c + 3] = a.forces[j]
            row[c + 3] = a.norms[j]
        row[i_need : i_need + 5] = (out.thrust_needed, a.saturated, np.max(np.abs(a.residual)), a.iterations,
                                    a.solve_time_us)  # fmt: skip
        row[i_need + 5 : i_need + 8] = out.thrust_force_s
        row[i_need + 8 : i_need + 14] = out.wrench
        row[i_pred] = _vlip_predict(vlip, xv, u0, x_cop, control_dt)[0]
        if k > 0:
            data[k - 1, i_pred + 1] = xv[0] - data[k - 1, i_pred]

        att = float(np.linalg.norm(out.attitude_error))
        offset = max(abs(s_pos[1]), abs(s_pos[2] - y0))
        violated = (
            not mpc_ok(res),
            not d.feasible,
            a.saturated,
            bool(np.min(margins[:, :2]) < 0.0),
            bool(np.min(margins[:, 2:]) < 0.0),
            att > settings.attitude_bound,
            abs(xv[0] - x_ref_now[0]) > settings.tracking_bound or offset > settings.offset_bound,
        )
        for name, bad in zip(CONSTRAINTS, violated):
            if bad:
                counts[name] += 1
                if first[name] is None:
                    first[name] = t
        rows = k + 1
        if att > settings.divergence_attitude or offset > settings.divergence_offset:
            diverged = t
            reason = (
                "attitude error" if att > settings.divergence_attitude else "COM offset from the VLIP plane"
            )
            break
        try:
            t1 = clock()
            x = plant.integrate(x, a.forces.ravel(), lam, feet_w_of(gait, r_sw), stance, plant_dt, n_sub)
            t_plant += clock() - t1
        except ValueError as e:  # the generated code refuses a non-finite state
            diverged, reason = t + control_dt, f"non-finite state ({e})"
            break
        if not np.all(np.isfinite(x)):
            diverged, reason = t + control_dt, "non-finite state"
            break
        if progress is not None and t + control_dt >= next_report - 1e-9:
            progress(t + control_dt)
            next_report += 1.0
    data = data[:rows]
    log = {c: data[:, i] for i, c in enumerate(cols)}
    log["mpc_status"] = np.array(statuses[:rows], dtype=object)
    wall = clock() - t_wall
    timings = {"mpc": t_mpc, "controller": t_ctrl, "plant": t_plant, "other": wall - t_mpc - t_ctrl - t_plant}
    return LoopResult(log, first, counts, diverged, reason, gait.steps, wall, timings)


def feet_w_of(gait: DiagonalGait, r_sw: np.ndarray) -> np.ndarray:
    """The gait's footholds (4, 3) in the world frame."""
    return gait.feet @ r_sw


def _vlip_predict(vlip, x: np.ndarray, u0: np.ndarray, x_cop: float, h: float) -> np.ndarray:
    """The VLIP state one RK4 step of ``h`` (s) after ``x`` with ``u0`` held (eq. 12).

    With the input held eq. 12 is linear with rate sqrt(lambda_y / (m y0)) ~ 1-3 rad/s, so one
    step of 10 ms has a relative error of about (rate h)^5 / 120 < 1e-10.
    """
    f = vlip.state_derivative
    k1 = f(x, u0, x_cop)
    k2 = f(x + 0.5 * h * k1, u0, x_cop)
    k3 = f(x + 0.5 * h * k2, u0, x_cop)
    k4 = f(x + h * k3, u0, x_cop)
    return x + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
