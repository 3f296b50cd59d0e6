"""Husky reduced-order model through the generated C (paper eqs. 1-9).

Conventions (see README): q = [p_B (m, world), roll, pitch, yaw (rad)], R_B = Rz Ry Rx,
v = qdot, q_d = [q, q_L] with q_L = [phi_i, gamma_i (rad), l_i (m)] for legs FR, HR, FL, HL.
Forces are in the world frame, except fan thrusts ``t_fan`` (12, N): fan i's thrust vector in its
own frame F_i (z along its body-fixed axis ``thruster_axes[i]``, x and y from the rotation taking
body z to it, ``models/fans.py``), so that [0, 0, T] is a thrust T along the axis. Every method
takes one state, shape (n,), or a batch, (N, n). The batches of the dynamics terms, the kinematics
and the VLIP run vectorised across states (``models.functions.VECTORISED``), the others loop.

``out``: the dynamics terms (``mass_matrix``, ``coriolis``, ``gravity``, ``bias``,
``mass_matrix_and_bias``) write their result into ``out`` if given (for a reused buffer, no
allocation): an array of the result's shape (a tuple of two for ``mass_matrix_and_bias``),
float64, C-contiguous, writeable and overlapping no input, else ValueError naming ``out``; it is
returned. After an error its contents are unspecified.

The body on footholds with fan thrusts, for a controller: x = [q, v] (12), u = [lam (12, N,
world), t_fan (12)], footholds ``feet`` (12, m, world); ``foothold_state_derivative`` is
xdot = f(x, u; feet), ``linearise`` its (A, B, c) (generated Jacobians, implicit differentiation
of eq. 8, ``models/linearisation.py``) and ``discretise`` their Euler or exact ZOH step.

Domain (``wair.dynamics.domain``): every method refuses a result that is not finite. Where M is
inverted (``forward_dynamics``, ``state_derivative``, ``foothold_dynamics``,
``foothold_state_derivative``, ``linearise``, ``discretise``) a pitch within ``COS_PITCH_MIN`` of
+-pi/2 is refused, and where leg states follow from footholds (``leg_states_from_footholds``,
``foothold_dynamics``) a foot within ``MIN_LEG_LENGTH_FOR_ANGLES`` of its hip or on its hip's y axis.
"""

from __future__ import annotations

import numpy as np

from ..kernels import Compiled, states
from ..params import LEGS, HuskyParams
from .domain import check_legs, check_pitch
from .vlip import discretise_affine


def _regular_chart(q: object, n: int, method: str, argument: str) -> np.ndarray:
    """``q`` (n numbers per state, the pitch at index 4) as the kernels read it, checked as they
    check it, and refused where |cos(pitch)| < ``COS_PITCH_MIN``. One state costs ~0.3 us."""
    a = states(q, n, method, argument)
    check_pitch(a, method, argument)
    return a


def leg_index(leg: int | str) -> int:
    """0-3 or one of "FR", "HR", "FL", "HL"."""
    if isinstance(leg, str) and leg in LEGS:
        return LEGS.index(leg)
    if isinstance(leg, int | np.integer) and not isinstance(leg, bool) and 0 <= leg < 4:
        return int(leg)
    raise ValueError(f"leg: expected an index 0-3 or one of {LEGS}, got {leg!r}")


class Hrom(Compiled):
    """The HROM of one robot (``params``), evaluated by the ``emitter``'s generated C."""

    def __init__(self, params: HuskyParams | None = None, emitter: str = "sympy") -> None:
        super().__init__(params, emitter)
        k = self._method_kernel
        self._mass_matrix = k("mass_matrix")
        self._coriolis = k("coriolis")
        self._gravity = k("gravity")
        self._bias = k("bias")
        self._mass_matrix_and_bias = k("mass_matrix_and_bias")
        self._foot_positions = k("foot_positions")
        self._foot_position = k("foot_position", "foot_positions")
        self._foot_jacobians = k("foot_jacobians")
        self._foot_jacobian = k("foot_jacobian", "foot_jacobians")
        self._thruster_positions = k("thruster_positions")
        self._thruster_map = k("thruster_map")
        self._thrust_force = k("thrust_generalized_force")
        self._wrench_force = k("wrench_generalized_force")
        self._forward_dynamics = k("forward_dynamics")
        self._state_derivative = k("state_derivative")
        self._leg_states = k("leg_states_from_footholds")
        self._foothold_legs = k("foothold_dynamics", "leg_states_from_footholds")
        self._foothold_dynamics = k("foothold_dynamics")
        self._fan_rotations = k("fan_rotations")
        self._fan_wrench = k("fan_wrench")
        self._fan_wrench_jacobians = k("fan_wrench_jacobians")
        self._fan_force = k("fan_generalized_force")
        self._fan_force_jacobians = k("fan_generalized_force_jacobians")
        self._foothold_state_derivative = k("foothold_state_derivative")
        self._linearise = k("linearise", "foothold_linearise")
        self._discretise = k("discretise", "foothold_linearise")

    def mass_matrix(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """M(q), 6x6 (eqs. 7-8): kg on the position block, kg m^2 on the angle block. ``out``: see
        the module docstring."""
        return self._mass_matrix(q, self._p, out=out)

    def coriolis(self, q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Coriolis and centrifugal vector C(q, v) v, N and N m."""
        return self._coriolis(q, v, self._p, out=out)

    def gravity(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Gravity vector dV/dq, N and N m."""
        return self._gravity(q, self._p, out=out)

    def bias(self, q: np.ndarray, v: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """h(q, v) = Coriolis + gravity (eq. 8), N and N m."""
        return self._bias(q, v, self._p, out=out)

    def mass_matrix_and_bias(
        self, q: np.ndarray, v: np.ndarray, out: tuple[np.ndarray, np.ndarray] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(M(q), h(q, v)) in one call; ``out`` = (M, h) arrays to write them to."""
        return self._mass_matrix_and_bias(q, v, self._p, out=out)

    def foot_positions(self, q_d: np.ndarray) -> np.ndarray:
        """All four foot positions p_f,i (eq. 3), shape (4, 3) (batch: (N, 4, 3)), m, world."""
        return self._foot_positions(q_d, self._p)

    def foot_position(self, q_d: np.ndarray, leg: int | str) -> np.ndarray:
        """Foot position p_f,i of ``leg`` (eq. 3), shape (3,) (batch: (N, 3)), m, world."""
        i = leg_index(leg)
        return self._foot_position(q_d, self._p)[..., i, :]

    def foot_jacobian(self, q_d: np.ndarray, leg: int | str) -> np.ndarray:
        """J_i = d p_f,i / d q_d, shape (3, 18) (batch: (N, 3, 18))."""
        i = leg_index(leg)
        return self._foot_jacobian(q_d, self._p)[..., i, :, :]

    def foot_jacobians(self, q_d: np.ndarray) -> np.ndarray:
        """All four J_i, shape (4, 3, 18) (batch: (N, 4, 3, 18))."""
        return self._foot_jacobians(q_d, self._p)

    def thruster_positions(self, q: np.ndarray) -> np.ndarray:
        """Thruster positions p_t,i (eq. 4), shape (4, 3), m, world."""
        return self._thruster_positions(q, self._p)

    def thruster_map(self, q: np.ndarray) -> np.ndarray:
        """B_t(q), 6x12: u_e = B_t [f_FR, f_HR, f_FL, f_HL] for thruster forces in N, world."""
        return self._thruster_map(q, self._p)

    def thrust_generalized_force(self, q: np.ndarray, f_t: np.ndarray) -> np.ndarray:
        """Generalised force u_e of four thruster forces ``f_t`` (12, N, world)."""
        return self._thrust_force(q, f_t, self._p)

    def wrench_generalized_force(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """Generalised force of a COM wrench ``w`` = [force (N), moment (N m)], world frame."""
        return self._wrench_force(q, w, self._p)

    def forward_dynamics(
        self, q: np.ndarray, v: np.ndarray, u_e: np.ndarray, q_L: np.ndarray, lam: np.ndarray
    ) -> np.ndarray:
        """vdot = M^-1 (u_e + sum_i J_i' lambda_i - h) (eq. 8), m/s^2 and rad/s^2.

        ``u_e`` (6) is the generalised thrust force, ``q_L`` (12) the leg states, ``lam`` (12)
        the foot forces in N, world frame, legs FR, HR, FL, HL. Refuses |cos(pitch)| <
        ``COS_PITCH_MIN``, where the Euler chart is singular.
        """
        q = _regular_chart(q, 6, "Hrom.forward_dynamics", "q")
        return self._forward_dynamics(q, v, u_e, q_L, lam, self._p)

    def leg_states_from_footholds(self, q: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """q_L (12) that puts the feet at ``feet`` (12, m, world, FR, HR, FL, HL): eq. 3 inverted.

        Refuses a foot closer than ``MIN_LEG_LENGTH_FOR_ANGLES`` to its hip (phi and gamma are
        undefined there) or on its hip's y axis (phi is).
        """
        q_l = self._leg_states(q, feet, self._p)
        check_legs(q_l, "Hrom.leg_states_from_footholds")
        return q_l

    def foothold_dynamics(
        self, q: np.ndarray, v: np.ndarray, f_t: np.ndarray, feet: np.ndarray, lam: np.ndarray
    ) -> np.ndarray:
        """vdot of the body on footholds ``feet`` (12, m, world) with foot forces ``lam`` and
        thruster forces ``f_t`` (12 each, N, world): ``forward_dynamics`` with q_L from
        ``leg_states_from_footholds`` and u_e = ``thrust_generalized_force(q, f_t)``, one call.

        Refuses what those two refuse: a foot within ``MIN_LEG_LENGTH_FOR_ANGLES`` of its hip or on
        its y axis, a pitch with |cos(pitch)| < ``COS_PITCH_MIN``."""
        q = _regular_chart(q, 6, "Hrom.foothold_dynamics", "q")
        check_legs(self._foothold_legs(q, feet, self._p), "Hrom.foothold_dynamics")
        return self._foothold_dynamics(q, v, f_t, feet, lam, self._p)

    def state_derivative(self, x: np.ndarray, u: np.ndarray, lam: np.ndarray) -> np.ndarray:
        """xdot = f(x, u, lambda) (eq. 9), x = [q, q_L, v, qdot_L] (36), u = [u_e, u_L] (18).

        Refuses |cos(pitch)| < ``COS_PITCH_MIN`` (pitch = x[4]), as ``forward_dynamics`` does."""
        x = _regular_chart(x, 36, "Hrom.state_derivative", "x")
        return self._state_derivative(x, u, lam, self._p)

    def fan_rotations(self, q: np.ndarray) -> np.ndarray:
        """R_B R_a,i, fan frame to world, shape (4, 3, 3) (batch (N, 4, 3, 3)): fan i's x, y and
        thrust axis (world) are the columns of [i]; world force of fan i = [i] @ t_fan[3i:3i+3]."""
        return self._fan_rotations(q, self._p)

    def fan_wrench(self, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
        """[F (N), tau (N m, about the COM)], world frame, of the fan thrusts ``t_fan`` (12, N, fan
        frames) acting at the thruster positions of eq. 4."""
        return self._fan_wrench(q, t_fan, self._p)

    def fan_wrench_jacobians(self, q: np.ndarray, t_fan: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(d w / dq (6, 6), d w / d t_fan (6, 12)) of ``fan_wrench``: N and N m per m, rad and N."""
        return self._fan_wrench_jacobians(q, t_fan, self._p)

    def fan_generalized_force(self, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
        """u_e of eq. 7 (6, N and N m) of the fan thrusts ``t_fan`` (12, N, fan frames):
        ``thrust_generalized_force`` of the forces rotated to the world by ``fan_rotations``."""
        return self._fan_force(q, t_fan, self._p)

    def fan_generalized_force_jacobians(
        self, q: np.ndarray, t_fan: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(d u_e / dq (6, 6), d u_e / d t_fan (6, 12)) of ``fan_generalized_force``."""
        return self._fan_force_jacobians(q, t_fan, self._p)

    def foothold_state_derivative(self, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """xdot = [v, vdot] (12) of x = [q, v] (12) under u = [lam (12, N, world), t_fan (12, N, fan
        frames)] on footholds ``feet`` (12, m, world), legs FR, HR, FL, HL; vdot of eq. 8 as
        ``foothold_dynamics`` with the fan forces rotated to the world. The foot forces act at the
        footholds as at points of the body (``models/linearisation.py``): no leg kinematics enters,
        so a swing leg (lam_i = 0) may have any foothold. Refuses |cos(pitch)| < ``COS_PITCH_MIN``."""
        x = _regular_chart(x, 12, "Hrom.foothold_state_derivative", "x")
        return self._foothold_state_derivative(x, u, feet, self._p)

    def linearise(
        self, x: np.ndarray, u: np.ndarray, feet: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A (12, 12), B (12, 24), c (12)) with xdot ~ A x + B u + c about (x, u; feet), exact at
        the point (c = f - A x - B u): the generated Jacobians of ``foothold_state_derivative``
        (same x, u, feet), as ``Vlip.linearise`` is of eq. 12. Refuses |cos(pitch)| <
        ``COS_PITCH_MIN``."""
        x = _regular_chart(x, 12, "Hrom.linearise", "x")
        return self._linearise(x, u, feet, self._p)

    def discretise(
        self, dt: float, method: str = "euler", *, x: np.ndarray, u: np.ndarray, feet: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, G, g) with x_{k+1} = F x_k + G u_k + g of ``linearise(x, u, feet)`` over a step ``dt``
        (s): "euler" or exact "zoh" for inputs held over the step (``discretise_affine``)."""
        x = _regular_chart(x, 12, "Hrom.discretise", "x")
        a, b, c = self._discretise(x, u, feet, self._p)
        if a.ndim != 2:
            raise ValueError("Hrom.discretise: expected one linearisation point (x, u, feet), got a batch")
        return discretise_affine(a, b, c, dt, method)
