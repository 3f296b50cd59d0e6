"""The HROM body on footholds, driven by foot forces and fan thrusts, and its linearisation.

State x = [q, v] (12: p_B (m, world), roll, pitch, yaw (rad), their rates), input
u = [lambda (12, N, world, legs FR, HR, FL, HL), t (12, N, each fan's frame, see ``models.fans``)],
footholds ``feet`` (12, m, world) a parameter: xdot = f(x, u; feet) = [v, vdot], vdot from eq. 8.

The foot forces enter as in ``HromEquations.foothold_dynamics`` (eq. 8 with q_L from eq. 3
inverted), written without the inverse kinematics: J_i,q = d p_f,i / dq at fixed q_L is the
Jacobian of the body point at the foot, [I, omega_k x (p_f,i - p_B)], and with q_L from the
footholds p_f,i is the foothold, so J_i,q' lambda_i = W(q) [lambda_i, (feet_i - p_B) x lambda_i]
with W = ``HromEquations.wrench_map``: the same function of (q, feet, lambda) where the inverse
kinematics is defined, and its derivatives too, without the atan2 and sqrt of eq. 3 inverted (and
defined for a foot at its hip as well).

The Jacobians follow from M(q) vdot = r(q, v, u; feet) by implicit differentiation,
d vdot / dz = M^-1 (dr/dz - (dM/dz) vdot): one Cholesky factorisation of M serves vdot and all
36 columns, where ``.jacobian`` of the unrolled solve differentiates the factor too
(``benchmarks/bench_linearise.py``: 2486 against 2593 operations after CSE, ~350 against ~400 ns
per call in C, 4 s against 13 s to derive, M and h included, and emit).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from .fans import FanEquations
from .hrom import HromEquations
from .linalg import cholesky_solve


@dataclass
class HromLinearisation:
    """f(x, u; feet) and its (A, B, c) for the HROM ``h`` with the fans ``fans``."""

    h: HromEquations
    fans: FanEquations

    @property
    def state(self) -> sp.Matrix:
        """x = [q, v] (12)."""
        return self.h.q.col_join(self.h.v)

    @property
    def input(self) -> sp.Matrix:
        """u = [lambda (12, world), t (12, fan frames)] (24)."""
        return self.h.lam.col_join(self.fans.thrust)

    @cached_property
    def foot_wrench(self) -> sp.Matrix:
        """[sum_i lambda_i, sum_i (feet_i - p_B) x lambda_i] (6): foot forces as a COM wrench, world."""
        force, moment = sp.zeros(3, 1), sp.zeros(3, 1)
        for i in range(4):
            lam = self.h.lam[3 * i : 3 * i + 3, 0]
            force += lam
            moment += (self.h.feet[3 * i : 3 * i + 3, 0] - self.h.q[0:3, 0]).cross(lam)
        return force.col_join(moment)

    @cached_property
    def rhs(self) -> sp.Matrix:
        """r = u_e(q, t) + W(q) foot wrench - h(q, v) (6, N and N m): M vdot = r (eq. 8)."""
        return self.fans.generalized_force + self.h.wrench_map * self.foot_wrench - self.h.bias

    @cached_property
    def accel(self) -> sp.Matrix:
        """vdot = M^-1 r (6, m/s^2 and rad/s^2), eq. 8 on footholds with fan thrusts."""
        return cholesky_solve(self.h.mass_matrix, self.rhs)

    @cached_property
    def state_derivative(self) -> sp.Matrix:
        """xdot = f(x, u; feet) = [v, vdot] (12)."""
        return self.h.v.col_join(self.accel)

    @cached_property
    def accel_jacobian(self) -> sp.Matrix:
        """d vdot / d[q, v, u] (6x36) by implicit differentiation of M vdot = r (module docstring).

        ``dM/dq_k vdot`` is formed with vdot as six symbols ``a``, replaced by ``accel`` at the end,
        so the C computes vdot once and shares M's factor between it and every column.
        """
        h, fans = self.h, self.fans
        a = sp.Matrix(sp.symbols("a0:6", real=True))
        dm_a = sp.Matrix.hstack(*(h.mass_matrix.diff(qk) * a for qk in h.q))
        # r = drive(q, u; feet) - h(q, v), each part differentiated by what it depends on: SymPy's
        # jacobian of the whole r would search the large h for the 24 inputs (1 s more codegen).
        drive = fans.generalized_force + h.wrench_map * self.foot_wrench
        dr_du = sp.Matrix.hstack(
            h.wrench_map * self.foot_wrench.jacobian(h.lam), fans.generalized_force.jacobian(fans.thrust)
        )
        dr_dq = drive.jacobian(h.q) - h.bias.jacobian(h.q) - dm_a
        rhs = sp.Matrix.hstack(dr_dq, -h.bias.jacobian(h.v), dr_du)
        return cholesky_solve(h.mass_matrix, rhs).xreplace(dict(zip(a, self.accel)))

    @cached_property
    def linearisation(self) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
        """(A, B, c): xdot ~ A x + B u + c about (x, u; feet), exact at the point (c = f - A x - B u).

        A = [[0, I], [dvdot/dq, dvdot/dv]] (12x12), B = [[0], [dvdot/du]] (12x24). f is affine in u
        (B does not depend on u, asserted), so f(x, u) - B u = f(x, 0) and c = f(x, 0) - A x: the
        same in exact arithmetic, with 9% fewer operations in the C than forming B u (measured).
        """
        jac = self.accel_jacobian
        a = sp.zeros(6, 6).row_join(sp.eye(6)).col_join(jac[:, 0:12])
        b = sp.zeros(6, 24).col_join(jac[:, 12:36])
        assert not b.free_symbols & set(self.input), "f must be affine in u"
        c = self.state_derivative.xreplace({s: sp.S.Zero for s in self.input}) - a * self.state
        return a, b, c
