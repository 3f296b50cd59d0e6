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

from ..control import _mpc
from ..control.mpc import Mpc
from ..dynamics.vlip import Vlip
from . import _loop
from .scenario import SPEED_ERROR_MAX, Scenario, cop_rule
from .schema import LOG_COLUMNS
from .summary import vlip_summary

__all__ = ["LOG_COLUMNS", "LOOPS", "Run", "Scenario", "simulate"]

#: The loops ``simulate`` runs: in C, or here (the reference).
LOOPS = ("compiled", "python")
#: The compiled loop's steps between returns to Python (where a signal, Ctrl-C, is handled).
CHUNK = 1000
#: The rules the compiled loop has in C, as this module found them (``_compiles``).
_SOLVE, _DIVERGED = Mpc.solve, Scenario.diverged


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
    loop: str = "compiled",
    **overrides,
) -> Run:
    """Run ``scenario`` (default: the paper's), with keyword overrides of its fields.

    ``progress(done, total)`` is called about a hundred times, in MPC steps. ``record_qp`` keeps
    each step's QP (``Mpc.qp()``) in ``Run.qps`` for reference solves and benchmarks. ``loop``:
    "compiled" runs the loop in C (``wair.sim._loop``) when no QP is recorded and the loop in C
    runs what the reference would (``_compiles``: the compiled MPC over the scenario's horizon,
    neither it nor the divergence rule a subclass's, patched or wrapped), else the loop here, in
    Python ("python", the reference; the same log, bit for bit, but for the MPC's solve times).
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
    if loop not in LOOPS:
        raise ValueError(f"loop: expected one of {LOOPS}, got {loop!r}")
    wall0 = time.perf_counter()
    vlip = Vlip(scenario.husky_params())
    ctrl = scenario.mpc(vlip)
    if loop == "compiled" and not record_qp and _compiles(scenario, ctrl):
        log, stop, qps = (*_compiled_loop(scenario, vlip, ctrl, progress), None)
    else:
        log, stop, qps = _closed_loop(scenario, vlip, ctrl, progress, record_qp)
    wall = time.perf_counter() - wall0
    summary = vlip_summary(scenario, log, vlip.params, wall, scenario.dt / scenario.substeps, stop)
    return Run(scenario, log, summary, qps)


def _closed_loop(
    scenario: Scenario, vlip: Vlip, ctrl: Mpc, progress: Callable[[int, int], None] | None, record_qp: bool
) -> tuple[dict[str, np.ndarray], tuple[float, str] | None, list | None]:
    """The loop (the reference): (log, stop (time, why) or None, the QPs if recorded)."""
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


def _compiles(scenario: Scenario, ctrl: Mpc) -> bool:
    """Whether the compiled loop runs what the reference would: the compiled MPC step of an
    ``Mpc`` itself over the scenario's horizon (else the reference refuses the references' window),
    and the ``Scenario``'s own divergence rule: a subclass's, a patched one or a wrapped ``solve``
    is Python's to run."""
    return (
        type(ctrl) is Mpc
        and Mpc.solve is _SOLVE
        and "solve" not in vars(ctrl)
        and ctrl.compiled is not None
        and ctrl.horizon == scenario.horizon
        and type(scenario).diverged is _DIVERGED
    )


def _compiled_loop(
    scenario: Scenario, vlip: Vlip, ctrl: Mpc, progress: Callable[[int, int], None] | None
) -> tuple[dict[str, np.ndarray], tuple[float, str] | None]:
    """The loop of ``_closed_loop`` in C (``wair.sim._loop``): (log, stop (time, why) or None).
    Python answers the MPC step's requests (a model, an exact solve) and reports the progress
    after the same steps as the reference."""
    n, nsub = scenario.steps, scenario.substeps
    kernels = [vlip.kernel(name).capsule for name in ("vlip_com_accel", "vlip_thrust", "vlip_com_accel_rk4")]
    run = _loop.VlipLoop(
        ctrl.compiled.core, *kernels, vlip.parameter_vector, scenario.reference_states(), n,
        scenario.horizon, scenario.dt, scenario.dt / nsub, float(nsub), scenario.slope, scenario.stride,
        scenario.divergence_bound, SPEED_ERROR_MAX, float(scenario.x0), scenario.initial_speed,
    )  # fmt: skip
    # Back to Python at the reference's progress reports, and at least every CHUNK steps (Ctrl-C).
    reports = {*range(1, n + 1, max(1, n // 100)), n} if progress is not None else set()
    for mark in sorted(reports | {*range(CHUNK, n, CHUNK), n}):
        if _advance(ctrl, run, mark) == _loop.STOP:
            break
        if mark in reports:
            progress(mark, n)
    ctrl.compiled.sync(run)
    log, stop = _compiled_log(scenario, run)
    if stop is not None and progress is not None:
        progress(n, n)
    return log, stop


def _advance(ctrl: Mpc, run: _loop.VlipLoop, until: int) -> int:
    """Run the compiled loop ``run`` up to step ``until``, answering its MPC step's requests; the
    outcome (``_loop.PAUSED``, ``END`` or ``STOP``)."""
    outcome = run.run(until)
    while outcome in (_loop.NEED_MODEL, _loop.NEED_RESCUE):
        request = _mpc.NEED_MODEL if outcome == _loop.NEED_MODEL else _mpc.NEED_RESCUE
        answer = ctrl.compiled.serve(request, run)
        if answer is not None and run.resume(*answer) == _loop.STOP:  # the rescued step finished
            return _loop.STOP
        outcome = run.run(until)
    return outcome


def _compiled_log(scenario: Scenario, run: _loop.VlipLoop) -> tuple[dict[str, np.ndarray], tuple | None]:
    """The log and the stop of a finished compiled loop, as ``_closed_loop`` gives them."""
    rows, code, stop_time = run.state()
    num, solve_us, iterations, relin, status, fallback = run.log()
    log = {name: num[:rows, j] for j, name in enumerate(LOG_COLUMNS[:11])}
    log["solve_us"] = solve_us[:rows]
    log["iterations"] = iterations[:rows]
    log["status"] = np.array(_loop.STATUS_NAMES, dtype=object)[status[:rows]]
    log["fallback"] = np.array(_loop.FALLBACK_NAMES, dtype=object)[fallback[:rows]]
    log["relinearised"] = relin[:rows]
    stop = None
    if code == _loop.STOP_DIVERGED:
        x, xdot, x_ref, xdot_ref = num[rows - 1, 1:5].tolist()
        stop = (stop_time, scenario.diverged(x, xdot, x_ref, xdot_ref))
    elif code == _loop.STOP_NOT_FINITE:
        stop = (stop_time, "non-finite state")
    return log, stop
