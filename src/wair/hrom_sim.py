"""The VLIP MPC closing the loop on the generated 3D HROM (plant part, drafted first)."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from .hrom import Hrom
from .hrom_control import euler_rate_matrix, euler_zyx, leg_ik, rot_y, rotation_zyx
from .params import HuskyParams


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
        return rotation_zyx(x[3:6]) @ euler_rate_matrix(x[3:6]) @ x[9:12]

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
        return leg_ik(d)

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
