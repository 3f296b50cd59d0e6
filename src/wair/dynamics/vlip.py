"""Variable-length inverted pendulum on a slope through the generated C (paper eqs. 10-13).

Slope frame: x along the slope (up), y normal to it. State x = [x_com (m), xdot_com (m/s)],
input u = [lambda_x, lambda_y] (N), ground reaction force with the signs of eq. 10; x_cop in m
along the slope; slope angles in radians.
"""

from __future__ import annotations

import numpy as np

from ..kernels import Compiled
from ..params import HuskyParams

DISCRETISATIONS = ("euler", "zoh")


def discretise_affine(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float, method: str = "euler"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete x_{k+1} = F x_k + G u_k + g of xdot = A x + B u + c over a step ``dt`` (s).

    "euler": F = I + A dt, G = B dt, g = c dt (the paper's). "zoh": exact for inputs held
    over the step, from the matrix exponential of [[A, B, c], [0, 0, 0]] dt.
    """
    if method not in DISCRETISATIONS:
        raise ValueError(f"method: expected one of {DISCRETISATIONS}, got {method!r}")
    if not (isinstance(dt, int | float | np.floating) and np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: expected a positive finite time step in s, got {dt!r}")
    n, m = b.shape
    if method == "euler":
        return np.eye(n) + a * dt, b * dt, c * dt
    from scipy.linalg import expm

    block = np.zeros((n + m + 1, n + m + 1))
    block[:n, :n], block[:n, n : n + m], block[:n, n + m] = a, b, c
    e = expm(block * dt)
    return e[:n, :n], e[:n, n : n + m], e[:n, n + m]


class Vlip(Compiled):
    """The VLIP of one robot (``params``: mass, gravity, vlip_height) in generated C."""

    def __init__(self, params: HuskyParams | None = None, emitter: str = "sympy") -> None:
        super().__init__(params, emitter)
        self._com_accel = self._kernel("vlip_com_accel")
        self._state_derivative = self._kernel("vlip_state_derivative")
        self._thrust = self._kernel("vlip_thrust")
        self._linearise = self._kernel("vlip_linearise")

    def com_accel(self, x: np.ndarray, u: np.ndarray, x_cop: float | np.ndarray) -> np.ndarray:
        """xddot_com = -(x_cop - x_com) lambda_y / (m y0) - lambda_x / m, m/s^2 (eq. 12)."""
        return self._com_accel(x, u, x_cop, self._p)

    def state_derivative(self, x: np.ndarray, u: np.ndarray, x_cop: float | np.ndarray) -> np.ndarray:
        """xdot = [xdot_com, xddot_com] of the nonlinear VLIP (eq. 12)."""
        return self._state_derivative(x, u, x_cop, self._p)

    def thrust(
        self, x: np.ndarray, u: np.ndarray, x_cop: float | np.ndarray, slope: float | np.ndarray
    ) -> np.ndarray:
        """[F_x, F_y] (N, slope frame) that complete the VLIP motion (eq. 10, yddot = 0).

        ``slope`` is the slope angle alpha in radians.
        """
        return self._thrust(x, u, x_cop, slope, self._p)

    def linearise(
        self, x0: np.ndarray, u0: np.ndarray, x_cop: float | np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(A, B, c) with xdot ~ A x + B u + c about (x0, u0, x_cop) (eq. 13, derived).

        Differs from the printed eq. 13: A[1, 0] = +lambda_y0 / (m y0), B[1] carries 1/m, and
        the affine term c = [0, -x_com0 lambda_y0 / (m y0)] is kept.
        """
        return self._linearise(x0, u0, x_cop, self._p)

    def discretise(
        self, dt: float, method: str = "euler", *, x0: np.ndarray, u0: np.ndarray, x_cop: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(F, G, g) with x_{k+1} = F x_k + G u_k + g of the linearisation about (x0, u0, x_cop)."""
        a, b, c = self.linearise(x0, u0, x_cop)
        if a.ndim != 2:
            raise ValueError("discretise: expected one linearisation point, got a batch")
        return discretise_affine(a, b, c, dt, method)
