"""An MPC on the full 3D HROM that chooses the foot forces and the fan thrusts together.

The paper's MPC works on a planar pendulum and minimises the ground force, so the fans carry
~95 % of the weight. This one works on the generated HROM rigid body (the convex MPC of MIT
Cheetah, Di Carlo et al. 2018, with the fans as inputs) and pays for thrust, so the feet push
wherever friction allows: the fans press the body to the slope instead of carrying it.

Model. The state x = [p_B (m, world), Phi_C (rad), pdot_B (m/s), Phidot_C (rad/s)] (12) of
``wair.sim.plant.HromPlant`` (chart angles Phi_C, zero in the slope-aligned pose), the inputs
u = [lam (12, N, world), t_fan (12, N, fan frames)] of ``Hrom.foothold_state_derivative`` on the
footholds of each step. Every MPC step, ``Hrom.linearise`` (the generated Jacobians) about the
current state and the last applied input, per distinct stance of the horizon, discretised
exactly for inputs held over a step (``zoh_series``: e^{A dt} and its integral, to rounding):
x_{k+1} = F x_k + G u_k + g over the horizon (one model per stance: a pair switch within the
horizon, predicted by the gait, changes the feet that carry force and where they stand).

Decision variables per step: the forces of the two stance feet in the slope frame S ([x along,
y lateral, z normal], N) and the four fans' thrusts in their own frames (z along each body-fixed
axis, N): 18. Swing feet carry nothing and have no variable. Input blocking
(``HromMpcSettings.input_blocks``, default (1, 4)): the first step's inputs are free and those
of the rest of the horizon are one held block, so the QP has 36 variables rather than 90 (the
condensed QP's solve is ~6 times cheaper, measured; the first step, the one applied, is free).

Constraints on every step of the horizon:

- each stance foot in the four-sided friction pyramid inscribed in its cone of
  ``friction_use`` times mu (vertices on the slope's x and y axes: exact along them,
  ``FOOT_FACES``), f_z in [foot_force_min, foot_force_max];
- each fan in the polytope of ``FanCone`` inscribed in its cone about its axis (exact along the
  fan's x and y axes), ``0 <= t_z <= T_max cos(deflection)`` so that |t| <= T_max at every vertex;
  the cone is in the fan's frame, so it is the cone about the body axis at whatever attitude the
  prediction has; a free-direction fan (deflection pi) has the cube inscribed in its ball;
- the predicted chart pitch within the legs' posture range (``posture_limits``), |roll| within
  ``roll_bound`` (widened to the current value when the body is already outside).

Cost (``HromMpcSettings``, why these defaults): the COM's position and velocity error in S to
the reference along the slope at the VLIP's height, the attitude error to the posture target
(the statics' least-thrust pitch) and rates; ``w_thrust`` per N of axial thrust plus
``r_thrust`` / 2 per N^2 (fan power); ``r_force`` / 2 per N^2 of foot force; the last state
weighted by the discrete Riccati cost-to-go (``terminal``).

Solver: ProxSuite through ``CompiledQp`` (compiled; warm-started, certified, exact DAQP rescue),
built once; or, with the compiled engine, ``HromMpcSettings.qp_solver`` "daqp": DAQP compiled,
exact, warm-started from the last step's working set. Engines (``HromMpcSettings.engine``):
"python", the reference, the step below in Python and NumPy; "compiled" (dense only), the whole
step in C++ (``compiled/wair_hrom_mpc.h``: the generated linearisation, the ZOH of ``zoh.c``, the
condensing, the checks and the fallbacks, the same QP code), asking Python only for the DAQP rescue
(the terminal weights by its own Riccati solve, ``wair_dare``, where the reference calls SciPy's).
The two agree within the QP's tolerance (the same statuses and fallbacks; u within 1e-9 N at a
tight ``eps_abs``: ``HromMpcSettings``' docstring).
"dense" (the default, measured faster): the condensed QP (the states eliminated: 18 variables
per input block, box bounds); "sparse": the states kept with the dynamics as equalities. A step
without an admissible solution falls back to the last plan's next input ("plan"), else holds the
last input ("hold"); counted. Besides the QP's statuses a step can be "not_finite" (NaN or inf
in its inputs, or a linearisation the generated code refuses), "singular" (the chart's pitch
within ``COS_PITCH_MIN`` of +-pi/2, where the Euler chart has no model) or "overflow" (a
prediction beyond 1e100).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..dynamics.domain import COS_PITCH_MIN
from ..geometry import slope_rotation
from ..kernels import _ext, zoh_series
from . import _mpc
from .fans import FanCone
from .hrom_mpc_config import HromMpcSettings
from .hrom_mpc_qp import N_STEP, InputLimits, PredictionQp, blocks
from .mpc_config import QP_SOLVERS
from .qp import SOLVED, QpData, solve_exact

#: Predictions beyond this (any unit) are refused as "overflow": the QP's products would overflow.
_HUGE = 1e100
#: How far (N) a solution may violate an input constraint and be applied (QP tolerance 1e-8).
CHECK_TOL = 1e-6


@dataclass
class HromMpcResult:
    """One step of ``HromMpc``: ``u`` (24) = [lam (12, N, world; zero for swing legs), t_fan (12,
    N, fan frames)] to hold over the next dt; ``plan`` (horizon, 18) the QP's inputs (NaN if none);
    ``predicted`` (horizon, 12) the states the model predicts under the plan; ``status`` (the QP
    vocabulary of ``wair.control.qp``), ``fallback`` ("", "active_set", "plan", "hold"),
    ``iterations``, ``solve_time_us`` (the whole step)."""

    u: np.ndarray
    plan: np.ndarray
    predicted: np.ndarray
    status: str
    fallback: str
    iterations: int
    solve_time_us: float

    @property
    def success(self) -> bool:
        return self.status == SOLVED


class HromMpc:
    """The MPC of the module docstring for one robot on one slope.

    ``model``: the plant's ``Hrom`` (chart model of ``HromPlant``); ``slope`` (rad); ``mu``;
    ``horizon`` steps of ``dt`` (s); ``pitch_range`` (rad): the chart pitch bounds; ``pitch_target``
    (rad): the posture the attitude cost pulls to. ``solve(x, refs, stances, feet)`` returns an
    ``HromMpcResult``. Calls are serialised by a lock (one ProxSuite workspace per MPC).
    """

    def __init__(
        self,
        model,
        slope: float,
        mu: float,
        horizon: int,
        dt: float,
        pitch_range: tuple[float, float],
        pitch_target: float,
        settings: HromMpcSettings | None = None,
    ) -> None:
        self.model = model
        self.settings = s = HromMpcSettings() if settings is None else settings
        p = model.params
        self.horizon, self.dt, self.mu = int(horizon), float(dt), float(mu)
        self.pitch_range = (float(pitch_range[0]), float(pitch_range[1]))
        self.pitch_target = float(pitch_target)
        self.r_ws = slope_rotation(slope)
        self.blocks = blocks(s.input_blocks, self.horizon)
        limits = InputLimits(
            len(self.blocks),
            self.mu * s.friction_use,
            p.thruster_deflection,
            p.thruster_max_thrust,
            s.foot_force_min,
            s.foot_force_max,
        )
        t = np.eye(12)
        t[0:3, 0:3] = t[6:9, 6:9] = self.r_ws.T  # world -> S for the COM position and velocity
        q = np.diag(np.concatenate([s.q_position, s.q_attitude, s.q_velocity, s.q_rate]))
        axial = p.thruster_deflection < 0.5 * math.pi
        self.prediction = PredictionQp(
            self.horizon, self.blocks, limits, t.T @ q @ t, self.pitch_range, s, axial
        )
        self._linearise = model.kernel("foothold_linearise")
        self._par = model.parameter_vector
        self._lock = threading.Lock()
        self._select: dict = {}
        free = p.thruster_deflection >= math.pi
        self._cone = None if free else FanCone(p.thruster_deflection, p.thruster_max_thrust)
        self.engine = s.engine
        self._compiled = _Compiled(self) if s.engine == "compiled" else None
        self.reset()

    def reset(self) -> None:
        """Forget the warm start, the terminal cost, the last plan and the last input."""
        with self._lock:
            self.prediction.reset()
            if self._compiled is not None:
                self._compiled.core.reset()
            self._plan, self._plan_age = None, 0
            self._last = np.zeros(N_STEP)
            self._last[2] = self._last[5] = self.settings.foot_force_min

    def selection(self, stance: tuple[int, int]) -> np.ndarray:
        """E (24, 18): u = E v for the step variables v of ``stance`` (slot j is leg stance[j])."""
        if stance not in self._select:
            e = np.zeros((24, N_STEP))
            for j, leg in enumerate(stance):
                e[3 * leg : 3 * leg + 3, 3 * j : 3 * j + 3] = self.r_ws
            e[12:, 6:] = np.eye(12)
            self._select[stance] = e
        return self._select[stance]

    def step_model(self, x: np.ndarray, stance: tuple[int, int], feet: np.ndarray, v: np.ndarray):
        """(F (12, 12), G (12, 18), g (12)) of x_{k+1} = F x_k + G v_k + g about ``x`` and the step
        variables ``v`` of ``stance`` on ``feet`` (12, m, world): ``Hrom.linearise``, exact ZOH."""
        e = self.selection(stance)
        a, b, c = self._linearise(x, e @ v, feet, self._par)
        f, phi = zoh_series(a, self.dt)
        return f, phi @ (b @ e), phi @ c

    def models(self, x: np.ndarray, stances: list, feet: np.ndarray) -> list:
        """The step models of the horizon about ``x`` and the last input, one per distinct stance."""
        cache, out = {}, []
        for k in range(self.horizon):
            key = (tuple(stances[k]), feet[k].tobytes())
            if key not in cache:
                cache[key] = self.step_model(x, key[0], feet[k], self._last)
            out.append(cache[key])
        return out

    def solve(self, x: np.ndarray, refs: np.ndarray, stances: list, feet: np.ndarray) -> HromMpcResult:
        """One step from the plant state ``x`` (12) to the reference states ``refs`` (horizon, 12)
        with stance pair ``stances[k]`` on ``feet[k]`` (horizon, 12, m, world) at step k."""
        with self._lock:
            t0 = time.perf_counter_ns()
            if self._compiled is not None:
                u, plan, predicted, status, fallback, iterations = self._compiled.step(x, refs, stances, feet)
                t = (time.perf_counter_ns() - t0) * 1e-3
                self._last = self.selection(tuple(stances[0])).T @ u  # for ``models``: E'E = I, to rounding
                return HromMpcResult(u, plan, predicted, status, fallback, iterations, t)
            status, fallback, iterations, plan, predicted = self._step(
                np.asarray(x, dtype=float), np.asarray(refs, dtype=float), stances, feet
            )
            if status == SOLVED:
                self._plan, self._plan_age = plan, 0
                v = self._clipped(plan[0])
            else:
                self._plan_age += 1
                if self._plan is not None and self._plan_age < self.horizon:
                    v, fallback = self._clipped(self._plan[self._plan_age]), "plan"
                else:
                    v, fallback = self._last, "hold"
                plan, predicted = np.full((self.horizon, N_STEP), np.nan), np.full((self.horizon, 12), np.nan)
            self._last = v
            u = self.selection(tuple(stances[0])) @ v
            t = (time.perf_counter_ns() - t0) * 1e-3
        return HromMpcResult(u, plan, predicted, status, fallback, iterations, t)

    def _clipped(self, v: np.ndarray) -> np.ndarray:
        """A copy of the step inputs ``v`` with the fans' thrusts in their exact cones (the QP's
        answer leaves them by its tolerance, 1e-8 N at most)."""
        v = np.array(v)
        if self._cone is not None:
            v[6:] = self._cone.clip(v[6:].reshape(4, 3)).ravel()
        return v

    def _step(self, x, refs, stances, feet):
        """(status, fallback, iterations, plan (horizon, 18) or None, predicted (horizon, 12) or None)."""
        n, pred = self.horizon, self.prediction
        if not (np.isfinite(x).all() and np.isfinite(refs).all() and np.isfinite(feet).all()):
            return "not_finite", "", 0, None, None
        if abs(math.cos(x[4])) < COS_PITCH_MIN:  # the chart's Euler singularity: no model there
            return "singular", "", 0, None, None
        try:
            models = self.models(x, stances, feet)
        except ValueError:  # the generated linearisation refused the point (a non-finite result)
            return "not_finite", "", 0, None, None
        with np.errstate(over="ignore", invalid="ignore"):
            gamma, z = pred.condense(x, models)
        if not (np.abs(z).max() < _HUGE and np.abs(gamma).max() < _HUGE):  # overflowed, or NaN
            return "overflow", "", 0, None, None
        pred.weights[-1] = pred.terminal_weight(tuple(stances[-1]), models[-1])
        status = pred.solve(x, gamma, z, refs)
        qp = pred.qp
        w, iterations = qp.x[: pred.n_variables].copy(), qp.iterations
        fallback = "active_set" if qp.exact else ""
        if status == SOLVED and not pred.limits.admissible(w, CHECK_TOL):
            status = "constraint_violation"
        if status != SOLVED:
            return status, "", iterations, None, None
        predicted = (gamma @ w + z).reshape(n, 12)
        return SOLVED, fallback, iterations, np.repeat(w.reshape(-1, N_STEP), self.blocks, axis=0), predicted

    def qp(self) -> QpData:
        """Copies of the QP data of the last step (for independent solves and benchmarks)."""
        with self._lock:
            d = self.prediction.data if self._compiled is None else self._compiled.qp()
            if d is None:
                raise RuntimeError("HromMpc.qp: no QP yet; call solve first")
            names = ("H", "g", "A", "b", "C", "l", "u", "lb", "ub")
            return QpData(*(np.array(getattr(d, f)) for f in names), d.n_inputs)


class _Compiled:
    """The step in C++ (``engine="compiled"``: ``wair.control._mpc.HromStep`` over
    ``compiled/wair_hrom_mpc.h``), built from ``mpc``'s data; here, only what the step asks for: the
    arguments converted when they are not float64 arrays and a list of pairs, and the exact rescue
    (DAQP, ``wair.control.qp.solve_exact``). The terminal weights are the step's own (``wair_dare``,
    what a C controller gets): they equal SciPy's of the reference to ~1e-13 relative, far inside
    the QP's tolerance (tests/test_hrom_mpc_compiled.py)."""

    def __init__(self, mpc: HromMpc) -> None:
        s, p, pred = mpc.settings, mpc.model.params, mpc.prediction
        lim = pred.limits
        self._eps, self._n = s.eps_abs, mpc.horizon
        self.core = _mpc.HromStep(
            _ext.linearise_capsule(mpc.model.emitter), mpc._par, mpc.horizon, mpc.dt, mpc.blocks, mpc.r_ws,
            pred.q_stage, pred.r_step, pred.w_step, lim.step_rows, lim.step_lo, lim.step_hi, *mpc.pitch_range,
            s.roll_bound, COS_PITCH_MIN, s.foot_force_min, p.thruster_deflection, p.thruster_max_thrust,
            CHECK_TOL, ("lqr", "stage").index(s.terminal), s.rescue, *pred.qp_settings.compiled(),
            QP_SOLVERS.index(s.qp_solver), s.eps_abs,
        )  # fmt: skip

    def step(self, x, refs, stances, feet) -> tuple:
        """(u, plan, predicted, status, fallback, iterations) of one step (``HromMpc.solve``)."""
        out = self.core.step(x, refs, stances, feet)
        if type(out) is tuple:
            return out
        if out is None:  # not in the form the core reads: checked and converted here
            x, refs, feet, stances = self._converted(x, refs, feet, stances)
            out = self.core.step(x, refs, stances, feet)
        if out == _mpc.NEED_RESCUE:
            h, g, c, lo, hi, lb, ub = self.core.qp()
            data = {"H": h, "g": g, "A": None, "b": None, "C": c, "l": lo, "u": hi, "l_box": lb, "u_box": ub}
            w, status, iterations = solve_exact(data, self._eps)
            out = self.core.resume(status, w, iterations)
        if type(out) is not tuple:
            raise RuntimeError(f"HromMpc.solve: the compiled step asked again ({out}) after its answer")
        return out

    def _converted(self, x, refs, feet, stances) -> tuple:
        """The arguments as the core reads them, or a ValueError naming the one that is not."""
        n, out = self._n, []
        for name, value, shape in (("x", x, (12,)), ("refs", refs, (n, 12)), ("feet", feet, (n, 12))):
            a = np.ascontiguousarray(value, dtype=float)
            if a.shape != shape:
                raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
            out.append(a)
        pairs = [tuple(int(leg) for leg in pair) for pair in stances]
        if len(pairs) != n or not all(len(pair) == 2 and set(pair) <= {0, 1, 2, 3} for pair in pairs):
            raise ValueError(f"stances: expected {n} pairs of legs 0..3, got {stances!r}")
        return *out, pairs

    def qp(self) -> QpData | None:
        """The last QP's data, or None before the first."""
        parts = self.core.qp()
        if parts is None:
            return None
        h, g, c, lo, hi, lb, ub = parts
        return QpData(h, g, np.zeros((0, len(g))), np.zeros(0), c, lo, hi, lb, ub, len(g))
