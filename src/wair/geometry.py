"""The runtime's one geometry kit: rotations (ZYX), the Euler-rate map, the rotation log, the
slope frame, cross products and moments, and the friction-cone margin.

Frames (SI units, radians):

- World W: z up, gravity ``-g e_z``. Slope S: W rotated by the slope angle alpha about the
  world y axis, ``R_WS = Ry(-alpha)``, so S-x = [cos a, 0, sin a] points up the slope and
  S-z = [-sin a, 0, cos a] is the slope normal (the VLIP's y). S-y = W-y is lateral. The slope
  surface is the plane S-z = 0 through the world origin.
- Body B: ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)`` (the convention of ``models/rotations.py`` and
  of every generated function); the slope-aligned pose is ``R_WB = R_WS``, i.e. roll = yaw = 0
  and pitch = -alpha.

Written on Python floats (arrays read with one ``tolist``, the same numbers in double precision):
these run on 3-vectors and 3x3 matrices every control step, where NumPy's per-call overhead
(``np.cross`` ~20 us, an element read ~0.1 us) would dominate. Leg inverse kinematics is not
here: it is the generated ``Hrom.leg_states_from_footholds`` (eq. 3 inverted).
"""

from __future__ import annotations

import math

import numpy as np


def rot_y(a: float) -> np.ndarray:
    """Rotation by ``a`` (rad) about y."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotation_zyx(euler: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` of ``euler = [roll, pitch, yaw]`` (rad), body to world."""
    roll, pitch, yaw = float(euler[0]), float(euler[1]), float(euler[2])
    cr, sr, cp, sp, cy, sy = (
        math.cos(roll),
        math.sin(roll),
        math.cos(pitch),
        math.sin(pitch),
        math.cos(yaw),
        math.sin(yaw),
    )
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def world_angular_velocity(euler: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """omega (rad/s, world) = R E(Phi) Phidot of ZYX angles ``euler`` and their ``rates``:
    yawdot e_z + pitchdot Rz e_y + rolldot Rz Ry e_x."""
    pitch, yaw = float(euler[1]), float(euler[2])
    dr, dp, dy = float(rates[0]), float(rates[1]), float(rates[2])
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    return np.array([cy * cp * dr - sy * dp, sy * cp * dr + cy * dp, dy - sp * dr])


def euler_zyx(rotation: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] (rad) of a rotation matrix, the inverse of ``rotation_zyx``.

    At pitch = +-pi/2 (gimbal lock) roll and yaw are not unique; roll is then set to 0.
    """
    (r00, r01, _), (r10, r11, _), (r20, r21, r22) = np.asarray(rotation, dtype=float).tolist()
    pitch = math.asin(max(-1.0, min(1.0, -r20)))
    if abs(r20) < 1.0 - 1e-12:
        return np.array([math.atan2(r21, r22), pitch, math.atan2(r10, r00)])
    return np.array([0.0, pitch, math.atan2(-r01, r11)])


def euler_rate_matrix(euler: np.ndarray) -> np.ndarray:
    """E(Phi) with omega_B^B = E Phidot for ZYX angles (eq. 6), body frame."""
    cr, sr = math.cos(euler[0]), math.sin(euler[0])
    cp, sp = math.cos(euler[1]), math.sin(euler[1])
    return np.array([[1.0, 0.0, -sp], [0.0, cr, sr * cp], [0.0, -sr, cr * cp]])


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis times angle, rad) of a rotation matrix; angle in [0, pi]."""
    r = np.asarray(rotation, dtype=float)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r.tolist()
    cos_angle = max(-1.0, min(1.0, 0.5 * (r00 + r11 + r22 - 1.0)))
    angle = math.acos(cos_angle)
    axis_sin = [0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)]
    if angle < 1e-6:
        return np.array(axis_sin)  # sin(angle) ~ angle
    if angle < math.pi - 1e-6:
        scale = angle / math.sin(angle)
        return np.array([v * scale for v in axis_sin])
    # Near pi: the axis from the symmetric part, sign from the skew part.
    axis_sin = np.array(axis_sin)
    sym = 0.5 * (r + np.eye(3))
    axis = np.sqrt(np.clip(np.diag(sym), 0.0, None))
    k = int(np.argmax(axis))
    axis = sym[k] / axis[k]
    if axis_sin @ axis < 0:
        axis = -axis
    return axis / np.linalg.norm(axis) * angle


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (NumPy's cross costs ~20 us on them)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def moment(points: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """sum_i points_i x forces_i of (n, 3) arrays."""
    m0 = m1 = m2 = 0.0
    for (a0, a1, a2), (b0, b1, b2) in zip(points.tolist(), forces.tolist()):
        m0 += a1 * b2 - a2 * b1
        m1 += a2 * b0 - a0 * b2
        m2 += a0 * b1 - a1 * b0
    return np.array([m0, m1, m2])


def slope_rotation(slope: float) -> np.ndarray:
    """``R_WS = Ry(-slope)``: slope frame S to world W, ``slope`` = alpha in rad."""
    return rot_y(-slope)


def skew(r: np.ndarray) -> np.ndarray:
    """[r_k]x (n, 3, 3) of points r (n, 3): [r]x f = r x f."""
    (x, y, z), o = r.T, np.zeros(len(r))
    return np.stack([[o, -z, y], [z, o, -x], [-y, x, o]]).transpose(2, 0, 1)


def cone_margin(forces: np.ndarray, mu: float) -> np.ndarray:
    """Margin of the exact friction cone, N: ``mu f_n - |f_t|`` per force (>= 0 inside).

    ``forces`` (..., 3) in a frame whose z axis is the contact normal (the slope frame S).
    """
    forces = np.asarray(forces, dtype=float)
    return mu * forces[..., 2] - np.hypot(forces[..., 0], forces[..., 1])


def footholds(
    hips: np.ndarray, y0: float, pitch: float, stride: float, x_cop: float, legs, roll: float = 0.0
) -> np.ndarray:
    """Footholds (n, 3, m, slope frame S) of the stance ``legs`` (leg indices) around ``x_cop``.

    ``hips`` (4, 3): hip offsets l_h (body frame, m); the body at COM height ``y0`` over the
    slope, turned from the slope-aligned pose by ``R = rotation_zyx([roll, pitch, 0])`` (rad:
    pitch about S-y, then roll). Each foot starts under its hip along the slope normal, the
    stance's midpoint at ``x_cop``; for a pair taking a step of ``stride`` (m), the front foot
    then moves by ``delta`` and the hind one by ``-delta`` (the midpoint stays),
    ``delta = (stride / 2) (H_f - H_h) / (H_f + H_h)`` with H the hips' heights over the slope:
    the COM swings +-stride/2 about the COP, and this gives the lower (pitched-down) hip the
    shorter swing, so that both legs sweep the same angle. The one foothold rule of the gait,
    the posture limits and the statics.
    """
    r = rotation_zyx((roll, pitch, 0.0))
    h = hips[list(legs)]
    hx = h[:, 0] * r[0, 0] + h[:, 1] * r[0, 1] + h[:, 2] * r[0, 2]  # (R l_h)_x
    x = x_cop + hx - hx.mean()
    if stride:
        if len(h) != 2:
            raise ValueError(f"legs: a step of {stride} m moves a pair of feet, got {len(h)} legs")
        heights = y0 + (h[:, 0] * r[2, 0] + h[:, 1] * r[2, 1] + h[:, 2] * r[2, 2])
        front, hind = (0, 1) if hx[0] >= hx[1] else (1, 0)
        delta = 0.5 * stride * (heights[front] - heights[hind]) / (heights[front] + heights[hind])
        x[front] += delta
        x[hind] -= delta
    return np.column_stack([x, h[:, 1], np.zeros(len(h))])
