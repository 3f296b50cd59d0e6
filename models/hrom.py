"""Husky reduced-order model (HROM): one rigid body, massless legs, a thruster wrench.

Paper section "Dynamics Modelling", eqs. 1-9. Frames: world W (z up, gravity along -z), body B
(x forward, y left, z up, origin at the COM). Generalised coordinates q = [p_B (m, world),
Phi_B = roll, pitch, yaw (rad)], velocities v = qdot; legs in the order FR, HR, FL, HL with
q_L,i = [phi_i, gamma_i (rad), l_i (m)], and q_d = [q, q_L] (18).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from .linalg import cholesky_solve
from .parameters import Params
from .rotations import body_angular_velocity, body_rotation, rot_x, rot_y

LEGS = ("FR", "HR", "FL", "HL")


def _vec(name: str, n: int) -> sp.Matrix:
    return sp.Matrix(sp.symbols(f"{name}0:{n}", real=True))


@dataclass
class HromEquations:
    """The HROM equations as SymPy expressions of the symbols below: what ``codegen`` emits, and
    what the runtime class ``wair.Hrom`` evaluates through the generated C."""

    P: Params

    def __post_init__(self) -> None:
        self.q = _vec("q", 6)  # eq. 1: [p_B, Phi_B]
        self.v = _vec("v", 6)  # v = qdot
        self.q_leg = _vec("qL", 12)  # eq. 2: [phi_i, gamma_i, l_i] per leg
        self.qdot_leg = _vec("qLd", 12)
        self.u_e = _vec("ue", 6)  # thrust wrench as a generalised force (eq. 8)
        self.u_leg = _vec("uL", 12)  # leg joint accelerations (massless legs are kinematic)
        self.lam = _vec("lam", 12)  # foot forces lambda_i, world frame, FR, HR, FL, HL
        self.f_thrust = _vec("ft", 12)  # thruster forces, world frame, FR, HR, FL, HL
        self.wrench = _vec("w", 6)  # [force (N), moment about the COM (N m)], world frame
        self.feet = _vec("pf", 12)  # foothold positions (m, world), FR, HR, FL, HL

    @property
    def q_d(self) -> sp.Matrix:
        return self.q.col_join(self.q_leg)

    @cached_property
    def rotation(self) -> sp.Matrix:
        """R_B(Phi_B), body to world."""
        return body_rotation(self.q[3:6, 0])

    @cached_property
    def omega(self) -> sp.Matrix:
        """omega_B^B = E(Phi_B) Phidot_B, rad/s, body frame (eq. 6)."""
        return body_angular_velocity(self.rotation, self.q[3:6, 0], self.v[3:6, 0])

    @cached_property
    def kinetic_energy(self) -> sp.Expr:
        """K = 1/2 m |pdot_B|^2 + 1/2 omega' I_B omega, J (eq. 5; the paper drops this 1/2)."""
        pdot = self.v[0:3, 0]
        trans = sp.Rational(1, 2) * self.P.mass * (pdot.T * pdot)[0]
        rot = sp.Rational(1, 2) * (self.omega.T * self.P.inertia * self.omega)[0]
        return trans + rot

    @cached_property
    def potential_energy(self) -> sp.Expr:
        """V = -m p_B' g with g = [0, 0, -gravity], J (eq. 5)."""
        g = sp.Matrix([0, 0, -self.P.gravity])
        return -self.P.mass * (self.q[0:3, 0].T * g)[0]

    @cached_property
    def mass_matrix(self) -> sp.Matrix:
        """M(q) = d^2 K / dv^2 (eqs. 7-8), 6x6; blocks kg and kg m^2."""
        return sp.hessian(self.kinetic_energy, self.v)

    @cached_property
    def coriolis(self) -> sp.Matrix:
        """Coriolis and centrifugal terms d/dt(dK/dv) - M vdot - dK/dq, N and N m (eq. 7)."""
        momentum = self.mass_matrix * self.v
        return momentum.jacobian(self.q) * self.v - sp.Matrix([self.kinetic_energy]).jacobian(self.q).T

    @cached_property
    def gravity(self) -> sp.Matrix:
        """Gravity terms dV/dq, N and N m (eq. 7)."""
        return sp.Matrix([self.potential_energy]).jacobian(self.q).T

    @cached_property
    def bias(self) -> sp.Matrix:
        """h(q, v) = Coriolis + gravity (eq. 8)."""
        return self.coriolis + self.gravity

    def foot_position(self, leg: int) -> sp.Matrix:
        """p_f,i = p_B + R_B l_h,i + R_B Ry(phi_i) Rx(gamma_i) [0, 0, -l_i]', m, world (eq. 3)."""
        phi, gamma, length = self.q_leg[3 * leg : 3 * leg + 3, 0]
        hip = self.P.hip_offsets[leg, :].T
        foot_in_hip = rot_y(phi) * rot_x(gamma) * sp.Matrix([0, 0, -length])
        return self.q[0:3, 0] + self.rotation * hip + self.rotation * foot_in_hip

    @cached_property
    def foot_positions(self) -> sp.Matrix:
        """All four feet, 4x3, rows FR, HR, FL, HL."""
        return sp.Matrix.vstack(*(self.foot_position(i).T for i in range(4)))

    @cached_property
    def foot_jacobians(self) -> list[sp.Matrix]:
        """J_i = d p_f,i / d q_d, 3x18 each (eq. 8)."""
        return [self.foot_position(i).jacobian(self.q_d) for i in range(4)]

    def thruster_position(self, i: int) -> sp.Matrix:
        """p_t,i = p_B + R_B l_t,i, m, world (eq. 4)."""
        return self.q[0:3, 0] + self.rotation * self.P.thruster_offsets[i, :].T

    @cached_property
    def thruster_positions(self) -> sp.Matrix:
        """All four thrusters, 4x3, rows FR, HR, FL, HL."""
        return sp.Matrix.vstack(*(self.thruster_position(i).T for i in range(4)))

    @cached_property
    def thruster_map(self) -> sp.Matrix:
        """6x12 map from the thruster forces (world frame) to the generalised force u_e.

        Column block i is (d p_t,i / d q)': virtual work of a force applied at thruster i.
        """
        return sp.Matrix.hstack(*(self.thruster_position(i).jacobian(self.q).T for i in range(4)))

    @cached_property
    def wrench_map(self) -> sp.Matrix:
        """6x6 map from a COM wrench [F, tau] (world frame) to the generalised force.

        The world angular velocity is R_B omega_B^B = R_B E(Phi) Phidot, so tau enters as
        (R_B E)' tau; the force enters unchanged because v_p = pdot_B.
        """
        omega_world = self.rotation * self.omega
        e_world = omega_world.jacobian(self.v[3:6, 0])
        top = sp.Matrix.hstack(sp.eye(3), sp.zeros(3, 3))
        bottom = sp.Matrix.hstack(sp.zeros(3, 3), e_world.T)
        return top.col_join(bottom)

    @cached_property
    def forward_dynamics(self) -> sp.Matrix:
        """vdot = M^-1 (u_e + sum_i J_i,q' lambda_i - h), eq. 8 solved for vdot.

        J_i,q are the first six columns of J_i: the leg columns of J_i' lambda_i are joint
        torques, carried by the leg motors since the legs are massless.
        """
        rhs = self.u_e - self.bias
        for i, jac in enumerate(self.foot_jacobians):
            rhs += jac[:, 0:6].T * self.lam[3 * i : 3 * i + 3, 0]
        return cholesky_solve(self.mass_matrix, rhs)

    @cached_property
    def leg_states_from_footholds(self) -> sp.Matrix:
        """q_L (12) placing each foot at ``feet`` (m, world): eq. 3 solved for [phi, gamma, l].

        With d = R_B' (p_f - p_B) - l_h = Ry(phi) Rx(gamma) [0, 0, -l]' = l [-cos(gamma) sin(phi),
        sin(gamma), -cos(gamma) cos(phi)]': l = |d|, gamma = atan2(d_y, |(d_x, d_z)|) in
        [-pi/2, pi/2] (asin(d_y / l) in exact arithmetic, but never outside its domain by
        rounding) and phi = atan2(-d_x, -d_z). A foot at its hip (l = 0) has no solution.
        """
        out = []
        for i in range(4):
            foot = self.feet[3 * i : 3 * i + 3, 0]
            rel = self.rotation.T * (foot - self.q[0:3, 0]) - self.P.hip_offsets[i, :].T
            length = sp.sqrt(rel.dot(rel))
            sagittal = sp.sqrt(rel[0] ** 2 + rel[2] ** 2)
            out += [sp.atan2(-rel[0], -rel[2]), sp.atan2(rel[1], sagittal), length]
        return sp.Matrix(out)

    @cached_property
    def foothold_dynamics(self) -> sp.Matrix:
        """vdot of the body standing on footholds: eq. 8 with q_L from the footholds and u_e = B_t f_t.

        Composes ``leg_states_from_footholds``, the thruster map and ``forward_dynamics``, so a
        plant with fixed footholds needs one call per evaluation.
        """
        legs = dict(zip(self.q_leg, self.leg_states_from_footholds))
        thrust = dict(zip(self.u_e, self.thruster_map * self.f_thrust))
        return self.forward_dynamics.xreplace(thrust).xreplace(legs)

    @cached_property
    def state_derivative(self) -> sp.Matrix:
        """xdot = f(x, u, lambda) (eq. 9) with x = [q_d, qdot_d] (36), u = [u_e, u_L] (18).

        The massless legs are driven kinematically: u_L are their joint accelerations.
        """
        return self.v.col_join(self.qdot_leg).col_join(self.forward_dynamics).col_join(self.u_leg)

    @property
    def state(self) -> sp.Matrix:
        return self.q_d.col_join(self.v).col_join(self.qdot_leg)
