"""The settings of the MPC on the full 3D HROM (``wair.control.hrom_mpc``): ``HromMpcSettings``,
a frozen dataclass validated once, here. SI units, rad; what each does is said by its field.

Why these defaults (measured on the paper's climb, 40 deg, mu 0.5, README "The HROM MPC"):

- Cost units: ``1/2 e' Q e`` per step, the VLIP MPC's scale (``wair.control.mpc_config``): 1 cm of
  position error costs as much as 10 N of foot force squared at ``r_force`` 1 /N^2 would.
- Tracking (slope frame S for the COM: x along, y lateral, z normal; the chart angles of
  ``HromPlant`` for the attitude, zero in the slope-aligned pose): ``q_position`` 1e6 /m^2 as the
  VLIP MPC's along the slope and on the normal height, 1e7 on the lateral offset, and
  ``q_attitude`` 1e4 /rad^2 (1 deg costs as 1 mm) on pitch and yaw, 1e5 on roll: the diagonal
  gait's moments otherwise sway the body 9 mm sideways and roll it 3 deg (measured; 2.4 mm and
  0.9 deg with these, for 0.2 N less thrust); ``q_velocity`` 3e4 /(m/s)^2 as the VLIP MPC's;
  ``q_rate`` 10 /(rad/s)^2, damping.
- Economy: the fans' power grows with thrust: ideal momentum theory gives P = T^1.5 /
  sqrt(2 rho A), convex in T; the MPC charges ``w_thrust`` per N of each fan's axial thrust
  (the L1 part, which the least-total statics minimise, ``wair.statics``) plus ``r_thrust`` /2 per
  N^2 of each fan's thrust vector (strict convexity, and a share of the load between fans as
  P'' > 0 asks). ``r_force`` /2 per N^2 is the small regulariser of the foot forces: feet cost
  almost nothing, so the MPC takes the ground's help wherever friction allows.
- ``foot_force_min`` 2.5 N: the statics' lambda_min (the VLIP MPC's 5 N shared by a pair);
  ``friction_use`` 0.9: the feet use at most 90 % of mu. At 100 % the MPC rests a foot on the edge
  of its cone, where MuJoCo's foot creeps 3.2 mm a stance (6.1 at most); at 90 % 0.35 mm (0.9),
  for 2.1 N more thrust on the paper's climb (measured, ``wair.sim.mujoco_loop``).
- Attitude within what the legs allow: the chart pitch within ``posture_limits`` of the stride
  (every stance leg 5 deg and 1 cm inside its limits), the chart roll within ``roll_bound``.
- ``pitch_target`` None: the posture of the least total thrust of the statics for the same fan
  model, stance (a diagonal pair) and pitch range (``ClimbStatics`` with ``pitch_range``),
  ``pitch_target_margin`` inside the range so that its bound is not the set point; a number:
  that pitch (rad).
- ``terminal`` "lqr": the last state's cost is the discrete Riccati cost-to-go of the model of
  the first step (the horizon of 5 steps is 50 ms, short of the body's dynamics); "stage": the
  stage weights.
- ``engine`` None: "compiled" for the dense form (the whole step in C++,
  ``compiled/wair_hrom_mpc.h``: 1.9 times faster, measured), "python" for the sparse; "python"
  is the reference, the step in Python over the same compiled QP. The two build the same QP to
  1e-14 relative (NumPy's and Eigen's sums round differently), so their answers differ within the
  QP's tolerance: u within 8e-8 N at ``eps_abs`` 1e-8, within 1e-11 N at 1e-11, with the same
  statuses and fallbacks (tests/test_hrom_mpc_compiled.py).
- ``qp_solver`` "proxsuite": the compiled step's QP by ProxSuite (certified, with the DAQP rescue);
  "daqp": by DAQP in C (``third_party/daqp``), exact, warm-started from the last step's working set,
  with ``eps_abs`` its primal tolerance and no rescue (it is the exact method): on the climb's
  recorded steps its step is 2.1 times faster at the median, 7.6 times at p99 (its QP 4.1 times,
  median; one run on a loaded machine, ``benchmarks/results/hrom_mpc.md``), its u the exact
  optimum where ProxSuite's is within eps_abs (1.3e-7 N apart at worst, tests/test_daqp_compiled.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from ..params import FORCE_MAX, real_number
from .mpc_config import QP_FORMS, resolve_engine

TERMINALS = ("lqr", "stage")


@dataclass(frozen=True)
class HromMpcSettings:
    """Weights, bounds and solver settings of ``HromMpc`` (module docstring: why these)."""

    q_position: tuple[float, float, float] = (1e6, 1e7, 1e6)  # 1/m^2, COM error in S
    q_attitude: tuple[float, float, float] = (1e5, 1e4, 1e4)  # 1/rad^2, chart roll, pitch, yaw
    q_velocity: tuple[float, float, float] = (3e4, 3e4, 3e4)  # 1/(m/s)^2, COM velocity error in S
    q_rate: tuple[float, float, float] = (10.0, 10.0, 10.0)  # 1/(rad/s)^2, chart angle rates
    r_force: float = 1e-3  # 1/N^2, each foot force component
    r_thrust: float = 0.3  # 1/N^2, each fan thrust component
    w_thrust: float = 10.0  # 1/N, each fan's axial thrust
    foot_force_min: float = 2.5  # N, least normal force of a stance foot
    foot_force_max: float = 200.0  # N, largest normal force of a stance foot
    friction_use: float = 0.9  # the share of mu the feet may use (< 1: a margin to slipping)
    roll_bound: float = math.radians(10.0)  # rad, |chart roll| on every step of the horizon
    pitch_target: float | None = None  # rad; None: the statics' posture (module docstring)
    pitch_target_margin: float = math.radians(2.0)  # rad
    terminal: str = "lqr"
    input_blocks: tuple[int, ...] = (1, 4)  # steps per block of held inputs (``hrom_mpc``)
    qp_form: str = "dense"
    eps_abs: float = 1e-8  # QP tolerance, N and N m
    max_iter: int = 200
    rescue: bool = True  # the exact active-set solve (DAQP) after two failed ProxSuite solves
    engine: str | None = None  # "compiled" or "python"; None: the default (module docstring)
    qp_solver: str = "proxsuite"  # or "daqp" (compiled engine only; module docstring)

    def __post_init__(self) -> None:
        for name in ("q_position", "q_attitude", "q_velocity", "q_rate"):
            value = getattr(self, name)
            if not (isinstance(value, tuple | list) and len(value) == 3):
                raise ValueError(f"{name}: expected three weights in [0, 1e12], got {value!r}")
            weights = [real_number(f"{name}[{i}]", v, lambda w: 0 <= w <= 1e12, "a weight in [0, 1e12]")
                       for i, v in enumerate(value)]  # fmt: skip
            object.__setattr__(self, name, tuple(weights))
        for name, lo, hi in (("r_force", 1e-9, 1e12), ("r_thrust", 1e-9, 1e12), ("w_thrust", 0.0, 1e12)):
            ok = lambda v, lo=lo, hi=hi: lo <= v <= hi  # noqa: E731
            real_number(name, getattr(self, name), ok, f"a weight in [{lo:g}, {hi:g}]")
        top = real_number("foot_force_max", self.foot_force_max, lambda v: 0 < v <= FORCE_MAX,
                          f"a force in (0, {FORCE_MAX:g}] N")  # fmt: skip
        real_number("foot_force_min", self.foot_force_min, lambda v: 0 <= v < top,
                    f"a force in [0, foot_force_max = {top:g}) N")  # fmt: skip
        real_number("friction_use", self.friction_use, lambda v: 0 < v <= 1, "a share of mu in (0, 1]")
        for name in ("roll_bound", "pitch_target_margin"):
            real_number(
                name, getattr(self, name), lambda v: 0 <= v < math.pi / 2, "an angle in [0, pi/2) rad"
            )
        if self.pitch_target is not None:
            real_number("pitch_target", self.pitch_target, lambda v: abs(v) < math.pi / 2,
                        "None or an angle in (-pi/2, pi/2) rad")  # fmt: skip
        b = self.input_blocks
        ok = isinstance(b, tuple | list) and len(b) >= 1
        if not (ok and all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in b)):
            raise ValueError(f"input_blocks: expected a tuple of positive step counts, got {b!r}")
        object.__setattr__(self, "input_blocks", tuple(b))
        if self.terminal not in TERMINALS:
            raise ValueError(f"terminal: expected one of {TERMINALS}, got {self.terminal!r}")
        if self.qp_form not in QP_FORMS:
            raise ValueError(f"qp_form: expected one of {QP_FORMS}, got {self.qp_form!r}")
        engine = resolve_engine(self.engine, self.qp_form, self.qp_solver)
        object.__setattr__(self, "engine", engine)
        real_number("eps_abs", self.eps_abs, lambda v: 0 < v <= 1e-3, "a tolerance in (0, 1e-3]")
        if not (
            isinstance(self.max_iter, int) and not isinstance(self.max_iter, bool) and self.max_iter >= 1
        ):
            raise ValueError(f"max_iter: expected a positive int, got {self.max_iter!r}")

    def to_dict(self) -> dict:
        """JSON-ready copy (tuples as lists)."""
        return {f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v for f in fields(self)}
