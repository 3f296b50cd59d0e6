"""The domain of the HROM's functions: where a finite state still has no answer.

Shared by ``wair.Hrom`` (generated C) and ``wair.numeric`` (NumPy): plain NumPy checks on the
validated float arrays, each raising a ValueError that names the method, the argument, the state
of a batch and the reason. Every other non-finite result is refused by the kernels themselves.
"""

from __future__ import annotations

import math

import numpy as np

from ..params import LEGS

#: Smallest |cos(pitch)| (pitch = q[4]) at which M is inverted. The ZYX Euler chart is singular at
#: pitch = +-pi/2 (gimbal lock): the condition number of M's angle block E' I_B E grows as
#: 1/cos^2(pitch), and the relative residual of vdot in M vdot = rhs as ~4e-17 / cos^2(pitch), both
#: emitters: ~5e-11 at this bound, i.e. within 0.057 degrees of +-90 degrees, and 0.3 at 1e-8.
COS_PITCH_MIN = 1e-3
#: Shortest leg (m, hip to foot) whose direction (phi_i, gamma_i) follows from a foothold: the angles
#: of a leg of length l carry an error of ~2e-16 |p| / l rad from rounding positions of size |p|
#: (m), 2e-10 rad per metre of |p| at this bound; a foot at its hip has no direction at all.
MIN_LEG_LENGTH_FOR_ANGLES = 1e-6


def check_pitch(a: np.ndarray, method: str, argument: str) -> None:
    """Refuse states ``a`` (float, (n,) or (N, n), the pitch at index 4) where |cos(pitch)| <
    ``COS_PITCH_MIN``. One state costs two float conversions."""
    if a.ndim == 1 and abs(math.cos(a[4])) >= COS_PITCH_MIN:
        return
    pitch = a[..., 4]
    bad = np.flatnonzero(np.abs(np.cos(pitch)) < COS_PITCH_MIN)
    if bad.size:
        where = f" (state {bad[0]} of the batch)" if pitch.ndim else ""
        value = float(np.ravel(pitch)[bad[0]])
        raise ValueError(
            f"{method}: argument '{argument}' has pitch {value!r} rad{where}, where |cos(pitch)| = "
            f"{abs(math.cos(value)):.3g} < COS_PITCH_MIN = {COS_PITCH_MIN}: the ZYX Euler chart is singular "
            "at pitch = +-pi/2 and M cannot be inverted there; express the state in a frame that keeps "
            "the pitch away from +-pi/2"
        )


def _first_leg(bad: np.ndarray) -> tuple[tuple[int, ...], str] | None:
    """Index of the first True of ``bad`` (legs last) and "leg XX[ of state k of the batch]"."""
    where = np.argwhere(bad)
    if not where.size:
        return None
    *state, leg = where[0]
    return tuple(where[0]), f"leg {LEGS[leg]}" + (f" of state {state[0]} of the batch" if state else "")


def check_legs(q_l: np.ndarray, method: str) -> None:
    """Refuse leg states ``q_l`` (12, from footholds) whose angles are undefined: a leg shorter than
    ``MIN_LEG_LENGTH_FOR_ANGLES`` has no direction, and a leg along the hip's y axis (gamma = +-pi/2
    to rounding, i.e. atan2(d_y, 0)) has no phi (where the generated vdot divides 0 by 0)."""
    lengths, gammas = q_l[..., 2::3], q_l[..., 1::3]
    if lengths.ndim == 1 and min(lengths.tolist()) >= MIN_LEG_LENGTH_FOR_ANGLES:
        if max(abs(g) for g in gammas.tolist()) < math.pi / 2:
            return
    short = _first_leg(lengths < MIN_LEG_LENGTH_FOR_ANGLES)
    if short:
        raise ValueError(
            f"{method}: argument 'feet': the foothold of {short[1]} is {float(lengths[short[0]]):.3g} m "
            f"from its hip, less than MIN_LEG_LENGTH_FOR_ANGLES = {MIN_LEG_LENGTH_FOR_ANGLES} m: a leg that "
            "short has no direction (phi, gamma)"
        )
    sideways = _first_leg(np.abs(gammas) >= math.pi / 2)
    if sideways:
        raise ValueError(
            f"{method}: argument 'feet': the foothold of {sideways[1]} lies on its hip's y axis (gamma = "
            f"{float(gammas[sideways[0]])!r} rad): phi is undefined there"
        )
