"""Variable-length inverted pendulum on a slope through the generated C (paper eqs. 10-13).

Slope frame: x along the slope (up), y normal to it. State x = [x_com (m), xdot_com (m/s)],
input u = [lambda_x, lambda_y] (N), ground reaction force with the signs of eq. 10; x_cop in m
along the slope; slope angles in radians.
"""

from __future__ import annotations

import math
from numbers import Real

import numpy as np

from ..kernels import Compiled, zoh_series
from ..params import HuskyParams

DISCRETISATIONS = ("euler", "zoh")


def time_step(dt: float) -> float:
    """``dt`` as a float if it is a real number, finite and positive (s); bools are refused."""
    if isinstance(dt, Real) and not isinstance(dt, bool | np.bool_):
        try:
            value = float(dt)
        except OverflowError:
            value = math.inf
        if math.isfinite(value) and value > 0:
            return value
    raise ValueError(f"dt: expected a positive finite time step in s, got {dt!r:.40}")


def _overflow(method: str, dt: float) -> ValueError:
    return ValueError(
        f"dt: the {method} discretisation over dt = {dt:.6g} s is not finite (F, G or g overflows "
        "float64: the model grows by more than 1e308 over one step); take a smaller dt"
    )


def _finite_result(method: str, dt: float, matrices: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """Refuse a discretisation that overflowed: F, G, g must be finite."""
    if not all(np.isfinite(m).all() for m in matrices):
        raise _overflow(method, dt)
    return matrices


def _affine_model(a: object, b: object, c: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (n, n), B (n, m), c (n,) as finite float arrays, or a ValueError naming the argument."""
    out = []
    for name, value in (("a", a), ("b", b), ("c", c)):
        arr = np.asarray(value)
        if arr.dtype.kind not in "iuf" or arr.dtype.itemsize > 8 or not np.isfinite(arr).all():
            raise ValueError(f"{name}: expected finite real numbers, got {arr.dtype} {arr.shape}")
        out.append(arr.astype(float))
    a, b, c = out
    n = a.shape[0] if a.ndim == 2 else -1
    if a.shape != (n, n) or b.ndim != 2 or b.shape[0] != n or c.shape != (n,):
        shapes = f"{a.shape}, {b.shape}, {c.shape}"
        raise ValueError(f"a, b, c: expected shapes (n, n), (n, m), (n,), got {shapes}")
    return a, b, c


def _euler(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """F = I + A dt, G = B dt, g = c dt of one model or of a stack of them (leading axis)."""
    return np.eye(a.shape[-1]) + a * dt, b * dt, c * dt


def discretise_affine(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float, method: str = "euler"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Discrete x_{k+1} = F x_k + G u_k + g of xdot = A x + B u + c over a step ``dt`` (s).

    "euler": F = I + A dt, G = B dt, g = c dt (the paper's). "zoh": exact for inputs held
    over the step: F = e^{A dt}, [G, g] = Phi [B, c] with Phi = int_0^dt e^{A s} ds, from a
    Taylor series of Phi with scaling and doubling, in C (``wair.kernels.zoh_series``,
    ``src/wair/kernels/zoh.c``): the block matrix exponential
    of [[A, B, c], [0, 0, 0]] dt to rounding (the tests hold the two to 1e-12 against
    ``scipy.linalg.expm``), on the HROM's 12 states and 24 inputs in a few us where ``expm`` of
    the 37x37 block takes ~210 us (the HROM MPC discretises every step). A ``dt``
    over which the model overflows float64 (F, G or g not finite) is refused, not bounded
    beforehand.
    """
    if method not in DISCRETISATIONS:
        raise ValueError(f"method: expected one of {DISCRETISATIONS}, got {method!r}")
    dt = time_step(dt)
    a, b, c = _affine_model(a, b, c)
    if method == "euler":
        return _finite_result(method, dt, _euler(a, b, c, dt))
    f, phi = zoh_series(a, dt)
    with np.errstate(over="ignore", invalid="ignore"):
        return _finite_result(method, dt, (f, phi @ b, phi @ c))


def zoh(a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact zero-order-hold (F, G, g) of xdot = A x + B u + c with two states over ``dt`` (s).

    F = e^{A dt} and [G, g] = Phi [B, c] with Phi = int_0^dt e^{A s} ds, from a Taylor series of
    the 2x2 matrices in plain floats (Horner, with scaling and squaring), which is ten times
    faster than ``wair.discretise_affine(..., "zoh")``'s NumPy series on 2x2 arrays; the
    tests hold the two together to 1e-12. Hot path (the MPC's re-linearisations): ``a`` is checked
    only for finiteness here, and like ``discretise_affine`` a result that overflows is refused.
    ``discretise_stack`` gives the same bits for a stack of models (the MPC's grid) in one call.
    """
    if a.shape != (2, 2):
        raise ValueError(f"zoh: expected a 2x2 A, got {a.shape}")
    h = dt = time_step(dt)
    m00, m01, m10, m11 = float(a[0, 0]) * h, float(a[0, 1]) * h, float(a[1, 0]) * h, float(a[1, 1]) * h
    if not math.isfinite(m00 + m01 + m10 + m11):  # also keeps the scaling loop below finite
        raise ValueError(f"zoh: expected a finite A dt, got A = {a.tolist()}, dt = {dt!r}")
    squarings = 0
    while max(abs(m00) + abs(m01), abs(m10) + abs(m11)) > 0.5:
        m00, m01, m10, m11, h = 0.5 * m00, 0.5 * m01, 0.5 * m10, 0.5 * m11, 0.5 * h
        squarings += 1
    # P = sum_k M^k / (k+1)! = I + M/2 (I + M/3 (I + ...)), M = A h, ||M|| <= 1/2: 14 terms.
    p00, p01, p10, p11 = 1.0, 0.0, 0.0, 1.0
    for k in range(15, 1, -1):
        p00, p01, p10, p11 = (
            1.0 + (m00 * p00 + m01 * p10) / k, (m00 * p01 + m01 * p11) / k,
            (m10 * p00 + m11 * p10) / k, 1.0 + (m10 * p01 + m11 * p11) / k,
        )  # fmt: skip
    # e^{A h} = I + M P, Phi(h) = h P; doubling: Phi(2h) = (I + e^{A h}) Phi(h), e^{2Ah} = e^{Ah}^2.
    f00, f01 = 1.0 + m00 * p00 + m01 * p10, m00 * p01 + m01 * p11
    f10, f11 = m10 * p00 + m11 * p10, 1.0 + m10 * p01 + m11 * p11
    q00, q01, q10, q11 = h * p00, h * p01, h * p10, h * p11
    for _ in range(squarings):
        q00, q01, q10, q11 = (
            q00 + f00 * q00 + f01 * q10, q01 + f00 * q01 + f01 * q11,
            q10 + f10 * q00 + f11 * q10, q11 + f10 * q01 + f11 * q11,
        )  # fmt: skip
        f00, f01, f10, f11 = (
            f00 * f00 + f01 * f10, f00 * f01 + f01 * f11, f10 * f00 + f11 * f10, f10 * f01 + f11 * f11,
        )  # fmt: skip
    if not all(map(math.isfinite, (f00, f01, f10, f11, q00, q01, q10, q11))):
        raise _overflow("zoh", dt)
    phi = np.array([[q00, q01], [q10, q11]])
    return _finite_result("zoh", dt, (np.array([[f00, f01], [f10, f11]]), phi @ b, phi @ c))


def discretise_stack(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float, method: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, G, g) stacks of K two-state models xdot = A x + B u + c (A (K, 2, 2), B (K, 2, m),
    c (K, 2), float64) over ``dt`` (s) by ``method``: bit for bit ``discretise_affine``'s "euler"
    and ``zoh``'s "zoh" of each model in turn, and their refusal of the first model they refuse."""
    if method not in DISCRETISATIONS:
        raise ValueError(f"method: expected one of {DISCRETISATIONS}, got {method!r}")
    if a.ndim != 3 or a.shape[1:] != (2, 2) or b.shape[:2] != a.shape[:2] or c.shape != a.shape[:2]:
        shapes = f"{a.shape}, {b.shape}, {c.shape}"
        raise ValueError(f"a, b, c: expected shapes (K, 2, 2), (K, 2, m), (K, 2), got {shapes}")
    dt = time_step(dt)
    with np.errstate(over="ignore", invalid="ignore"):
        if method == "zoh":
            return _zoh_stack(a, b, c, dt)
        for name, value in (("a", a), ("b", b), ("c", c)):
            if not np.isfinite(value).all():
                raise ValueError(f"{name}: expected finite real numbers, got {value.dtype} {value.shape[1:]}")
        return _finite_result(method, dt, _euler(a, b, c, dt))


def _zoh_stack(a: np.ndarray, b: np.ndarray, c: np.ndarray, dt: float) -> tuple[np.ndarray, ...]:
    """``zoh`` of K models at once, entry by entry the same IEEE operations in the same order, on
    (2, 2, K) arrays (the models last): a 2x2 product X Y as X[:, 0] Y[0] + X[:, 1] Y[1]
    (broadcast); each model doubles its own number of times."""
    m = np.moveaxis(a * dt, 0, -1).copy()
    bad = ~np.isfinite(m[0, 0] + m[0, 1] + m[1, 0] + m[1, 1])
    m[:, :, bad] = 0.0  # refused below; keeps the scaling loop finite
    h, squarings = np.full(len(a), dt), np.zeros(len(a), dtype=int)
    while (big := np.abs(m).sum(axis=1).max(axis=0) > 0.5).any():
        m[:, :, big] *= 0.5
        h[big] *= 0.5
        squarings += big
    # P = I + M/2 (I + M/3 (I + ...)), 14 terms (zoh's Horner).
    p, m0, m1 = np.broadcast_to(np.eye(2)[:, :, None], m.shape), m[:, 0:1], m[:, 1:2]
    for k in range(15, 1, -1):
        p = m0 * p[0:1] + m1 * p[1:2]
        p /= k
        p[0, 0] += 1.0
        p[1, 1] += 1.0
    f = m0 * p[0:1]  # e^{A h} = I + M P, on the diagonal (1 + M[:, 0] P[0]) + M[:, 1] P[1]
    f[0, 0] += 1.0
    f[1, 1] += 1.0
    f += m1 * p[1:2]
    q = h * p
    for s in range(squarings.max(initial=0)):  # doubling (zoh's), of the models still to double
        on = squarings > s
        fo, qo = f[:, :, on], q[:, :, on]
        q[:, :, on] = qo + fo[:, 0:1] * qo[0:1] + fo[:, 1:2] * qo[1:2]
        f[:, :, on] = fo[:, 0:1] * fo[0:1] + fo[:, 1:2] * fo[1:2]
    f, q = np.ascontiguousarray(np.moveaxis(f, -1, 0)), np.ascontiguousarray(np.moveaxis(q, -1, 0))
    g, gd = q @ b, (q @ c[:, :, None])[:, :, 0]
    finite = [np.isfinite(x).reshape(len(x), -1).all(axis=1) for x in (f, q, g, gd)]
    refused = np.flatnonzero(bad | ~np.logical_and.reduce(finite))
    if refused.size and bad[refused[0]]:
        raise ValueError(f"zoh: expected a finite A dt, got A = {a[refused[0]].tolist()}, dt = {dt!r}")
    if refused.size:
        raise _overflow("zoh", dt)
    return f, g, gd


class Vlip(Compiled):
    """The VLIP of one robot (``params``: mass, gravity, vlip_height) in generated C."""

    def __init__(self, params: HuskyParams | None = None, emitter: str = "sympy") -> None:
        super().__init__(params, emitter)
        self._com_accel = self._method_kernel("com_accel", "vlip_com_accel")
        self._state_derivative = self._method_kernel("state_derivative", "vlip_state_derivative")
        self._thrust = self._method_kernel("thrust", "vlip_thrust")
        self._linearise = self._method_kernel("linearise", "vlip_linearise")
        self._discretise = self._method_kernel("discretise", "vlip_linearise")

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
        """(F, G, g) with x_{k+1} = F x_k + G u_k + g of the linearisation about (x0, u0, x_cop),
        over a step ``dt`` (s) by ``method`` (see ``discretise_affine``, which refuses a ``dt``
        over which the model overflows)."""
        a, b, c = self._discretise(x0, u0, x_cop, self._p)
        if a.ndim != 2:
            raise ValueError("Vlip.discretise: expected one linearisation point (x0, u0, x_cop), got a batch")
        return discretise_affine(a, b, c, dt, method)
