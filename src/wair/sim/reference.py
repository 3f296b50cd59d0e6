"""The reference profiles a climb can follow instead of the paper's velocity step (``Scenario``'s
``reference_knots`` and ``reference_table``): their checks and their position and velocity in time.

Frames and units: along the slope, x (m) up it, times t (s) from the start, speeds (m/s). Knots
(t, v) give a piecewise-linear velocity whose position is integrated exactly (quadratic between
knots); a table's rows (t, x, xdot) are each interpolated linearly. Both hold the last velocity
after the last time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

#: Largest |speed| (m/s) of the reference and of the initial state: an 8 kg climbing robot does
#: not run at 10 m/s.
SPEED_MAX = 10.0
#: Largest |position| (m) of the start and of a table's rows: positions stay where a float
#: resolves a millimetre stride by far.
POSITION_MAX = 1e4
#: Columns of the reference profiles: velocity knots, and rows of a table (and of its CSV).
KNOT_COLUMNS, TABLE_COLUMNS = ("t", "v"), ("t", "x", "xdot")
#: A number as a field may hold it (Python's or NumPy's).
Number = int | float | np.integer | np.floating


def check_profile(
    name: str, rows: Sequence, columns: tuple[str, ...], labels: Sequence[str] | None = None
) -> tuple[tuple[float, ...], ...]:
    """``rows`` of a reference profile as tuples of floats, checked: each row ``len(columns)``
    finite numbers (``columns`` names them: ``KNOT_COLUMNS`` or ``TABLE_COLUMNS``), the first time
    0 s, times strictly increasing, speeds (the last column) within ``SPEED_MAX``, a table's x
    within ``POSITION_MAX``. ValueError naming ``name`` and the row (``labels[i]``, default "row
    i+1")."""
    if isinstance(rows, str) or not isinstance(rows, Sequence | np.ndarray):
        raise ValueError(f"{name}: expected a list of ({', '.join(columns)}) rows, got {rows!r}")
    out: list[tuple[float, ...]] = []
    for i, row in enumerate(rows):
        where = f"{name}: {labels[i] if labels else f'row {i + 1}'}"
        ok = isinstance(row, Sequence | np.ndarray) and not isinstance(row, str) and len(row) == len(columns)
        if not (ok and all(isinstance(v, Number) and not isinstance(v, bool) for v in row)):
            raise ValueError(f"{where}: expected {len(columns)} numbers ({', '.join(columns)}), got {row!r}")
        values = tuple(float(v) for v in row)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{where}: expected finite numbers, got {row!r}")
        if not out and values[0] != 0.0:
            raise ValueError(f"{where}: expected the profile to start at t = 0 s, got t = {values[0]!r} s")
        if out and values[0] <= out[-1][0]:
            raise ValueError(f"{where}: t = {values[0]!r} s is not after the previous row's {out[-1][0]!r} s")
        if columns == TABLE_COLUMNS and abs(values[1]) > POSITION_MAX:
            raise ValueError(f"{where}: x = {values[1]!r} m beyond {POSITION_MAX:g} m")
        if abs(values[-1]) > SPEED_MAX:
            raise ValueError(f"{where}: {columns[-1]} = {values[-1]!r} m/s beyond {SPEED_MAX:g} m/s")
        out.append(values)
    return tuple(out)


def knots_reference(knots: np.ndarray, x0: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and velocity (m/s) at ``t`` (s) of the piecewise-linear velocity of ``knots``
    ((n, 2): t s, v m/s) from x0 (m), integrated exactly; the last velocity is held after the last knot."""
    tk, vk = knots.T
    accel = np.append(np.diff(vk) / np.diff(tk), 0.0)  # m/s^2 on each segment; 0 after the last knot
    xk = x0 + np.concatenate(([0.0], np.cumsum(0.5 * (vk[:-1] + vk[1:]) * np.diff(tk))))
    i = np.maximum(np.searchsorted(tk, t, side="right") - 1, 0)
    tau = t - tk[i]
    return xk[i] + vk[i] * tau + 0.5 * accel[i] * tau**2, vk[i] + accel[i] * tau


def table_reference(table: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and velocity (m/s) at ``t`` (s) of a ``table`` ((n, 3): t s, x m, xdot m/s), each
    column interpolated linearly; after the last row the last velocity is held."""
    tk, xk, vk = table.T
    after = np.where(t > tk[-1], vk[-1] * (t - tk[-1]), 0.0)
    return np.interp(t, tk, xk) + after, np.interp(t, tk, vk)
