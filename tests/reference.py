"""Small references written by hand for the tests, independent of the generated code."""

from __future__ import annotations

import numpy as np


def leg_ik(d: np.ndarray) -> np.ndarray:
    """[phi, gamma, l] with Ry(phi) Rx(gamma) [0, 0, -l] = d (eq. 3 solved for the leg), by hand:
    the foot is [-l cos(gamma) sin(phi), l sin(gamma), -l cos(gamma) cos(phi)] from the hip (body
    frame, m). Takes (..., 3), returns (..., 3), rad and m."""
    length = np.linalg.norm(d, axis=-1)
    return np.stack([np.arctan2(-d[..., 0], -d[..., 2]), np.arcsin(d[..., 1] / length), length], axis=-1)
