"""Closed-loop VLIP climb (paper section "Simulation Results and Discussion").

Frames and units: slope frame, x along the slope (m, up), y normal to it; SI units; the world
frame is the slope frame rotated by the slope angle alpha about the lateral axis.

The scenario (all in :class:`Scenario`, the defaults reproduce the paper):

- Plant: the nonlinear VLIP of eq. 12 through the generated ``state_derivative``, integrated
  by classical RK4 at ``plant_dt`` (1 kHz) with the force and the COP held over each MPC step.
  If ``dt`` is not a multiple of ``plant_dt``, the step is split into ceil(dt / plant_dt)
  equal substeps (the summary reports the substep used).
- Controller: :class:`wair.mpc.Mpc` at 1 / ``dt`` (100 Hz), horizon 5, mu = 0.5, slope 40 deg,
  10 s. The MPC does not see the slope: the VLIP's along-slope dynamics do not depend on it
  (eq. 12); the slope enters through the thrust only.
- Reference: along the slope from the initial COM position, at ``v_initial`` (0.2 m/s) until
  ``t_step`` (5 s), then at ``v_final`` (0.4 m/s); the position is continuous, the velocity
  steps. The robot starts on the reference (``x0`` = 0 m, ``xdot0`` = ``v_initial``). The MPC
  sees the reference states at the next ``horizon`` sample times (so it previews the step).
- COP rule (fixed footholds): the COP is the midpoint of the stance pair of footholds, hind
  and front ``foot_spacing`` apart. At each MPC step, before solving, whenever the COM is more
  than half a ``stride`` ahead of the COP, both footholds step forward by one stride (and back
  by one if the COM is more than half a stride behind). The first COP is half a stride ahead of
  the start, so the COM swings from -s/2 to +s/2 about every COP: symmetric about it.
- Thrust: [F_x, F_y] from eq. 10 with yddot = 0 (``Vlip.thrust``) at each MPC sample, for the
  state of the sample and the force applied from it.

The log has one row per MPC step, the state at the sample, the force applied over the next
``dt``, the thrust and the solver's figures (see ``LOG_COLUMNS``). The summary is plain JSON.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from ..control import mpc as _mpc
from ..dynamics.vlip import DISCRETISATIONS, Vlip
from ..params import HuskyParams

#: Columns of the log, in order; units: s, m, m/s, m/s^2, N, us.
LOG_COLUMNS = (
    "t", "x", "xdot", "x_ref", "xdot_ref", "x_cop", "lambda_x", "lambda_y", "F_x", "F_y", "xddot",
    "solve_us", "iterations", "status", "fallback", "relinearised",
)  # fmt: skip
_TEXT_COLUMNS = ("status", "fallback")
#: Force tolerance of the constraint checks of the summary, N.
CHECK_TOL = 1e-6


@dataclass
class Scenario:
    """Inputs of one run. Angles in degrees, SI units otherwise; see the module docstring."""

    slope_deg: float = 40.0
    mu: float = 0.5
    horizon: int = 5
    dt: float = 0.01  # s, MPC period and prediction step
    duration: float = 10.0  # s
    discretisation: str = "euler"
    plant_dt: float = 0.001  # s, RK4 step of the plant
    # Reference along the slope.
    v_initial: float = 0.2  # m/s
    v_final: float = 0.4  # m/s
    t_step: float = 5.0  # s
    x0: float = 0.0  # m, initial COM position (the reference starts here)
    xdot0: float | None = None  # m/s, initial COM velocity; None: v_initial
    # Footholds and COP.
    stride: float = 0.2  # m
    foot_spacing: float = 0.3  # m, hind to front foothold (figures only)
    # Forces and weights of the MPC (wair.mpc defaults).
    lambda_min: float = _mpc.LAMBDA_MIN
    lambda_x_max: float = _mpc.LAMBDA_X_MAX
    lambda_y_max: float = _mpc.LAMBDA_Y_MAX
    q_position: float = _mpc.Q_POSITION
    q_velocity: float = _mpc.Q_VELOCITY
    r_lambda_x: float = _mpc.R_LAMBDA_X
    r_lambda_y: float = _mpc.R_LAMBDA_Y
    relinearise_dlambda: float = _mpc.RELINEARISE_DLAMBDA
    linearise_about: str = "cop"
    qp_form: str = "dense"
    params: dict = field(default_factory=dict)  # HuskyParams overrides, e.g. {"mass": 9.0}

    def validate(self) -> Scenario:
        """Raise ValueError with a clear message on an input that cannot run; return self."""

        def real(name, low=None, high=None, low_open=False, allow_none=False):
            value = getattr(self, name)
            if value is None and allow_none:
                return
            ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
            if not ok or not math.isfinite(value):
                raise ValueError(f"{name}: expected a finite number, got {value!r}")
            if low is not None and (value <= low if low_open else value < low):
                raise ValueError(f"{name}: expected a value {'>' if low_open else '>='} {low}, got {value!r}")
            if high is not None and value > high:
                raise ValueError(f"{name}: expected a value <= {high}, got {value!r}")

        real("slope_deg", 0.0, 90.0)
        real("mu", 0.0, low_open=True)
        if (
            isinstance(self.horizon, bool)
            or not isinstance(self.horizon, int | np.integer)
            or self.horizon < 1
        ):
            raise ValueError(f"horizon: expected an integer >= 1, got {self.horizon!r}")
        if self.horizon > _mpc.MAX_HORIZON:
            raise ValueError(f"horizon: expected at most {_mpc.MAX_HORIZON} steps, got {self.horizon}")
        real("dt", 0.0, low_open=True)
        real("duration", 0.0, low_open=True)
        if self.duration < self.dt * (1 - 1e-9):
            raise ValueError(
                f"duration: expected at least one MPC step dt = {self.dt} s, got {self.duration} s"
            )
        if self.duration / self.dt > 1e7:
            raise ValueError(f"duration: {self.duration} s is more than 1e7 MPC steps of {self.dt} s")
        if self.discretisation not in DISCRETISATIONS:
            raise ValueError(
                f"discretisation: expected one of {DISCRETISATIONS}, got {self.discretisation!r}"
            )
        real("plant_dt", 0.0, low_open=True)
        if self.plant_dt > self.dt:
            raise ValueError(
                f"dt: expected at least the plant step plant_dt = {self.plant_dt} s, got {self.dt} s"
            )
        if self.dt / self.plant_dt > 1e4:
            raise ValueError(f"plant_dt: more than 1e4 plant steps per MPC step ({self.plant_dt} s)")
        for name in ("v_initial", "v_final", "x0"):
            real(name)
        real("xdot0", allow_none=True)
        real("t_step", 0.0)
        real("stride", 0.0, low_open=True)
        real("foot_spacing", 0.0)
        for name in ("lambda_min", "lambda_x_max", "lambda_y_max"):
            real(name, 0.0)
        for name in ("q_position", "q_velocity", "r_lambda_x", "r_lambda_y"):
            real(name, 0.0, low_open=True)
        if not (isinstance(self.relinearise_dlambda, int | float) and self.relinearise_dlambda >= 0):
            raise ValueError(f"relinearise_dlambda: expected a number >= 0, got {self.relinearise_dlambda!r}")
        if self.linearise_about not in _mpc.LINEARISE_ABOUT:
            raise ValueError(
                f"linearise_about: expected one of {_mpc.LINEARISE_ABOUT}, got {self.linearise_about!r}"
            )
        if self.qp_form not in _mpc.QP_FORMS:
            raise ValueError(f"qp_form: expected one of {_mpc.QP_FORMS}, got {self.qp_form!r}")
        if not isinstance(self.params, dict):
            raise ValueError(
                f"params: expected a dict of HuskyParams overrides, got {type(self.params).__name__}"
            )
        self.husky_params()  # raises ValueError on a bad override
        return self

    # ------------------------------------------------------------------ derived quantities
    def husky_params(self) -> HuskyParams:
        names = {f.name for f in fields(HuskyParams)}
        unknown = sorted(set(self.params) - names)
        if unknown:
            raise ValueError(f"params: unknown HuskyParams field(s) {unknown}")
        return HuskyParams(**self.params)

    @property
    def steps(self) -> int:
        """Number of MPC steps."""
        return max(1, int(math.floor(self.duration / self.dt + 1e-9)))

    @property
    def substeps(self) -> int:
        """RK4 steps of the plant per MPC step."""
        return max(1, int(math.ceil(self.dt / self.plant_dt - 1e-9)))

    def reference(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Reference position (m) and velocity (m/s) along the slope at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        before = t < self.t_step
        x = np.where(
            before,
            self.x0 + self.v_initial * t,
            self.x0 + self.v_initial * self.t_step + self.v_final * (t - self.t_step),
        )
        return x, np.where(before, self.v_initial, self.v_final)

    def reference_window(self, k: int) -> np.ndarray:
        """The reference states the MPC sees at step ``k``: samples k+1 .. k+horizon, (horizon, 2)."""
        return np.column_stack(self.reference(self.dt * np.arange(k + 1, k + 1 + self.horizon)))

    def mpc(self, vlip: Vlip) -> _mpc.Mpc:
        """The controller of this scenario."""
        return _mpc.Mpc(
            vlip, self.horizon, self.dt, self.mu, discretisation=self.discretisation,
            lambda_min=self.lambda_min, lambda_x_max=self.lambda_x_max, lambda_y_max=self.lambda_y_max,
            q_position=self.q_position, q_velocity=self.q_velocity, r_lambda_x=self.r_lambda_x,
            r_lambda_y=self.r_lambda_y, relinearise_dlambda=self.relinearise_dlambda,
            linearise_about=self.linearise_about, qp_form=self.qp_form,
        )  # fmt: skip

    def to_dict(self) -> dict:
        d = asdict(self)
        d["xdot0"] = self.v_initial if self.xdot0 is None else self.xdot0
        return d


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

    def write_log(self, path: str | Path) -> Path:
        """Write the log as CSV (header row of ``LOG_COLUMNS``, full float precision)."""
        return write_csv(self.log, LOG_COLUMNS, path)

    def write_summary(self, path: str | Path) -> Path:
        """Write the summary as JSON (no NaN: a value that does not apply is null)."""
        return write_json(self.summary, path)


def write_csv(log: dict[str, np.ndarray], columns, path: str | Path) -> Path:
    """Write the ``columns`` of ``log`` as CSV: a header row, then one row per entry, floats in
    full precision, integers and booleans as integers, text as is ("nan" where no value)."""
    path = Path(path)
    with path.open("w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(columns) + "\n")
        for row in zip(*(log[c] for c in columns), strict=True):
            f.write(",".join(_csv_cell(v) for v in row) + "\n")
    return path


def write_json(data: dict, path: str | Path) -> Path:
    """Write ``data`` as indented JSON; NaN and inf are refused."""
    import json

    path = Path(path)
    path.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return path


def _csv_cell(v) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, bool | np.bool_):
        return str(int(v))
    if isinstance(v, int | np.integer):
        return str(int(v))
    return repr(float(v))


def read_log(path: str | Path) -> dict[str, np.ndarray]:
    """Read a ``log.csv`` written by :meth:`Run.write_log` back into column arrays."""
    import csv

    with Path(path).open(encoding="utf-8", newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for j, name in enumerate(header):
        values = [r[j] for r in body]
        if name in _TEXT_COLUMNS:
            out[name] = np.array(values, dtype=object)
        elif name in ("iterations", "relinearised"):
            out[name] = np.array(values, dtype=int)
        else:
            out[name] = np.array(values, dtype=float)
    return out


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
    Raises ValueError on invalid inputs (before doing anything); never on a failing QP, which is
    counted, falls back (see :mod:`wair.mpc`) and is reported in the log and the summary.
    """
    if scenario is None:
        scenario = Scenario()
    if overrides:
        names = {f.name for f in fields(Scenario)}
        unknown = sorted(set(overrides) - names)
        if unknown:
            raise ValueError(f"simulate: unknown scenario field(s) {unknown}")
        scenario = Scenario(**(asdict(scenario) | overrides))
    scenario.validate()
    wall0 = time.perf_counter()

    vlip = Vlip(scenario.husky_params())
    ctrl = scenario.mpc(vlip)
    n, horizon, dt = scenario.steps, scenario.horizon, scenario.dt
    alpha = math.radians(scenario.slope_deg)
    nsub = scenario.substeps
    h = dt / nsub
    hh, h6 = 0.5 * h, h / 6.0
    stride = scenario.stride
    half = 0.5 * stride
    # Reference at every sample time, k = 0 .. n + horizon.
    t_all = dt * np.arange(n + horizon + 1)
    xr_all, vr_all = scenario.reference(t_all)
    ref = np.column_stack([xr_all, vr_all])

    f = vlip.kernel("vlip_state_derivative")  # the generated eq. 12, called directly per RK4 stage
    thrust = vlip.kernel("vlip_thrust")
    p = vlip.parameter_vector
    num = np.empty((n, 11))  # t .. xddot of LOG_COLUMNS
    solve_us = np.empty(n)
    iterations = np.empty(n, dtype=int)
    relin = np.empty(n, dtype=int)
    status: list[str] = []
    fallback: list[str] = []
    qps = [] if record_qp else None

    x0 = float(scenario.x0)
    x1 = float(scenario.v_initial if scenario.xdot0 is None else scenario.xdot0)
    x_cop = x0 + half
    state = np.empty(2)
    ucop = np.empty(1)
    every = max(1, n // 100)
    for k in range(n):
        # COP rule: keep the COM within half a stride of the COP (footholds step by a stride).
        while x0 - x_cop > half:
            x_cop += stride
        while x_cop - x0 > half * (1 + 1e-9) + 1e-12:
            x_cop -= stride
        state[0], state[1] = x0, x1
        res = ctrl.solve(state, ref[k + 1 : k + 1 + horizon], x_cop)
        u = res.u0
        if qps is not None:
            qps.append(ctrl.qp())
        ucop[0] = x_cop
        fx, fy = thrust(state, u, ucop, alpha, p).tolist()
        d0, a0 = f(state, u, ucop, p).tolist()
        num[k] = (k * dt, x0, x1, ref[k, 0], ref[k, 1], x_cop, u[0], u[1], fx, fy, a0)
        solve_us[k] = res.solve_time_us
        iterations[k] = res.iterations
        relin[k] = res.relinearised
        status.append(res.status)
        fallback.append(res.fallback)
        # Plant: RK4 of eq. 12 with u and x_cop held; the first stage is the sample's derivative.
        for j in range(nsub):
            if j:
                state[0], state[1] = x0, x1
                d0, a0 = f(state, u, ucop, p).tolist()
            state[0], state[1] = x0 + hh * d0, x1 + hh * a0
            d1, a1 = f(state, u, ucop, p).tolist()
            state[0], state[1] = x0 + hh * d1, x1 + hh * a1
            d2, a2 = f(state, u, ucop, p).tolist()
            state[0], state[1] = x0 + h * d2, x1 + h * a2
            d3, a3 = f(state, u, ucop, p).tolist()
            x0 += h6 * (d0 + 2.0 * (d1 + d2) + d3)
            x1 += h6 * (a0 + 2.0 * (a1 + a2) + a3)
        if not (math.isfinite(x0) and math.isfinite(x1)):
            # Cannot happen with finite bounded forces; stop rather than log NaN if it does.
            raise FloatingPointError(f"simulate: the plant state became non-finite at t = {k * dt:.3f} s")
        if progress is not None and (k % every == 0 or k == n - 1):
            progress(k + 1, n)
    wall = time.perf_counter() - wall0

    log = {name: num[:, j] for j, name in enumerate(LOG_COLUMNS[:11])}
    log["solve_us"] = solve_us
    log["iterations"] = iterations
    log["status"] = np.array(status, dtype=object)
    log["fallback"] = np.array(fallback, dtype=object)
    log["relinearised"] = relin
    summary = summarise(scenario, log, vlip.params, wall_time_s=wall, substep_s=h)
    return Run(scenario, log, summary, qps)


def stats(a: np.ndarray) -> dict:
    """Mean, median, p99 and max of the finite entries of ``a`` (None for each if there are none)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return {"mean": None, "median": None, "p99": None, "max": None}
    return {
        "mean": float(a.mean()),
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def settling_time(t: np.ndarray, err: np.ndarray, t_from: float, band: float) -> float | None:
    """Time after ``t_from`` from which |err| stays within ``band`` to the end (None: never)."""
    after = t >= t_from - 1e-12
    if not after.any():
        return None
    ta, ea = t[after], np.abs(err[after])
    out = np.nonzero(ea > band)[0]
    if len(out) == 0:
        return 0.0
    if out[-1] == len(ea) - 1:
        return None
    return float(ta[out[-1] + 1] - t_from)


def summarise(
    scenario: Scenario, log: dict, params: HuskyParams, wall_time_s: float, substep_s: float
) -> dict:
    """The summary of a run (JSON-ready; see the module docstring of :mod:`wair.cli`)."""
    t = log["t"]
    ex = log["x"] - log["x_ref"]
    ev = log["xdot"] - log["xdot_ref"]
    lx, ly = log["lambda_x"], log["lambda_y"]
    fx, fy = log["F_x"], log["F_y"]
    status = log["status"]
    failures = status != "solved"
    kinds, counts = np.unique(status[failures].astype(str), return_counts=True)
    fb = log["fallback"].astype(str)
    ratio = np.abs(lx) / np.maximum(ly, 1e-300)
    margin = scenario.mu * ly - np.abs(lx)
    f_total = np.hypot(fx, fy)
    capacity = 4.0 * params.thruster_max_thrust
    band = 0.05 * abs(scenario.v_final - scenario.v_initial) or 0.01
    stepped = scenario.t_step < scenario.duration
    bounds_ok = (
        (ly >= scenario.lambda_min - CHECK_TOL)
        & (ly <= scenario.lambda_y_max + CHECK_TOL)
        & (np.abs(lx) <= scenario.lambda_x_max + CHECK_TOL)
    )
    return {
        "plant": "vlip",
        "inputs": scenario.to_dict() | {"plant_substep_s": substep_s},
        "steps": int(len(t)),
        "qp_failures": int(failures.sum()),
        "failure_statuses": {str(k): int(c) for k, c in zip(kinds, counts, strict=True)},
        "fallbacks": {"plan": int((fb == "plan").sum()), "hold": int((fb == "hold").sum())},
        "relinearisations": int(np.sum(log["relinearised"])),
        "solve_time_us": stats(log["solve_us"]),
        "iterations": {"mean": float(np.mean(log["iterations"])), "max": int(np.max(log["iterations"]))},
        "tracking": {
            "position_rmse_m": float(np.sqrt(np.mean(ex**2))),
            "velocity_rmse_mps": float(np.sqrt(np.mean(ev**2))),
            "position_max_abs_m": float(np.max(np.abs(ex))),
            "velocity_max_abs_mps": float(np.max(np.abs(ev))),
            "settle_band_mps": float(band),
            "velocity_settling_time_s": settling_time(t, ev, scenario.t_step, band) if stepped else None,
            "final_position_error_m": float(ex[-1]),
            "final_velocity_error_mps": float(ev[-1]),
        },
        "friction_cone": {
            "mu": scenario.mu,
            "max_ratio": float(ratio.max()),
            "mean_ratio": float(ratio.mean()),
            "min_margin_N": float(margin.min()),
            "violations": int(np.sum(margin < -CHECK_TOL)),
        },
        "force_bound_violations": int(np.sum(~bounds_ok)),
        "min_normal_force_N": float(ly.min()),
        "max_normal_force_N": float(ly.max()),
        "max_tangential_force_N": float(np.max(np.abs(lx))),
        "thrust_N": {
            "max_along": float(np.max(np.abs(fx))),
            "max_normal": float(np.max(np.abs(fy))),
            "max_total": float(f_total.max()),
            "mean_total": float(f_total.mean()),
            "capacity": capacity,
            "steps_over_capacity": int(np.sum(f_total > capacity)),
        },
        "wall_time_s": float(wall_time_s),
        "realtime_factor": float(scenario.steps * scenario.dt / wall_time_s),
    }
