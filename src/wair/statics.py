"""The least thrust a climb needs: Husky's statics on a slope, for a design chart.

For a slope alpha (rad), a friction coefficient mu, a stance (``STANCES``: the diagonal pair FR+HL
or all four feet), a fan model (``FanModel``) and the postures the legs allow, ``ClimbStatics``
finds the least fan thrust with which the robot holds still on the slope or climbs it at constant
speed (the same statics). Slope frame S (``wair.geometry``: x up the slope, y lateral, z normal),
forces in N on the robot, positions in m from the COM:

- force and moment balance about the COM, ``sum_j f_j + sum_i t_i + m g = 0`` and
  ``sum_j r_j x f_j + sum_i p_i x t_i = 0`` (eqs. 7-8 at rest; gravity acts at the COM);
- each stance foot in its true friction cone ``|(f_x, f_y)| <= mu f_z``, ``f_z >= lambda_min``;
- each fan's force ``t_i`` within ``deflection`` of its axis ``R_SB a_i`` (the true cone) and
  ``|t_i| <= T_i <= T_max``. A cone wider than a half-space (deflection in (90, 180) deg) is not
  convex: it is taken as the half-space (conservative); 180 deg is the free-direction force;
- the posture: the COM at y0 (``vlip_height``) over the slope, the body at ``R_SB = Ry(pitch)
  Rx(roll)`` from the slope-aligned pose, the feet at mid-stance (``wair.geometry.footholds``,
  stride 0); every stance leg's hip angles and length within husky.toml's limits.

For a fixed posture this is a second-order cone program, solved by Clarabel (to 1e-8) with the true
cones in ~0.25 ms (an LP of inscribed pyramids took 0.05-1.2 s a case for 1 %).

The objective is the sum of the fans' thrust magnitudes ``sum_i T_i`` (a fan's effort and limit;
vanes only turn it), not of their axial parts. A second program gives the least largest fan,
``min max_i T_i`` (the rating a fan needs): the robot is ``feasible`` when that is at most T_max,
and its least total is then the one with every fan within T_max (else the total it would take).

The posture search: a grid (``ClimbStatics.grid``: ``pitch_step`` through 0 and the legs' exact
limits) finds the basin, bounded Brent refines it within a step to ``pitch_tolerance`` (~15
programs). ``roll=None`` searches the roll too (grid, then Nelder-Mead): 5-20 % less thrust at 40
deg for 6 times the cost; the default holds the slope-aligned roll, as the controllers do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import clarabel
import numpy as np
from scipy import sparse
from scipy.optimize import minimize, minimize_scalar

from .dynamics.hrom import Hrom
from .geometry import footholds, rotation_zyx, skew, slope_rotation
from .params import FORCE_MAX, MU_MAX, HuskyParams, real_number

#: Stances by name: leg indices (FR, HR, FL, HL = 0-3). "pair": one stance of the diagonal gait.
STANCES = {"pair": (0, 3), "four": (0, 1, 2, 3)}
INFEASIBLE, TIE = 1e6, 1e-7  # weights: an infeasible posture's cost; closer values are equal (and zero)
_SOLVED = (clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved)
_INFEASIBLE = (clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible)
_FORCE = f"a force in [0, {FORCE_MAX:g}] N (T_max > 0)"


@dataclass(frozen=True)
class FanModel:
    """Body-fixed fans: ``axes`` (n, 3, body frame, nonzero, normalised here), ``positions`` (n, 3,
    m, body frame, from the COM), ``deflection`` (rad, in [0, pi]: the half-angle of the cone about
    its axis a fan's force can point in; 0 a fixed axis, pi any direction), ``max_thrust`` (N per
    fan, > 0)."""

    axes: np.ndarray
    positions: np.ndarray
    deflection: float
    max_thrust: float

    def __post_init__(self) -> None:
        axes, positions = (np.array(a, dtype=float, ndmin=2) for a in (self.axes, self.positions))
        if axes.ndim != 2 or axes.shape[1:] != (3,) or positions.shape != axes.shape or not len(axes):
            raise ValueError(
                f"FanModel: expected axes, positions of one shape (n, 3), got {axes.shape}, {positions.shape}"
            )
        if not (np.isfinite(axes).all() and np.isfinite(positions).all()):
            raise ValueError("FanModel.axes, FanModel.positions: expected finite numbers (no NaN or inf)")
        norms = np.linalg.norm(axes, axis=1)
        if norms.min() < 1e-12:
            raise ValueError(f"FanModel.axes: the axis of fan {int(np.argmin(norms))} has zero length")
        deflection = real_number(
            "FanModel.deflection", self.deflection, lambda v: 0 <= v <= math.pi, "[0, pi] rad"
        )
        thrust = real_number("FanModel.max_thrust", self.max_thrust, lambda v: 0 < v <= FORCE_MAX, _FORCE)
        values = axes / norms[:, None], positions, deflection, thrust
        for name, value in zip(self.__dataclass_fields__, values):
            if isinstance(value, np.ndarray):
                value.flags.writeable = False
            object.__setattr__(self, name, value)

    @classmethod
    def from_params(
        cls, params: HuskyParams, deflection: float | None = None, max_thrust: float | None = None
    ) -> FanModel:
        """The fans of ``params`` (``thruster_offsets``; ``thruster_axes`` and ``thruster_deflection``
        where they exist, else +z and pi), ``deflection`` (rad) and ``max_thrust`` (N) overriding."""
        axes = getattr(params, "thruster_axes", np.tile([0.0, 0.0, 1.0], (len(params.thruster_offsets), 1)))
        deflection = getattr(params, "thruster_deflection", math.pi) if deflection is None else deflection
        max_thrust = params.thruster_max_thrust if max_thrust is None else max_thrust
        return cls(axes, params.thruster_offsets, deflection, max_thrust)


@dataclass(frozen=True)
class StaticsSettings:
    """How the statics are posed and searched; SI units, rad.

    ``lambda_min``: least normal force of each stance foot, N (2.5: the MPC's 5 N of eq. 18 shared
    by a pair). ``moment_balance``, ``posture_limit``: False drops the moment balance, and the leg
    limits (the pitch then spans [-pi/2, pi/2]); with both False and free-direction fans the least
    total is ``W (sin a - mu cos a) / sqrt(1 + mu^2)``. ``pitch_step``, ``roll_step``: the posture
    grid's spacing; ``pitch_tolerance``: the search's. ``roll``: held at this value, or None: searched.
    ``pitch_range``: None, or (lowest, highest) pitch (rad) a posture may have besides the leg
    limits: a controller's own posture range (``wair.control.hrom_mpc``: ``posture_limits``).
    """

    lambda_min: float = 2.5
    moment_balance: bool = True
    posture_limit: bool = True
    pitch_step: float = math.radians(10.0)
    roll_step: float = math.radians(20.0)
    pitch_tolerance: float = 1e-3
    roll: float | None = 0.0
    pitch_range: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        angle = "an angle in (0, pi/2] rad"
        if self.pitch_range is not None:
            pair = tuple(self.pitch_range) if isinstance(self.pitch_range, tuple | list) else ()
            lo, hi = pair if len(pair) == 2 else (math.nan, math.nan)
            ok = lambda v: -math.pi / 2 <= v <= math.pi / 2  # noqa: E731
            real_number("StaticsSettings.pitch_range[0]", lo, ok, "a pitch in [-pi/2, pi/2] rad")
            real_number(
                "StaticsSettings.pitch_range[1]", hi, lambda v: ok(v) and v >= lo, "a pitch in [lo, pi/2] rad"
            )
            object.__setattr__(self, "pitch_range", (float(lo), float(hi)))
        real_number("StaticsSettings.lambda_min", self.lambda_min, lambda v: 0 <= v <= FORCE_MAX, _FORCE)
        real_number("StaticsSettings.pitch_step", self.pitch_step, lambda v: 0 < v <= math.pi / 2, angle)
        real_number("StaticsSettings.roll_step", self.roll_step, lambda v: 0 < v <= math.pi / 2, angle)
        ok = lambda v: 0 < v <= self.pitch_step  # noqa: E731
        real_number(
            "StaticsSettings.pitch_tolerance", self.pitch_tolerance, ok, "an angle in (0, pitch_step] rad"
        )
        if self.roll is not None:
            real_number(
                "StaticsSettings.roll", self.roll, lambda v: abs(v) < math.pi / 2, "None or |roll| < pi/2"
            )


@dataclass(frozen=True)
class MinimumThrust:
    """The least thrust of one case (``ClimbStatics.solve``); slope frame S, N, m, rad.

    ``min_total_thrust_N``: the least sum of the fans' thrusts (each within ``max_thrust`` if
    ``feasible``: min_max_fan_thrust_N <= max_thrust); ``min_max_fan_thrust_N``: the least largest
    fan; both ``inf`` if no thrust holds the robot (the rest is then None). ``posture_pitch``,
    ``posture_roll``, ``rotation`` (R_SB): the least total's posture; ``feet``, ``fan_positions``
    (n, 3): from the COM; ``foot_forces``, ``fan_forces`` (n, 3): on the robot; ``fan_thrusts``: T_i.
    """

    slope: float
    mu: float
    stance: str
    deflection: float
    max_thrust: float
    weight: float
    min_total_thrust_N: float
    min_max_fan_thrust_N: float
    feasible: bool
    posture_pitch: float | None = None
    posture_roll: float | None = None
    rotation: np.ndarray | None = field(default=None, repr=False)
    feet: np.ndarray | None = field(default=None, repr=False)
    foot_forces: np.ndarray | None = field(default=None, repr=False)
    fan_positions: np.ndarray | None = field(default=None, repr=False)
    fan_forces: np.ndarray | None = field(default=None, repr=False)
    fan_thrusts: np.ndarray | None = field(default=None, repr=False)

    @property
    def thrust_to_weight(self) -> float:
        """min_total_thrust_N over the weight m g."""
        return self.min_total_thrust_N / self.weight


@dataclass(frozen=True)
class _Postures:
    """B postures: pitch, roll (B,) rad; rotation R_SB (B, 3, 3); feet (B, n_stance, 3), m, S."""

    pitch: np.ndarray
    roll: np.ndarray
    rotation: np.ndarray
    feet: np.ndarray


class _Program:
    """The cone program of one slope, friction, stance, fan model and objective, for any posture,
    in units of the weight: x = [f_j (3 each), t_i (3 each), T_i, (s, the largest T_i)].

    Clarabel's form ``A x + s = b``, s in: zero cones (the balance; ``t_i = T_i a_i`` for a fixed
    axis), a nonnegative cone (``f_z >= lambda_min``, ``0 <= T_i [<= cap] [<= s]``, the half-space
    ``a_i . t_i >= 0``), second-order cones ((u, v): |v| <= u) ``(mu f_z, f_x, f_y)``, ``(T_i, t_i)``
    and ``(tan(delta) a_i . t_i, (I - a_i a_i') t_i)``. ``gravity``: the weight in S per unit
    weight; ``lambda_min``, ``cap`` (T_max, or None) per unit weight; ``objective``: "total" or
    "max". The entries that turn with the body are filled per posture into a template built once,
    and Clarabel's data updated in place (no new set-up): ~0.25 ms a posture.
    """

    def __init__(self, gravity, mu, n_stance, fans, lambda_min, moment, objective, cap) -> None:
        self.fans, self.n_s, self.n_f, self.moment = fans, n_stance, len(fans.axes), moment
        self.i_t, self.i_T = 3 * n_stance, 3 * (n_stance + self.n_f)
        self.n = self.i_T + self.n_f + (objective == "max")
        self.q = np.zeros(self.n)
        self.q[[self.n - 1] if objective == "max" else slice(self.i_T, self.i_T + self.n_f)] = 1.0
        self._axis = self._half = self._cone = None  # (rows, columns) filled per posture
        self._a, self.b, self.cones = self._template(gravity, mu, lambda_min, objective, cap)
        pattern = self._a != 0
        pattern[3 : 3 + 3 * moment, : self.i_T] = True
        for entries in (self._axis, self._half, self._cone):
            if entries is not None:
                pattern[entries] = True
        csc = sparse.csc_matrix(pattern.astype(float))
        self._structure = csc.indices, csc.indptr, csc.shape
        self._entries = csc.indices, np.repeat(np.arange(self.n), np.diff(csc.indptr))
        self._p, self._solver = sparse.csc_matrix((self.n, self.n)), None
        self._settings = clarabel.DefaultSettings()
        self._settings.presolve_enable = self._settings.input_sparse_dropzeros = False  # A updated in place
        self._fallbacks = [clarabel.DefaultSettings() for _ in range(2)]  # more regularisation
        self._fallbacks[0].static_regularization_constant = 1e-6  # the default: 1e-8
        self._fallbacks[1].static_regularization_constant = 1e-5
        for settings in (self._settings, *self._fallbacks):
            settings.verbose = False

    def _template(self, gravity, mu: float, lambda_min: float, objective: str, cap: float | None):
        """(A with the fixed entries, b, cones); records the entries ``matrix`` fills."""
        n, n_s, n_f, i_t, i_T, delta = self.n, self.n_s, self.n_f, self.i_t, self.i_T, self.fans.deflection
        fixed, half, conic = delta == 0.0, math.pi / 2 <= delta < math.pi, 0.0 < delta < math.pi / 2
        a, b = np.zeros((6 + 6 * n_s + 20 * n_f, n)), np.zeros(6 + 6 * n_s + 20 * n_f)  # rows to spare
        feet, fans, thrusts, forces = (
            np.arange(n_s),
            np.arange(n_f),
            i_T + np.arange(n_f),
            i_t + np.arange(3 * n_f),
        )
        a[:3, :i_T], b[:3] = np.tile(np.eye(3), n_s + n_f), -gravity
        row = 3 + 3 * self.moment
        if fixed:  # t_i - T_i a_i = 0
            a[row + np.arange(3 * n_f), forces] = 1.0
            self._axis = row + np.arange(3 * n_f), np.repeat(thrusts, 3)
            row += 3 * n_f
        cones, start = [clarabel.ZeroConeT(row)], row
        a[row + feet, 3 * feet + 2], b[row + feet] = -1.0, -lambda_min
        a[row + n_s + fans, thrusts] = -1.0
        row += n_s + n_f
        if cap is not None:
            a[row + fans, thrusts], b[row + fans] = 1.0, cap
            row += n_f
        if objective == "max":
            a[row + fans, thrusts], a[row + fans, n - 1] = 1.0, -1.0
            row += n_f
        if half:  # -a_i . t_i <= 0
            self._half = np.repeat(row + fans, 3), forces
            row += n_f
        cones.append(clarabel.NonnegativeConeT(row - start))
        for j in feet:
            a[row : row + 3, 3 * j : 3 * j + 3] = -np.array([[0, 0, mu], [1, 0, 0], [0, 1, 0]])
            row += 3
        cones += [clarabel.SecondOrderConeT(3)] * n_s
        if not fixed:
            for i in fans:
                a[row, i_T + i], a[row + 1 : row + 4, i_t + 3 * i : i_t + 3 * i + 3] = -1.0, -np.eye(3)
                row += 4
            cones += [clarabel.SecondOrderConeT(4)] * n_f
        if conic:  # rows (-tan(delta) a', a a' - I) per fan
            self._cone = (
                (row + np.arange(4 * n_f)).repeat(3),
                np.tile(forces.reshape(n_f, 1, 3), (1, 4, 1)).ravel(),
            )
            row += 4 * n_f
            cones += [clarabel.SecondOrderConeT(4)] * n_f
        return a[:row], b[:row], cones

    def matrix(self, rotation: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """A's CSC data (in the template's structure) at the posture ``rotation`` (R_SB) on
        ``feet`` (n_s, 3, m, S, from the COM)."""
        a = self._a.copy()
        axes = self.fans.axes @ rotation.T
        if self.moment:
            a[3:6, : self.i_T] = np.hstack([*skew(feet), *skew(self.fans.positions @ rotation.T)])
        for entries in (self._axis, self._half):
            if entries is not None:
                a[entries] = -axes.ravel()
        if self._cone is not None:
            tan, blocks = math.tan(self.fans.deflection), np.einsum("fi,fj->fij", axes, axes) - np.eye(3)
            a[self._cone] = np.concatenate([-tan * axes[:, None, :], blocks], axis=1).ravel()
        return a[self._entries]

    def solve(self, rotation: np.ndarray, feet: np.ndarray) -> tuple[float, np.ndarray | None]:
        """(least objective per unit weight, x) at a posture; (inf, None) if infeasible there."""
        data = self.matrix(rotation, feet)
        a = lambda: sparse.csc_matrix((data, *self._structure[:2]), shape=self._structure[2])  # noqa: E731
        if self._solver is None:
            self._solver = clarabel.DefaultSolver(self._p, self.q, a(), self.b, self.cones, self._settings)
        else:
            self._solver.update(A=data)
        solution = self._solver.solve()
        for settings in self._fallbacks:  # seen: an infeasible posture left uncertified
            if solution.status in _SOLVED + _INFEASIBLE:
                break
            solution = clarabel.DefaultSolver(self._p, self.q, a(), self.b, self.cones, settings).solve()
        if solution.status in _INFEASIBLE:
            return math.inf, None
        if solution.status not in _SOLVED:
            raise RuntimeError(f"wair.statics: the cone program was not solved: {solution.status}")
        x = np.array(solution.x)
        return float(self.q @ x), x


class ClimbStatics:
    """The least thrust of one robot (``params``, default Husky), fan model (``fans``, default
    ``FanModel.from_params(params)``) and ``settings`` on any slope, friction and stance (the
    module docstring gives the statics, the cone program and the posture search)."""

    def __init__(
        self,
        params: HuskyParams | None = None,
        fans: FanModel | None = None,
        settings: StaticsSettings | None = None,
    ) -> None:
        self.params = p = HuskyParams() if params is None else params
        self.fans = FanModel.from_params(p) if fans is None else fans
        self.settings = StaticsSettings() if settings is None else settings
        self.weight = p.mass * p.gravity
        self._legs = Hrom(p) if self.settings.posture_limit else None
        self._grids: dict[str, np.ndarray] = {}

    def postures(self, stance: str, pitch, roll) -> _Postures:
        """The body at ``pitch`` and ``roll`` (rad, broadcast to (B,)) on ``stance``'s feet."""
        p, legs = self.params, list(STANCES[stance])
        pitch, roll = (
            a.astype(float) for a in np.broadcast_arrays(np.atleast_1d(pitch), np.atleast_1d(roll))
        )
        rot = np.stack([rotation_zyx(np.array([r, psi, 0.0])) for psi, r in zip(pitch, roll)])
        # Mid-stance (no step): the feet under the hips around the COM, relative to the COM.
        y0 = p.vlip_height
        feet = [footholds(p.hip_offsets, y0, psi, 0.0, 0.0, legs, r) for psi, r in zip(pitch, roll)]
        return _Postures(pitch, roll, rot, np.stack(feet) - [0.0, 0.0, y0])

    def legs_fit(self, stance: str, posture: _Postures) -> np.ndarray:
        """(B,) bool: every leg of ``stance`` within the hip-angle and leg-length limits in the
        ``posture`` (all True with ``posture_limit=False``), by the generated leg inverse kinematics
        with the slope frame as the world; the other legs stand under their hips, unchecked. A
        pitch outside ``pitch_range`` does not fit either."""
        inside = np.ones(len(posture.pitch), dtype=bool)
        if self.settings.pitch_range is not None:
            lo, hi = self.settings.pitch_range
            inside = (posture.pitch >= lo - 1e-12) & (posture.pitch <= hi + 1e-12)
        if self._legs is None:
            return inside
        p, legs, n = self.params, list(STANCES[stance]), len(posture.pitch)
        feet = np.einsum("bij,lj->bli", posture.rotation, p.hip_offsets)
        feet[..., 2] = 0.0
        feet[:, legs] = posture.feet + [0.0, 0.0, p.vlip_height]
        zeros = np.zeros(n)
        q = np.column_stack([zeros, zeros, zeros + p.vlip_height, posture.roll, posture.pitch, zeros])
        q_leg = self._legs.leg_states_from_footholds(q, feet.reshape(n, 12)).reshape(n, 4, 3)[:, legs]
        return (
            inside
            & (np.abs(q_leg[..., :2]).max(axis=(1, 2)) <= p.hip_angle_max)
            & (q_leg[..., 2].min(axis=1) >= p.leg_length_min)
            & (q_leg[..., 2].max(axis=1) <= p.leg_length_max)
        )

    def grid(self, stance: str) -> np.ndarray:
        """The posture grid (k, 2: pitch, roll; rad) of ``stance``: rolls at ``roll_step`` through 0
        (or the held roll); at each, the pitches at ``pitch_step`` through 0 inside the run of
        pitches nearest 0 where the legs fit, and that run's two ends (found to 0.05 deg).
        ValueError if no posture fits."""
        if stance not in STANCES:
            raise ValueError(f"stance: expected one of {tuple(STANCES)}, got {stance!r}")
        if stance not in self._grids:
            s, reach = self.settings, math.pi / 2
            if s.posture_limit:
                reach = min(self.params.hip_angle_max + math.radians(0.1), math.radians(89.0))
            fine = np.radians(np.arange(-math.degrees(reach), math.degrees(reach) + 1e-9, 0.05))
            points = []
            for roll in [s.roll] if s.roll is not None else _axis(reach, s.roll_step):
                fits = np.concatenate(
                    [[False], self.legs_fit(stance, self.postures(stance, fine, roll)), [False]]
                )
                if fits.any():  # the run through the fitting pitch k nearest 0 (indices padded by 1)
                    k = 1 + int(np.argmin(np.where(fits[1:-1], np.abs(fine), np.inf)))
                    lo, hi = k - int(np.argmin(fits[k::-1])), k + int(np.argmin(fits[k:])) - 2
                    inside = [x for x in _axis(reach, s.pitch_step) if fine[lo] < x < fine[hi]]
                    points += [(x, roll) for x in [fine[lo], *inside, fine[hi]]]
            if not points:
                raise ValueError(
                    f"ClimbStatics: no posture puts the legs of stance {stance!r} within their limits"
                )
            self._grids[stance] = np.array(points)
        return self._grids[stance]

    def solve(self, slope: float, mu: float, stance: str = "pair") -> MinimumThrust:
        """The least thrust on a ``slope`` (rad, in [0, pi/2]) with friction ``mu`` (> 0) on
        ``stance`` ("pair" or "four")."""
        slope = real_number("slope", slope, lambda v: 0 <= v <= math.pi / 2, "an angle in [0, pi/2] rad")
        mu = real_number("mu", mu, lambda v: 0 < v <= MU_MAX, f"a friction coefficient in (0, {MU_MAX:g}]")
        self.grid(stance)
        w, n_s, cap = self.weight, len(STANCES[stance]), self.fans.max_thrust / self.weight * (1 + 1e-6)
        gravity = slope_rotation(slope).T @ np.array([0.0, 0.0, -1.0])  # the weight in S, per unit weight
        problem = (gravity, mu, n_s, self.fans, self.settings.lambda_min / w, self.settings.moment_balance)
        out = {"slope": slope, "mu": mu, "stance": stance, "weight": w}
        out |= {"deflection": self.fans.deflection, "max_thrust": self.fans.max_thrust}
        program = _Program(*problem, "total", None)
        best, _, usable = self._search(program, stance)
        if best is None:
            return MinimumThrust(
                **out, min_total_thrust_N=math.inf, min_max_fan_thrust_N=math.inf, feasible=False
            )
        rating, worst, _ = self._search(_Program(*problem, "max", None), stance, usable, best)
        value, x = self._solve_at(program, stance, best)
        if worst <= cap < x[program.i_T : program.i_T + program.n_f].max():  # the least total overloads a fan
            program = _Program(*problem, "total", cap)
            best = self._search(program, stance, usable, rating)[0]
            value, x = self._solve_at(program, stance, best)
        posture = self.postures(stance, best[0], best[1])
        rot = posture.rotation[0]
        return MinimumThrust(
            **out,
            min_total_thrust_N=value * w if value > TIE else 0.0,  # zero to the solver's tolerance
            min_max_fan_thrust_N=worst * w if worst > TIE else 0.0,
            feasible=bool(worst <= cap),
            posture_pitch=float(best[0]),
            posture_roll=float(best[1]),
            rotation=rot,
            feet=posture.feet[0],
            foot_forces=x[: program.i_t].reshape(n_s, 3) * w,
            fan_positions=self.fans.positions @ rot.T,
            fan_forces=x[program.i_t : program.i_T].reshape(program.n_f, 3) * w,
            fan_thrusts=x[program.i_T : program.i_T + program.n_f] * w,
        )

    def _solve_at(self, program: _Program, stance: str, point: np.ndarray) -> tuple[float, np.ndarray]:
        posture = self.postures(stance, point[0], point[1])
        value, x = program.solve(posture.rotation[0], posture.feet[0])
        if x is None:
            raise RuntimeError(f"wair.statics: the program at the posture found, {point} rad, is infeasible")
        return value, x

    def _value(self, program: _Program, stance: str, point) -> float:
        """The program's value (units of weight) at [pitch, roll]; INFEASIBLE where it or the legs are."""
        posture = self.postures(stance, point[0], point[1])
        if not self.legs_fit(stance, posture)[0]:
            return INFEASIBLE
        return min(program.solve(posture.rotation[0], posture.feet[0])[0], INFEASIBLE)

    def _search(self, program: _Program, stance: str, usable: np.ndarray | None = None, extra=None):
        """(posture [pitch, roll] (rad) or None, least value per unit weight, the grid's feasible
        points) of ``program``: the best point of the grid (only its ``usable`` points, if given,
        and ``extra``; among values within ``TIE`` the nearest the slope-aligned pose), refined to
        ``pitch_tolerance`` unless zero: by bounded Brent within a ``pitch_step`` and the legs' run
        with a held roll, else by Nelder-Mead. (None, inf, []) if no grid posture is feasible."""
        s, grid = self.settings, self.grid(stance)
        points = grid if usable is None else usable
        points = points if extra is None else np.vstack([points, extra])
        posture = self.postures(stance, points[:, 0], points[:, 1])
        values = np.array(
            [program.solve(posture.rotation[k], posture.feet[k])[0] for k in range(len(points))]
        )
        low, usable = float(values.min()), points[np.isfinite(values)]
        if not math.isfinite(low):
            return None, math.inf, usable
        near = points[values <= low + TIE]
        best = near[np.argmin(np.linalg.norm(near, axis=1))]
        if low <= TIE:
            return best, low, usable
        if s.roll is not None:
            bounds = np.clip(
                best[0] + np.array([-s.pitch_step, s.pitch_step]), grid[:, 0].min(), grid[:, 0].max()
            )
            f = lambda x: self._value(program, stance, (x, best[1]))  # noqa: E731
            refined = minimize_scalar(
                f, bounds=bounds, method="bounded", options={"xatol": s.pitch_tolerance}
            )
            point = np.array([refined.x, best[1]])
        else:
            steps = 0.5 * np.diag([s.pitch_step, s.roll_step])
            simplex = np.array(
                [best] + [best - e if np.abs(best + e).max() > math.pi / 2 else best + e for e in steps]
            )
            options = {"xatol": s.pitch_tolerance, "fatol": TIE, "initial_simplex": simplex}
            refined = minimize(
                lambda z: self._value(program, stance, z), best, method="Nelder-Mead", options=options
            )
            point = refined.x
        if refined.fun < low - TIE:
            return point, float(refined.fun), usable
        return best, low, usable


def _axis(reach: float, step: float) -> list[float]:
    """The multiples of ``step`` in [-reach, reach] (rad)."""
    n = math.floor(reach / step + 1e-9)
    return list(step * np.arange(-n, n + 1))
