"""The VLIP MPC closing the loop on the generated 3D HROM: does the VLIP's thrust transfer?

The paper designs forces on the VLIP (eqs. 10-18) and claims they "can be seamlessly
transferred to the full dynamics". Here the full dynamics are the plant: the HROM rigid body
of eq. 7 through the generated C (``wair.Hrom``: mass matrix, Coriolis, gravity, foot
Jacobians, thruster map), driven by the VLIP MPC's forces and thrust on the paper's scenario
(``wair.vlip_sim.Scenario``), with every limit the VLIP does not see checked and reported.

Frames and units: SI, radians (degrees only in the summary's ``*_deg`` fields). World W (z up,
gravity -z), slope S = W rotated by the slope angle about the world y axis (x up the slope,
z its normal, the VLIP's y), body B. See ``wair.hrom_control``.

Plant (``HromPlant``)
    One rigid body (6 DoF) with massless legs, integrated by classical RK4 at the scenario's
    plant step (``Scenario.substeps`` steps per MPC step, 1 kHz by default) with the
    generated ``forward_dynamics``. Foot forces and thruster forces are inputs held over an
    MPC step (zero-order hold, world frame): thruster forces act at the thrusters (u_e =
    B_t(q) f_t at every stage), foot forces at the footholds through the foot Jacobians, the
    legs' states following from the pose by the inverse kinematics of eq. 3 at every stage.
    The orientation is integrated in ZYX angles of a body-fixed chart frame C = B Ry(alpha)
    that coincides with the world frame when the body is aligned with the slope: the body's
    own ZYX angles are singular at pitch -90 deg, i.e. exactly on a vertical wall, the top of
    the sweep. The model is the same (its parameters expressed in C); logs give the body's
    own angles (the paper's Phi_B) and the attitude error.
    The feet do not slip and do not react: their forces are the controller's (as in the
    paper's HROM, where "the no-slippage condition is ensured" by the controller). Slipping is
    therefore detected (each foot's force against its exact cone) rather than simulated; and
    a body that the thrust cannot hold is not caught by the ground either: it sinks or falls
    while the massless legs follow kinematically, which shows as height and leg-length
    violations.

Gait (``DiagonalGait``)
    Two-point contact on diagonal pairs, FR+HL then FL+HR, on fixed footholds. The COP rule is
    the VLIP run's (``wair.simulate``): the COP steps by a stride whenever the COM is more than
    half a stride from it; each COP step is a gait step. The stance pair's footholds have the
    COP as midpoint and sit under the hips in the body's posture (``hrom_control.footholds``),
    symmetric about the sagittal plane, so the lateral COP is 0. Swing feet follow a lifted
    straight path (drawing and leg checks only).

Controller (``wair.hrom_control.HromController``), every MPC step
    1. The VLIP MPC (``Scenario.mpc``) on the HROM's COM along the slope gives
       (lambda_x, lambda_y) and the COP.
    2. The force-distribution QP (ProxSuite) splits the ground force (-lambda_x, 0, lambda_y)
       between the two stance feet with their COP at the planned one, each inside its
       friction pyramid, exact when feasible.
    3. The thrusters' wrench: eq. 10's force (with the realised foot forces) plus a PD that
       holds the COM at the VLIP's height and on its plane (zero lateral thrust demand in the
       nominal motion); the moment cancelling the feet's moment about the COM plus an
       attitude PD (``AttitudeLaw``, 25 rad/s, critically damped) to a posture target: the
       slope-aligned pose pitched so that evenly shared thrust also cancels the feet's
       mid-step moment (thrust vectoring by posture, bounded by the legs' limits), or the
       slope-aligned pose itself (``HromSettings(posture="slope")``).
    4. ``ThrustAllocator`` maps it to the four thrusters (free-direction force vectors of at
       most ``thruster_max_thrust`` each): the closed-form minimum-norm allocation when it
       fits, else a QP that keeps the moment first.

Checks (every MPC step; ``CONSTRAINTS``)
    "mpc" (an MPC step not solved), "friction" (a foot outside its exact cone by more than
    1e-6 N, or the distribution unable to realise the MPC's force and COP), "thrust" (the
    desired wrench beyond the thrusters), "leg_length" and "hip_angle" (any of the four legs,
    stance on its foothold, swing on its path, outside [l_min, l_max] or |phi|, |gamma| >
    hip_angle_max), "attitude" (the attitude error to the posture target above
    ``attitude_bound``, 15 deg), "tracking" (the COM more than ``tracking_bound`` (5 cm) from
    the reference along the slope, or ``offset_bound`` (3 cm) off the VLIP's height or
    plane). The binding constraint is the one violated first (ties in the order above). A climb
    succeeds when it runs to the end with none of them violated but "thrust": saturation is
    reported apart (``thrust_feasible``), since the allocation then keeps the moment and gives
    up force, and the run shows what that costs. A body that is lost (attitude error above
    60 deg, COM 0.5 m off the plane, a non-finite state) stops the run; it is reported, not
    raised.

Outputs: ``simulate_hrom`` (``wair simulate --plant hrom``) writes the VLIP run's outputs for
the HROM (log.csv with the VLIP columns first, summary.json with the VLIP fields plus "hrom",
Figs. 3-8 from the HROM's COM) plus the HROM's columns, ``vlip_log.csv`` (the VLIP run of the
same scenario), ``HROM_FIGURES`` (COM: VLIP prediction vs HROM; attitude; feet; legs; thrust;
an animation). ``sweep_hrom`` (``wair sweep --plant hrom``) runs scenarios in parallel and
writes the feasibility map (``hrom_feasibility.csv/.json/.png``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..control.hrom import HromController, HromSettings, footholds, leg_ik
from ..dynamics.hrom import Hrom
from ..geometry import (
    euler_rate_matrix,
    euler_zyx,
    rot_y,
    rotation_zyx,
    slope_rotation,
    world_angular_velocity,
)
from ..params import LEGS, HuskyParams
from .vlip import stats, write_csv, write_json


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

    def __init__(self, params: HuskyParams | None = None, slope: float = 0.0, emitter: str = "sympy") -> None:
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
        self.model = Hrom(chart, emitter)
        self._hips_c = np.array(chart.hip_offsets, dtype=float)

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
        # One generated kernel per RK4 stage: leg inverse kinematics, thruster map and forward
        # dynamics together (``Hrom.foothold_dynamics``), called without the method wrapper.
        fdyn, par = model.kernel("foothold_dynamics"), model.parameter_vector
        f_t = np.ascontiguousarray(f_t, dtype=float)
        lam = np.ascontiguousarray(lam, dtype=float)
        # Legs out of stance carry no force; their feet are put at their nominal place under
        # the hip in the pose at the start (at leg length y0), so that their kinematics is
        # regular over the step whatever ``feet`` holds for them.
        footholds = np.array(feet, dtype=float).reshape(4, 3)
        rot = self.chart_rotation(x)
        for i in set(range(4)) - set(stance):
            footholds[i] = x[:3] + rot @ (self._hips_c[i] - [0.0, 0.0, self.params.vlip_height])
        footholds = footholds.ravel()

        def accel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            return fdyn(q, v, f_t, footholds, lam, par)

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

    Step j has the pair ``PAIRS[j % 2]`` in stance on the footholds of
    ``wair.hrom_control.footholds``: their midpoint is the step's COP ``c`` (S-x, m), each
    foot near the point under its hip (along the slope normal) when the COM is over the COP
    with the body in its posture (pitched by psi about S-y from the slope), shifted to even
    the legs' swing. The legs are symmetric about the sagittal plane, so the feet's lateral
    COP is 0. When the COP moves to
    a new value (the VLIP's heuristic), the other pair touches down at the new COP and the
    old pair lifts off. A swing foot moves from its last foothold towards the next one
    predicted with the last step length, on a straight line lifted by ``4 h s (1 - s)`` along
    the slope normal, ``s`` the phase of the COM over the step, ``(x_com - c) / step + 1/2``
    clipped to [0, 1]. Swing feet carry no force; they are drawn and checked against the leg
    limits but do not enter the dynamics.
    """

    def __init__(
        self, params: HuskyParams, x_cop: float, step: float, swing_height: float = 0.05, pitch: float = 0.0
    ) -> None:
        self.hips = np.asarray(params.hip_offsets, dtype=float)
        self.y0 = params.vlip_height
        self.stride = abs(float(step))
        self.pitch = float(pitch)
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
        """Foothold of ``leg`` (S, m) in a step with COP ``x_cop`` and the current posture."""
        pair = PAIRS[0] if leg in PAIRS[0] else PAIRS[1]
        feet = footholds(self.hips, self.y0, self.pitch, self.stride, x_cop, pair)
        return feet[pair.index(leg)]

    def update(self, x_cop: float, pitch: float | None = None) -> bool:
        """Move to the COP ``x_cop`` (m, S-x) with the posture ``pitch`` (rad, None: keep);
        returns True when that is a step (a pair switch)."""
        if abs(x_cop - self.x_cop) < 1e-12:
            return False
        if pitch is not None:
            self.pitch = float(pitch)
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


def hrom_columns() -> list[str]:
    """Names of the HROM columns of the log, after the VLIP run's ``LOG_COLUMNS`` (units and
    frames in ``COLUMN_DOC``)."""
    cols = ["p_x", "p_y", "p_z", "roll", "pitch", "yaw", "att_x", "att_y", "att_z", "posture_pitch"]
    cols += ["v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"]
    cols += ["com_s_y", "com_s_z", "comdot_s_y", "comdot_s_z", "stance_pair"]
    for leg in LEGS:
        cols += [f"contact_{leg}", f"f_{leg}_x", f"f_{leg}_y", f"f_{leg}_z", f"cone_margin_{leg}"]
    cols += ["dist_residual", "dist_iterations", "dist_solve_us"]
    for leg in LEGS:
        cols += [f"foot_{leg}_x", f"foot_{leg}_y", f"foot_{leg}_z"]
    for leg in LEGS:
        cols += [f"phi_{leg}", f"gamma_{leg}", f"l_{leg}"]
    cols += [f"leg_margin_{leg}" for leg in LEGS]
    for k in LEGS:
        cols += [f"thrust_{k}_x", f"thrust_{k}_y", f"thrust_{k}_z", f"thrust_{k}_norm"]
    cols += ["thrust_needed_max", "thrust_saturated", "alloc_residual", "alloc_iterations", "alloc_solve_us"]
    cols += ["thrust_F_s_x", "thrust_F_s_y", "thrust_F_s_z"]
    cols += ["wrench_F_x", "wrench_F_y", "wrench_F_z", "wrench_tau_x", "wrench_tau_y", "wrench_tau_z"]
    cols += ["vlip_pred_x", "vlip_pred_error"]
    return cols


#: Units and frames of the HROM log columns (by name or prefix); the VLIP columns are those of
#: ``wair.vlip_sim.LOG_COLUMNS`` (x, xdot: the HROM's COM along the slope).
COLUMN_DOC = {
    "p_": "body COM position, m, world",
    "roll, pitch, yaw": "body ZYX Euler angles (the paper's Phi_B), rad",
    "att_": "attitude error, rotation vector of R_WB R_target', rad, world",
    "posture_pitch": "attitude target: pitch about S-y from the slope-aligned pose, rad",
    "v_": "COM velocity, m/s, world",
    "omega_": "body angular velocity, rad/s, world",
    "com_s_, comdot_s_": "COM lateral (y) and normal (z) position and velocity in the slope frame S, m, m/s",
    "stance_pair": "0: FR+HL in stance, 1: FL+HR",
    "contact_<leg>": "1 if the leg is in stance",
    "f_<leg>_": "foot force on the robot, N, slope frame (x along, y lateral, z normal); 0 in swing",
    "cone_margin_<leg>": "mu f_z - |f_t| of the exact friction cone, N (NaN in swing)",
    "dist_": "force-distribution QP: max |residual| (N, N m), iterations, wall time (us)",
    "foot_<leg>_": "foot position, m, world (stance: the foothold; swing: the swing path)",
    "phi_, gamma_, l_": "leg states (eq. 2): rad, rad, m",
    "leg_margin_<leg>": "least margin to the leg limits, min(l - l_min, l_max - l, a_max - |phi|,"
    " a_max - |gamma|), m or rad (< 0: violated)",
    "thrust_<k>_x/y/z, _norm": "thruster force, N, world, and its magnitude",
    "thrust_needed_max": "largest thruster force the minimum-norm allocation of the desired wrench needs, N",
    "thrust_saturated": "1 if the desired wrench was beyond the thrust limit",
    "alloc_": "thrust-allocation: max |residual| (N, N m), QP iterations (0: closed form), wall time (us)",
    "thrust_F_s_": "thrusters' total desired force, N, slope frame (x, z: eq. 10's F_x, F_y)",
    "wrench_": "thrusters' desired wrench about the COM, N and N m, world",
    "vlip_pred_x": "VLIP prediction of x at the next row from this row's HROM state and input, m",
    "vlip_pred_error": "the HROM's x at the next row minus that prediction, m",
}


@dataclass
class LoopResult:
    """What ``closed_loop`` returns.

    ``log``: column -> array, one row per MPC step (state at t, input held over [t, t + dt]),
    columns ``wair.vlip_sim.LOG_COLUMNS`` then ``hrom_columns()``; ``first_violation``:
    constraint -> first time (s) it was violated, or None; ``violations``: constraint -> number
    of steps violating it; ``diverged``: the time the run was stopped because the body was lost
    (None if it ran to the end), ``diverged_reason``; ``steps``: gait steps taken;
    ``wall_time_s``; ``timings``: wall time (s) spent in the MPC, the controller
    (distribution, wrench, allocation), the plant (RK4) and the rest (gait, legs, checks, log).
    """

    log: dict[str, np.ndarray]
    first_violation: dict[str, float | None]
    violations: dict[str, int]
    diverged: float | None
    diverged_reason: str
    steps: int
    wall_time_s: float
    timings: dict[str, float]


def closed_loop(scenario, settings: HromSettings | None = None, progress=None) -> LoopResult:
    """The paper's scenario (``wair.vlip_sim.Scenario``) on the HROM.

    The same MPC, reference and COP rule as the VLIP run (``wair.simulate``): the MPC sees the
    HROM's COM along the slope and the reference at the next ``horizon`` samples; the COP
    steps by a stride whenever the COM is more than half a stride from it, and each COP step is
    a gait step (``DiagonalGait``). Under the MPC, ``HromController`` turns its force into foot
    forces and thruster forces, held over the ``scenario.substeps`` RK4 steps of
    ``HromPlant`` of one MPC period. The COM starts on the reference (``x0``, ``xdot0``) at
    height y0 over the slope, the body at rest in its posture target. ``progress(done,
    total)`` is called about a hundred times, in MPC steps.
    """
    import time

    from ..dynamics.vlip import Vlip
    from .vlip import LOG_COLUMNS

    scenario.validate()
    settings = HromSettings() if settings is None else settings
    p = scenario.husky_params()
    y0 = p.vlip_height
    alpha = math.radians(scenario.slope_deg)
    plant = HromPlant(p, alpha, settings.emitter)
    vlip = Vlip(p, settings.emitter)
    mpc = scenario.mpc(vlip)
    ctrl = HromController(plant.model, p, alpha, scenario.mu, settings, scenario.stride)
    n, horizon, dt = scenario.steps, scenario.horizon, scenario.dt
    nsub = scenario.substeps
    h = dt / nsub
    stride = scenario.stride
    half = 0.5 * stride
    ref = np.column_stack(scenario.reference(dt * np.arange(n + horizon + 1)))
    r_ws = slope_rotation(alpha)
    r_sw = r_ws.T
    limits = (p.leg_length_min, p.leg_length_max, p.hip_angle_max)
    hips = p.hip_offsets

    cols = list(LOG_COLUMNS) + hrom_columns()
    n_vlip = len(LOG_COLUMNS)
    data = np.full((n, len(cols)), np.nan)
    status, fallback = [], []
    first = dict.fromkeys(CONSTRAINTS)
    counts = dict.fromkeys(CONSTRAINTS, 0)
    diverged, reason = None, ""
    lam = np.zeros(12)

    x_com0 = float(scenario.x0)
    xdot0 = float(scenario.v_initial if scenario.xdot0 is None else scenario.xdot0)
    x_cop = x_com0 + half
    gait = DiagonalGait(p, x_cop, stride, settings.swing_height)
    p_start, v_start = r_ws @ [x_com0, 0.0, y0], r_ws @ [xdot0, 0.0, 0.0]
    x = plant.state(p_start, r_ws, v_start, np.zeros(3))
    xv = np.empty(2)
    clock = time.perf_counter
    t_mpc = t_ctrl = t_plant = 0.0
    t_wall = clock()
    every = max(1, n // 100)
    rows = 0
    for k in range(n):
        t = k * dt
        p_b, pdot = x[:3], x[6:9]
        s_pos, s_vel = r_sw @ p_b, r_sw @ pdot
        xv[0], xv[1] = s_pos[0], s_vel[0]
        while xv[0] - x_cop > half:  # the COP rule of wair.simulate
            x_cop += stride
        while x_cop - xv[0] > half * (1 + 1e-9) + 1e-12:
            x_cop -= stride
        gait.update(x_cop, ctrl.pitch)
        t1 = clock()
        res = mpc.solve(xv, ref[k + 1 : k + 1 + horizon], x_cop)
        t2 = clock()
        t_mpc += t2 - t1
        u0 = res.u0
        xdd = float(vlip.com_accel(xv, u0, x_cop))
        if k == 0:  # start at rest in the posture target, on footholds for that posture
            for _ in range(2):
                pitch0 = ctrl.start(p_b, pdot, u0, x_cop, xdd, gait.feet[list(gait.stance)])
                gait = DiagonalGait(p, x_cop, stride, settings.swing_height, pitch0)
            x = plant.state(p_start, r_ws @ rot_y(ctrl.pitch), v_start, np.zeros(3))
        stance = gait.stance
        feet_s = gait.feet[list(stance)]
        r_wb = plant.body_rotation(x)
        omega = plant.angular_velocity(x)
        t1 = clock()
        out = ctrl.step(x[:6], p_b, pdot, r_wb, omega, u0, x_cop, xdd, feet_s, dt)
        t2 = clock()
        t_ctrl += t2 - t1
        d, a = out.distribution, out.allocation
        lam[:] = 0.0
        for j, i in enumerate(stance):
            lam[3 * i : 3 * i + 3] = out.foot_forces[j]
        feet_now = gait.foot_positions(xv[0]) @ r_sw  # stance on footholds, swing on its path
        legs, margins = _legs((feet_now - p_b) @ r_wb - hips, *limits)
        fx, fy = vlip.thrust(xv, u0, x_cop, alpha).tolist()
        pred = _vlip_predict(vlip, xv, u0, x_cop, dt)

        # log row: the VLIP run's columns, then the HROM's
        cone = [0.0, 0.0, 0.0, 0.0, math.nan] * 4
        for j, i in enumerate(stance):
            cone[5 * i : 5 * i + 5] = [1.0, *d.forces[j].tolist(), float(d.cone_margin[j])]
        thr = np.column_stack([a.forces, a.norms]).ravel().tolist()
        data[k, : n_vlip - 5] = (t, xv[0], xv[1], ref[k, 0], ref[k, 1], x_cop, u0[0], u0[1], fx, fy, xdd)
        data[k, n_vlip - 5 : n_vlip - 3] = (res.solve_time_us, res.iterations)
        data[k, n_vlip - 1] = res.relinearised
        status.append(res.status)
        fallback.append(res.fallback)
        err = out.attitude_error
        row = [
            *p_b.tolist(),
            *euler_zyx(r_wb).tolist(),
            *err.tolist(),
            out.pitch,
            *pdot.tolist(),
            *omega.tolist(),
        ]
        row += [s_pos[1], s_pos[2], s_vel[1], s_vel[2], gait.pair_index, *cone]
        row += [float(np.abs(d.residual).max()), d.iterations, d.solve_time_us]
        row += feet_now.ravel().tolist() + legs + margins[:4] + thr
        row += [a.needed, float(a.saturated), float(np.abs(a.residual).max()), a.iterations, a.solve_time_us]
        row += out.thrust_force_s.tolist() + out.wrench.tolist() + [float(pred[0]), math.nan]
        data[k, n_vlip:] = row
        if k > 0:
            data[k - 1, -1] = xv[0] - data[k - 1, -2]

        att = math.sqrt(float(err @ err))
        offset = max(abs(s_pos[1]), abs(s_pos[2] - y0))
        violated = (
            res.status != "solved",
            not d.feasible,
            a.saturated,
            margins[4] < 0.0,
            margins[5] < 0.0,
            att > settings.attitude_bound,
            abs(xv[0] - ref[k, 0]) > settings.tracking_bound or offset > settings.offset_bound,
        )
        for name, bad in zip(CONSTRAINTS, violated):
            if bad:
                counts[name] += 1
                if first[name] is None:
                    first[name] = t
        rows = k + 1
        if att > settings.divergence_attitude or offset > settings.divergence_offset:
            diverged = t
            reason = "attitude error" if att > settings.divergence_attitude else "COM off the VLIP's plane"
            break
        t1 = clock()
        try:
            x = plant.integrate(x, a.forces.ravel(), lam, gait.feet @ r_sw, stance, h, nsub)
        except ValueError as e:  # the generated code refuses a non-finite state
            diverged, reason = t + dt, f"non-finite state ({e})"
            break
        t_plant += clock() - t1
        if not np.all(np.isfinite(x)):
            diverged, reason = t + dt, "non-finite state"
            break
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    wall = clock() - t_wall
    data = data[:rows]
    log = {c: data[:, i] for i, c in enumerate(cols)}
    log["status"] = np.array(status[:rows], dtype=object)
    log["fallback"] = np.array(fallback[:rows], dtype=object)
    log["iterations"] = log["iterations"].astype(int)
    log["relinearised"] = log["relinearised"].astype(int)
    timings = {"mpc": t_mpc, "controller": t_ctrl, "plant": t_plant, "other": wall - t_mpc - t_ctrl - t_plant}
    return LoopResult(log, first, counts, diverged, reason, gait.steps, wall, timings)


def _legs(d: np.ndarray, length_min: float, length_max: float, angle_max: float) -> tuple[list, list]:
    """Leg states and limit margins of the feet ``d`` (4, 3) relative to the hips, body frame.

    Returns (12 floats [phi, gamma, l] per leg, 6 floats: the least margin of each leg, then
    the least length margin and the least angle margin over the legs), see ``leg_ik`` and
    ``leg_limit_margins``; NumPy is slow on 4 x 3.
    """
    legs, least = [], []
    worst_l = worst_a = math.inf
    for dx, dy, dz in d.tolist():
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        phi, gamma = math.atan2(-dx, -dz), math.asin(max(-1.0, min(1.0, dy / length)))
        legs += [phi, gamma, length]
        m_l = min(length - length_min, length_max - length)
        m_a = angle_max - max(abs(phi), abs(gamma))
        least.append(min(m_l, m_a))
        worst_l, worst_a = min(worst_l, m_l), min(worst_a, m_a)
    return legs, least + [worst_l, worst_a]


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


# ============================================================================= runs, outputs, sweep

#: The figures ``simulate_hrom`` writes beside the VLIP run's (``wair.plots.FIGURES``).
HROM_FIGURES = (
    "hrom_com.png",
    "hrom_attitude.png",
    "hrom_feet.png",
    "hrom_legs.png",
    "hrom_thrust.png",
    "hrom_animation.gif",
)
#: Constraints whose violation fails a climb; "thrust" (saturation) is reported on its own.
FAILING = ("mpc", "friction", "leg_length", "hip_angle", "attitude", "tracking")
_TEXT = ("status", "fallback")


@dataclass
class HromRun:
    """A finished HROM run: the scenario, the settings, the log (column -> array), the summary
    (JSON-ready), the loop's result and the VLIP run of the same scenario (``wair.simulate``)."""

    scenario: object
    settings: HromSettings
    log: dict[str, np.ndarray]
    summary: dict
    loop: LoopResult
    vlip: object | None = None

    def write_log(self, path) -> Path:
        """All columns of the log as CSV (full float precision; "nan" where a value does not
        apply, e.g. a swing foot's cone margin)."""
        return write_csv(self.log, list(self.log), path)

    def write_summary(self, path) -> Path:
        return write_json(self.summary, path)


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def run_hrom(scenario=None, settings: HromSettings | None = None, progress=None, compare_vlip: bool = True):
    """Run ``scenario`` (``wair.vlip_sim.Scenario``, default the paper's) on the HROM.

    Returns an ``HromRun``. Raises ValueError on invalid inputs (``Scenario.validate``) before
    doing anything; never on a run that fails physically: a body that is lost (attitude beyond
    ``divergence_attitude`` or COM ``divergence_offset`` off the VLIP's plane, or a non-finite
    state) stops the run, and the summary names the constraint that bound first. With
    ``compare_vlip`` the VLIP run of the same scenario is made too, for the comparison.
    """
    from .vlip import Scenario, simulate, summarise

    scenario = Scenario() if scenario is None else scenario
    scenario.validate()
    settings = HromSettings() if settings is None else settings
    loop = closed_loop(scenario, settings, progress)
    vlip_run = simulate(scenario) if compare_vlip else None
    log = loop.log
    params = scenario.husky_params()
    n = len(log["t"])
    if n == 0:
        raise RuntimeError("run_hrom: no step was taken")
    summary = summarise(scenario, log, params, loop.wall_time_s, scenario.dt / scenario.substeps)
    summary["plant"] = "hrom"
    summary["realtime_factor"] = float(n * scenario.dt / loop.wall_time_s)
    summary["hrom"] = hrom_summary(scenario, settings, loop, params, vlip_run.log if vlip_run else None)
    # On the HROM a step is over capacity when one thruster saturates, not only when the total
    # eq. 10 thrust exceeds the four thrusters' sum (the VLIP run's test).
    summary["thrust_N"]["steps_over_capacity"] = int(summary["hrom"]["thrust"]["saturated_steps"])
    return HromRun(scenario, settings, log, summary, loop, vlip_run)


def hrom_summary(
    scenario, settings: HromSettings, loop: LoopResult, params: HuskyParams, vlip_log=None
) -> dict:
    """The HROM part of a run's summary (JSON-ready; SI units, angles in degrees)."""
    from dataclasses import asdict

    log = loop.log
    t = log["t"]
    n_planned = scenario.steps
    completed = loop.diverged is None and len(t) == n_planned
    y0 = params.vlip_height
    att = np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2)
    cones = np.column_stack([log[f"cone_margin_{leg}"] for leg in LEGS])
    normals = np.column_stack([log[f"f_{leg}_z"] for leg in LEGS])
    tangential = np.column_stack([np.hypot(log[f"f_{leg}_x"], log[f"f_{leg}_y"]) for leg in LEGS])
    contact = np.column_stack([log[f"contact_{leg}"] for leg in LEGS]) > 0
    use = np.where(contact, tangential / np.maximum(scenario.mu * normals, 1e-300), np.nan)
    lengths = np.column_stack([log[f"l_{leg}"] for leg in LEGS])
    angles = np.column_stack(
        [np.maximum(np.abs(log[f"phi_{leg}"]), np.abs(log[f"gamma_{leg}"])) for leg in LEGS]
    )
    norms = np.column_stack([log[f"thrust_{leg}_norm"] for leg in LEGS])
    totals = np.linalg.norm(
        sum(np.column_stack([log[f"thrust_{leg}_{a}"] for a in "xyz"]) for leg in LEGS), axis=1
    )
    f_max = params.thruster_max_thrust
    x_err = log["x"] - log["x_ref"]
    normal_off = log["com_s_z"] - y0
    lateral_off = log["com_s_y"]
    if vlip_log is not None:
        k = min(len(t), len(vlip_log["t"]))
        vs_vlip = log["x"][:k] - vlip_log["x"][:k]
        vs_vlip_max, vs_vlip_rms = float(np.abs(vs_vlip).max()), float(np.sqrt(np.mean(vs_vlip**2)))
    else:
        vs_vlip_max = vs_vlip_rms = None
    pred = log["vlip_pred_error"]
    firsts = {k: v for k, v in loop.first_violation.items() if v is not None}
    binding = min(firsts, key=lambda k: (firsts[k], CONSTRAINTS.index(k))) if firsts else None
    failing = [k for k in FAILING if loop.violations[k] > 0]
    # Normalised margins (1 = far from the limit, 0 = at it, < 0 = beyond), worst over the run.
    a_max = params.hip_angle_max
    margins = {
        "friction": float(np.nanmin(cones / np.maximum(scenario.mu * normals, 1e-9)))
        if contact.any()
        else None,
        "thrust": float(1.0 - np.max(log["thrust_needed_max"]) / f_max),
        "leg_length": float(
            min(
                np.min(lengths - params.leg_length_min),
                np.min(params.leg_length_max - lengths),
            )
            / (params.leg_length_max - params.leg_length_min)
        ),
        "hip_angle": float(1.0 - np.max(angles) / a_max),
        "attitude": float(1.0 - np.max(att) / settings.attitude_bound),
        "tracking": float(
            1.0
            - max(
                np.max(np.abs(x_err)) / settings.tracking_bound,
                np.max(np.abs(normal_off)) / settings.offset_bound,
                np.max(np.abs(lateral_off)) / settings.offset_bound,
            )
        ),
    }
    present = {k: v for k, v in margins.items() if v is not None}
    limiting = min(present, key=present.get) if present else None
    posture = np.degrees(log["posture_pitch"])
    wall = loop.wall_time_s
    sim_time = len(t) * scenario.dt
    setting_dict = {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(settings).items()}
    return {
        "settings": setting_dict,
        "completed": bool(completed),
        "stopped_at_s": None if loop.diverged is None else float(loop.diverged),
        "stop_reason": loop.diverged_reason or None,
        "success": bool(completed and not failing),
        "thrust_feasible": bool(loop.violations["thrust"] == 0),
        "binding": binding,
        "binding_time_s": None if binding is None else float(firsts[binding]),
        "failed_constraints": failing,
        "first_violation_s": {k: (None if v is None else float(v)) for k, v in loop.first_violation.items()},
        "violation_steps": dict(loop.violations),
        "normalised_margins": margins,
        "limiting": limiting,
        "gait_steps": int(loop.steps),
        "attitude": {
            "bound_deg": math.degrees(settings.attitude_bound),
            "max_error_deg": float(np.degrees(att.max())),
            "rms_error_deg": float(np.degrees(np.sqrt(np.mean(att**2)))),
            "posture_pitch_deg": {
                "min": float(posture.min()),
                "max": float(posture.max()),
                "mean": float(posture.mean()),
            },
            "body_pitch_deg": {
                "min": float(np.degrees(log["pitch"].min())),
                "max": float(np.degrees(log["pitch"].max())),
            },
            "max_roll_deg": float(np.degrees(np.abs(log["roll"]).max())),
            "max_angular_velocity_rad_s": float(
                np.sqrt(log["omega_x"] ** 2 + log["omega_y"] ** 2 + log["omega_z"] ** 2).max()
            ),
        },
        "legs": {
            "length_range_m": [float(lengths.min()), float(lengths.max())],
            "length_limits_m": [params.leg_length_min, params.leg_length_max],
            "max_hip_angle_deg": float(np.degrees(angles.max())),
            "hip_angle_limit_deg": math.degrees(a_max),
            "violation_steps": int(loop.violations["leg_length"] + loop.violations["hip_angle"]),
            "length_violation_steps": int(loop.violations["leg_length"]),
            "angle_violation_steps": int(loop.violations["hip_angle"]),
        },
        "feet": {
            "mu": scenario.mu,
            "cone_violation_steps": int(loop.violations["friction"]),
            "min_cone_margin_N": _finite(np.nanmin(cones)),
            "max_friction_use": _finite(np.nanmax(use)),
            "min_normal_force_N": _finite(np.nanmin(np.where(contact, normals, np.nan))),
            "distribution_max_residual": float(np.max(log["dist_residual"])),
            "distribution_time_us": stats(log["dist_solve_us"]),
        },
        "thrust": {
            "limit_per_thruster_N": f_max,
            "max_per_thruster_N": float(norms.max()),
            "needed_max_N": float(np.max(log["thrust_needed_max"])),
            "needed_median_N": float(np.median(log["thrust_needed_max"])),
            "needed_over_limit": float(np.max(log["thrust_needed_max"]) / f_max),
            "saturated_steps": int(loop.violations["thrust"]),
            "saturated_fraction": float(loop.violations["thrust"] / max(len(t), 1)),
            "max_total_N": float(totals.max()),
            "max_wrench_residual": float(np.max(log["alloc_residual"])),
            "allocation_time_us": stats(log["alloc_solve_us"]),
        },
        "com": {
            "tracking_max_abs_m": float(np.abs(x_err).max()),
            "tracking_bound_m": settings.tracking_bound,
            "vs_vlip_run_max_abs_m": vs_vlip_max,
            "vs_vlip_run_rms_m": vs_vlip_rms,
            "vlip_one_step_prediction_max_abs_m": _finite(np.nanmax(np.abs(pred)))
            if np.isfinite(pred).any()
            else None,
            "normal_offset_max_abs_m": float(np.abs(normal_off).max()),
            "lateral_offset_max_abs_m": float(np.abs(lateral_off).max()),
            "offset_bound_m": settings.offset_bound,
        },
        "timings_s": {k: float(v) for k, v in loop.timings.items()},
        "simulated_s": float(sim_time),
        "wall_time_s": float(wall),
        "realtime_factor": float(sim_time / wall),
    }


def simulate_hrom(scenario=None, out_dir=None, progress=None, *, figures: bool = True, settings=None):
    """``wair simulate --plant hrom``: run ``scenario`` on the HROM and write its outputs.

    Returns ``(log, summary)``. With ``out_dir`` (created if missing) it writes ``log.csv``
    (the VLIP run's columns, ``wair.vlip_sim.LOG_COLUMNS``, for the HROM's COM, then
    ``hrom_columns()``; units in ``COLUMN_DOC``), ``summary.json`` (the VLIP run's fields for
    the HROM run plus ``"hrom"``, see ``hrom_summary``), ``vlip_log.csv`` (the VLIP run of the
    same scenario, the prediction it is compared with) and, with ``figures``, the VLIP run's
    figures (``wair.plots.FIGURES``, drawn from the HROM's COM) and ``HROM_FIGURES``.
    ``progress(done, total)`` is called during the run and the figures.
    """
    run = run_hrom(scenario, settings, _scaled(progress, 0.0, 0.8) if progress else None)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        run.write_log(out / "log.csv")
        run.write_summary(out / "summary.json")
        if run.vlip is not None:
            run.vlip.write_log(out / "vlip_log.csv")
        if figures:
            write_figures(run, out, _scaled(progress, 0.8, 1.0) if progress else None)
    if progress is not None:
        progress(100, 100)
    return run.log, run.summary


def _scaled(progress, lo: float, hi: float):
    """A progress(done, total) that maps a sub-task onto [lo, hi] of a 0-100 bar."""

    def report(done: int, total: int) -> None:
        progress(int(round(100 * (lo + (hi - lo) * done / max(total, 1)))), 100)

    return report


def write_figures(run: HromRun, out_dir, progress=None) -> list[Path]:
    """The VLIP run's figures (from the HROM's log) and ``HROM_FIGURES`` into ``out_dir``."""
    from ..report import hrom_figures as hrom_plots
    from ..report import vlip_figures as vlip_plots
    from .vlip import Run

    out = Path(out_dir)
    params = run.scenario.husky_params()
    alpha = math.radians(run.scenario.slope_deg)
    title = f"HROM, slope {run.scenario.slope_deg:g} deg, mu {run.scenario.mu:g}"
    vlip_log = run.vlip.log if run.vlip is not None else None
    jobs = [
        lambda: vlip_plots.write_figures(Run(run.scenario, run.log, run.summary), out),
        lambda: hrom_plots.plot_com(
            run.log,
            vlip_log,
            out / "hrom_com.png",
            title + ": COM, VLIP prediction vs HROM",
            params.vlip_height,
        ),
        lambda: hrom_plots.plot_attitude(
            run.log, run.settings.attitude_bound, out / "hrom_attitude.png", title
        ),
        lambda: hrom_plots.plot_feet(run.log, run.scenario.mu, out / "hrom_feet.png", title),
        lambda: hrom_plots.plot_legs(run.log, params, out / "hrom_legs.png", title),
        lambda: hrom_plots.plot_thrust(run.log, params.thruster_max_thrust, out / "hrom_thrust.png", title),
        lambda: hrom_plots.animate(run.log, params, alpha, out / "hrom_animation.gif"),
    ]
    paths: list[Path] = []
    for i, job in enumerate(jobs):
        result = job()
        paths += result if isinstance(result, list) else [result]
        if progress is not None:
            progress(i + 1, len(jobs))
    return paths


def _sweep_one(fields: dict, settings: dict) -> dict:
    from .vlip import Scenario

    return run_hrom(Scenario(**fields), HromSettings(**settings), compare_vlip=False).summary


def sweep_hrom(
    scenarios, out_dir=None, progress=None, *, jobs: int | None = None, settings=None
) -> list[dict]:
    """``wair sweep --plant hrom``: run each scenario on the HROM (in parallel processes) and
    write the feasibility map.

    Returns the summaries, in the order of ``scenarios`` (the CLI tabulates them like the VLIP
    sweep's). With ``out_dir`` it also writes ``hrom_feasibility.csv`` (one row per scenario:
    slope, mu, success, thrust-feasible, the binding constraint and when it bound, the
    limiting constraint, the thrust needed against the limit, the worst attitude error, leg
    and cone margins), ``hrom_feasibility.json`` and ``hrom_feasibility.png``.
    """
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from dataclasses import asdict
    from multiprocessing import get_context

    scenarios = list(scenarios)
    for s in scenarios:
        s.validate()
    settings = HromSettings() if settings is None else settings
    jobs = jobs or os.cpu_count() or 1
    summaries: list[dict | None] = [None] * len(scenarios)
    if jobs == 1 or len(scenarios) == 1:
        for i, s in enumerate(scenarios):
            summaries[i] = run_hrom(s, settings, compare_vlip=False).summary
            if progress is not None:
                progress(i + 1, len(scenarios))
    else:
        with ProcessPoolExecutor(
            max_workers=min(jobs, len(scenarios)), mp_context=get_context("spawn")
        ) as pool:
            futures = {
                pool.submit(_sweep_one, asdict(s), asdict(settings)): i for i, s in enumerate(scenarios)
            }
            for done, fut in enumerate(as_completed(futures), 1):
                summaries[futures[fut]] = fut.result()
                if progress is not None:
                    progress(done, len(scenarios))
    if out_dir is not None:
        write_feasibility(summaries, Path(out_dir))
    return summaries  # type: ignore[return-value]


#: Columns of ``hrom_feasibility.csv``.
FEASIBILITY_COLUMNS = (
    "slope_deg", "mu", "success", "thrust_feasible", "binding", "binding_time_s", "limiting",
    "failed_constraints", "completed", "stopped_at_s", "thrust_needed_max_N", "thrust_needed_median_N",
    "thrust_limit_N",
    "thrust_needed_over_limit", "thrust_saturated_fraction", "attitude_max_error_deg",
    "max_hip_angle_deg", "leg_length_min_m", "leg_length_max_m", "min_cone_margin_N",
    "max_friction_use", "tracking_max_abs_m", "normal_offset_max_abs_m", "realtime_factor",
)  # fmt: skip


def feasibility_row(summary: dict) -> dict:
    """One row of the feasibility map from a run's summary."""
    h = summary["hrom"]
    return {
        "slope_deg": summary["inputs"]["slope_deg"],
        "mu": summary["inputs"]["mu"],
        "success": h["success"],
        "thrust_feasible": h["thrust_feasible"],
        "binding": h["binding"],
        "binding_time_s": h["binding_time_s"],
        "limiting": h["limiting"],
        "failed_constraints": " ".join(h["failed_constraints"]),
        "completed": h["completed"],
        "stopped_at_s": h["stopped_at_s"],
        "thrust_needed_max_N": h["thrust"]["needed_max_N"],
        "thrust_needed_median_N": h["thrust"]["needed_median_N"],
        "thrust_limit_N": h["thrust"]["limit_per_thruster_N"],
        "thrust_needed_over_limit": h["thrust"]["needed_over_limit"],
        "thrust_saturated_fraction": h["thrust"]["saturated_fraction"],
        "attitude_max_error_deg": h["attitude"]["max_error_deg"],
        "max_hip_angle_deg": h["legs"]["max_hip_angle_deg"],
        "leg_length_min_m": h["legs"]["length_range_m"][0],
        "leg_length_max_m": h["legs"]["length_range_m"][1],
        "min_cone_margin_N": h["feet"]["min_cone_margin_N"],
        "max_friction_use": h["feet"]["max_friction_use"],
        "tracking_max_abs_m": h["com"]["tracking_max_abs_m"],
        "normal_offset_max_abs_m": h["com"]["normal_offset_max_abs_m"],
        "realtime_factor": h["realtime_factor"],
    }


def write_feasibility(summaries: list[dict], out_dir: Path) -> list[Path]:
    """``hrom_feasibility.csv``, ``.json`` and ``.png`` of a sweep's summaries."""
    import csv
    import json

    from ..report.hrom_figures import plot_feasibility

    out_dir.mkdir(parents=True, exist_ok=True)
    rows = [feasibility_row(s) for s in summaries]
    csv_path = out_dir / "hrom_feasibility.csv"
    with csv_path.open("w", encoding="utf-8", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FEASIBILITY_COLUMNS, lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r[k] is None else r[k]) for k in FEASIBILITY_COLUMNS})
    json_path = out_dir / "hrom_feasibility.json"
    json_path.write_text(json.dumps(rows, indent=1, allow_nan=False) + "\n", encoding="utf-8")
    f_max = summaries[0]["hrom"]["thrust"]["limit_per_thruster_N"] if summaries else 20.0
    png = plot_feasibility(rows, f_max, out_dir / "hrom_feasibility.png")
    return [csv_path, json_path, png]
