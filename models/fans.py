"""Body-fixed ducted fans: each pushes along its own axis, within a cone of deflection.

Paper eq. 4 places the thrusters (``HromEquations.thruster_position``); here each fan i also has
a thrust axis a_i (``thruster_axes``, unit, body frame) and its own frame F_i: z along a_i, x and
y from ``fan_rotation``. A fan's force is given in F_i, t_i = [t_x, t_y, t_z] (N): t_z >= 0 along
the axis, (t_x, t_y) the part its vanes or gimbal deflect (the runtime bounds the angle and the
magnitude; the equations hold for any t_i). In the body frame the force is R_a,i t_i, in the world
frame R_B R_a,i t_i, and it acts at the fan, p_t,i = p_B + R_B l_t,i (eq. 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from .hrom import HromEquations


def fan_rotation(axis: sp.Matrix) -> sp.Matrix:
    """R_a, 3x3: fan frame to body frame, its third column the unit ``axis`` a = [a_x, a_y, a_z].

    For a_z >= 0 the smallest rotation taking body z to a (Rodrigues, about z x a), so the
    default axis +z gives the identity; for a_z < 0, where that rotation degenerates (a = -z),
    Rx(pi) followed by the smallest rotation taking body z to Rx(pi) a, so a = -z gives
    diag(1, -1, -1). With s = +1 (a_z >= 0) or -1 and k = 1 / (1 + s a_z) >= 1/2, both are

        [[1 - a_x^2 k,  -s a_x a_y k,      a_x],
         [-a_x a_y k,    s (1 - a_y^2 k),  a_y],
         [-s a_x,       -a_y,              a_z]],

    orthonormal with determinant +1 for a unit ``axis`` (a_x^2 + a_y^2 = (1 - s a_z)(1 + s a_z)).
    The one branch, on the sign of a parameter, is a ternary in the C.
    """
    a_x, a_y, a_z = axis
    s = sp.Piecewise((sp.S.One, a_z >= 0), (-sp.S.One, True))
    k = 1 / (1 + s * a_z)
    return sp.Matrix(
        [
            [1 - a_x**2 * k, -s * a_x * a_y * k, a_x],
            [-a_x * a_y * k, s * (1 - a_y**2 * k), a_y],
            [-s * a_x, -a_y, a_z],
        ]
    )


@dataclass
class FanEquations:
    """The fans of the HROM ``h``: fan frames, the thrust wrench and its generalised force."""

    h: HromEquations

    def __post_init__(self) -> None:
        self.thrust = sp.Matrix(sp.symbols("tf0:12", real=True))  # t_i in F_i, N, FR, HR, FL, HL

    def body_force(self, i: int) -> sp.Matrix:
        """Force of fan i in the body frame, R_a,i t_i, N."""
        return fan_rotation(self.h.P.thruster_axes[i, :].T) * self.thrust[3 * i : 3 * i + 3, 0]

    @cached_property
    def rotations(self) -> sp.Matrix:
        """R_B R_a,i (fan frame to world) of the four fans, stacked 12x3: rows 3i..3i+2 are fan i's,
        its columns the fan's x, y and axis in the world frame."""
        rot = self.h.rotation
        return sp.Matrix.vstack(*(rot * fan_rotation(self.h.P.thruster_axes[i, :].T) for i in range(4)))

    @cached_property
    def world_forces(self) -> sp.Matrix:
        """The four fans' forces R_B R_a,i t_i (12, N, world), FR, HR, FL, HL."""
        return sp.Matrix.vstack(*(self.h.rotation * self.body_force(i) for i in range(4)))

    @cached_property
    def body_wrench(self) -> tuple[sp.Matrix, sp.Matrix]:
        """(F_B, tau_B): total force (N) and moment about the COM (N m) in the body frame,
        sum_i R_a,i t_i and sum_i l_t,i x R_a,i t_i: constant in q, since the fans ride on the body."""
        force, moment = sp.zeros(3, 1), sp.zeros(3, 1)
        for i in range(4):
            f = self.body_force(i)
            force += f
            moment += self.h.P.thruster_offsets[i, :].T.cross(f)
        return force, moment

    @cached_property
    def wrench(self) -> sp.Matrix:
        """[F, tau] (6): total fan force (N) and moment about the COM (N m), world frame, R_B F_B and
        R_B tau_B (moment of the forces of eq. 4's thruster positions about p_B)."""
        force, moment = self.body_wrench
        return (self.h.rotation * force).col_join(self.h.rotation * moment)

    @cached_property
    def generalized_force(self) -> sp.Matrix:
        """u_e (6) of eq. 7: [R_B F_B, E' tau_B], N and N m.

        The virtual work of the wrench: the force enters unchanged since the velocity of p_B is
        pdot_B, the moment through the body angular velocity omega_B^B = E(Phi) Phidot (eq. 6), so
        (R_B E)' R_B tau_B = E' tau_B; equal to ``thruster_map`` times ``world_forces``.
        """
        force, moment = self.body_wrench
        e = self.h.omega.jacobian(self.h.v[3:6, 0])  # E(Phi), body frame
        return (self.h.rotation * force).col_join(e.T * moment)
