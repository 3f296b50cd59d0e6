"""The HROM closed loop (``wair.sim.hrom``, ``wair.control.hrom``) is right.

Pieces first, each against an independent computation: the generated leg inverse kinematics
against the generated forward kinematics (eq. 3) and a hand-written inverse, the chart change
of the plant against a plain-Euler plant, the plant's free flight against rigid-body mechanics
(energy, momentum, parabola), the force distribution and the thrust allocation against their
defining equations (the free-direction allocation: the body-fixed one is in
``test_fans_closed_loop``). Then the closed loop on the paper's scenario, with 20 N thrusters,
beyond reach and diverging, each with its verdict. Tolerances are stated in each test.
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import leg_ik

import wair
from wair.control.contact import ForceDistribution, ThrustAllocator, min_norm_allocation
from wair.geometry import cone_margin, euler_zyx, rotation_log, rotation_zyx, slope_rotation
from wair.sim.plant import HromPlant
from wair.sim.scenario import Scenario

P = wair.HuskyParams()
M, G = P.mass, P.gravity


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


# ----------------------------------------------------------------------------- rotations


def test_rotation_helpers_invert_each_other() -> None:
    """euler_zyx inverts rotation_zyx (|pitch| < pi/2) and rotation_log is the angle-axis, to 1e-12."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        e = np.array([rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)])
        np.testing.assert_allclose(euler_zyx(rotation_zyx(e)), e, atol=1e-12)
        r = random_rotation(rng)
        w = rotation_log(r)
        angle = np.linalg.norm(w)
        k = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / max(angle, 1e-300)
        np.testing.assert_allclose(np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k, r, atol=1e-10)
    s = slope_rotation(np.radians(40))
    np.testing.assert_allclose(s[:, 0], [np.cos(np.radians(40)), 0, np.sin(np.radians(40))], atol=1e-15)
    np.testing.assert_allclose(euler_zyx(s), [0, -np.radians(40), 0], atol=1e-15)


# ----------------------------------------------------------------------------- legs


def test_generated_leg_ik_inverts_the_generated_foot_kinematics() -> None:
    """``leg_states_from_footholds`` of the generated eq. 3 feet gives back the legs (|angles| <
    60 deg), to 1e-12, and agrees with the inverse written by hand."""
    rng = np.random.default_rng(1)
    hrom = wair.Hrom()
    n = 500
    q = np.column_stack([rng.uniform(-1, 1, (n, 3)), rng.uniform(-0.5, 0.5, (n, 3))])
    legs = np.stack(
        [rng.uniform(-1.04, 1.04, (n, 4)), rng.uniform(-1.04, 1.04, (n, 4)), rng.uniform(0.2, 0.55, (n, 4))],
        axis=-1,
    )
    feet = hrom.foot_positions(np.concatenate([q, legs.reshape(n, 12)], axis=1))
    back = hrom.leg_states_from_footholds(q, feet.reshape(n, 12)).reshape(n, 4, 3)
    np.testing.assert_allclose(back, legs, atol=1e-12)
    for k in range(0, n, 10):
        d = (feet[k] - q[k, :3]) @ rotation_zyx(q[k, 3:]) - P.hip_offsets
        np.testing.assert_allclose(leg_ik(d), legs[k], atol=1e-12)


@pytest.mark.parametrize("slope_deg", [0.0, 40.0, 90.0])
def test_plant_leg_states_reach_the_footholds(slope_deg: float) -> None:
    """The chart model's generated leg states put its feet on the footholds, to 1e-12 m, and the
    plant's body leg states (the chart's phi plus the slope) are those the body's own geometry
    gives (hand-written inverse of eq. 3 in the body frame), to 1e-12."""
    rng = np.random.default_rng(2)
    plant = HromPlant(P, slope=np.radians(slope_deg))
    s = slope_rotation(np.radians(slope_deg))
    for _ in range(50):
        r_wb = s @ rotation_zyx(rng.uniform(-0.3, 0.3, 3))
        x = plant.state(s @ [0, 0, 0.4] + rng.uniform(-0.05, 0.05, 3), r_wb, np.zeros(3), np.zeros(3))
        feet = (s @ np.column_stack([P.hip_offsets[:, :2], np.zeros(4)]).T).T + rng.uniform(-0.1, 0.1, (4, 3))
        q_d = np.concatenate([x[:6], plant.model.leg_states_from_footholds(x[:6], feet.ravel())])
        np.testing.assert_allclose(plant.model.foot_positions(q_d), feet, atol=1e-12)
        np.testing.assert_allclose(plant.body_rotation(x), r_wb, atol=1e-12)
        d = (feet - x[:3]) @ r_wb - P.hip_offsets
        np.testing.assert_allclose(plant.leg_states(x, feet), leg_ik(d), atol=1e-12)


# ----------------------------------------------------------------------------- plant


def _energy(plant: HromPlant, x: np.ndarray) -> float:
    """Kinetic plus potential energy, J (eq. 5 with the 1/2 on the rotational term)."""
    m = plant.model.mass_matrix(x[:6])
    return float(0.5 * x[6:] @ m @ x[6:] + P.mass * P.gravity * x[2])


def _momentum(plant: HromPlant, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(linear momentum, kg m/s; angular momentum about the COM, kg m^2/s), world frame."""
    r_wb = plant.body_rotation(x)
    return P.mass * x[6:9], r_wb @ P.inertia @ r_wb.T @ plant.angular_velocity(x)


def _forces(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return rng.normal(0, 8, 12), np.concatenate([rng.normal(0, 10, 3), np.zeros(6), rng.normal(0, 10, 3)])


@pytest.mark.parametrize("slope_deg", [40.0, 90.0])
def test_chart_plant_is_the_same_rigid_body(slope_deg: float) -> None:
    """Under the same thrust and foot forces, the chart plant and a plain-Euler plant (slope 0)
    move the body the same way: position and rotation agree to 1e-9 after 0.2 s."""
    rng = np.random.default_rng(3)
    chart, plain = HromPlant(P, slope=np.radians(slope_deg)), HromPlant(P, slope=0.0)
    r0 = rotation_zyx([0.2, -0.4, 0.3])  # away from pitch = -90 deg for the plain chart
    feet = np.array([[0.2, -0.1, -0.4], [-0.2, -0.1, -0.4], [0.2, 0.1, -0.4], [-0.2, 0.1, -0.4]])
    f_t, lam = _forces(rng)
    xs = [p.state([0, 0, 0], r0, [0.3, -0.1, 0.2], [0.5, -0.2, 0.8]) for p in (chart, plain)]
    for _ in range(20):
        xs = [p.integrate(x, f_t, lam, feet, (0, 3), 1e-3, 10) for p, x in zip((chart, plain), xs)]
    np.testing.assert_allclose(xs[0][:3], xs[1][:3], atol=1e-9)
    np.testing.assert_allclose(chart.body_rotation(xs[0]), plain.body_rotation(xs[1]), atol=1e-9)
    np.testing.assert_allclose(chart.angular_velocity(xs[0]), plain.angular_velocity(xs[1]), atol=1e-8)


def test_integrate_equals_the_composed_dynamics() -> None:
    """One RK4 step of ``integrate`` (the fused ``foothold_dynamics``) equals RK4 built on the
    composed path: leg states from the footholds, thrust's generalised force, forward dynamics."""
    rng = np.random.default_rng(4)
    plant = HromPlant(P, slope=np.radians(40))
    s = slope_rotation(np.radians(40))
    x = plant.state(s @ [0, 0, 0.4], s @ rotation_zyx([0.1, -0.05, 0.2]), [0.4, 0, 0.1], [0.3, -0.4, 0.2])
    feet = (s @ np.column_stack([P.hip_offsets[:, :2], np.zeros(4)]).T).T
    f_t, lam = _forces(rng)
    model = plant.model

    def derivative(x: np.ndarray) -> np.ndarray:
        q, v = x[:6], x[6:]
        q_l = model.leg_states_from_footholds(q, feet.ravel())
        return np.concatenate(
            [v, model.forward_dynamics(q, v, model.thrust_generalized_force(q, f_t), q_l, lam)]
        )

    h = 1e-3
    k1 = derivative(x)
    k2 = derivative(x + h / 2 * k1)
    k3 = derivative(x + h / 2 * k2)
    k4 = derivative(x + h * k3)
    expected = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(plant.integrate(x, f_t, lam, feet, (0, 3), h, 1), expected, rtol=0, atol=1e-13)


@pytest.mark.parametrize("slope_deg", [0.0, 40.0, 90.0])
def test_free_body_falls_as_a_rigid_body(slope_deg: float) -> None:
    """No thrust, no foot forces, 1 s of RK4 at 1 kHz, tumbling: the COM follows the parabola
    p0 + v0 t - g t^2/2 e_z (to 1e-10 m; RK4 is exact on it), linear momentum gains m g t
    (1e-10), angular momentum about the COM is constant (1e-9 relative) and so is the energy
    (1e-8 relative)."""
    plant = HromPlant(P, slope=np.radians(slope_deg))
    s = slope_rotation(np.radians(slope_deg))
    p0, v0, w0 = np.array([0.1, -0.2, 0.5]), np.array([0.4, 0.1, 2.0]), np.array([1.5, -2.0, 3.0])
    x = plant.state(p0, s @ rotation_zyx([0.1, 0.2, -0.1]), v0, w0)
    e0, (lin0, ang0) = _energy(plant, x), _momentum(plant, x)
    feet = np.zeros((4, 3))
    zero = np.zeros(12)
    for _ in range(100):
        x = plant.integrate(x, zero, zero, feet, (), 1e-3, 10)
    t = 1.0
    np.testing.assert_allclose(x[:3], p0 + v0 * t - 0.5 * G * t * t * np.array([0, 0, 1]), atol=1e-10)
    lin, ang = _momentum(plant, x)
    np.testing.assert_allclose(lin, lin0 - M * G * t * np.array([0, 0, 1]), atol=1e-10)
    np.testing.assert_allclose(ang, ang0, atol=1e-9 * np.linalg.norm(ang0))
    assert abs(_energy(plant, x) - e0) <= 1e-8 * abs(e0)


# ----------------------------------------------------------------------------- force distribution

FEET = np.array([[0.15, -0.10, 0.0], [-0.15, 0.10, 0.0]])  # FR, HL footholds, slope frame


@pytest.mark.parametrize("mu", [0.3, 0.5, 1.0])
def test_distribution_reproduces_total_force_and_cop_when_feasible(mu: float) -> None:
    """|lambda_x| <= mu lambda_y and the COP between the feet: the foot forces sum to the
    commanded force and put the COP at x_cop to 1e-7 N (N m), every foot inside its exact cone,
    tangential forces in proportion to the normal ones (equal friction use)."""
    rng = np.random.default_rng(5)
    dist = ForceDistribution(mu)
    for _ in range(200):
        lam_y = rng.uniform(2, 80)
        force = np.array([rng.uniform(-mu, mu) * lam_y, 0.0, lam_y])
        x_cop = rng.uniform(-0.14, 0.14)
        feet = FEET + np.array([rng.uniform(-0.1, 0.1), 0, 0])
        x_cop += feet[:, 0].mean()
        r = dist.solve(feet, force, x_cop)
        assert r.feasible, r
        np.testing.assert_allclose(r.forces.sum(axis=0), force, atol=1e-7)
        assert abs(r.forces[:, 2] @ (feet[:, 0] - x_cop)) <= 1e-7
        assert np.all(cone_margin(r.forces, mu) >= -1e-7)
        ratio = r.forces[:, 0] / r.forces[:, 2]
        np.testing.assert_allclose(ratio, force[0] / force[2], atol=1e-6)


def test_distribution_reports_what_it_cannot_realise() -> None:
    """Traction beyond the cone: the feet stay inside their pyramids (8.2 % of mu at most
    outside the exact cone, here none since the force is sagittal), the normal force and the
    COP are kept, and the unrealised traction is the residual. A COP outside the feet is
    reported in the COP row, with the whole normal force kept on the nearer foot."""
    dist = ForceDistribution(0.5)
    r = dist.solve(FEET, np.array([15.0, 0.0, 20.0]), 0.05)
    assert not r.feasible
    np.testing.assert_allclose(r.residual, [5.0, 0, 0, 0], atol=1e-6)
    assert np.all(r.cone_margin >= -1e-7)
    r = dist.solve(FEET, np.array([2.0, 0.0, 20.0]), 0.3)
    assert not r.feasible and abs(r.residual[3]) > 1.0
    np.testing.assert_allclose(r.forces[:, 2], [20.0, 0.0], atol=1e-6)


# ----------------------------------------------------------------------------- thrust allocation


def test_allocation_is_exact_and_minimal_within_the_limit() -> None:
    """A wrench within reach: B_t f = u_e to 1e-7, every |f_i| <= f_max, and f is the
    minimum-norm allocation (to 1e-6 N)."""
    rng = np.random.default_rng(6)
    plant = HromPlant(P, slope=np.radians(40))
    s = slope_rotation(np.radians(40))
    alloc = ThrustAllocator(P.thruster_max_thrust)
    for _ in range(100):
        x = plant.state([0, 0, 0.4], s @ rotation_zyx(rng.uniform(-0.2, 0.2, 3)), np.zeros(3), np.zeros(3))
        q = x[:6]
        wrench = np.concatenate(
            [s @ [rng.uniform(20, 50), rng.uniform(-3, 3), rng.uniform(0, 30)], rng.uniform(-0.5, 0.5, 3)]
        )
        u = plant.model.wrench_generalized_force(q, wrench)
        b = plant.model.thruster_map(q)
        need = min_norm_allocation(b, u)
        if np.linalg.norm(need, axis=1).max() > 0.98 * P.thruster_max_thrust:
            continue
        a = alloc.solve(b, u)
        assert not a.saturated
        np.testing.assert_allclose(b @ a.forces.ravel(), u, atol=1e-7)
        np.testing.assert_allclose(a.forces, need, atol=1e-6)
        assert np.all(a.norms <= P.thruster_max_thrust)


def test_allocation_saturates_inside_the_limit() -> None:
    """A wrench beyond reach (total force above 4 f_max, f_max = 20 N): saturated, every |f_i| <= f_max, the
    moment kept (to 1e-3 N m) before the force. With the forces along z, roll 0.3 and pitch
    0.2 N m take a + b = 0.3 / 0.14 and a - b = 0.2 / 0.12 N off the two right thrusters (lever
    arms 0.14 m and 0.12 m), and the rest, 80 - a - b N, is the most they can push up."""
    plant = HromPlant(P, slope=0.0)
    q = np.zeros(6)
    f_max = 20.0  # N per thruster, below the default so that 100 N is out of reach
    alloc = ThrustAllocator(f_max)
    u = plant.model.wrench_generalized_force(q, np.array([0.0, 0.0, 100.0, 0.3, 0.2, 0.1]))
    a = alloc.solve(plant.model.thruster_map(q), u)
    assert a.saturated and a.needed > f_max
    assert np.all(a.norms <= f_max * (1 + 1e-9))
    assert np.abs(a.residual[3:]).max() < 1e-3
    a_b, a_m_b = 0.3 / 0.14, 0.2 / 0.12
    expected = 20.0 - np.array([(a_b + a_m_b) / 2, (a_b - a_m_b) / 2, 0, 0])
    np.testing.assert_allclose(a.forces[:, 2], expected, atol=2e-3)
    np.testing.assert_allclose(a.residual[2], 100.0 - (80.0 - a_b), atol=2e-3)


def test_allocation_qp_agrees_with_the_closed_form_within_reach() -> None:
    """Within reach the QP alone (no closed-form shortcut) finds the minimum-norm allocation
    too, to 1e-5 N: the shortcut is the QP's optimum."""
    plant = HromPlant(P, slope=np.radians(40))
    s = slope_rotation(np.radians(40))
    alloc = ThrustAllocator(P.thruster_max_thrust)
    x = plant.state([0, 0, 0.4], s @ rotation_zyx([0.05, 0.6, -0.1]), np.zeros(3), np.zeros(3))
    u = plant.model.wrench_generalized_force(x[:6], np.concatenate([s @ [45.0, 1.0, 40.0], [0.2, -0.3, 0.1]]))
    b = plant.model.thruster_map(x[:6])
    a = alloc.solve(b, u, fast_path=False)
    assert not a.saturated
    np.testing.assert_allclose(a.forces, min_norm_allocation(b, u), atol=1e-5)


# ----------------------------------------------------------------------------- closed loop


@pytest.fixture(scope="module")
def paper_run():
    """The paper's scenario (40 deg, mu 0.5, 10 s) on the HROM, with the VLIP run beside it;
    the default fans (body-fixed, 20 degree vanes: ``test_fans_closed_loop``)."""
    from wair.sim.hrom import run_hrom

    return run_hrom(Scenario())


#: Free-direction fans (deflection pi): the model before the fans had axes, forces held in the world.
FREE = {"thruster_deflection": np.pi}


@pytest.fixture(scope="module")
def free_run():
    """The paper's scenario with free-direction fans."""
    from wair.sim.hrom import run_hrom

    return run_hrom(Scenario(params=FREE), compare_vlip=False)


def test_paper_scenario_keeps_every_limit(paper_run) -> None:
    """The default climb completes with no foot outside its exact cone (1e-6 N), the legs
    inside their length and joint limits, the attitude within its stated bound of the posture
    target (15 deg) and the COM within 5 cm of the reference along the slope and 3 cm of the
    VLIP's height and plane. With the default thrusters (30 N each) the thrust fits too; the
    next test checks the transfer, and a saturating case is below."""
    s = paper_run.summary
    assert s["success"] and s["completed"] and s["failure"] is None, s["failure"]
    assert all(c["violation_steps"] == 0 for c in s["checks"].values())
    log, p = paper_run.log, wair.HuskyParams()
    for leg in wair.LEGS:
        on = log[f"contact_{leg}"] > 0
        assert np.all(log[f"cone_margin_{leg}"][on] >= -1e-6)
        assert np.all(log[f"l_{leg}"] >= p.leg_length_min) and np.all(log[f"l_{leg}"] <= p.leg_length_max)
        assert np.all(np.abs(log[f"phi_{leg}"]) <= p.hip_angle_max)
        assert np.all(np.abs(log[f"gamma_{leg}"]) <= p.hip_angle_max)
    att = np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2)
    assert att.max() <= np.radians(15.0)
    assert np.abs(log["x"] - log["x_ref"]).max() <= 0.05
    assert np.abs(log["com_s_z"] - p.vlip_height).max() <= 0.03
    assert np.abs(log["com_s_y"]).max() <= 1e-3  # lateral motion regulated
    assert np.abs(log["roll"]).max() <= 1e-3 and np.abs(log["yaw"]).max() <= 1e-3
    # The feet realise the MPC's force and COP exactly in every step.
    assert log["dist_residual"].max() <= 1e-6
    for name, margin in s["checks"].items():
        assert margin["margin"] is None or margin["margin"] >= -1e-9, name


def test_vlip_prediction_transfers_exactly_while_the_thrust_fits(free_run) -> None:
    """Free-direction fans, whose forces are held in the world over a step: where the allocation
    realises the wrench (not saturated), the HROM's COM after an MPC step is the VLIP's one-step
    prediction from the same state and force, to 1e-6 m: the forces transfer. (Not to rounding:
    the thrust is held over the step, while eq. 12's COP term, (x - x_cop) lambda_y / (m y0),
    moves with x; over 10 ms at 0.4 m/s that is ~1e-7 m. Body-fixed fans' thrust turns with the
    body over the step: ``test_fans_closed_loop``.) No thruster ever exceeds its limit; the
    forces swing up to 65 degrees off the fans' axes, which body-fixed fans cannot."""
    log, s = free_run.log, free_run.summary
    assert s["hrom"]["thrust"]["max_angle_deg"] == pytest.approx(65.7, abs=0.1)
    ok = (log["thrust_saturated"][:-1] == 0) & (log["thrust_saturated"][1:] == 0)
    err = log["model_pred_error"][:-1]
    assert ok.sum() > 100
    assert np.nanmax(np.abs(err[ok])) <= 1e-6
    f_max = wair.HuskyParams().thruster_max_thrust
    for leg in wair.LEGS:
        assert np.all(log[f"thrust_{leg}_norm"] <= f_max * (1 + 1e-9))
    assert s["checks"]["thrust"]["violation_steps"] == s["hrom"]["thrust"]["saturated_steps"] == 0
    assert s["success"] and s["hrom"]["com"]["tracking_max_abs_m"] <= 0.05


def test_summary_extends_the_vlip_summary(paper_run) -> None:
    """The HROM summary has the VLIP run's fields (same keys) plus "hrom"; JSON-clean."""
    import json

    from wair.sim.summary import HROM_CHECKS
    from wair.sim.vlip import simulate

    vlip = simulate(duration=0.2).summary
    s = paper_run.summary
    assert set(vlip) <= set(s) and s["plant"] == "hrom"
    json.dumps(s, allow_nan=False)
    assert tuple(s["checks"]) == HROM_CHECKS


def test_fans_share_of_the_weight_depends_on_the_slope(paper_run) -> None:
    """The normal force rests on lambda_min = 5 N: the fans carry m g less its vertical part,
    5 cos(slope) N of 78.5 N: 0.933 on the flat, 0.948 at 40 deg, all but 1e-3 on the wall
    (the VLIP run; the HROM's thrusters carry the same share to 1e-3)."""
    from wair.sim.vlip import simulate

    shares = [simulate(slope_deg=a).summary["thrust_N"]["weight_share_mean"] for a in (0.0, 40.0, 90.0)]
    np.testing.assert_allclose(shares, [0.933, 0.948, 0.9995], atol=1e-3)
    assert paper_run.summary["hrom"]["thrust"]["weight_share_mean"] == pytest.approx(shares[1], abs=1e-3)


def test_with_20_N_thrusters_the_climb_fails_on_tracking() -> None:
    """With 20 N per free-direction fan (thrust-to-weight 1.02) the thrust saturates in most
    steps and the climb does not only saturate: the COM leaves its tracking bounds (along the
    slope beyond 5 cm, off the VLIP's height beyond 3 cm), while the attitude stays within its
    bound. (With body-fixed fans the body is lost: ``test_fans_closed_loop``.)"""
    from wair.sim.hrom import run_hrom

    s = run_hrom(Scenario(params={"thruster_max_thrust": 20.0} | FREE), compare_vlip=False).summary
    assert not s["success"] and s["completed"] and s["failure"]["constraint"] == "tracking"
    assert s["hrom"]["thrust"]["saturated_fraction"] > 0.5
    assert (
        s["hrom"]["com"]["tracking_max_abs_m"] > 0.05 and s["hrom"]["com"]["normal_offset_max_abs_m"] > 0.03
    )
    assert s["checks"]["attitude"]["violation_steps"] == 0


def test_a_slope_beyond_reach_is_reported_not_raised() -> None:
    """A vertical wall with the thrusters limited to 12 N: the run fails, saturated from the
    start, and the summary says what failed first and that the body was then lost."""
    from wair.sim.hrom import run_hrom

    run = run_hrom(
        Scenario(slope_deg=90.0, duration=3.0, params={"thruster_max_thrust": 12.0}), compare_vlip=False
    )
    s = run.summary
    assert not s["success"] and s["checks"]["thrust"]["first_violation_s"] == 0.0
    f = s["failure"]
    assert f["constraint"] in ("hip_angle", "attitude", "tracking", "leg_length")
    assert "thrust beyond its limit since 0.000 s" in f["reason"]
    assert (
        not s["completed"] and "stopped" in f["reason"] and s["checks"]["divergence"]["violation_steps"] == 1
    )
    assert f["time_s"] <= s["checks"]["divergence"]["first_violation_s"]


def test_a_hrom_run_that_diverges_along_the_slope_ends() -> None:
    """The hostile review's diverging case on the HROM: it stops with a verdict, soon."""
    import time

    from wair.sim.hrom import run_hrom

    t0 = time.perf_counter()
    s = run_hrom(Scenario(mu=0.05, dt=0.05, discretisation="zoh", duration=20.0), compare_vlip=False).summary
    assert time.perf_counter() - t0 < 10.0
    assert not s["success"] and not s["completed"] and s["checks"]["divergence"]["violation_steps"] == 1


def test_write_hrom_run_writes_the_outputs(tmp_path) -> None:
    """Log (VLIP columns then HROM columns), summary, the VLIP run's log, all figures."""
    import json

    from PIL import Image

    from wair.report.files import read_log
    from wair.report.outputs import HROM_FIGURES, write_hrom_run
    from wair.report.vlip_figures import FIGURES
    from wair.sim.hrom import run_hrom
    from wair.sim.schema import LOG_COLUMNS, hrom_columns

    calls, figs = [], []
    run = run_hrom(Scenario(duration=0.6), progress=lambda d, n: calls.append((d, n)))
    write_hrom_run(run, tmp_path, progress=lambda d, n: figs.append((d, n)))
    header = (tmp_path / "log.csv").read_text().splitlines()[0].split(",")
    assert header == list(LOG_COLUMNS) + hrom_columns()
    back = read_log(tmp_path / "log.csv")
    np.testing.assert_allclose(back["x"], run.log["x"], rtol=0, atol=0)
    assert json.loads((tmp_path / "summary.json").read_text())["completed"]
    assert (tmp_path / "vlip_log.csv").exists()
    for name in FIGURES + HROM_FIGURES:
        assert (tmp_path / name).stat().st_size > 1000, name
    with Image.open(tmp_path / "hrom_animation.gif") as gif:
        assert gif.n_frames == 6
    files = len(FIGURES) + len(HROM_FIGURES)  # a step a file written
    assert calls[-1] == (60, 60) and figs == [(k, files) for k in range(1, files + 1)]


def test_hrom_sweep_writes_the_feasibility_map(tmp_path) -> None:
    """Two short runs in this process (jobs=1): one row each, with its verdict and the thrust it
    needed against the static minimum of ``wair.statics`` for the same slope, mu, fans and
    stance (``static_minimum``): at 20 degrees the closed loop's largest fan needs several times
    the least one, on the wall no posture lets 20 degree vanes hold the robot at all."""
    import csv

    from wair.report.outputs import FEASIBILITY_COLUMNS, write_sweep
    from wair.sim.sweep import run_sweep

    sums = run_sweep(
        [Scenario(slope_deg=20.0, duration=0.5), Scenario(slope_deg=90.0, duration=0.5, mu=0.3)],
        "hrom",
        jobs=1,
    )
    assert [s["inputs"]["slope_deg"] for s in sums] == [20.0, 90.0]
    write_sweep(sums, tmp_path)
    with (tmp_path / "hrom_feasibility.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert list(rows[0]) == list(FEASIBILITY_COLUMNS) and len(rows) == 2
    assert [r["success"] for r in rows] == [str(int(s["success"])) for s in sums]
    assert (tmp_path / "hrom_feasibility.png").stat().st_size > 1000
    from wair.statics import ClimbStatics, StaticsSettings

    least = ClimbStatics(settings=StaticsSettings(lambda_min=2.5)).solve(np.radians(20.0), 0.5, "pair")
    assert float(rows[0]["static_min_max_fan_N"]) == pytest.approx(least.min_max_fan_thrust_N, rel=1e-12)
    ratio = float(rows[0]["thrust_needed_max_N"]) / least.min_max_fan_thrust_N
    assert float(rows[0]["needed_over_static"]) == pytest.approx(ratio, rel=1e-12) and ratio > 2.0
    assert rows[1]["static_min_total_N"] == "" and rows[1]["static_feasible"] == "0"


@pytest.mark.parametrize("controller", ["vlip", "hrom-mpc"])
def test_a_loop_step_makes_no_reference_cycles_so_the_collector_may_pause(controller: str) -> None:
    """``drive`` pauses the cyclic collector over the steps (``collector_paused``): that is safe
    only if the steps leave no cyclic garbage, so what a run leaves for the collector must not
    grow with its steps; and the collector is back as it was, however the run ends."""
    import gc

    from wair.control.hrom import HromSettings
    from wair.sim.hrom import run_hrom

    def cyclic_garbage(duration: float) -> int:
        gc.collect()
        run_hrom(Scenario(duration=duration), HromSettings(controller=controller), compare_vlip=False)
        return gc.collect()

    cyclic_garbage(0.3)  # first-use caches and imports
    short = cyclic_garbage(0.3)
    assert cyclic_garbage(3.0) - short < 10  # ten times the steps, no more garbage
    assert gc.isenabled()

    def fail(done: int, total: int) -> None:
        raise KeyboardInterrupt

    for enabled in (True, False):
        (gc.enable if enabled else gc.disable)()
        with pytest.raises(KeyboardInterrupt):
            run_hrom(Scenario(duration=0.1), HromSettings(controller=controller), progress=fail)
        assert gc.isenabled() is enabled
    gc.enable()
