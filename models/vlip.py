"""Planar variable-length inverted pendulum (VLIP) on a slope with thrust at the COM.

Paper section "WAIR Reduced-Order Model", eqs. 10-13. Slope frame S: x along the slope (up),
y normal to it; alpha is the slope angle (rad). State x = [x_com (m), xdot_com (m/s)],
input u = [lambda_x, lambda_y] (N), the ground reaction force as signed in eq. 10.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import sympy as sp

from .parameters import Params


@dataclass
class VlipEquations:
    """The VLIP equations as SymPy expressions: what ``codegen`` emits, and what the runtime class
    ``wair.Vlip`` evaluates through the generated C."""

    P: Params

    def __post_init__(self) -> None:
        self.x = sp.Matrix(sp.symbols("x_com xdot_com", real=True))
        self.u = sp.Matrix(sp.symbols("lambda_x lambda_y", real=True))
        self.x_cop = sp.Symbol("x_cop", real=True)
        self.slope = sp.Symbol("alpha", real=True)

    @cached_property
    def com_accel(self) -> sp.Expr:
        """xddot_com = -(x_cop - x_com) lambda_y / (m y0) - lambda_x / m, m/s^2 (eq. 12)."""
        m, y0 = self.P.mass, self.P.vlip_height
        lam_x, lam_y = self.u
        return -(self.x_cop - self.x[0]) * lam_y / (m * y0) - lam_x / m

    @cached_property
    def state_derivative(self) -> sp.Matrix:
        """xdot = [xdot_com, xddot_com] of the nonlinear VLIP."""
        return sp.Matrix([self.x[1], self.com_accel])

    @cached_property
    def thrust(self) -> sp.Matrix:
        """[F_x, F_y] that complete the VLIP motion, N, slope frame (eq. 10 with yddot = 0)."""
        m, g = self.P.mass, self.P.gravity
        lam_x, lam_y = self.u
        f_x = m * self.com_accel + lam_x + m * g * sp.sin(self.slope)
        f_y = -lam_y + m * g * sp.cos(self.slope)
        return sp.Matrix([f_x, f_y])

    @cached_property
    def linearisation(self) -> tuple[sp.Matrix, sp.Matrix, sp.Matrix]:
        """A, B, c of xdot ~ A x + B u + c about (x, u, x_cop) (eq. 13, derived).

        c = f(x0, u0) - A x0 - B u0 is the affine term that eq. 13 drops; A[1, 0] is
        +lambda_y0/(m y0) (eq. 13 prints a minus) and B[1, :] carries the 1/m of eq. 12.
        """
        f = self.state_derivative
        a = f.jacobian(self.x)
        b = f.jacobian(self.u)
        c = (f - a * self.x - b * self.u).applyfunc(sp.expand)
        return a, b, c
