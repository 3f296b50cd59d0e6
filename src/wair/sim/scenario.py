"""The climb every plant runs: its inputs (validated once, here), the reference, the COP rule and
classical RK4 in Python (paper section "Simulation Results and Discussion").

Frames and units: slope frame, x along the slope (m, up), the VLIP's y normal to it; SI units;
angles in radians, except ``Scenario.slope_deg`` (degrees, the boundary with the command line);
``Scenario.slope`` is the same angle in radians, the one the code uses.

- Reference (``Scenario.reference``, the one source of every plant's and controller's
  reference): along the slope from the initial COM position ``x0``, at ``v_initial`` (0.2 m/s)
  until ``t_step`` (5 s), then at ``v_final`` (0.4 m/s); the position is continuous, the velocity
  steps. Or a profile instead of the step (at most one; the step's three fields then keep their
  defaults, unused): ``reference_knots``, (t s, v m/s) knots of a piecewise-linear velocity whose
  position is integrated exactly from ``x0`` (quadratic between knots); or ``reference_table``,
  (t s, x m, xdot m/s) rows, each column interpolated linearly, its first x at ``x0`` (within
  1 nm). Both start at t = 0 with times strictly increasing, speeds within ``SPEED_MAX``; after
  the last time the last velocity is held. The robot starts on the reference (``xdot0`` = the
  reference's velocity at t = 0 unless given). The MPC sees the reference states at the next
  ``horizon`` sample times (so it previews the step). Files: ``wair.sim.scenario_file``.
- COP rule (fixed footholds): the COP is the midpoint of the stance pair of footholds. At each
  MPC step, before solving, whenever the COM is more than half a ``stride`` ahead of the COP,
  the footholds step forward by strides until it is not (and back if the COM is more than half
  a stride behind). The first COP is half a stride ahead of the start, so the COM swings from
  -s/2 to +s/2 about every COP: symmetric about it. ``cop_rule`` takes constant time whatever
  the distance (a diverged state cannot make it loop).
- Checks shared by the plants: the COM more than ``tracking_bound`` (5 cm) from the reference
  along the slope is a tracking failure; more than ``divergence_bound`` (0.5 m), or a speed
  error above ``SPEED_ERROR_MAX`` (20 m/s), or a non-finite state, and the run has diverged: it
  stops there with that verdict.

Inputs outside the documented bounds below are refused with a ValueError naming the field:
they are not physically meaningful for this robot and model, and some of them (a stride of
1e-12 m, a speed of 1e20 m/s, a pendulum 1 um high) would only make a run take forever or
return noise.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from os import PathLike
from typing import Self, TypeVar

import numpy as np

from ..control import mpc as _mpc
from ..dynamics.vlip import DISCRETISATIONS, Vlip
from ..params import FORCE_MAX, MU_MAX, HuskyParams
from .reference import (
    KNOT_COLUMNS,
    POSITION_MAX,
    SPEED_MAX,
    TABLE_COLUMNS,
    Number,
    check_profile,
    knots_reference,
    table_reference,
)

#: A speed error beyond twice the largest speed (no admissible start or reference step has one)
#: is a diverged state, m/s.
SPEED_ERROR_MAX = 2.0 * SPEED_MAX
#: Stride bounds (m): from a centimetre to ten metres.
STRIDE_MIN, STRIDE_MAX = 0.01, 10.0
#: Largest foot spacing (m) accepted.
SPACING_MAX = 10.0
#: Cost weights in [WEIGHT_MIN, WEIGHT_MAX]: beyond, the QP is too ill-conditioned to mean much.
WEIGHT_MIN, WEIGHT_MAX = 1e-9, 1e12
#: Largest plant step times the VLIP's fastest rate sqrt(lambda_y_max / (m y0)) (1/s): RK4's
#: relative error per step is then below 0.5^5 / 120 = 3e-4. Refuses, e.g., a 1 um pendulum.
RESOLUTION_MAX = 0.5
#: Largest number of MPC steps of a run, and of plant steps per MPC step.
MAX_STEPS, MAX_SUBSTEPS = 10_000_000, 10_000
#: Largest |x0 - x| (m) of a reference table's first row: it starts where the robot does.
TABLE_START_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Scenario:
    """Inputs of one climb, validated when made (ValueError naming the field): see the module
    docstring; the defaults reproduce the paper. SI units; ``slope_deg`` in degrees."""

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
    xdot0: float | None = None  # m/s, initial COM velocity; None: the reference's at t = 0
    reference_knots: tuple[tuple[float, float], ...] = ()  # (t s, v m/s), instead of the step
    reference_table: tuple[tuple[float, float, float], ...] = ()  # (t s, x m, xdot m/s), instead
    # Footholds and COP.
    stride: float = 0.2  # m
    foot_spacing: float = 0.3  # m, hind to front foothold (figures only)
    # Checks of the COM along the slope, every plant.
    tracking_bound: float = 0.05  # m, |x - x_ref| beyond it: "tracking"
    divergence_bound: float = 0.5  # m, |x - x_ref| beyond it: "divergence", the run stops
    # Forces and weights of the MPC (wair.control.mpc defaults).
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
    qp_solver: str = "proxsuite"  # the compiled MPC steps' QP solver: ProxSuite, or DAQP (dense form)
    params: dict = field(default_factory=dict)  # HuskyParams overrides, e.g. {"mass": 9.0}
    # A push on the HROM plant's COM: [x along, y lateral, z normal] N in the slope frame, held
    # over the MPC steps whose interval starts in [push_time, push_time + push_duration).
    push_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    push_time: float = 3.0  # s
    push_duration: float = 0.1  # s

    def __post_init__(self) -> None:
        if not isinstance(self.params, dict):
            raise ValueError(
                f"params: expected a dict of HuskyParams overrides, got {type(self.params).__name__}"
            )
        object.__setattr__(self, "params", dict(self.params))  # the caller's dict is not shared
        _check_push(self)
        _check_numbers(self)
        _check_steps(self)
        _check_profiles(self)
        for name, allowed in (
            ("discretisation", DISCRETISATIONS),
            ("linearise_about", _mpc.LINEARISE_ABOUT),
            ("qp_form", _mpc.QP_FORMS),
            ("qp_solver", _mpc.QP_SOLVERS),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(f"{name}: expected one of {allowed}, got {getattr(self, name)!r}")
        if self.qp_solver == "daqp" and self.qp_form != "dense":
            raise ValueError("qp_solver, qp_form: 'daqp' is the dense form's; 'sparse' needs 'proxsuite'")
        for f in fields(Scenario):  # plain Python numbers from here on (JSON-ready, one type each)
            value = getattr(self, f.name)  # (a subclass's own fields are its business)
            if isinstance(value, Number) and not isinstance(value, bool):
                object.__setattr__(self, f.name, int(value) if f.name == "horizon" else float(value))
        p = self.husky_params()  # raises ValueError on a bad override
        rate = math.sqrt(self.lambda_y_max / (p.mass * p.vlip_height))
        if self.plant_dt * rate > RESOLUTION_MAX:
            raise ValueError(
                f"plant_dt: {self.plant_dt} s does not resolve the VLIP's fastest rate "
                f"sqrt(lambda_y_max / (m y0)) = {rate:.4g} 1/s (m = {p.mass:g} kg, "
                f"y0 = {p.vlip_height:g} m): "
                f"expected plant_dt * rate <= {RESOLUTION_MAX}"
            )

    # ------------------------------------------------------------------ derived quantities
    @property
    def slope(self) -> float:
        """The slope angle alpha, rad."""
        return math.radians(self.slope_deg)

    def husky_params(self) -> HuskyParams:
        """The robot: ``HuskyParams`` with the overrides of ``params``."""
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
        """RK4 steps of the plant per MPC step: ceil(dt / plant_dt), equal steps of dt / substeps."""
        return max(1, int(math.ceil(self.dt / self.plant_dt - 1e-9)))

    @property
    def step_time(self) -> float | None:
        """When the reference's velocity steps, s (``t_step``); None when a profile replaces the step."""
        return None if self.reference_knots or self.reference_table else self.t_step

    @property
    def initial_speed(self) -> float:
        """xdot0, m/s (the reference's velocity at t = 0 unless given)."""
        return float(self.reference(0.0)[1] if self.xdot0 is None else self.xdot0)

    def reference(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Reference position (m) and velocity (m/s) along the slope at times ``t`` (s, >= 0): the
        step, or the profile of ``reference_knots`` or ``reference_table`` (module docstring)."""
        t = np.asarray(t, dtype=float)
        if self.reference_knots:
            return knots_reference(np.array(self.reference_knots), self.x0, t)
        if self.reference_table:
            return table_reference(np.array(self.reference_table), t)
        before = t < self.t_step
        x = np.where(
            before,
            self.x0 + self.v_initial * t,
            self.x0 + self.v_initial * self.t_step + self.v_final * (t - self.t_step),
        )
        return x, np.where(before, self.v_initial, self.v_final)

    def reference_states(self) -> np.ndarray:
        """The reference at every sample time k dt, k = 0 .. steps + horizon: (steps + horizon + 1, 2)."""
        return np.column_stack(self.reference(self.dt * np.arange(self.steps + self.horizon + 1)))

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
            linearise_about=self.linearise_about, qp_form=self.qp_form, qp_solver=self.qp_solver,
        )  # fmt: skip

    def diverged(self, x: float, xdot: float, x_ref: float, xdot_ref: float) -> str:
        """Why the COM state (m, m/s) has left the bounded region about the reference, or ""."""
        if not (math.isfinite(x) and math.isfinite(xdot)):
            return "non-finite state"
        if abs(x - x_ref) > self.divergence_bound:
            error = abs(x - x_ref)
            return f"|x - x_ref| = {error:.3g} m beyond the divergence bound {self.divergence_bound:g} m"
        if abs(xdot - xdot_ref) > SPEED_ERROR_MAX:
            return f"|xdot - xdot_ref| = {abs(xdot - xdot_ref):.3g} m/s beyond {SPEED_ERROR_MAX:g} m/s"
        return ""

    def push(self, k: int) -> np.ndarray | None:
        """The push (3, N, slope frame) held over MPC step ``k``, or None (no push then)."""
        t = k * self.dt
        if (
            any(self.push_force)
            and self.push_time - 1e-9 * self.dt <= t < self.push_time + self.push_duration - 1e-9 * self.dt
        ):
            return np.array(self.push_force)
        return None

    def to_dict(self) -> dict:
        """The inputs as plain JSON-ready values (``xdot0`` resolved, tuples and arrays as lists)."""
        params = {k: np.asarray(v).tolist() for k, v in self.params.items()}
        return asdict(self) | {
            "xdot0": self.initial_speed,
            "params": params,
            "push_force": list(self.push_force),
            "reference_knots": [list(row) for row in self.reference_knots],
            "reference_table": [list(row) for row in self.reference_table],
        }

    def replace(self, **overrides) -> Self:
        """A copy of the same class with some fields changed (validated); ValueError naming
        unknown fields."""
        unknown = sorted(set(overrides) - {f.name for f in fields(self)})
        if unknown:
            raise ValueError(f"unknown scenario field(s) {unknown}")
        return dataclasses.replace(self, **overrides)

    @classmethod
    def from_toml(cls, path: str | PathLike) -> Self:
        """The scenario of a TOML file (schema: ``wair.sim.scenario_file``); fields the file leaves
        out keep their defaults. ValueError naming the file and the key on an unknown key or a bad
        value."""
        from .scenario_file import read_scenario

        return read_scenario(cls, path)

    def to_toml(self, path: str | PathLike) -> None:
        """Write every field to ``path``; ``from_toml`` reads back the same scenario to the bit."""
        from .scenario_file import write_scenario

        write_scenario(self, path)


def _check_numbers(s: Scenario) -> None:
    """Refuse a number field outside its documented range."""
    _real(s, "slope_deg", 0.0, 90.0)
    _real(s, "mu", 0.0, MU_MAX, low_open=True)
    _real(s, "dt", 0.0, low_open=True)
    _real(s, "duration", 0.0, low_open=True)
    _real(s, "plant_dt", 0.0, low_open=True)
    for name in ("v_initial", "v_final"):
        _real(s, name, -SPEED_MAX, SPEED_MAX)
    if s.xdot0 is not None:
        _real(s, "xdot0", -SPEED_MAX, SPEED_MAX)
    _real(s, "x0", -POSITION_MAX, POSITION_MAX)
    _real(s, "t_step", 0.0)
    _real(s, "stride", STRIDE_MIN, STRIDE_MAX)
    _real(s, "foot_spacing", 0.0, SPACING_MAX)
    _real(s, "divergence_bound", 0.0, POSITION_MAX, low_open=True)
    _real(s, "tracking_bound", 0.0, s.divergence_bound, low_open=True)
    for name in ("lambda_min", "lambda_x_max", "lambda_y_max"):
        _real(s, name, 0.0, FORCE_MAX)
    for name in ("q_position", "q_velocity", "r_lambda_x", "r_lambda_y"):
        _real(s, name, WEIGHT_MIN, WEIGHT_MAX)
    if not (
        isinstance(s.relinearise_dlambda, Number)
        and not isinstance(s.relinearise_dlambda, bool)
        and s.relinearise_dlambda >= 0  # inf allowed: the paper's LTI model
    ):
        raise ValueError(
            f"relinearise_dlambda: expected a number >= 0 (N, inf allowed), got {s.relinearise_dlambda!r}"
        )


def _check_profiles(s: Scenario) -> None:
    """Refuse a bad reference profile, two of them, or a profile with the step's fields changed."""
    knots = check_profile("reference_knots", s.reference_knots, KNOT_COLUMNS)
    table = check_profile("reference_table", s.reference_table, TABLE_COLUMNS)
    object.__setattr__(s, "reference_knots", knots)
    object.__setattr__(s, "reference_table", table)
    if knots and table:
        raise ValueError("reference_table: expected one reference profile, got reference_knots too")
    if not (knots or table):
        return
    name = "reference_knots" if knots else "reference_table"
    for f in fields(s):
        if f.name in ("v_initial", "v_final", "t_step") and getattr(s, f.name) != f.default:
            raise ValueError(
                f"{f.name}: the step is not used with {name}: expected its default {f.default!r}"
            )
    if table and abs(table[0][1] - s.x0) > TABLE_START_TOLERANCE:
        raise ValueError(
            f"reference_table: row 1: x = {table[0][1]!r} m, expected the initial COM position "
            f"x0 = {s.x0!r} m (the reference starts where the robot does: set x0)"
        )
    if knots:
        with np.errstate(over="ignore", invalid="ignore"):  # refused just below
            at_knots = knots_reference(np.array(knots), s.x0, np.array([row[0] for row in knots]))
        if not np.all(np.isfinite(at_knots)):
            raise ValueError(
                "reference_knots: times too close (an infinite acceleration) or too far apart (an "
                "infinite position) for a finite reference"
            )


def _check_push(s: Scenario) -> None:
    """Refuse a push that is not three finite forces within FORCE_MAX, or a negative time."""
    f = s.push_force
    ok = isinstance(f, tuple | list | np.ndarray) and len(f) == 3
    if not (ok and all(isinstance(v, Number) and not isinstance(v, bool) and abs(v) <= FORCE_MAX for v in f)):
        raise ValueError(
            f"push_force: expected three forces (N, slope frame) of at most {FORCE_MAX:g} N, got {f!r}"
        )
    object.__setattr__(s, "push_force", tuple(float(v) for v in f))
    _real(s, "push_time", 0.0, POSITION_MAX)
    _real(s, "push_duration", 0.0, POSITION_MAX)


def _check_steps(s: Scenario) -> None:
    """Refuse a horizon, a step or a duration that cannot run."""
    if isinstance(s.horizon, bool) or not isinstance(s.horizon, int | np.integer) or s.horizon < 1:
        raise ValueError(f"horizon: expected an integer >= 1, got {s.horizon!r}")
    if s.horizon > _mpc.MAX_HORIZON:
        raise ValueError(f"horizon: expected at most {_mpc.MAX_HORIZON} steps, got {s.horizon}")
    if s.duration < s.dt * (1 - 1e-9):
        raise ValueError(f"duration: expected at least one MPC step dt = {s.dt} s, got {s.duration} s")
    if s.duration / s.dt > MAX_STEPS:
        raise ValueError(f"duration: {s.duration} s is more than {MAX_STEPS:g} MPC steps of {s.dt} s")
    if s.plant_dt > s.dt:
        raise ValueError(f"dt: expected at least the plant step plant_dt = {s.plant_dt} s, got {s.dt} s")
    if s.dt / s.plant_dt > MAX_SUBSTEPS:
        raise ValueError(f"plant_dt: more than {MAX_SUBSTEPS:g} plant steps per MPC step ({s.plant_dt} s)")


def _real(
    s: Scenario, name: str, low: float | None = None, high: float | None = None, low_open=False
) -> None:
    """Refuse ``s.<name>`` unless it is a finite real number within [low, high] ((low, high])."""
    value = getattr(s, name)
    if isinstance(value, bool) or not isinstance(value, Number) or not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if low is not None and (value <= low if low_open else value < low):
        raise ValueError(f"{name}: expected a value {'>' if low_open else '>='} {low:g}, got {value!r}")
    if high is not None and value > high:
        raise ValueError(f"{name}: expected a value <= {high:g}, got {value!r}")


def cop_rule(x_com: float, x_cop: float, stride: float) -> float:
    """The COP (m, along the slope) after the rule for the COM at ``x_com``: footholds step by
    whole strides until the COM is within half a stride ahead of the COP and at most (a hair
    more than) half a stride behind it. Constant time: the number of strides is computed, then
    rounding is corrected by at most one stride each way."""
    half = 0.5 * stride
    ahead = x_com - x_cop
    if ahead > half:
        x_cop += math.ceil((ahead - half) / stride) * stride
        if x_com - x_cop > half:
            x_cop += stride
        return x_cop
    behind_max = half * (1 + 1e-9) + 1e-12
    behind = x_cop - x_com
    if behind > behind_max:
        x_cop -= math.ceil((behind - behind_max) / stride) * stride
        if x_cop - x_com > behind_max:
            x_cop -= stride
    return x_cop


T = TypeVar("T")


def rk4_step(accel: Callable[[T, T], T], q: T, v: T, h: float, steps: int = 1) -> tuple[T, T]:
    """``steps`` classical RK4 steps of ``h`` (s) of the second-order system qddot = accel(q, qdot).

    Both plants are such systems: the VLIP (q = x_com, floats) and the HROM body (q, v arrays).
    Written on the operators only, so the same code runs on Python floats and on arrays. The
    plants integrate in generated C with this arithmetic, operation for operation
    (``models.functions.Rk4Step``: ``vlip_com_accel_rk4``, ``foothold_dynamics_rk4``); this is
    their reference, and the one-step VLIP prediction of the HROM loop. Returns (q, v) at
    t + steps h.
    """
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(steps):
        a1 = accel(q, v)
        v2 = v + hh * a1
        a2 = accel(q + hh * v, v2)
        v3 = v + hh * a2
        a3 = accel(q + hh * v2, v3)
        v4 = v + h * a3
        a4 = accel(q + h * v3, v4)
        q = q + h6 * (v + 2.0 * (v2 + v3) + v4)
        v = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
    return q, v


def rk4_first_order(deriv: Callable[[T], T], x: T, h: float, steps: int = 1) -> T:
    """``steps`` classical RK4 steps of ``h`` (s) of the first-order system xdot = deriv(x): the
    same method as ``rk4_step`` (on x = [q, v] it does the same operations, so the same result to
    the last bit), for a ``deriv`` that takes the whole state, as the generated
    ``foothold_state_derivative`` of the HROM plant does: the reference of its generated RK4
    (``foothold_state_derivative_rk4``, the same arithmetic in C). Returns x at t + steps h.
    """
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(steps):
        k1 = deriv(x)
        k2 = deriv(x + hh * k1)
        k3 = deriv(x + hh * k2)
        k4 = deriv(x + h * k3)
        x = x + h6 * (k1 + 2.0 * (k2 + k3) + k4)
    return x
