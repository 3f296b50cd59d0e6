"""The closed-loop VLIP climb (paper section "Simulation Results and Discussion"): ``simulate``.

Frames and units: slope frame, x along the slope (m, up), y normal to it; SI units; the world
frame is the slope frame rotated by the slope angle about the lateral axis. The scenario, its
reference and COP rule are ``wair.sim.scenario``'s; the defaults reproduce the paper:

- Plant: the nonlinear VLIP of eq. 12 (the generated ``vlip_com_accel``) integrated by classical
  RK4 at ``plant_dt`` (1 kHz) with the force and the COP held over each MPC step, all the
  substeps of a step in one call of the generated ``vlip_com_accel_rk4`` (the arithmetic of
  ``rk4_step``, in C). If ``dt`` is not a multiple of ``plant_dt``, the step is split into
  ceil(dt / plant_dt) equal substeps (the summary reports the substep used).
- Controller: ``wair.control.mpc.Mpc`` at 1 / ``dt`` (100 Hz), horizon 5, mu = 0.5, slope 40 deg,
  10 s. The MPC does not see the slope: the VLIP's along-slope dynamics do not depend on it
  (eq. 12); the slope enters through the thrust only.
- Thrust: [F_x, F_y] from eq. 10 with yddot = 0 (``Vlip.thrust``) at each MPC sample, for the
  state of the sample and the force applied from it.
- Divergence: a state that has left the bounded region about the reference
  (``Scenario.diverged``) is logged and the run stops there, failed; a non-finite state is not
  logged (the run stops before it).

The log has one row per MPC step (``wair.sim.schema.LOG_COLUMNS``); the summary and its verdict
are ``wair.sim.summary.vlip_summary``'s. Files are written by ``wair.report``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..dynamics.vlip import Vlip
from .scenario import Scenario, cop_rule
from .schema import LOG_COLUMNS
from .summary import vlip_summary

__all__ = ["LOG_COLUMNS", "Run", "Scenario", "simulate"]


@dataclass
class Run:
    """A finished run: the scenario, the log (column name -> array, one row per MPC step), the
    summary (JSON-ready dict) and, with ``record_qp=True``, the QP of every step."""

    scenario: Scenario
    log: dict[str, np.ndarray]
    summary: dict
    qps: list | None = None

    def __iter__(self):
        """``log, summary = wair.simulate()``."""
        return iter((self.log, self.summary))


def simulate(
    scenario: Scenario | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
    record_qp: bool = False,
    **overrides,
) -> Run:
    """Run ``scenario`` (default: the paper's), with keyword overrides of its fields.

    ``progress(done, total)`` is called about a hundred times, in MPC steps. ``record_qp`` keeps
    each step's QP (``Mpc.qp()``) in ``Run.qps`` for reference solves and benchmarks.
    Raises ValueError on invalid inputs (before doing anything; a push too: the VLIP has no body);
    never on a run that fails: a failing QP is counted and falls back (see ``wair.control.mpc``),
    a diverged state stops the run, and the summary's verdict (``success``, ``failure``) says so.
    """
    if scenario is None:
        scenario = Scenario()
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario: expected a wair.Scenario or None, got {type(scenario).__name__}")
    if overrides:
        scenario = scenario.replace(**overrides)
    if any(scenario.push_force):
        raise ValueError(
            "push_force: the VLIP plant has no body to push; expected (0, 0, 0) (the HROM plants take it)"
        )
    wall0 = time.perf_counter()
    vlip = Vlip(scenario.husky_params())
    log, stop, qps = _closed_loop(scenario, vlip, progress, record_qp)
    wall = time.perf_counter() - wall0
    summary = vlip_summary(scenario, log, vlip.params, wall, scenario.dt / scenario.substeps, stop)
    return Run(scenario, log, summary, qps)


def _closed_loop(
    scenario: Scenario, vlip: Vlip, progress: Callable[[int, int], None] | None, record_qp: bool
) -> tuple[dict[str, np.ndarray], tuple[float, str] | None, list | None]:
    """The loop: (log, stop (time, why) or None, the QPs if recorded)."""
    ctrl = scenario.mpc(vlip)
    n, horizon, dt = scenario.steps, scenario.horizon, scenario.dt
    slope, stride = scenario.slope, scenario.stride
    nsub = scenario.substeps
    h, n_steps = np.array([dt / nsub]), np.array([float(nsub)])
    ref = scenario.reference_states()
    f = vlip.kernel("vlip_com_accel")  # the generated eq. 12, for the log
    plant = vlip.kernel("vlip_com_accel_rk4")  # the plant over one MPC step, in C
    thrust = vlip.kernel("vlip_thrust")
    p = vlip.parameter_vector
    num = np.empty((n, 11))  # t .. xddot of LOG_COLUMNS
    solve_us = np.empty(n)
    iterations = np.empty(n, dtype=int)
    relin = np.empty(n, dtype=int)
    status: list[str] = []
    fallback: list[str] = []
    qps = [] if record_qp else None
    state = np.empty(2)
    ucop = np.empty(1)
    x0, x1 = float(scenario.x0), scenario.initial_speed
    x_cop = x0 + 0.5 * stride
    stop = None
    rows = n
    every = max(1, n // 100)
    for k in range(n):
        x_cop = cop_rule(x0, x_cop, stride)
        why = scenario.diverged(x0, x1, ref[k, 0], ref[k, 1])
        state[0], state[1] = x0, x1
        res = ctrl.solve(state, ref[k + 1 : k + 1 + horizon], x_cop)
        u = res.u0
        if qps is not None:
            qps.append(ctrl.qp())
        ucop[0] = x_cop
        fx, fy = thrust(state, u, ucop, slope, p).tolist()
        xddot = f(state, u, ucop, p).item()
        num[k] = (k * dt, x0, x1, ref[k, 0], ref[k, 1], x_cop, u[0], u[1], fx, fy, xddot)
        solve_us[k] = res.solve_time_us
        iterations[k] = res.iterations
        relin[k] = res.relinearised
        status.append(res.status)
        fallback.append(res.fallback)
        if why:
            stop, rows = (k * dt, why), k + 1
            break
        try:
            x0, x1 = plant(state, u, ucop, h, n_steps, p).tolist()
        except ValueError:  # the generated code refuses a non-finite stage state
            x0 = math.nan
        if not (math.isfinite(x0) and math.isfinite(x1)):
            stop, rows = ((k + 1) * dt, "non-finite state"), k + 1
            break
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    if stop is not None and progress is not None:
        progress(n, n)
    log = {name: num[:rows, j] for j, name in enumerate(LOG_COLUMNS[:11])}
    log["solve_us"] = solve_us[:rows]
    log["iterations"] = iterations[:rows]
    log["status"] = np.array(status, dtype=object)
    log["fallback"] = np.array(fallback, dtype=object)
    log["relinearised"] = relin[:rows]
    return log, stop, qps
