"""Body-fixed fans in the HROM closed loop: the allocation keeps every fan in its cone and range,
the plant turns the held thrust with the body, and the climb with them is what it is.

References: SciPy's convex hull of the polytope's vertices, quadprog on the allocation QP's own
data, the closed-form minimum-norm allocation, the plant's world-force path with the fan
rotations recomputed at every RK4 stage, and the logged pose and world-frame thrust (angles
re-derived by hand). The verdicts of the climb at 0, 20 and 45 degrees are stated as found.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial import Delaunay

import wair
from wair.control import contact
from wair.control.contact import ThrustAllocator, min_norm_allocation
from wair.control.fans import CAP_BAND, CONE_FACES, FanCone
from wair.geometry import rotation_zyx, slope_rotation
from wair.sim.hrom import run_hrom
from wair.sim.plant import HromPlant
from wair.sim.scenario import Scenario, rk4_step

P = wair.HuskyParams()
T_MAX = P.thruster_max_thrust
SLOPE = math.radians(40.0)


def _vertices(cone: FanCone) -> np.ndarray:
    """The polytope's vertices as its docstring defines them: the origin and rings on the sphere."""
    d, n = cone.modelled, math.ceil(cone.modelled / CAP_BAND - 1e-9)
    points = [[0.0, 0.0, 0.0], [0.0, 0.0, cone.t_max]]
    for j in range(1, n + 1):
        for k in range(CONE_FACES):
            th, a = j * d / n, 2 * math.pi * k / CONE_FACES
            points.append(
                cone.t_max * np.array([math.sin(th) * math.cos(a), math.sin(th) * math.sin(a), math.cos(th)])
            )
    return np.array(points)


def _inside(cone: FanCone, t: np.ndarray, capped: bool = True) -> np.ndarray:
    c, u, lo, hi = cone.rows(capped)
    return (t @ c.T <= u + 1e-12).all(axis=1) & (t >= lo).all(axis=1) & (t <= hi).all(axis=1)


@pytest.mark.parametrize("degrees", [5.0, 20.0, 45.0, 90.0])
def test_the_polytope_is_the_hull_of_its_vertices_inside_the_cone(degrees: float) -> None:
    """The rows of ``FanCone.rows`` are the convex hull of the origin and the rings (SciPy's
    Delaunay on 2e5 random points: the same points inside), the hull lies inside the exact set
    (angle <= deflection, |t| <= t_max), and its conservatism is the docstring's."""
    cone = FanCone(math.radians(degrees), T_MAX)
    rng = np.random.default_rng(0)
    t = rng.uniform(-T_MAX, T_MAX, (200_000, 3))
    inside = _inside(cone, t)
    assert np.array_equal(inside, Delaunay(_vertices(cone)).find_simplex(t) >= 0)
    t_in = t[inside]
    assert np.all(cone.angles(t_in) <= math.radians(degrees) + 1e-12)
    assert np.all(np.linalg.norm(t_in, axis=1) <= T_MAX * (1 + 1e-12))
    capacity = {5.0: 0.999, 20.0: 0.991, 45.0: 0.963, 90.0: 0.921}[degrees]
    assert cone.capacity() == pytest.approx(capacity, abs=5e-4)
    if degrees < 90.0:  # mid-face deflection atan(tan(d) cos(pi/8)): 18.6 of 20, 42.7 of 45 degrees
        b = math.pi / CONE_FACES
        edge = np.array([[math.cos(b), math.sin(b), 0.0]]) * math.tan(math.radians(degrees)) * math.cos(b)
        assert _inside(cone, edge + [0.0, 0.0, 1.0]).all()
        assert not _inside(cone, 1.001 * edge + [0.0, 0.0, 1.0]).any()


def _problem(rng: np.random.Generator, plant: HromPlant, scale: float):
    """(fan map B, u_e, fan rotations) of a random pose on the 40 degree slope and a wrench about
    the climb's (``scale`` times it: > 1.5 is beyond reach)."""
    s = slope_rotation(SLOPE)
    x = plant.state(
        [0, 0, 0.4], s @ rotation_zyx(rng.uniform(-0.3, 0.3, 3) + [0, 0.6, 0]), np.zeros(3), np.zeros(3)
    )
    q = x[:6]
    force = s @ [rng.uniform(30, 55), rng.uniform(-3, 3), rng.uniform(40, 60)]
    wrench = scale * np.concatenate([force, rng.uniform(-1.0, 1.0, 3)])
    model = plant.model
    u = model.wrench_generalized_force(q, wrench)
    return model.fan_generalized_force_jacobians(q, np.zeros(12))[1], u, model.fan_rotations(q)


@pytest.mark.parametrize("degrees", [0.0, 20.0, 45.0, 120.0])
def test_every_allocated_fan_is_inside_its_cone_and_range(degrees: float) -> None:
    """Random poses and wrenches, within reach and far beyond it: every fan's thrust within the
    deflection of its axis (the modelled one: a half-space beyond 90 degrees) to 1e-12 rad and
    at most T_max; the world forces are the fan-frame thrusts rotated, the residual is what the
    thrusts leave of u_e, and a wrench realised to 1e-7 is not saturated."""
    rng = np.random.default_rng(1)
    plant = HromPlant(P, SLOPE)
    alloc = ThrustAllocator(T_MAX, deflection=math.radians(degrees))
    modelled = min(math.radians(degrees), math.pi / 2)
    for k in range(60):
        b, u, rot = _problem(rng, plant, (0.7, 1.0, 3.0)[k % 3])
        a = alloc.solve(b, u, rotations=rot)
        assert a.frame == "fan"
        assert np.all(a.angles <= modelled + 1e-12) and np.all(a.norms <= T_MAX * (1 + 1e-12))
        np.testing.assert_allclose(
            a.angles, np.arctan2(np.hypot(a.thrusts[:, 0], a.thrusts[:, 1]), a.thrusts[:, 2])
        )
        np.testing.assert_allclose(a.forces, np.einsum("fij,fj->fi", rot, a.thrusts), atol=1e-12)
        np.testing.assert_allclose(a.residual, u - b @ a.thrusts.ravel(), atol=1e-12)
        if np.abs(a.residual).max() < 1e-7:
            assert not a.saturated


def test_within_the_cones_the_closed_form_is_the_answer() -> None:
    """When the minimum-norm allocation is inside every cone and the range it is returned as it
    is ("min_norm"): exact and optimal."""
    rng = np.random.default_rng(2)
    plant = HromPlant(P, SLOPE)
    alloc = ThrustAllocator(T_MAX, deflection=math.radians(45.0))
    used = 0
    for _ in range(40):
        b, u, rot = _problem(rng, plant, 0.8)
        need = min_norm_allocation(b, u)
        if FanCone(math.radians(45.0), T_MAX).angles(need).max() > math.radians(45.0):
            continue
        a = alloc.solve(b, u, rotations=rot)
        used += 1
        assert a.status == "min_norm" and not a.saturated
        np.testing.assert_allclose(a.thrusts, need, atol=1e-9)
    assert used > 10


def test_the_allocation_qp_is_the_optimum_of_its_polytope() -> None:
    """The QP path (no closed form) against quadprog on the same data (the elastic QP with the
    whole polytope, ``_ConeQps``): the same thrusts to 1e-6 N, where the wrench is within reach
    and where it is beyond (both solvers exact)."""
    quadprog = pytest.importorskip("quadprog")
    rng = np.random.default_rng(3)
    plant = HromPlant(P, SLOPE)
    cone = FanCone(math.radians(20.0), T_MAX)
    qps = contact._ConeQps(cone)
    for k in range(20):
        b, u, _ = _problem(rng, plant, (0.9, 2.0)[k % 2])
        t, status, _ = qps.solve(b, u, capped=True)
        data = qps._data[True]
        lo, hi = data["l_box"], data["u_box"]
        box = hi < 1e19
        rows = [data["A"], -data["C"], np.eye(24), -np.eye(24)[box]]
        rhs = [u, -data["u"], lo, -hi[box]]
        x = quadprog.solve_qp(data["H"], -data["g"], np.vstack(rows).T, np.concatenate(rhs), 6)[0]
        assert status == "solved"
        np.testing.assert_allclose(t, x[:12].reshape(4, 3), atol=1e-6)


def test_a_fixed_axis_cannot_push_sideways() -> None:
    """Fixed axes (deflection 0), all along body z: a wrench with a force across them cannot be
    realised at any thrust. The fans stay on their axes, the allocation is saturated, what the
    task ``needed`` is inf, and the moment is kept before the force."""
    plant = HromPlant(P, 0.0)
    q = np.zeros(6)
    model = plant.model
    u = model.wrench_generalized_force(q, np.array([10.0, 0.0, 50.0, 0.2, -0.1, 0.0]))
    b = model.fan_generalized_force_jacobians(q, np.zeros(12))[1]
    a = ThrustAllocator(T_MAX, deflection=0.0).solve(b, u, rotations=model.fan_rotations(q))
    assert a.saturated and a.needed == math.inf
    assert np.abs(a.thrusts[:, :2]).max() <= 1e-9 and np.all(a.angles <= 1e-9)
    np.testing.assert_allclose(a.residual[0], 10.0, atol=1e-6)  # the force across the axes
    assert np.abs(a.residual[2:]).max() <= 1e-6  # the rest realised


def test_free_direction_fans_keep_the_world_model() -> None:
    """Deflection pi: world forces (``thruster_map``), the old closed form, no rotations needed;
    with them, each force's angle from its fan's axis."""
    plant = HromPlant(P, SLOPE)
    s = slope_rotation(SLOPE)
    x = plant.state([0, 0, 0.4], s @ rotation_zyx([0.0, 0.6, 0.0]), np.zeros(3), np.zeros(3))
    q, model = x[:6], plant.model
    u = model.wrench_generalized_force(q, np.concatenate([s @ [45.0, 1.0, 40.0], [0.2, -0.3, 0.1]]))
    b = model.thruster_map(q)
    alloc = ThrustAllocator(T_MAX)
    assert alloc.free_direction and alloc.frame == "world"
    a = alloc.solve(b, u)
    np.testing.assert_allclose(a.forces, min_norm_allocation(b, u), atol=1e-9)
    assert np.isnan(a.angles).all()
    rot = model.fan_rotations(q)
    axes = rot[:, :, 2]
    by_hand = np.arccos(np.einsum("fi,fi->f", axes, a.forces) / np.linalg.norm(a.forces, axis=1))
    np.testing.assert_allclose(alloc.solve(b, u, rotations=rot).angles, by_hand, atol=1e-7)


def test_bad_fan_inputs_are_refused() -> None:
    for bad in (-0.1, math.pi + 1e-9, math.nan):
        with pytest.raises(ValueError, match="deflection"):
            ThrustAllocator(T_MAX, deflection=bad)
    b = np.hstack([np.eye(6), np.eye(6)])
    with pytest.raises(ValueError, match="rotations"):
        ThrustAllocator(T_MAX, deflection=0.3).solve(b, np.ones(6))
    with pytest.raises(ValueError, match="rotations"):
        ThrustAllocator(T_MAX, deflection=0.3).solve(b, np.ones(6), rotations=np.eye(3))
    with pytest.raises(ValueError, match="frame"):
        HromPlant(P, SLOPE).integrate(
            np.zeros(12), np.zeros(12), np.zeros(12), np.zeros((4, 3)), (), 1e-3, 1, "body"
        )


# ----------------------------------------------------------------------------- plant


@pytest.mark.parametrize("slope_deg", [0.0, 40.0, 90.0])
def test_the_plant_turns_the_held_thrust_with_the_body(slope_deg: float) -> None:
    """Thrusts held in the fan frames (``frame="fan"``, tilted axes) move the body as world forces
    recomputed from the pose at every RK4 stage would (the world path, ``foothold_dynamics``, fed
    ``fan_rotations(q) t`` per stage), to 1e-12; and the chart model's fan axes are the body's in
    the world (R_WB a_i) at any slope."""
    axes = np.array([[0.3, 0.0, 1.0], [-0.3, 0.0, 1.0], [0.3, 0.2, -1.0], [0.0, 0.5, 0.5]])
    params = wair.HuskyParams(thruster_axes=axes, thruster_deflection=math.radians(45.0))
    plant = HromPlant(params, math.radians(slope_deg))
    s = slope_rotation(math.radians(slope_deg))
    r_wb = s @ rotation_zyx([0.1, -0.2, 0.3])
    x = plant.state(s @ [0, 0, 0.4], r_wb, [0.2, 0.0, -0.1], [0.8, -1.5, 0.6])
    feet = (s @ np.column_stack([P.hip_offsets[:, :2], np.zeros(4)]).T).T
    rng = np.random.default_rng(4)
    t_fan = rng.normal(0, 8, 12)
    lam = np.concatenate([rng.normal(0, 10, 3), np.zeros(6), rng.normal(0, 10, 3)])
    model = plant.model
    np.testing.assert_allclose(model.fan_rotations(x[:6])[:, :, 2], params.thruster_axes @ r_wb.T, atol=1e-12)

    def accel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        world = np.einsum("fij,fj->fi", model.fan_rotations(q), t_fan.reshape(4, 3)).ravel()
        return model.foothold_dynamics(q, v, world, feet.ravel(), lam)

    q, v = rk4_step(accel, x[:6].copy(), x[6:].copy(), 1e-3, 10)
    got = plant.integrate(x, t_fan, lam, feet, (0, 3), 1e-3, 10, frame="fan")
    np.testing.assert_allclose(got, np.concatenate([q, v]), rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------- the climb


@pytest.fixture(scope="module")
def climb():
    """The paper's scenario with the default fans (body-fixed, +z, 20 degree vanes, 30 N)."""
    return run_hrom(Scenario(), compare_vlip=False)


def test_every_logged_fan_is_inside_its_cone(climb) -> None:
    """The angle of each fan's logged world force from its axis, re-derived from the logged body
    pose (ZYX angles) and the axes of husky.toml, is within the cone on every row to 1e-9 rad,
    and is the logged angle (1e-9 rad); no fan beyond T_max; the "fan_cone" check is clean."""
    log, s = climb.log, climb.summary
    r_wb = np.stack([rotation_zyx(e) for e in np.column_stack([log["roll"], log["pitch"], log["yaw"]])])
    for i, leg in enumerate(wair.LEGS):
        f = np.column_stack([log[f"thrust_{leg}_{a}"] for a in "xyz"])
        axis = r_wb @ P.thruster_axes[i]
        angle = np.arctan2(np.linalg.norm(np.cross(axis, f), axis=1), np.einsum("ki,ki->k", axis, f))
        assert np.all(angle <= P.thruster_deflection + 1e-9), leg
        np.testing.assert_allclose(angle, log[f"thrust_{leg}_angle"], rtol=0, atol=1e-9)
        assert np.all(np.linalg.norm(f, axis=1) <= T_MAX * (1 + 1e-9))
    assert s["checks"]["fan_cone"]["violation_steps"] == 0
    assert (
        s["checks"]["fan_cone"]["margin"] >= -1e-12
    )  # 0 at the edge: the pyramid's vertices lie on the cone
    thrust = s["hrom"]["thrust"]
    assert thrust["max_angle_deg"] <= math.degrees(P.thruster_deflection) + 1e-7
    assert thrust["fan_model"] == {
        "axes_body": P.thruster_axes.tolist(),
        "deflection_deg": pytest.approx(20.0, abs=0.01),
        "max_thrust_N": T_MAX,
        "model": "body-fixed",
        "held_in": "fan frames",
    }


def test_the_default_climb_succeeds_with_its_fans_vectored_by_posture(climb) -> None:
    """40 degrees, mu 0.5, 20 degree vanes: the climb succeeds within every limit. The posture law
    pitches the body about 39 degrees from the slope (within its leg limits, 40.7), which points
    the fans' axes near the force eq. 10 asks of them (about 42 degrees from the slope normal):
    the median fan is 2.7 degrees off its axis, and the vanes reach their 20 degrees only around
    the velocity step at 5 s, where the QP keeps them in their cones and still realises the
    wrench exactly."""
    log, s = climb.log, climb.summary
    assert s["success"] and s["completed"], s["failure"]
    angles = np.degrees(np.column_stack([log[f"thrust_{leg}_angle"] for leg in wair.LEGS])).max(axis=1)
    assert np.median(angles) < 5.0
    at_limit = log["t"][angles >= math.degrees(P.thruster_deflection) - 1e-6]
    assert len(at_limit) > 5 and np.all((at_limit > 4.9) & (at_limit < 5.3))
    assert s["hrom"]["thrust"]["saturated_steps"] == 0 and s["hrom"]["thrust"]["max_wrench_residual"] < 1e-6
    assert 35.0 < s["hrom"]["attitude"]["posture_pitch_deg"]["mean"] < 41.0


def test_the_vlip_prediction_transfers_but_for_the_thrust_turning_with_the_body(climb) -> None:
    """The thrust is held in the fan frames over an MPC step, so it turns with the body: against
    the world-held force of the VLIP's one-step prediction the COM moves by (omega x F) dt^3 / (6 m)
    (F the fans' total force, omega the body's rate: up to 2e-6 m along the slope here). With that
    accounted for, the HROM's COM after a step is the VLIP's prediction to 1e-6 m, as with world-
    held (free-direction) thrust."""
    log = climb.log
    force = sum(np.column_stack([log[f"thrust_{leg}_{a}"] for a in "xyz"]) for leg in wair.LEGS)
    omega = np.column_stack([log["omega_x"], log["omega_y"], log["omega_z"]])
    turn = np.cross(omega, force) @ slope_rotation(SLOPE)[:, 0] * 0.01**3 / (6 * P.mass)
    ok = (log["thrust_saturated"][:-1] == 0) & (log["thrust_saturated"][1:] == 0)
    err = log["model_pred_error"][:-1]
    assert ok.sum() > 900
    assert np.nanmax(np.abs(err[ok])) > 1e-6  # the turn shows
    assert np.nanmax(np.abs(err[ok] - turn[:-1][ok])) <= 1e-6


def test_wider_vanes_realise_the_same_climb(climb) -> None:
    """45 degree vanes: the same climb as with 20 (the COM and pose to 1e-9): wherever the 20 degree
    cones bind the allocation still realises the wrench exactly, and a fan-frame thrust realising
    a wrench applies the same body wrench over the step whatever its split."""
    wide = run_hrom(Scenario(params={"thruster_deflection": math.radians(45.0)}), compare_vlip=False)
    assert wide.summary["success"]
    for name in ("x", "p_z", "pitch"):
        np.testing.assert_allclose(wide.log[name], climb.log[name], rtol=0, atol=1e-9)
    assert math.degrees(max(wide.log[f"thrust_{leg}_angle"].max() for leg in wair.LEGS)) <= 45.0 + 1e-7


def test_fixed_axis_fans_cannot_climb_40_degrees() -> None:
    """Fixed axes (0 degrees): the fans push only along body z, and the posture law's pitch (30
    degrees at the start, at most 40.7 within the leg limits) leaves body z short of the force
    eq. 10 asks (about 42 degrees from the slope normal): no thrust realises the wrench from the
    first step ("cone-limited"), the COM sinks, and the climb fails on tracking at 0.26 s; the
    body is lost (attitude beyond 60 degrees) at 0.36 s. The fans never leave their axes."""
    s = run_hrom(Scenario(params={"thruster_deflection": 0.0}), compare_vlip=False).summary
    assert not s["success"] and not s["completed"]
    assert s["failure"]["constraint"] == "tracking" and s["failure"]["time_s"] == pytest.approx(0.26)
    assert "attitude error" in s["failure"]["reason"] and s["checks"]["divergence"]["violation_steps"] == 1
    thrust = s["hrom"]["thrust"]
    assert thrust["cone_limited_steps"] == s["steps"] and thrust["needed_max_N"] is None
    assert thrust["max_angle_deg"] <= 1e-7 and s["checks"]["fan_cone"]["violation_steps"] == 0


def test_with_20_N_body_fixed_fans_the_climb_is_lost() -> None:
    """20 N per fan with 20 degree vanes: saturated from 0.63 s, cone-limited at times; the
    attitude leaves its bound at 1.36 s and the body is lost at 1.42 s (with free-direction fans
    of 20 N the climb completes, failing on tracking: ``test_hrom_sim``)."""
    s = run_hrom(Scenario(params={"thruster_max_thrust": 20.0}), compare_vlip=False).summary
    assert not s["success"] and not s["completed"]
    assert s["failure"]["constraint"] == "attitude" and s["failure"]["time_s"] == pytest.approx(1.36)
    assert s["checks"]["thrust"]["first_violation_s"] == pytest.approx(0.63)
    assert s["hrom"]["thrust"]["cone_limited_steps"] > 0


def test_a_fan_outside_its_cone_fails_the_run(monkeypatch) -> None:
    """The "fan_cone" check: an allocation whose fan leaves its cone (forced here: the allocation
    never does) fails the run at that step, naming the fan and its angle."""
    solve = ThrustAllocator.solve

    def leaky(self, *args, **kwargs):
        a = solve(self, *args, **kwargs)
        a.angles[2] = P.thruster_deflection + 1e-6
        return a

    monkeypatch.setattr(ThrustAllocator, "solve", leaky)
    s = run_hrom(Scenario(duration=0.2), compare_vlip=False).summary
    assert not s["success"] and s["failure"]["constraint"] == "fan_cone" and s["failure"]["time_s"] == 0.0
    assert s["failure"]["reason"].startswith("fan FL at 20.002 deg from its axis (1e-06 rad beyond its cone")
    assert s["checks"]["fan_cone"]["violation_steps"] == 20
