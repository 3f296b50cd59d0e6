"""The thrusts a body-fixed fan can give, and the polytope inside them that the thrust allocation
(``wair.control.contact.ThrustAllocator``) uses: ``FanCone``.

A fan's thrust is a vector t = [t_x, t_y, t_z] (N) in the fan's own frame F_i: z along its
body-fixed axis, x and y from the smallest rotation taking body z to it (``models/fans.py``,
``Hrom.fan_rotations``). Angles in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Faces of the pyramid inscribed in each body-fixed fan's cone (``FanCone``).
CONE_FACES = 8
#: Widest polar band of the polytope inscribed in a fan's thrust range (``FanCone``), rad.
CAP_BAND = math.radians(10.0)


@dataclass(frozen=True)
class FanCone:
    """The thrusts t = [t_x, t_y, t_z] (N) a body-fixed fan can give, in its own frame F_i (z along
    its axis, ``Hrom.fan_rotations``), and the polytope inside them that the allocation QP uses.

    The exact set: ``angle(t, z) <= deflection`` (rad) and ``|t| <= t_max`` (N). It is convex up to a
    half-space; a wider cone (deflection in (pi/2, pi)) is not, and is taken as the half-space,
    ``modelled = min(deflection, pi/2)`` (conservative). Deflection pi is the free-direction model,
    which ``ThrustAllocator`` keeps as it was (no ``FanCone``).

    The polytope is the convex hull of the origin and of rings of ``faces`` (default
    ``CONE_FACES``, 8; the HROM MPC takes 4) points on the
    sphere ``|t| = t_max``, at azimuths ``2 pi k / faces`` (vertices on the fan's x and y axes, so
    the sagittal deflection of the default fans is exact) and polar angles ``j modelled / n``,
    ``j = 0..n``, ``n = ceil(modelled / CAP_BAND)``: ``faces`` side faces through the origin (the pyramid
    inscribed in the cone; for a fixed axis the box holds ``t_x = t_y = 0`` instead, for a
    half-space ``t_z >= 0``) and ``faces n`` cap facets inscribed in the sphere, with the box
    ``|t_x|, |t_y| <= t_max sin(modelled)``, ``0 <= t_z <= t_max``. Its worst-case conservatism (8 faces): at
    mid-face azimuth the deflection reaches ``atan(tan(modelled) cos(pi/8))``, 18.6 deg of 20 and
    42.7 of 45 (exact along the fan's x and y); the thrust magnitude ``capacity`` of t_max at
    worst, 0.991 at 20 deg, 0.963 at 45 deg, 0.921 for a half-space (exact along the axis and at the
    vertices).
    """

    deflection: float
    t_max: float
    faces: int = CONE_FACES

    @property
    def modelled(self) -> float:
        return min(self.deflection, 0.5 * math.pi)

    def rows(self, capped: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(C (k, 3), u (k), box lower (3), box upper (3)) of ``C t <= u``: the pyramid, and with
        ``capped`` the cap facets and the range's box."""
        d, t, n = self.modelled, self.t_max, self.faces
        mid = [2.0 * math.pi * (k + 0.5) / n for k in range(n)]  # the faces' azimuths
        rows, upper = [], []
        if 0.0 < d < 0.5 * math.pi:
            rows += [[math.cos(b), math.sin(b), -math.tan(d) * math.cos(math.pi / n)] for b in mid]
            upper += [0.0] * n
        if capped and d > 0.0:
            bands = math.ceil(d / CAP_BAND - 1e-9)
            polar = [j * d / bands for j in range(bands + 1)]
            c = math.cos(math.pi / n)
            for lo, hi in zip(polar[:-1], polar[1:], strict=True):  # the plane through both rings
                phi = math.atan2(math.cos(lo) - math.cos(hi), c * (math.sin(hi) - math.sin(lo)))
                dist = t * (math.sin(phi) * c * math.sin(lo) + math.cos(phi) * math.cos(lo))
                rows += [
                    [math.sin(phi) * math.cos(b), math.sin(phi) * math.sin(b), math.cos(phi)] for b in mid
                ]
                upper += [dist] * n
        side = t * math.sin(d) if capped else (0.0 if d == 0.0 else 1e20)
        box_lo, box_hi = np.array([-side, -side, 0.0]), np.array([side, side, t if capped else 1e20])
        return np.array(rows).reshape(-1, 3), np.array(upper), box_lo, box_hi

    def capacity(self) -> float:
        """The least |t| / t_max on the polytope's cap (the distance of its nearest cap facet)."""
        c, u, _, _ = self.rows(True)
        cap = c[:, 2] > 0.0
        return float(min(np.min(u[cap] / self.t_max, initial=1.0), 1.0))

    @staticmethod
    def angles(t: np.ndarray) -> np.ndarray:
        """Angle of each thrust (n, 3, fan frames) from its axis, rad (0 for a zero thrust)."""
        return np.arctan2(np.hypot(t[:, 0], t[:, 1]), t[:, 2])

    def clip(self, t: np.ndarray) -> np.ndarray:
        """``t`` (n, 3) moved into the exact (modelled) set: t_z >= 0, the lateral part cut to the
        cone, then the whole scaled to t_max; a no-op on what is inside (the QP's answers leave it by
        its tolerance, 1e-9 at most)."""
        d, t_max = self.modelled, self.t_max
        slope = math.tan(d) if d < 0.5 * math.pi else None
        out = []
        for tx, ty, tz in t.tolist():  # floats: NumPy is slow on a few fans (hot path of the MPC)
            tz = max(tz, 0.0)
            lateral = math.hypot(tx, ty)
            if slope is not None and lateral > slope * tz:
                tx, ty = tx * (slope * tz / lateral), ty * (slope * tz / lateral)
            norm = math.sqrt(tx * tx + ty * ty + tz * tz)
            if norm > t_max:
                tx, ty, tz = tx * (t_max / norm), ty * (t_max / norm), tz * (t_max / norm)
            out.append((tx, ty, tz))
        return np.array(out, dtype=float).reshape(-1, 3)
