"""Rotations of the NumPy reference ``wair.numeric`` (batched, (N, 3, 3)), and its fan frames.

Written apart from ``models/`` and the generated C (and from ``wair.geometry``, the runtime's
kit), so that the reference shares no code with what it checks. ZYX Euler angles
[roll, pitch, yaw] with R_B = Rz(yaw) Ry(pitch) Rx(roll), body to world.
"""

from __future__ import annotations

import numpy as np


def rot_x(a: np.ndarray) -> np.ndarray:
    """Rotations by the angles ``a`` (rad, shape (N,)) about x, shape (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([one, zero, zero, zero, c, -s, zero, s, c], axis=-1).reshape(*np.shape(a), 3, 3)


def rot_y(a: np.ndarray) -> np.ndarray:
    """Rotations by the angles ``a`` (rad, shape (N,)) about y, shape (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, zero, s, zero, one, zero, -s, zero, c], axis=-1).reshape(*np.shape(a), 3, 3)


def rot_z(a: np.ndarray) -> np.ndarray:
    """Rotations by the angles ``a`` (rad, shape (N,)) about z, shape (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    return np.stack([c, -s, zero, s, c, zero, zero, zero, one], axis=-1).reshape(*np.shape(a), 3, 3)


def body_rotation(euler: np.ndarray) -> np.ndarray:
    """R_B = Rz(yaw) Ry(pitch) Rx(roll), body to world, for ``euler`` (N, 3) = [roll, pitch, yaw]."""
    return rot_z(euler[..., 2]) @ rot_y(euler[..., 1]) @ rot_x(euler[..., 0])


def euler_rate_matrix(euler: np.ndarray) -> np.ndarray:
    """E(Phi), shape (N, 3, 3): omega_B (rad/s, body frame) = E Phidot (eq. 6)."""
    cr, sr = np.cos(euler[..., 0]), np.sin(euler[..., 0])
    cp, sp = np.cos(euler[..., 1]), np.sin(euler[..., 1])
    one, zero = np.ones_like(cr), np.zeros_like(cr)
    rows = [one, zero, -sp, zero, cr, sr * cp, zero, -sr, cr * cp]
    return np.stack(rows, axis=-1).reshape(*cr.shape, 3, 3)


def euler_rate_matrix_dot(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """dE/dt along the Euler rates ``rates`` (rad/s), shape (N, 3, 3), entry by entry."""
    cr, sr = np.cos(euler[..., 0]), np.sin(euler[..., 0])
    cp, sp = np.cos(euler[..., 1]), np.sin(euler[..., 1])
    rd, pd = rates[..., 0], rates[..., 1]
    zero = np.zeros_like(cr)
    rows = [
        zero, zero, -cp * pd,
        zero, -sr * rd, cr * cp * rd - sr * sp * pd,
        zero, -cr * rd, -sr * cp * rd - cr * sp * pd,
    ]  # fmt: skip
    return np.stack(rows, axis=-1).reshape(*cr.shape, 3, 3)


def skew(w: np.ndarray) -> np.ndarray:
    """[w]_x (3, 3) of a vector ``w`` (3): [w]_x v = w x v."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def fan_frames(axes: np.ndarray) -> np.ndarray:
    """R_a,i (4, 3, 3), fan frame to body, of the unit thrust ``axes`` (4, 3, body frame).

    The convention of ``models/fans.py``, computed another way (Rodrigues about the axis
    z x a / |z x a| by the angle between them): for a_z >= 0 the smallest rotation taking body z
    to a; for a_z < 0 the flip F = Rx(pi) = diag(1, -1, -1) followed by the smallest rotation
    taking z to F a.
    """
    out = np.empty((len(axes), 3, 3))
    flip = np.diag([1.0, -1.0, -1.0])
    for i, axis in enumerate(np.asarray(axes, dtype=float)):
        first = np.eye(3) if axis[2] >= 0 else flip
        target = first @ axis
        k = np.cross([0.0, 0.0, 1.0], target)
        s, c = np.linalg.norm(k), target[2]
        turn = np.eye(3)
        if s > 0:
            kx = skew(k / s)
            turn = np.eye(3) + s * kx + (1 - c) * kx @ kx
        out[i] = first @ turn
    return out
