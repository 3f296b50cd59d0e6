"""The MPC on the full 3D HROM closing the loop on the HROM plant (``--controller hrom-mpc``).

The same plant, gait, scenario, checks and log as the VLIP stack's loop (``wair.sim.hrom``),
with ``wair.control.hrom_mpc.HromMpc`` in place of the VLIP MPC and the controller under it:
every MPC step it takes the plant's state, the reference of the next ``horizon`` samples and
the gait's schedule over them, and returns the foot forces (world) and the fans' thrusts (fan
frames) that the plant holds over the step, the thrusts turning with the body.

- Reference (the plant's state coordinates): the COM on the scenario's reference along the slope
  at the VLIP's height y0 over it, on the sagittal plane, moving along the slope; the attitude
  the slope-aligned pose pitched by the posture target about S-y; no rotation rates.
- Posture target and range: the chart pitch within ``posture_limits`` of the stride (every stance
  leg 5 deg and 1 cm inside its limits over a step; ``HromSettings.posture_pitch_max`` replaces
  them by +-that), and the target the statics' least-thrust pitch within that range for the same
  fans and a diagonal pair (``wair.statics.ClimbStatics``, ``pitch_range``), unless
  ``HromMpcSettings.pitch_target`` gives one. The run starts at rest in it, as the stack's does.
- Schedule: step k of the horizon has the gait's current pair on its footholds until the COM,
  predicted at constant speed, passes half a stride beyond the COP (the COP rule,
  ``cop_rule``), then the other pair on its next footholds.
- Log columns of the VLIP run, for the HROM MPC: lambda_x, lambda_y the feet's total force in the
  VLIP's sign convention (eq. 10), F_x, F_y the fans' total force along and normal to the slope,
  xddot and model_pred_x the MPC's own prediction (acceleration along the slope over the step,
  position at the next row); the distribution and allocation columns are 0 (there are none).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..control.contact import Allocation, Distribution, nan_max
from ..control.fans import FanCone
from ..control.hrom import ControlStep, HromSettings
from ..control.hrom_mpc import HromMpc, HromMpcResult
from ..control.mpc import MpcResult
from ..geometry import cone_margin, rot_y, rotation_log
from .gait import DiagonalGait
from .hrom_loop import HromLoop
from .scenario import Scenario
from .sensor import Sensor
from .summary import controller_statics

#: The residuals of the distribution (4) and allocation (6) the HROM MPC has not got (read-only).
_NONE = np.zeros(6)
_NONE.flags.writeable = False


def posture_target(scenario: Scenario, settings: HromSettings, pitch_range: tuple[float, float]):
    """(pitch target (rad), the statics' least total thrust (N) in the range, inf if none) of the
    module docstring: ``wair.sim.summary.controller_statics``, which the summary reads again (once
    per robot and settings: it is cached)."""
    mpc = settings.mpc
    least, _ = controller_statics(scenario, settings.posture_pitch_max, mpc.foot_force_min)
    total = math.inf if least is None else least.min_total_thrust_N
    if mpc.pitch_target is not None:
        return float(mpc.pitch_target), total
    lo, hi = pitch_range
    pitch = 0.0 if least is None or least.posture_pitch is None else least.posture_pitch
    margin = min(mpc.pitch_target_margin, 0.5 * (hi - lo))
    return min(max(pitch, lo + margin), hi - margin), total


class MpcLoop(HromLoop):
    """The state of one closed loop of the HROM MPC on the HROM plant (module docstring); ``model``
    and ``sensor``: what the controller knows (``wair.sim.hrom_loop``'s module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        settings: HromSettings,
        model: Scenario | None = None,
        sensor: Sensor | None = None,
    ) -> None:
        super().__init__(scenario, settings, model, sensor)
        s, m, p = scenario, self.model, self.params
        pitch_range = (self.ctrl.pitch_min, self.ctrl.pitch_max)
        self.pitch_target, self.static_minimum = posture_target(m, settings, pitch_range)
        self.hmpc = HromMpc(
            self.ctrl.model, s.slope, m.mu, s.horizon, s.dt, pitch_range, self.pitch_target, settings.mpc
        )
        self.ctrl.pitch = self.pitch_target
        self.gait = DiagonalGait(
            self.model_params, self.x_cop, s.stride, settings.swing_height, self.pitch_target
        )
        self.r_target = self.r_ws @ rot_y(self.pitch_target)
        self.x = self.plant.state(self.p_start, self.r_target, self.v_start, np.zeros(3))
        ref = self.ref
        refs = np.zeros((len(ref), 12))
        refs[:, 0:3] = (
            np.column_stack([ref[:, 0], np.zeros(len(ref)), np.full(len(ref), p.vlip_height)]) @ self.r_ws.T
        )
        refs[:, 4] = self.pitch_target
        refs[:, 6:9] = np.column_stack([ref[:, 1], np.zeros((len(ref), 2))]) @ self.r_ws.T
        self.refs = refs
        self.cone = FanCone(p.thruster_deflection, p.thruster_max_thrust)
        self._fan_rotations = self.plant.model.kernel("fan_rotations")
        self._fan_wrench = self.plant.model.kernel("fan_wrench")
        self._predicted = None
        self._no_plan = np.full((s.horizon, 2), np.nan)  # the MpcResult's plan: none (read-only)
        self._no_plan.flags.writeable = False

    def schedule(self, xv: np.ndarray) -> tuple[list, np.ndarray]:
        """(stance pair per step of the horizon, their footholds (horizon, 12, m, world))."""
        s, g, n = self.scenario, self.gait, self.scenario.horizon
        now, after = (a.ravel() for a in g.in_world(self.r_ws))
        (x, xdot), half, pairs = xv.tolist(), 0.5 * s.stride, (g.stance, g.swing)
        stances, feet = [], np.empty((n, 12))
        for j in range(n):
            ahead = x + xdot * j * s.dt - self.x_cop > half
            stances.append(pairs[ahead])
            feet[j] = after if ahead else now
        return stances, feet

    def decide(self, k: int, xv: np.ndarray, x: np.ndarray):
        """(the step's ``MpcResult`` in the VLIP's terms, xddot (m/s^2), the ``ControlStep``) from
        the state ``x`` the controller sees (``xv``: its COM along the slope, m, m/s)."""
        s, clock = self.scenario, time.perf_counter
        self.gait.update(self.x_cop, self.pitch_target)
        t1 = clock()
        stances, feet = self.schedule(xv)
        res = self.hmpc.solve(x, self.refs[k + 1 : k + 1 + s.horizon], stances, feet)
        self.time["mpc"] += clock() - t1
        t1 = clock()
        out, summary = self.control_step(res)
        self.time["controller"] += clock() - t1
        self._predicted = res.predicted[0] if res.success else None
        xdd = math.nan
        if self._predicted is not None:
            xdd = ((self.r_ws.T @ self._predicted[6:9])[0] - xv[1]) / s.dt
        return summary, xdd, out

    def control_step(self, res: HromMpcResult) -> tuple[ControlStep, MpcResult]:
        """The ``ControlStep`` and ``MpcResult`` the loop logs and checks, of the MPC's input."""
        x, u, r_sw, mu = self.x, res.u, self.r_sw, self.scenario.mu
        lam_w = u[:12].reshape(4, 3).take(self.gait.stance, axis=0)  # the stance rows (take: cheaper)
        lam_s = lam_w @ self.r_ws
        thrusts = u[12:].reshape(4, 3)
        par = self.plant.model.parameter_vector
        forces = np.einsum("kij,kj->ki", self._fan_rotations(x[:6], par), thrusts)
        norms = np.sqrt((thrusts * thrusts).sum(axis=1))
        wrench = self._fan_wrench(x[:6], u[12:], par)
        status = res.status
        dist = Distribution(lam_s, _NONE[:4], cone_margin(lam_s, mu), status, 0, 0.0)
        alloc = Allocation(
            thrusts, "fan", forces, norms, self.cone.angles(thrusts), _NONE, False, status, 0, 0.0,
            nan_max(norms.tolist()),
        )  # fmt: skip
        r_wb = self.plant.pose(x)[0]
        err = rotation_log(r_wb @ self.r_target.T)
        thrust_s = r_sw @ forces.sum(axis=0)
        out = ControlStep(lam_w, dist, thrust_s, wrench, alloc, alloc.needed, err, self.pitch_target)
        ground = lam_s.sum(axis=0)
        lam2 = np.array([-ground[0], ground[2]])
        summary = MpcResult(
            lam2, status, res.iterations, res.solve_time_us, self._no_plan, res.fallback, True
        )
        return out, summary

    def model_columns(self, xv: np.ndarray, res, out) -> tuple[float, float, float]:
        """(F_x, F_y, model_pred_x): the fans' total force in S (x, z) and the MPC's prediction."""
        pred = math.nan if self._predicted is None else float((self.r_ws.T @ self._predicted[:3])[0])
        return float(out.thrust_force_s[0]), float(out.thrust_force_s[2]), pred
