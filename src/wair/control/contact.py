"""Contact and thrust: the foot forces and thruster forces that realise the VLIP MPC's wrench.

1. ``ForceDistribution``: a QP that splits the MPC's total ground force between the stance
   feet so that their COP is the planned one, each foot inside its friction pyramid;
2. ``ThrustAllocator``: the four fans' thrusts for a desired generalised force u_e, each fan
   within its cone about its body-fixed axis and its thrust range (``FanCone``: a pyramid and a
   cap inscribed in them), or for free-direction fans within the thrust limit (closed form, else
   a QP); ``min_norm_allocation``: the unconstrained thrust the task needs.

The QPs are ``wair.control.qp``'s: ``CompiledQp`` (ProxSuite compiled, with ``ProxQp``'s warm ->
cold retry, its answers certified, and the exact active-set rescue) for the feet and
free-direction fans, its exact active-set solve (DAQP) for body-fixed fans; their statuses are
that module's vocabulary.
Frames: slope frame S for the foot forces (``(-lambda_x, 0, lambda_y)`` in S is the VLIP's
ground force of eq. 10 on the robot), each fan's own frame F_i (z along its axis,
``Hrom.fan_rotations``) or the world frame W for the fans' thrusts; see ``wair.geometry``. SI
units, rad.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np

from ..geometry import cone_margin
from .fans import FanCone
from .qp import CompiledQp, QpSettings, solve_exact

# ----------------------------------------------------------------------------- friction


def _pyramid_rows(mu: float) -> np.ndarray:
    """Rows c with c . f <= 0: the regular eight-sided pyramid around the cone |f_t| <= mu f_n.

    Faces at every 45 degrees, each tangent to the cone: exact along the slope axes (so every
    sagittal force the MPC admits, |lambda_x| <= mu lambda_y, is realisable with no lateral
    force) and at most 1/cos(22.5 deg) - 1 = 8.2 % outside the cone between the faces. The
    exact cone is checked on the result (``cone_margin``).
    """
    rows = []
    for k in range(8):
        a = k * math.pi / 4
        rows.append([math.cos(a), math.sin(a), -mu])
    return np.array(rows)


# ----------------------------------------------------------------------------- force distribution


@dataclass
class Distribution:
    """Result of ``ForceDistribution.solve``.

    ``forces`` (n_feet, 3): foot forces on the robot, N, slope frame S. ``residual`` (4): the
    part of [F_x, F_y, F_z (N), COP moment (N m)] not realised (0 when feasible).
    ``cone_margin`` (n_feet): ``mu f_n - |f_t|``, N, of the exact cone. ``status`` the ProxSuite
    status name, ``iterations``, ``solve_time_us`` (wall time of the whole call).
    """

    forces: np.ndarray
    residual: np.ndarray
    cone_margin: np.ndarray
    status: str
    iterations: int
    solve_time_us: float

    @property
    def feasible(self) -> bool:
        """The commanded total force and COP are realised to 1e-6 and every foot is in its cone."""
        worst = max(map(abs, self.residual.tolist()))  # floats: NumPy's reductions are slow on 4 entries
        return worst <= 1e-6 and min(self.cone_margin.tolist()) >= -1e-6


class ForceDistribution:
    """Split a total ground force between stance feet: a QP on ProxSuite, built once.

    Decision variables: the foot forces f_i (3 each, N, slope frame S, on the robot) and
    elastic slacks s+, s- >= 0 (4 each) of the four equalities

        sum_i f_i = F                                   (total force, 3 rows)
        sum_i f_z,i (x_i - x_cop) = 0                   (the feet's COP along S-x is x_cop)

    with ``F = [-lambda_x, 0, lambda_y]`` from the VLIP MPC. Inequalities: each f_i in the
    eight-sided friction pyramid (``_pyramid_rows``) and ``f_z,i >= f_min``. Cost:

        sum_i (|f_t,i|^2 / n_i + eps f_z,i^2) + rho . (s+ + s-)

    where n_i is the share of the normal force the two equalities of f_z imply for a pair of
    feet (for any other count, equal shares): tangential forces in proportion to the normal
    ones, the split that keeps every foot equally far from slipping. The shares depend on the
    footholds and the COP only, so within a gait step only the right-hand side changes and
    ProxSuite keeps its factorisation. The slacks carry an exact (L1) penalty: when
    the commanded force and COP are realisable they are realised exactly (to the solver
    tolerance, 1e-9), and when they are not the QP returns the closest realisable forces and
    the unrealised part in ``residual``, in the order: the normal force is kept first (penalty
    1e5 per N), then the COP (1e4 per N m), then the tangential force (1e3 per N): the body is
    not dropped to keep the COP, and traction is what gives way at the friction limit. The
    lateral COP is not constrained: for two feet it follows from the normal split.
    """

    def __init__(self, mu: float, n_feet: int = 2, f_min: float = 0.0) -> None:
        if not (np.isfinite(mu) and mu > 0):
            raise ValueError(f"mu: expected a positive friction coefficient, got {mu!r}")
        if not (isinstance(n_feet, int) and n_feet >= 1):
            raise ValueError(f"n_feet: expected a positive int, got {n_feet!r}")
        if not (np.isfinite(f_min) and f_min >= 0):
            raise ValueError(f"f_min: expected a non-negative force in N, got {f_min!r}")
        self.mu, self.n_feet, self.f_min = float(mu), n_feet, float(f_min)
        nf = 3 * n_feet
        self._n = nf + 8
        pyramid = _pyramid_rows(self.mu)
        n_in = 9 * n_feet + 8
        c = np.zeros((n_in, self._n))
        for i in range(n_feet):
            c[8 * i : 8 * i + 8, 3 * i : 3 * i + 3] = pyramid
            c[8 * n_feet + i, 3 * i + 2] = 1.0
        c[9 * n_feet :, nf:] = np.eye(8)
        self._c = c
        self._l = np.concatenate([np.full(8 * n_feet, -1e20), np.full(n_feet, self.f_min), np.zeros(8)])
        self._u = np.concatenate([np.zeros(8 * n_feet), np.full(n_feet, 1e20), np.full(8, 1e20)])
        rho = np.array([1e3, 1e3, 1e5, 1e4])  # per N, per N m for the COP row
        self._g = np.concatenate([np.zeros(nf), rho, rho])
        self._a = np.zeros((4, self._n))
        self._a[:, nf : nf + 4] = np.eye(4)
        self._a[:, nf + 4 :] = -np.eye(4)
        for i in range(n_feet):
            self._a[0:3, 3 * i : 3 * i + 3] = np.eye(3)
        self._h = np.zeros((self._n, self._n))
        self._h[nf:, nf:] = 1e-8 * np.eye(8)
        # Feasible and bounded by construction (elastic); its cold start is from no guess.
        self._qp = CompiledQp(self._n, 4, n_in, QpSettings(max_iter=1000, cold_guess="none"))
        self._initialised = False
        self._key = None
        self._lock = threading.Lock()

    def normal_split(self, feet_x: np.ndarray, normal: float, x_cop: float) -> np.ndarray:
        """Normal forces (N) that the total ``normal`` and the COP ``x_cop`` (m, S-x) imply."""
        if self.n_feet == 2 and abs(feet_x[1] - feet_x[0]) > 1e-9:
            w = (feet_x[1] - x_cop) / (feet_x[1] - feet_x[0])
            return normal * np.array([w, 1.0 - w])
        return np.full(self.n_feet, normal / self.n_feet)

    def solve(self, feet: np.ndarray, force: np.ndarray, x_cop: float) -> Distribution:
        """Foot forces realising the total ``force`` (3, N, S) with the COP at ``x_cop`` (m, S-x).

        ``feet`` (n_feet, 2 or 3): foot positions in S (m); only S-x enters the COP row.
        """
        feet = np.asarray(feet, dtype=float)
        force = np.asarray(force, dtype=float)
        if feet.shape[0] != self.n_feet or feet.ndim != 2 or feet.shape[1] < 1:
            raise ValueError(f"feet: expected shape ({self.n_feet}, 2 or 3), got {feet.shape}")
        f = force.tolist() if force.shape == (3,) else None
        if f is None or not all(map(math.isfinite, f)):  # floats: NumPy is slow on a few numbers
            raise ValueError(f"force: expected 3 finite numbers (N, slope frame), got {force!r}")
        if not (math.isfinite(x_cop) and all(map(math.isfinite, feet.ravel().tolist()))):
            raise ValueError("feet and x_cop: expected finite positions in m")
        with self._lock:  # one QP object: calls from several threads take turns
            return self._solve(feet, [*f, 0.0], float(x_cop))

    def _solve(self, feet: np.ndarray, rhs: list[float], x_cop: float) -> Distribution:
        """``solve`` of checked inputs; ``rhs``: the equalities' right-hand side [F (3, N, S), 0]."""
        t0 = time.perf_counter_ns()
        nf = 3 * self.n_feet
        a = self._a
        qp = self._qp
        b = np.array(rhs)
        key = (tuple(feet[:, 0].tolist()), x_cop)
        if key != self._key:  # new stance: new weights and COP row; else only b changes
            self._key = key
            shares = np.maximum(self.normal_split(feet[:, 0], 1.0, x_cop), 1e-3)
            h = self._h
            for i in range(self.n_feet):
                w = 2.0 / shares[i]
                h[3 * i, 3 * i] = h[3 * i + 1, 3 * i + 1] = w
                h[3 * i + 2, 3 * i + 2] = 2e-6 * w
            a[3, 2:nf:3] = feet[:, 0] - x_cop
            if self._initialised:
                qp.update(H=h, A=a, b=b, update_preconditioner=False)
            else:
                qp.init(h, self._g, a, b, self._c, self._l, self._u)
                self._initialised = True
        else:
            qp.update_b(b)
        status = qp.solve()
        z = qp.x
        forces = z[:nf].reshape(self.n_feet, 3).copy()
        residual = b - a[:, :nf] @ z[:nf]
        return Distribution(
            forces=forces,
            residual=residual,
            cone_margin=cone_margin(forces, self.mu),
            status=status,
            iterations=qp.iterations,
            solve_time_us=(time.perf_counter_ns() - t0) * 1e-3,
        )


# ----------------------------------------------------------------------------- thrust allocation

#: Exact (L1) penalties of the allocation QPs on the unrealised wrench: per N, per N m (moment first).
_RHO = np.array([1e2, 1e2, 1e2, 1e4, 1e4, 1e4])


@dataclass
class Allocation:
    """Result of ``ThrustAllocator.solve``.

    ``thrusts`` (4, 3): the fans' thrusts in ``frame``, "fan" (each in its own frame, body-fixed
    fans) or "world" (free-direction fans), rows FR, HR, FL, HL, each in its set; ``forces`` (4, 3):
    the same as world forces at the pose of the call, N; ``norms`` (4): |t_i|, N; ``angles`` (4):
    each from its axis, rad (NaN for free-direction fans solved without ``rotations``).
    ``residual`` (6): the part of the desired generalised force not realised (N, N m).
    ``saturated``: the desired force could not be realised by the fans. ``status`` ("min_norm"
    when the closed form sufficed, else the QP's, ``wair.control.qp``'s vocabulary),
    ``iterations`` (all QP passes),
    ``solve_time_us`` (wall time of the whole call); ``needed``: the largest fan thrust the task
    asks for whatever the limit, N (the minimum-norm allocation, or for body-fixed fans outside
    their cones the QP's within the cones and without the limit; inf if no thrust within the
    cones realises the wrench).
    """

    thrusts: np.ndarray
    frame: str
    forces: np.ndarray
    norms: np.ndarray
    angles: np.ndarray
    residual: np.ndarray
    saturated: bool
    status: str
    iterations: int
    solve_time_us: float
    needed: float


class ThrustAllocator:
    """The four fans' thrusts t with ``B t = u_e``, each fan within its cone and range.

    ``u_e`` is the desired generalised force (eq. 7), ``B`` the map of the variables to it. Body-
    fixed fans (``deflection`` < pi, rad): t in the fans' own frames, ``B = d u_e / d t_fan`` (the
    generated ``Hrom.fan_generalized_force_jacobians``; u_e is linear in t_fan), each fan in its
    ``FanCone``. Free-direction fans (``deflection`` = pi, the model before fans had axes): t the
    world forces, ``B`` the generated ``thruster_map``, each ``|t_i| <= f_max``.

    1. The minimum-norm allocation ``t = B' (B B')^-1 u`` (thrust shared as evenly as the wrench
       allows) in closed form: the answer when every fan is inside its exact set (checked), being
       then the optimum of every QP below.
    2. Otherwise a QP in t and elastic slacks s+, s- >= 0 of the six equalities ``B t + s+ - s- =
       u``, cost ``|t|^2 / 2 + rho . (s+ + s-)`` (and a small regulariser on s): an exact (L1)
       penalty, so the wrench is realised exactly whenever some allocation within the
       constraints realises it, and otherwise the closest one is returned, the moment rows
       weighted 100x (per N m against per N): the attitude is kept before the translation.

       - Body-fixed fans: first each fan in its pyramid with no thrust limit (``FanCone.rows``):
         its largest fan is what the task ``needed`` (inf if even then the wrench is not
         realised), and the answer if within f_max; else the same QP with the whole polytope
         (the limit too). Both solved exactly by DAQP (``_ConeQps`` says why not ProxSuite).
       - Free-direction fans: ProxSuite, warm-started from the previous solve; the 2-norm ball of
         each fan is replaced by an outer polytope, the box ``|t_i,k| <= f_max`` and two
         supporting planes ``n . t_i <= f_max``, at the direction of the previous step's force
         and at that of the minimum-norm force.

    Every answer is then put into the fan's exact set (``FanCone.clip``; for free-direction fans
    scaled onto the ball, a few percent at most where the QP's direction turned away from both
    planes), so the returned thrusts never leave it, at the cost of a small residual. The result
    is marked saturated when the residual exceeds ``tol`` (N, or N m x 10: at a 0.1 m lever).
    """

    def __init__(self, f_max: float, tol: float = 1e-3, deflection: float = math.pi) -> None:
        if not (np.isfinite(f_max) and f_max > 0):
            raise ValueError(f"f_max: expected a positive thrust limit in N, got {f_max!r}")
        if not (np.isfinite(deflection) and 0.0 <= deflection <= math.pi):
            raise ValueError(f"deflection: expected a cone half-angle in [0, pi] rad, got {deflection!r}")
        self.f_max, self.tol, self.deflection = float(f_max), float(tol), float(deflection)
        self.free_direction = self.deflection >= math.pi
        self.frame = "world" if self.free_direction else "fan"
        self.cone = None if self.free_direction else FanCone(self.deflection, self.f_max)
        self._qp = _BallQp(self.f_max) if self.free_direction else _ConeQps(self.cone)
        self._lock = threading.Lock()

    def solve(
        self,
        thrust_map: np.ndarray,
        u_des: np.ndarray,
        fast_path: bool = True,
        rotations: np.ndarray | None = None,
    ) -> Allocation:
        """Fan thrusts for the generalised force ``u_des`` (6, N and N m) through ``thrust_map``
        (6, 12: B of the class docstring). ``rotations`` (4, 3, 3): fan frame to world
        (``Hrom.fan_rotations``), required for body-fixed fans (world forces and angles), optional
        for free-direction ones (their angles). ``fast_path=False`` skips step 1 (for tests)."""
        t0 = time.perf_counter_ns()
        b = np.asarray(thrust_map, dtype=float)
        u_des = np.asarray(u_des, dtype=float)
        if b.shape != (6, 12) or u_des.shape != (6,):
            raise ValueError(f"thrust_map (6, 12) and u_des (6,) expected, got {b.shape}, {u_des.shape}")
        if not (np.isfinite(b).all() and _finite(u_des)):
            raise ValueError("thrust_map and u_des: expected finite numbers")
        if rotations is not None:
            rotations = np.asarray(rotations, dtype=float)
            if rotations.shape != (4, 3, 3) or not _finite(rotations):
                raise ValueError(f"rotations: expected (4, 3, 3) finite fan rotations, got {rotations.shape}")
        elif not self.free_direction:
            raise ValueError("rotations: body-fixed fans need their fan rotations (Hrom.fan_rotations)")
        with self._lock:  # one QP object and the previous directions: calls take turns
            return self._allocate(b, u_des, fast_path, rotations, t0)

    def _allocate(self, b, u_des, fast_path, rotations, t0: int) -> Allocation:
        need = (b.T @ np.linalg.solve(b @ b.T, u_des)).reshape(4, 3)
        need_norms = np.sqrt((need * need).sum(axis=1))
        if self.free_direction:
            thrusts, norms, status, iterations, needed = self._ball(b, u_des, need, need_norms, fast_path)
            forces = thrusts
            angles = (  # the forces in the fan frames (R' f), then their angle from z
                np.full(4, math.nan)
                if rotations is None
                else FanCone.angles(np.matmul(forces[:, None, :], rotations)[:, 0, :])
            )
        else:
            need_angles = self.cone.angles(need)
            thrusts, status, iterations, needed = self._cones(
                b, u_des, need, need_norms, need_angles, fast_path
            )
            closed = thrusts is need  # the closed form: its norms and angles are the need's
            norms = need_norms if closed else np.sqrt((thrusts * thrusts).sum(axis=1))
            forces = np.matmul(rotations, thrusts[:, :, None])[:, :, 0]
            angles = need_angles if closed else self.cone.angles(thrusts)
        residual = u_des - b @ thrusts.ravel()
        saturated = self._short(residual)
        elapsed = (time.perf_counter_ns() - t0) * 1e-3
        return Allocation(
            thrusts,
            self.frame,
            forces,
            norms,
            angles,
            residual,
            saturated,
            status,
            iterations,
            elapsed,
            needed,
        )

    def _short(self, residual: np.ndarray) -> bool:
        """The residual (6) beyond ``tol``: N, and N m x 10 (at a 0.1 m lever)."""
        r = [abs(v) for v in residual.tolist()]  # floats: NumPy is slow on six numbers
        return max(nan_max(r[:3]), 10.0 * nan_max(r[3:])) > self.tol

    def _ball(self, b, u_des, need, need_norms, fast_path) -> tuple[np.ndarray, np.ndarray, str, int, float]:
        """Free-direction fans: the closed form or the QP, scaled onto the ball; (forces, norms,
        status, iterations, needed)."""
        f_max, needed = self.f_max, nan_max(need_norms.tolist())
        if fast_path and needed <= f_max:
            forces, status, iterations = need, "min_norm", 0
        else:
            forces, status, iterations = self._qp.solve(b, u_des, need, need_norms)
        norms = np.sqrt((forces * forces).sum(axis=1))
        over = norms > f_max
        if over.any():
            forces[over] *= (f_max / norms[over])[:, None]
            norms = np.minimum(norms, f_max)
        self._qp.remember(forces, norms)
        return forces, norms, status, iterations, needed

    def _cones(
        self, b, u_des, need, need_norms, need_angles, fast_path
    ) -> tuple[np.ndarray, str, int, float]:
        """Body-fixed fans: the closed form (``need``, its ``need_norms`` and ``need_angles``) if
        inside the cones, else the QPs, clipped into the set."""
        cone, f_max = self.cone, self.f_max
        inside = nan_max(need_angles.tolist()) <= cone.modelled
        needed = nan_max(need_norms.tolist())
        if inside and fast_path and needed <= f_max:
            return need, "min_norm", 0, needed
        iterations = 0
        if not inside or not fast_path:
            t, status, iterations = self._qp.solve(b, u_des, capped=False)
            largest = float(np.sqrt((t * t).sum(axis=1)).max())
            if not inside:  # what the task needs within the cones: inf if no thrust realises it
                needed = math.inf if self._short(u_des - b @ t.ravel()) else largest
            if largest <= f_max:
                return cone.clip(t), status, iterations, needed
        t, status, more = self._qp.solve(b, u_des, capped=True)
        return cone.clip(t), status, iterations + more, needed


def _finite(a: np.ndarray) -> bool:
    """Every entry of the small array ``a`` is finite (floats: NumPy is slow on a few numbers)."""
    return all(map(math.isfinite, a.ravel().tolist()))


def nan_max(values: list[float]) -> float:
    """The largest of the floats ``values`` as NumPy's ``max`` has it (NaN if one is): for a few
    numbers, where NumPy's call costs more than the work."""
    return math.nan if any(map(math.isnan, values)) else max(values)


def _allocation_data(slack_weight: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(H, g, A) of the allocation QPs: cost |t|^2 / 2 + rho . (s+ + s-) + ``slack_weight`` |s|^2 / 2
    (a regulariser: the penalty stays exact, its slope at s = 0 being rho), A = [B, I, -I] with B
    (the first 12 columns) set per call."""
    h = np.zeros((24, 24))
    h[:12, :12] = np.eye(12)
    h[12:, 12:] = slack_weight * np.eye(12)
    a = np.zeros((6, 24))
    a[:, 12:18] = np.eye(6)
    a[:, 18:24] = -np.eye(6)
    return h, np.concatenate([np.zeros(12), _RHO, _RHO]), a


class _ConeQps:
    """The two allocation QPs of body-fixed fans: each fan in its pyramid, without and with (the
    whole ``FanCone`` polytope) its thrust limit; rows constant, only B and u change. Solved by
    DAQP (``wair.control.qp.solve_exact``, exact, cold), not ProxSuite: the polytope's vertices are
    degenerate (nine active rows at full axial thrust) and a saturated QP is nearly an LP, where on
    the recorded QPs of saturated climbs ProxSuite took up to 0.9 s (12000 iterations) or called
    the (always feasible) QP infeasible, and DAQP solves each in under 0.4 ms. The slacks'
    regulariser is 1e-4: with 1e-8, DAQP failed on 21 of those 81 QPs (7 of them cycling)."""

    def __init__(self, cone: FanCone) -> None:
        h, g, self._a = _allocation_data(1e-4)
        self._data = {}
        for capped in (False, True):
            rows, upper, lo, hi = cone.rows(capped)
            k = len(rows)
            c = np.zeros((4 * k, 24))
            for i in range(4):
                c[k * i : k * (i + 1), 3 * i : 3 * i + 3] = rows
            box_lo = np.concatenate([np.tile(lo, 4), np.zeros(12)])
            box_hi = np.concatenate([np.tile(hi, 4), np.full(12, 1e20)])
            self._data[capped] = {"H": h, "g": g, "A": self._a, "C": c, "l": np.full(4 * k, -1e20)}
            self._data[capped] |= {"u": np.tile(upper, 4), "l_box": box_lo, "u_box": box_hi}

    def solve(self, b: np.ndarray, u_des: np.ndarray, capped: bool) -> tuple[np.ndarray, str, int]:
        self._a[:, :12] = b
        data = self._data[capped]
        data["b"] = u_des
        x, status, iterations = solve_exact(data)
        return x[:12].reshape(4, 3).copy(), status, iterations


class _BallQp:
    """The allocation QP of free-direction fans (``ThrustAllocator``): box and two supporting planes
    per fan, at the previous step's direction and the minimum-norm one. (A cheaper fallback that
    gives up force along its own direction was tried and dropped: in the paper's climb the COM then
    lags, the MPC answers with more traction, whose moment needs yet more thrust, and the loop runs
    away.)"""

    def __init__(self, f_max: float) -> None:
        self._h, self._g, self._a = _allocation_data(1e-8)
        self._c = np.zeros((8, 24))
        self._l, self._u = np.full(8, -1e20), np.full(8, f_max)
        self._lb = np.concatenate([np.full(12, -f_max), np.zeros(12)])
        self._ub = np.concatenate([np.full(12, f_max), np.full(12, 1e20)])
        self._previous = np.tile([0.0, 0.0, 1.0], (4, 1))  # last step's force directions
        self._f_max = f_max
        self._qp = None

    def remember(self, forces: np.ndarray, norms: np.ndarray) -> None:
        big = norms > 1e-6 * self._f_max
        self._previous[big] = forces[big] / norms[big, None]

    def solve(self, b, u_des, need, need_norms) -> tuple[np.ndarray, str, int]:
        self._a[:, :12] = b
        c = self._c
        c[:] = 0.0
        for i in range(4):
            c[2 * i, 3 * i : 3 * i + 3] = self._previous[i]
            if need_norms[i] > 1e-9:
                c[2 * i + 1, 3 * i : 3 * i + 3] = need[i] / need_norms[i]
        if self._qp is None:
            # Warm-started it usually takes a few iterations; after a jump (a gait step) that start
            # can stall, so a short warm attempt (40) is followed, if needed, by a cold one (300).
            self._qp = CompiledQp(24, 6, 8, QpSettings(max_iter=300, warm_max_iter=40), box=True)
            self._qp.init(self._h, self._g, self._a, u_des, c, self._l, self._u, self._lb, self._ub)
        else:
            self._qp.update(A=self._a, b=u_des, C=c, update_preconditioner=False)
        status = self._qp.solve()
        return self._qp.x[:12].reshape(4, 3).copy(), status, self._qp.iterations


def min_norm_allocation(thruster_map: np.ndarray, u_des: np.ndarray) -> np.ndarray:
    """The unconstrained minimum-norm thrusts (4, 3, N, in the frame of ``thruster_map``'s
    variables) for ``u_des``: the thrust the task needs, whatever the limit and the cones."""
    f, *_ = np.linalg.lstsq(np.asarray(thruster_map, dtype=float), np.asarray(u_des, dtype=float), rcond=None)
    return f.reshape(4, 3)
