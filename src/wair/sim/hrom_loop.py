"""The HROM closed loop's state, one MPC step at a time: ``HromLoop`` (the VLIP stack on the HROM
plant, ``wair.sim.hrom``'s module docstring) and what every controller's loop shares with it: the
log row, the checks, the plant step and the result (``wair.sim.hrom_mpc.MpcLoop`` subclasses it).

What the controller knows may differ from the world (a robustness study, ``wair.sim.montecarlo``):

- ``model``: the scenario the controller is designed for, its robot (``params``) and friction
  (``mu``); the plant, the push and every check are the run's ``scenario`` (the world as it is).
  A fan weaker than the model's gives no more than its own limit (``as_built``), and the feet's
  friction cones are checked at the world's mu. Default: the run's scenario (no difference).
- ``sensor`` (``wair.sim.sensor.Sensor``): the controller decides from the state the sensor
  reads, late and noisy; the plant integrates the true one. Default: none (the true state).

Without either the loop does exactly what it did before they existed, bit for bit.
"""

from __future__ import annotations

import gc
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace

import numpy as np

from ..control.contact import nan_max
from ..control.hrom import ControlStep, HromController, HromSettings
from ..dynamics.vlip import Vlip
from ..geometry import cone_margin, euler_zyx, rot_y, slope_rotation
from .gait import DiagonalGait
from .plant import HromPlant
from .scenario import Scenario, cop_rule
from .schema import LOG_COLUMNS, LoopResult, hrom_columns
from .sensor import Sensor
from .summary import FAN_ANGLE_TOL, HROM_CHECKS

#: The checks a loop flags per row (all but "divergence", which is the stop).
_FLAGGED = HROM_CHECKS[:-1]


def leg_margins(legs: list[float], length_min: float, length_max: float, angle_max: float) -> list[float]:
    """Margins to the leg limits of 12 floats [phi, gamma (rad), l (m)] per leg: the least margin
    of each leg (4), then the least length margin (m) and the least angle margin (rad) over the
    legs; < 0 is a violation. Floats: NumPy is slow on 4 x 3; and ``b if b < a else a``, which is
    ``min(a, b)`` to the object (NaN included), is cheaper than the call (``max`` likewise)."""
    per_leg, least_l, least_a = [], math.inf, math.inf
    for i in (0, 3, 6, 9):
        length, phi, gamma = legs[i + 2], abs(legs[i]), abs(legs[i + 1])
        short, long = length - length_min, length_max - length
        m_l = long if long < short else short
        m_a = angle_max - (gamma if gamma > phi else phi)
        per_leg.append(m_a if m_a < m_l else m_l)
        least_l = m_l if m_l < least_l else least_l
        least_a = m_a if m_a < least_a else least_a
    return [*per_leg, least_l, least_a]


def as_built(out: ControlStep, fan_limit: float, mu: float) -> ControlStep:
    """``out`` as the robot realises it: each fan's thrust (and its world force) scaled down to
    ``fan_limit`` (N) where the controller asked for more, and the feet's cone margins at the
    world's ``mu`` (``out`` itself when neither changes anything)."""
    a, d = out.allocation, out.distribution
    if a.norms.max() > fan_limit * (1.0 + 1e-9):  # beyond rounding (the allocation's own check)
        scale = np.minimum(1.0, fan_limit / np.maximum(a.norms, 1e-300))
        column = scale[:, None]
        a = replace(a, thrusts=a.thrusts * column, forces=a.forces * column, norms=a.norms * scale)
    margin = cone_margin(d.forces, mu)
    if not np.array_equal(margin, d.cone_margin):
        d = replace(d, cone_margin=margin)
    return (
        out if a is out.allocation and d is out.distribution else replace(out, allocation=a, distribution=d)
    )


def hrom_row(
    loop: HromLoop, out: ControlStep, s_pos: list, s_vel: list, feet_now, legs, margins, fans
) -> list:
    """The HROM's columns of ``loop``'s log row (``hrom_columns`` but the last two, the model's
    prediction and its error) under ``out``: ``s_pos``, ``s_vel`` the COM in S (3 floats each),
    ``feet_now`` (4, 3, world), ``legs`` and ``margins`` (``leg_margins``), ``fans`` the fans'
    (norms, angles) (4 floats each)."""
    d, a, x = out.distribution, out.allocation, loop.x.tolist()
    r_wb, omega = loop.plant.pose(loop.x)
    row = [*x[:3], *euler_zyx(r_wb).tolist(), *out.attitude_error.tolist(), out.pitch, *x[6:9]]
    row += [*omega.tolist(), s_pos[1], s_pos[2], s_vel[1], s_vel[2], loop.gait.pair_index]
    cone = [0.0, 0.0, 0.0, 0.0, math.nan] * 4
    forces, margin = d.forces.tolist(), d.cone_margin.tolist()
    for j, i in enumerate(loop.gait.stance):
        cone[5 * i : 5 * i + 5] = [1.0, *forces[j], margin[j]]
    row += [*cone, max(map(abs, d.residual.tolist())), d.iterations, d.solve_time_us]
    row += [*feet_now.ravel().tolist(), *legs, *margins[:4]]
    for force, norm, angle in zip(a.forces.tolist(), *fans, strict=True):
        row += [*force, norm, angle]
    row += [a.needed, float(a.saturated), max(map(abs, a.residual.tolist())), a.iterations, a.solve_time_us]
    return row + out.thrust_force_s.tolist() + out.wrench.tolist()


#: The RK4 steps of the VLIP's one-step prediction (``vlip_prediction``).
_ONE_STEP = np.array([1.0])


def vlip_prediction(loop: HromLoop, xv: np.ndarray, u0: np.ndarray, x_cop: float) -> float:
    """The VLIP's x one MPC step after ``xv`` with ``u0`` held: one RK4 step of dt of eq. 12, by the
    generated ``vlip_com_accel_rk4`` (with the input held it is linear with rate
    sqrt(lambda_y / (m y0)) ~ 1-3 rad/s, so one step of 10 ms has a relative error of about
    (rate h)^5 / 120 < 1e-10)."""
    p = loop.vlip.parameter_vector
    return float(loop.vlip_step(xv, u0, np.array([x_cop]), loop.dt_step, _ONE_STEP, p)[0])


class HromLoop:
    """The state of one closed loop of the VLIP stack on the HROM (``wair.sim.hrom.closed_loop``);
    ``model`` and ``sensor``: what the controller knows (module docstring)."""

    def __init__(
        self,
        scenario: Scenario,
        settings: HromSettings,
        model: Scenario | None = None,
        sensor: Sensor | None = None,
    ) -> None:
        self.scenario, self.settings, self.model = scenario, settings, scenario if model is None else model
        self.params = p = scenario.husky_params()  # the robot as built: the plant's and the checks'
        self.plant = HromPlant(p, scenario.slope, settings.emitter)
        self.model_params = q = p if model is None else model.husky_params()  # the controller's robot
        chart = self.plant.model if model is None else HromPlant(q, scenario.slope, settings.emitter).model
        self.world_limits = None if model is None else (p.thruster_max_thrust, scenario.mu)  # ``as_built``
        self.readings = None if sensor is None else sensor.readings()
        self.vlip = Vlip(q, settings.emitter)
        self.vlip_step = self.vlip.kernel("vlip_com_accel_rk4")
        self.mpc = self.model.mpc(self.vlip)
        self.ctrl = HromController(chart, q, scenario.slope, self.model.mu, settings, scenario.stride)
        self.ref = scenario.reference_states()
        self.r_ws = slope_rotation(scenario.slope)
        self.r_sw = self.r_ws.T  # (a view)
        self.dt_step = np.array([scenario.dt])  # of ``vlip_prediction``
        self._h, self._substeps = scenario.dt / scenario.substeps, scenario.substeps
        self._leg_limits = (p.leg_length_min, p.leg_length_max, p.hip_angle_max)
        self._fan_limits = (p.thruster_deflection + FAN_ANGLE_TOL, p.thruster_max_thrust * (1.0 + 1e-9))
        self.cols = list(LOG_COLUMNS) + hrom_columns()
        n = scenario.steps
        self.data = np.full((n, len(self.cols)), np.nan)
        self.flags = np.zeros((n, len(_FLAGGED)), dtype=bool)
        self.status: list[str] = []
        self.fallback: list[str] = []
        self.lam = np.zeros(12)
        self.time = {"mpc": 0.0, "controller": 0.0, "plant": 0.0}
        x_com0 = float(scenario.x0)
        self.x_cop = x_com0 + 0.5 * scenario.stride
        self.gait = DiagonalGait(q, self.x_cop, scenario.stride, settings.swing_height)
        self.p_start = self.r_ws @ [x_com0, 0.0, p.vlip_height]
        self.v_start = self.r_ws @ [scenario.initial_speed, 0.0, 0.0]
        self.x = self.plant.state(self.p_start, self.r_ws, self.v_start, np.zeros(3))

    def step(self, k: int) -> tuple[float, str] | None:
        """MPC step ``k``: control, log row, checks, plant; returns (time, why) if the run stops."""
        s, r_sw = self.scenario, self.r_sw
        s_pos, s_vel = r_sw @ self.x[:3], r_sw @ self.x[6:9]  # m, m/s
        xv = np.array([s_pos[0], s_vel[0]])
        seen = self.x if self.readings is None else self.readings.observe(self.x)  # the controller's
        xv_seen = xv if seen is self.x else np.array([(r_sw @ seen[:3])[0], (r_sw @ seen[6:9])[0]])
        self.x_cop = cop_rule(xv_seen[0], self.x_cop, s.stride)
        res, xdd, out = self.decide(k, xv_seen, seen)
        out = out if self.world_limits is None else as_built(out, *self.world_limits)
        return self._finish(k, xv, s_pos, s_vel, res, xdd, out)

    def decide(self, k: int, xv: np.ndarray, x: np.ndarray):
        """(the VLIP MPC's result, its xddot (m/s^2), the ``ControlStep``) of step ``k`` from the
        state ``x`` the controller sees (``xv``: its COM along the slope, m, m/s)."""
        s, clock = self.scenario, time.perf_counter
        self.gait.update(self.x_cop, self.ctrl.pitch)
        t1 = clock()
        res = self.mpc.solve(xv, self.ref[k + 1 : k + 1 + s.horizon], self.x_cop)
        self.time["mpc"] += clock() - t1
        u0 = res.u0
        xdd = float(self.vlip.com_accel(xv, u0, self.x_cop))
        p_b, pdot = x[:3], x[6:9]
        if k == 0:
            x = self._start(p_b, pdot, u0, xdd)
            x = x if self.readings is None else self.readings.restart(x)  # the sensor starts there
        r_wb, omega = self.plant.pose(x)
        t1 = clock()
        out = self.ctrl.step(x[:6], p_b, pdot, r_wb, omega, u0, self.x_cop, xdd, self.gait.stance_feet, s.dt)
        self.time["controller"] += clock() - t1
        return res, xdd, out

    def _finish(self, k: int, xv: np.ndarray, s_pos, s_vel, res, xdd: float, out) -> tuple[float, str] | None:
        """Log row ``k``, its checks and the plant under ``out``; ``s_pos``, ``s_vel``: the COM in S."""
        s, settings, x, p = self.scenario, self.settings, self.x, self.params
        t = k * s.dt
        a, stance = out.allocation, self.gait.stance
        lam, forces = [0.0] * 12, out.foot_forces.tolist()
        for j, i in enumerate(stance):
            lam[3 * i : 3 * i + 3] = forces[j]
        self.lam[:] = lam
        x0, x1 = xv.tolist()
        feet_now = self.gait.foot_positions(x0) @ self.r_sw  # stance on footholds, swing on its path
        legs = self.plant.leg_values(x, feet_now)
        margins = leg_margins(legs, *self._leg_limits)
        norms, angles, s_pos, s_vel = a.norms.tolist(), a.angles.tolist(), s_pos.tolist(), s_vel.tolist()
        ref = self.ref[k].tolist()
        hrom = hrom_row(self, out, s_pos, s_vel, feet_now, legs, margins, (norms, angles))
        self._log(k, t, xv, ref, res, xdd, out, hrom)
        att = math.sqrt(float(out.attitude_error @ out.attitude_error))
        offset = max(abs(s_pos[1]), abs(s_pos[2] - p.vlip_height))
        self.flags[k] = (
            res.status != "solved",
            not out.distribution.feasible,
            a.saturated,
            nan_max(angles) > self._fan_limits[0] or nan_max(norms) > self._fan_limits[1],
            margins[4] < 0.0,
            margins[5] < 0.0,
            att > settings.attitude_bound,
            abs(x0 - ref[0]) > s.tracking_bound or offset > settings.offset_bound,
        )
        why = s.diverged(x0, x1, ref[0], ref[1])
        if att > settings.divergence_attitude:
            limit = math.degrees(settings.divergence_attitude)
            why = f"attitude error {math.degrees(att):.1f} deg beyond {limit:g} deg"
        elif offset > settings.divergence_offset:
            why = f"COM {offset:.3g} m off the VLIP's plane, beyond {settings.divergence_offset:g} m"
        if why:
            return t, why
        push = s.push(k)
        return self._integrate(t, out, None if push is None else self.r_ws @ push)

    def model_columns(self, xv: np.ndarray, res, out) -> tuple[float, float, float]:
        """(F_x, F_y, model_pred_x) of the log: eq. 10's thrust and the VLIP's one-step prediction."""
        fx, fy = self.vlip.thrust(xv, res.u0, self.x_cop, self.scenario.slope).tolist()
        return fx, fy, vlip_prediction(self, xv, res.u0, self.x_cop)

    def _start(self, p_b: np.ndarray, pdot: np.ndarray, u0: np.ndarray, xdd: float) -> np.ndarray:
        """Start at rest in the posture target, on footholds for that posture; the new state."""
        s, p = self.scenario, self.model_params
        for _ in range(2):
            feet = self.gait.feet[list(self.gait.stance)]
            pitch0 = self.ctrl.start(p_b, pdot, u0, self.x_cop, xdd, feet)
            self.gait = DiagonalGait(p, self.x_cop, s.stride, self.settings.swing_height, pitch0)
        self.x = self.plant.state(self.p_start, self.r_ws @ rot_y(self.ctrl.pitch), self.v_start, np.zeros(3))
        return self.x

    def _integrate(self, t: float, out, push: np.ndarray | None = None) -> tuple[float, str] | None:
        """The plant over one MPC step under ``out``'s forces and the ``push`` (3, N, world, or
        None); (time, why) if the state is lost."""
        s, t1, g, a = self.scenario, time.perf_counter(), self.gait, out.allocation
        feet = g.in_world(self.r_ws)[0]
        try:
            self.x = self.plant.integrate(
                self.x, a.thrusts.ravel(), self.lam, feet, g.stance, self._h, self._substeps, a.frame, push
            )
        except ValueError as e:  # the generated code refuses a non-finite state
            return t + s.dt, f"non-finite state ({e})"
        self.time["plant"] += time.perf_counter() - t1
        if not all(map(math.isfinite, self.x.tolist())):
            return t + s.dt, "non-finite state"
        return None

    def _log(self, k: int, t: float, xv: np.ndarray, ref: list, res, xdd: float, out, hrom: list) -> None:
        """Row ``k`` of the log: the VLIP run's columns, then the HROM's (``hrom``, ``hrom_row``);
        ``ref``: the reference at the row (2 floats)."""
        fx, fy, pred = self.model_columns(xv, res, out)
        (x, xdot), (u_x, u_y), (x_ref, xdot_ref) = xv.tolist(), res.u0.tolist(), ref
        row = [t, x, xdot, x_ref, xdot_ref, self.x_cop, u_x, u_y, fx, fy, xdd, res.solve_time_us]
        row += [res.iterations, math.nan, math.nan, res.relinearised]  # status, fallback: text
        row += [*hrom, pred, math.nan]
        self.data[k] = row
        self.status.append(res.status)
        self.fallback.append(res.fallback)
        if k > 0:
            self.data[k - 1, -1] = xv[0] - self.data[k - 1, -2]

    def result(self, rows: int, stop: tuple[float, str] | None, wall: float) -> LoopResult:
        data = self.data[:rows]
        log = {c: data[:, i] for i, c in enumerate(self.cols)}
        log["status"] = np.array(self.status[:rows], dtype=object)
        log["fallback"] = np.array(self.fallback[:rows], dtype=object)
        log["iterations"] = log["iterations"].astype(int)
        log["relinearised"] = log["relinearised"].astype(int)
        flags = {name: self.flags[:rows, j] for j, name in enumerate(_FLAGGED)}
        timings = dict(self.time) | {"other": wall - sum(self.time.values())}
        return LoopResult(log, flags, stop, self.gait.steps, wall, timings)


@contextmanager
def collector_paused() -> Iterator[None]:
    """Python's cyclic garbage collector off over a loop's steps (its progress callbacks too), and
    back as it was after, however they end. A step creates no reference cycles
    (``tests/test_hrom_sim.py`` holds that): its objects go by reference counting, and the
    collector's full passes over every object of the process find nothing to collect (measured:
    up to 90 ms of a 160 ms run when they fall in it, with what a command-line run has loaded)."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def drive(loop: HromLoop, progress: Callable[[int, int], None] | None = None) -> LoopResult:
    """Run ``loop`` (any subclass of ``HromLoop``) over its scenario's MPC steps until the end or
    a stop; ``progress(done, total)`` about a hundred times, in MPC steps. The loop's result."""
    t_wall, n = time.perf_counter(), loop.scenario.steps
    every, stop, rows = max(1, n // 100), None, n
    with collector_paused():
        for k in range(n):
            stop = loop.step(k)
            if stop is not None:
                rows = k + 1
                break
            if progress is not None and (k % every == 0 or k == n - 1):
                progress(k + 1, n)
    if stop is not None and progress is not None:
        progress(n, n)
    return loop.result(rows, stop, time.perf_counter() - t_wall)
