"""The gait of the HROM run: diagonal two-point contact on fixed footholds, stepping with the COP.

Slope frame S (x along the slope, up; y lateral; z normal), m and rad.
"""

from __future__ import annotations

import numpy as np

from ..geometry import footholds
from ..params import HuskyParams

#: Stance pairs of the two-point-contact gait, leg indices (FR, HR, FL, HL = 0-3): FR+HL, FL+HR.
PAIRS = ((0, 3), (2, 1))


class DiagonalGait:
    """Diagonal two-point-contact gait with fixed footholds on the slope.

    Step j has the pair ``PAIRS[j % 2]`` in stance on the footholds of
    ``wair.geometry.footholds``: their midpoint is the step's COP ``c`` (S-x, m), each
    foot near the point under its hip (along the slope normal) when the COM is over the COP
    with the body in its posture (pitched by psi about S-y from the slope), shifted to even
    the legs' swing. The legs are symmetric about the sagittal plane, so the feet's lateral
    COP is 0. When the COP moves (``wair.sim.scenario.cop_rule``), the other pair touches down
    at the new COP and the old pair lifts off. A swing foot moves from its last foothold towards the next one
    predicted with the last step length, on a straight line lifted by ``4 h s (1 - s)`` along
    the slope normal, ``s`` the phase of the COM over the step, ``(x_com - c) / step + 1/2``
    clipped to [0, 1]. Swing feet carry no force; they are drawn and checked against the leg
    limits but do not enter the dynamics. ``stance_feet`` (2, 3): the stance rows of ``feet``
    (read-only, renewed at every step).
    """

    def __init__(
        self, params: HuskyParams, x_cop: float, step: float, swing_height: float = 0.05, pitch: float = 0.0
    ) -> None:
        self.hips = np.asarray(params.hip_offsets, dtype=float)
        self.y0 = params.vlip_height
        self.stride = abs(float(step))
        self.pitch = float(pitch)
        self.swing_height = float(swing_height)
        self.pair_index = 0
        self.steps = 0
        self.x_cop = float(x_cop)
        self.step_length = float(step) if abs(step) > 1e-9 else 0.1
        self.feet = np.zeros((4, 3))  # slope frame; stance feet fixed, swing feet = liftoff point
        self.targets = np.zeros((4, 3))
        for i in self.stance:
            self.feet[i] = self.targets[i] = self.foothold(i, self.x_cop)
        for i in self.swing:
            self.feet[i] = self.foothold(i, self.x_cop - self.step_length)
            self.targets[i] = self.foothold(i, self.x_cop + self.step_length)
        self._keep_stance()

    @property
    def stance(self) -> tuple[int, int]:
        return PAIRS[self.pair_index]

    @property
    def swing(self) -> tuple[int, int]:
        return PAIRS[1 - self.pair_index]

    def foothold(self, leg: int, x_cop: float) -> np.ndarray:
        """Foothold of ``leg`` (S, m) in a step with COP ``x_cop`` and the current posture."""
        pair = PAIRS[0] if leg in PAIRS[0] else PAIRS[1]
        feet = footholds(self.hips, self.y0, self.pitch, self.stride, x_cop, pair)
        return feet[pair.index(leg)]

    def update(self, x_cop: float, pitch: float | None = None) -> bool:
        """Move to the COP ``x_cop`` (m, S-x) with the posture ``pitch`` (rad, None: keep);
        returns True when that is a step (a pair switch)."""
        if abs(x_cop - self.x_cop) < 1e-12:
            return False
        if pitch is not None:
            self.pitch = float(pitch)
        step = x_cop - self.x_cop
        self.step_length = step
        self.pair_index = 1 - self.pair_index
        self.steps += 1
        self.x_cop = float(x_cop)
        for i in self.stance:
            self.feet[i] = self.targets[i] = self.foothold(i, x_cop)
        for i in self.swing:
            self.targets[i] = self.foothold(i, x_cop + step)
        self._keep_stance()
        return True

    def _keep_stance(self) -> None:
        """Keep the stance feet (``stance_feet``) of the step just made; forget ``in_world``'s."""
        self.stance_feet = self.feet[list(self.stance)]
        self.stance_feet.flags.writeable = False
        self._world: tuple | None = None

    def in_world(self, r_ws: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(``feet``, ``targets``) (4, 3, m) in the world of the slope rotation ``r_ws`` (S to W), kept
        (read-only) until the next step."""
        if self._world is None or self._world[0] is not r_ws:
            world = self.feet @ r_ws.T, self.targets @ r_ws.T
            for a in world:
                a.flags.writeable = False
            self._world = (r_ws, *world)
        return self._world[1], self._world[2]

    def foot_positions(self, x_com: float) -> np.ndarray:
        """All four feet (4, 3, m, slope frame) with the COM at ``x_com`` (S-x)."""
        s = min(1.0, max(0.0, (x_com - self.x_cop) / self.step_length + 0.5))
        lift, rest = 4.0 * self.swing_height * s * (1.0 - s), 1 - s
        out, targets = self.feet.tolist(), self.targets.tolist()
        for i in self.swing:  # floats: NumPy is slow on two 3-vectors
            (fx, fy, fz), (tx, ty, tz) = out[i], targets[i]
            out[i] = [rest * fx + s * tx, rest * fy + s * ty, rest * fz + s * tz + lift]
        return np.array(out)
