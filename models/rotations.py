"""Elementary rotations and the body angular velocity of an Euler-angle parametrisation."""

from __future__ import annotations

import sympy as sp


def rot_x(a: sp.Expr) -> sp.Matrix:
    """Rotation by ``a`` (rad) about x."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a: sp.Expr) -> sp.Matrix:
    """Rotation by ``a`` (rad) about y."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a: sp.Expr) -> sp.Matrix:
    """Rotation by ``a`` (rad) about z."""
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def body_rotation(euler: sp.Matrix) -> sp.Matrix:
    """R_B = Rz(yaw) Ry(pitch) Rx(roll), body to world, for ``euler = [roll, pitch, yaw]``."""
    roll, pitch, yaw = euler
    return rot_z(yaw) * rot_y(pitch) * rot_x(roll)


def body_angular_velocity(rotation: sp.Matrix, angles: sp.Matrix, rates: sp.Matrix) -> sp.Matrix:
    """omega_B^B = vee(R' dR/dt) (paper eq. 6, derived rather than typed in), rad/s, body frame.

    Only these three entries are trig-simplified: it turns the raw product into E(Phi) Phidot
    with no cos^2 + sin^2 residue, and costs a fraction of a second.
    """
    rdot = sp.zeros(3, 3)
    for angle, rate in zip(angles, rates):
        rdot += rotation.diff(angle) * rate
    skew = rotation.T * rdot
    omega = sp.Matrix([skew[2, 1], skew[0, 2], skew[1, 0]])
    return omega.applyfunc(lambda e: sp.collect(sp.trigsimp(sp.expand(e)), rates))
