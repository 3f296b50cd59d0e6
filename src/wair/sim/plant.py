"""The HROM plant: the generated rigid body of eq. 7 with massless legs on fixed footholds, RK4.

Frames and units: SI, radians. World W (z up, gravity -z), slope S = W rotated by the slope
angle about the world y axis, body B, and the chart frame C below.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..dynamics.hrom import Hrom
from ..geometry import euler_rate_matrix, euler_zyx, rot_y, rotation_zyx, world_angular_velocity
from ..params import HuskyParams

#: The push of no push: -0.0 is the identity of addition (x + -0.0 is x, bit for bit, -0.0 included),
#: so a step without a push gives the bits of the derivative alone.
_NO_PUSH = np.full(3, -0.0)
_NO_PUSH.flags.writeable = False


class HromPlant:
    """The HROM rigid body (eq. 7, generated C) with massless legs on fixed footholds, RK4 (generated C).

    The body state is integrated in ZYX Euler angles of a chart frame C fixed to the body,
    ``R_WC = R_WB Ry(slope)``: C coincides with the world frame when the body is aligned with
    the slope, so the chart angles are the attitude relative to the slope-aligned pose and
    stay far from the Euler singularity at every slope, a vertical wall included (the body's
    own ZYX angles would sit exactly on it there: pitch = -90 deg). The generated model is the
    same; only its parameters are expressed in C (inertia ``R_BC' I_B R_BC``, hip and thruster
    offsets ``R_BC' l``, fan axes ``R_BC' a``), since ``HuskyParams`` is a runtime input of every
    generated function. The chart model's fan frames (``Hrom.fan_rotations``: R_WC R_a(R_BC' a))
    ride on the body like the body's own; with the default axes (+z) they are the body frame.

    State ``x = [p_B (m, world), Phi_C (rad), pdot_B (m/s), Phidot_C (rad/s)]`` (12). Inputs
    over a step, held: the fans' thrusts (12, N) applied at the thrusters, and foot forces
    ``lam`` (12, N, world) applied at the fixed footholds ``feet`` (4, 3, m, world) of the legs
    in ``stance``; swing legs carry no force. The thrusts are held in ``frame``:

    - "fan" (body-fixed fans, the physical choice): each fan's thrust in its own frame, turning
      with the body during the step; at every RK4 stage the generated
      ``foothold_state_derivative`` rotates them to the world (``fan_generalized_force``) and
      applies the foot forces at the footholds as at points of the body;
    - "world" (free-direction fans, the model before fans had axes): world forces, u_e =
      B_t(q) f_t at every stage through the generated ``foothold_dynamics``, whose leg states
      q_L follow from the pose and the footholds by the inverse kinematics of eq. 3, so the foot
      Jacobians J_i(q_d) of ``forward_dynamics`` act at the footholds. (The two apply the same
      foot forces: J_i's body columns at fixed q_L are those of the foothold as a body point.)
    """

    def __init__(self, params: HuskyParams | None = None, slope: float = 0.0, emitter: str = "sympy") -> None:
        self.params = HuskyParams() if params is None else params
        if isinstance(slope, bool) or not (
            isinstance(slope, int | float | np.floating) and math.isfinite(slope)
        ):
            raise ValueError(f"slope: expected a finite angle in rad, got {slope!r}")
        self.slope = float(slope)
        self.r_bc = rot_y(self.slope)
        p = self.params
        chart = replace(
            p,
            inertia=self.r_bc.T @ p.inertia @ self.r_bc,
            hip_offsets=p.hip_offsets @ self.r_bc,
            thruster_offsets=p.thruster_offsets @ self.r_bc,
            thruster_axes=p.thruster_axes @ self.r_bc,
        )
        self.model = Hrom(chart, emitter)
        # A swing foot's nominal place (m, chart frame, from the COM): under its hip at leg length y0.
        self._nominal_feet = np.array(chart.hip_offsets, dtype=float) - [0.0, 0.0, p.vlip_height]
        self._leg_states = self.model.kernel("leg_states_from_footholds")
        self._fan_step = self.model.kernel("foothold_state_derivative_rk4", "HromPlant.integrate")
        self._world_step = self.model.kernel("foothold_dynamics_rk4", "HromPlant.integrate")
        self._pose: tuple | None = None  # (state, R_WB, omega) of ``pose``

    # ------------------------------------------------------------------ state conversion

    def chart_rotation(self, x: np.ndarray) -> np.ndarray:
        """R_WC of the state ``x``."""
        return rotation_zyx(x[3:6])

    def body_rotation(self, x: np.ndarray) -> np.ndarray:
        """R_WB = R_WC R_BC' of the state ``x`` (body to world)."""
        return rotation_zyx(x[3:6].tolist()) @ self.r_bc.T  # floats: the same numbers, read faster

    def angular_velocity(self, x: np.ndarray) -> np.ndarray:
        """omega (rad/s, world) = R_WC E(Phi_C) Phidot_C."""
        return world_angular_velocity(x[3:6].tolist(), x[9:12].tolist())

    def pose(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(R_WB, omega) of the state ``x``, kept for the last state asked about (a loop asks twice a
        step): the state object is held, so the same object is the same state unless changed in
        place, which the loops never do."""
        if self._pose is None or self._pose[0] is not x:
            self._pose = (x, self.body_rotation(x), self.angular_velocity(x))
        return self._pose[1], self._pose[2]

    def state(self, p_b: np.ndarray, r_wb: np.ndarray, pdot_b: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Plant state of a pose (m, world; body to world rotation) and rates (m/s, rad/s, world)."""
        r_wc = np.asarray(r_wb, dtype=float) @ self.r_bc
        phi = euler_zyx(r_wc)
        rates = np.linalg.solve(r_wc @ euler_rate_matrix(phi), np.asarray(omega, dtype=float))
        return np.concatenate([np.asarray(p_b, dtype=float), phi, np.asarray(pdot_b, dtype=float), rates])

    def leg_states(self, x: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """The legs' states (4, 3) [phi_i, gamma_i (rad), l_i (m)] of the body (eq. 2) that put
        the feet at ``feet`` (4, 3, m, world): the generated ``leg_states_from_footholds`` of the
        chart model, whose hip angle is the body's less the slope (R_WC Ry(phi_C) = R_WB
        Ry(slope + phi_C)), so phi = phi_C + slope, wrapped to (-pi, pi]."""
        return np.array(self.leg_values(x, feet)).reshape(4, 3)

    def leg_values(self, x: np.ndarray, feet: np.ndarray) -> list[float]:
        """``leg_states`` as 12 floats, leg by leg (the loops' log and checks take floats)."""
        legs = self._leg_states(
            x[:6], np.ascontiguousarray(feet, dtype=float).ravel(), self.model.parameter_vector
        ).tolist()
        slope, turn = self.slope, 2.0 * math.pi
        for i in range(0, 12, 3):
            phi = legs[i] + slope
            legs[i] = phi - turn if phi > math.pi else phi
        return legs

    # ------------------------------------------------------------------ physics

    def integrate(
        self,
        x: np.ndarray,
        thrust: np.ndarray,
        lam: np.ndarray,
        feet: np.ndarray,
        stance: tuple[int, ...],
        dt: float,
        n_steps: int,
        frame: str = "world",
        force: np.ndarray | None = None,
    ) -> np.ndarray:
        """``n_steps`` RK4 steps of ``dt`` (s) with ``thrust`` (12, N, in ``frame``: "world" or
        "fan", see the class docstring) and ``lam`` held; returns the new state. ``force`` (3, N,
        world), if given, is an external force at the COM held too (a push): with p_B the COM, M is
        block-diagonal (m I on the position block), so it adds force / m to pddot and nothing else.

        Only the legs in ``stance`` (indices 0-3, FR, HR, FL, HL) carry force (the others' entries
        of ``lam`` must be zero); with ``frame="world"`` their feet are put at their nominal place
        under the hip in the pose at the start (at leg length y0), so that their kinematics is
        regular over the step whatever ``feet`` holds for them.

        One call of generated C for all the steps: ``foothold_state_derivative_rk4`` ("fan") or
        ``foothold_dynamics_rk4`` ("world"), RK4 around the generated derivative the Python loop
        called at every stage (``wair.sim.scenario.rk4_first_order`` and ``rk4_step``, same
        arithmetic, same bits). Raises ValueError (from the generated code) naming the RK4 step
        if a stage state is not finite, and for ``dt`` not > 0 or ``n_steps`` not a whole number
        from 1 to 1e6.
        """
        par = self.model.parameter_vector
        push = _NO_PUSH if force is None else force
        if frame == "fan":  # the kernel converts and checks every argument
            u = np.concatenate((lam, thrust))
            return self._fan_step(x, u, np.reshape(feet, 12), push, dt, n_steps, par)
        if frame == "world":
            footholds = np.array(feet, dtype=float).reshape(4, 3)
            rot = self.chart_rotation(x)
            for i in range(4):
                if i not in stance:
                    footholds[i] = x[:3] + rot @ self._nominal_feet[i]
            return self._world_step(x, thrust, footholds.ravel(), lam, push, dt, n_steps, par)
        raise ValueError(f"frame: expected 'fan' or 'world', got {frame!r}")
