"""Both controllers' closed loops on the MuJoCo plant (``wair.sim.mujoco_plant``): the VLIP stack
(``MujocoLoop``, the loop of ``wair.sim.hrom_loop.HromLoop``) and the HROM MPC
(``MujocoMpcLoop``, of ``wair.sim.hrom_mpc.MpcLoop``), and ``run_mujoco``.

The same scenario, gait, controllers, checks and log as on the HROM plant; only the plant step
and the state read differ: every MPC step the controller's foot forces (world) and fans' thrusts
are held over the ``scenario.substeps`` physics steps of the engine (the whole-body layer, the
fans' lag and the contacts act on every one), and the next step reads the chart state of the
engine's torso. The run starts, as on the HROM plant, at rest in the posture target with every
foot on the slope at its gait position, the fans spun up to their first command.

What differs in the log (``wair.sim.schema``): the leg columns (``phi_<leg>``, ``gamma_<leg>``,
``l_<leg>``, ``leg_margin_<leg>``) and the "leg_length" and "hip_angle" checks are the engine's
joints at the row's time, ``l`` the slide plus ``foot_radius`` (hip to the ground point, the
HROM's leg length for a leg normal to the slope); extra columns ``MUJOCO_COLUMNS``: each foot's
measured contact force on the robot ``mj_f_<leg>_x/y/z`` (N, slope frame, mean over the step,
0 in the air), each stance foot's slip since touch-down ``slip_<leg>`` (m, NaN in swing or before
touch-down, at the end of the step), ``mj_torque_use`` (the largest |requested joint torque| /
its limit of the stance legs in contact over the step; > 1: a motor clipped) and
``mj_thrust_sum`` (the sum of the fans' realised thrust magnitudes at the end of the step, N; the
commanded are ``thrust_<k>_norm``).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..control.hrom import HromSettings
from ..params import LEGS
from .hrom import HromRun
from .hrom_loop import HromLoop, drive, leg_margins
from .hrom_mpc import MpcLoop
from .mujoco_plant import MujocoPlant
from .scenario import Scenario
from .schema import LoopResult
from .sensor import Sensor
from .summary import HROM_CHECKS, hrom_summary

#: Columns the MuJoCo loops add to the HROM log (module docstring).
MUJOCO_COLUMNS = tuple(
    [f"mj_f_{leg}_{a}" for leg in LEGS for a in "xyz"] + [f"slip_{leg}" for leg in LEGS]
) + ("mj_torque_use", "mj_thrust_sum")

#: Columns of the loops' check flags (``HromLoop.flags``) of the legs' checks.
_LENGTH, _ANGLE = HROM_CHECKS.index("leg_length"), HROM_CHECKS.index("hip_angle")


class MujocoSteps:
    """The plant step and state read of a loop on the MuJoCo plant (a mixin before the loop)."""

    def _mujoco(self) -> None:
        """Make the engine; called at the end of the loop's ``__init__``."""
        s = self.scenario
        self.engine = MujocoPlant(self.params, s.slope, s.mu, s.dt / s.substeps, self.settings.emitter)
        self.mj_data = np.full((s.steps, len(MUJOCO_COLUMNS)), np.nan)
        self._started = False
        self._leg_cols = [self.cols.index(f"phi_{leg}") for leg in LEGS]
        self._margin_cols = [self.cols.index(f"leg_margin_{leg}") for leg in LEGS]

    def _integrate(self, t: float, out, push: np.ndarray | None = None) -> tuple[float, str] | None:
        """The engine over one MPC step under ``out``'s forces and the ``push`` (3, N, world, or
        None); (time, why) if the body is lost."""
        s, eng, t1 = self.scenario, self.engine, time.perf_counter()
        k = int(round(t / s.dt))
        if not self._started:
            x_com = (self.r_ws.T @ self.x[:3])[0]
            eng.reset(self.x, self.gait.foot_positions(x_com) @ self.r_ws.T)
            self._started = True
        self._engine_legs(k)
        a = out.allocation
        try:
            eng.step(self.lam, a.thrusts, a.frame, self.gait, s.dt, s.substeps, push)
        except ValueError as e:  # an unstable engine step, or leg kinematics out of its domain
            return t + s.dt, f"non-finite state ({e})"
        self.x = eng.state()
        norms = np.sqrt((eng.fans.thrust.reshape(4, 3) ** 2).sum(axis=1))
        self.mj_data[k] = np.concatenate(
            [(eng.contact_forces @ self.r_ws).ravel(), eng.slip, [eng.torque_use, norms.sum()]]
        )
        self.time["plant"] += time.perf_counter() - t1
        if not np.all(np.isfinite(self.x)):
            return t + s.dt, "non-finite state"
        return None

    def _engine_legs(self, k: int) -> None:
        """Row ``k``'s leg columns, margins and leg checks from the engine's joints."""
        p, row = self.params, self.data[k]
        legs = np.array(self.engine.data.qpos[7:19]).reshape(4, 3)
        legs[:, 2] += p.foot_radius
        margins = leg_margins(legs.ravel().tolist(), p.leg_length_min, p.leg_length_max, p.hip_angle_max)
        for i, c in enumerate(self._leg_cols):
            row[c : c + 3] = legs[i]
        row[self._margin_cols] = margins[:4]
        self.flags[k, _LENGTH], self.flags[k, _ANGLE] = margins[4] < 0.0, margins[5] < 0.0

    def result(self, rows: int, stop: tuple[float, str] | None, wall: float) -> LoopResult:
        res = super().result(rows, stop, wall)
        for j, name in enumerate(MUJOCO_COLUMNS):
            res.log[name] = self.mj_data[:rows, j]
        return res


class MujocoLoop(MujocoSteps, HromLoop):
    """The VLIP stack's closed loop on the MuJoCo plant (``model``, ``sensor``: ``HromLoop``'s)."""

    def __init__(
        self,
        scenario: Scenario,
        settings: HromSettings,
        model: Scenario | None = None,
        sensor: Sensor | None = None,
    ) -> None:
        super().__init__(scenario, settings, model, sensor)
        self._mujoco()


class MujocoMpcLoop(MujocoSteps, MpcLoop):
    """The HROM MPC's closed loop on the MuJoCo plant (``model``, ``sensor``: ``HromLoop``'s)."""

    def __init__(
        self,
        scenario: Scenario,
        settings: HromSettings,
        model: Scenario | None = None,
        sensor: Sensor | None = None,
    ) -> None:
        super().__init__(scenario, settings, model, sensor)
        self._mujoco()


def mujoco_loop(
    scenario: Scenario,
    settings: HromSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
    model: Scenario | None = None,
    sensor: Sensor | None = None,
) -> LoopResult:
    """The scenario's closed loop of ``settings.controller`` on the MuJoCo plant, as
    ``wair.sim.hrom.closed_loop`` runs it on the HROM plant (``progress(done, total)`` about a
    hundred times, in MPC steps); ``model``, ``sensor``: what the controller knows
    (``wair.sim.hrom_loop``'s module docstring; default: all of the world, exactly)."""
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: expected a wair.Scenario, got {type(scenario).__name__}")
    settings = HromSettings() if settings is None else settings
    loop = (MujocoMpcLoop if settings.controller == "hrom-mpc" else MujocoLoop)(
        scenario, settings, model, sensor
    )
    return drive(loop, progress)


def mujoco_summary(scenario: Scenario, settings: HromSettings, loop: LoopResult) -> dict:
    """``hrom_summary`` with ``"plant": "mujoco"`` and a "mujoco" block: the engine's model
    (leg mass, fan lag, limits, contact, step), the measured contact forces against the commanded
    (slope frame, stance rows with the foot down), the slip per stance (its value at the stance's
    last row), the joints' torque use and the fans' realised thrust."""
    params = scenario.husky_params()
    summary = hrom_summary(scenario, settings, loop, params) | {"plant": "mujoco"}
    log = loop.log
    errors, slips = [], []
    for leg in LEGS:
        down = (log[f"contact_{leg}"] > 0) & np.isfinite(log[f"slip_{leg}"])
        diff = np.column_stack([log[f"mj_f_{leg}_{a}"] - log[f"f_{leg}_{a}"] for a in "xyz"])
        errors.append(np.linalg.norm(diff, axis=1)[down])
        ends = down & ~np.append(down[1:], False)  # last row of each stance with the foot down
        slips.append(log[f"slip_{leg}"][ends])
    errors, slips = np.concatenate(errors), np.concatenate(slips)
    use = log["mj_torque_use"]
    summary["mujoco"] = {
        "model": {
            "leg_mass_kg": params.leg_mass,
            "fan_time_constant_s": params.fan_time_constant,
            "hip_torque_max_Nm": params.hip_torque_max,
            "leg_force_max_N": params.leg_force_max,
            "foot_radius_m": params.foot_radius,
            "contact_time_constant_s": params.contact_time_constant,
            "contact_impedance": params.contact_impedance,
            "timestep_s": scenario.dt / scenario.substeps,
        },
        "contact_force_error_N": _stats(errors),
        "slip_per_stance_m": _stats(slips) | {"stances": int(slips.size)},
        "torque_use_max": float(np.nanmax(use)) if np.isfinite(use).any() else None,
        "torque_clipped_steps": int(np.sum(use > 1.0)),
        "realised_thrust_sum_N": _stats(log["mj_thrust_sum"]),
    }
    return summary


def _stats(a: np.ndarray) -> dict:
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"mean": None, "max": None}
    return {"mean": float(a.mean()), "max": float(a.max())}


def run_mujoco(
    scenario: Scenario | None = None,
    settings: HromSettings | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> HromRun:
    """Run ``scenario`` (default the paper's) with ``settings.controller`` on the MuJoCo plant;
    an ``HromRun`` (no VLIP run beside it). Raises ValueError on invalid inputs before doing
    anything; never on a run that fails physically (the summary's verdict says what failed)."""
    scenario = Scenario() if scenario is None else scenario
    settings = HromSettings() if settings is None else settings
    loop = mujoco_loop(scenario, settings, progress)
    return HromRun(scenario, settings, loop.log, mujoco_summary(scenario, settings, loop), loop)
