"""The HROM's generated linearisation (``wair.Hrom.linearise``, ``discretise``,
``foothold_state_derivative``; both emitters).

x = [q, v] (12), u = [lambda (12, N, world), t_fan (12, N, fan frames)], footholds ``feet``;
xdot = f(x, u; feet) = [v, vdot]. Held against: ``foothold_dynamics`` (the plant's function, leg
inverse kinematics and all) with the fan thrusts rotated to the world by hand, its central
differences, Pinocchio's analytical ABA derivatives, ``wair.numeric`` and the other emitter.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation
from test_hrom import pinocchio_model

import wair
from wair.dynamics.numeric import NumericHrom, body_rotation, euler_rate_matrix, euler_rate_matrix_dot
from wair.dynamics.numeric_rotations import fan_frames
from wair.dynamics.vlip import discretise_affine

EMITTERS = ("sympy", "casadi")
N = 60


def random_params(rng: np.random.Generator) -> wair.HuskyParams:
    """A robot with a random mass, full inertia, hip and fan offsets, and fan axes (both branches)."""
    mass = rng.uniform(2, 20)
    a, b, c = rng.uniform(0.05, 0.5, 3)
    r = Rotation.random(random_state=rng).as_matrix()
    inertia = r @ np.diag(mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])) @ r.T
    axes = rng.normal(size=(4, 3))
    axes[1, 2] = -abs(axes[1, 2])
    return wair.HuskyParams(
        mass=mass,
        gravity=rng.uniform(1, 20),
        inertia=(inertia + inertia.T) / 2,
        hip_offsets=rng.uniform(-0.3, 0.3, (4, 3)),
        thruster_offsets=rng.uniform(-0.3, 0.3, (4, 3)),
        thruster_axes=axes,
    )


@pytest.fixture(params=["default", "random"])
def params(request) -> wair.HuskyParams:
    return wair.HuskyParams() if request.param == "default" else random_params(np.random.default_rng(17))


def random_points(params: wair.HuskyParams, rng: np.random.Generator, n: int = N) -> dict[str, np.ndarray]:
    """n points (x, u, feet): |pitch| < 1.2, footholds of leg states within the joint limits."""
    q = np.column_stack([rng.uniform(-1, 1, (n, 3)), rng.uniform(-1.2, 1.2, (n, 3))])
    v = np.column_stack([rng.normal(0, 1, (n, 3)), rng.normal(0, 2, (n, 3))])
    q_l = np.tile([0.0, 0.0, 0.4], (n, 4)) + rng.uniform(-1, 1, (n, 12)) * np.tile([0.9, 0.9, 0.15], 4)
    feet = wair.Hrom(params).foot_positions(np.hstack([q, q_l])).reshape(n, 12)
    lam, t_fan = rng.normal(0, 20, (n, 12)), rng.normal(0, 10, (n, 12))
    return {"x": np.hstack([q, v]), "u": np.hstack([lam, t_fan]), "feet": feet}


@pytest.fixture
def points(params) -> dict[str, np.ndarray]:
    return random_points(params, np.random.default_rng(4))


def world_fan_forces(params: wair.HuskyParams, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
    """R_B R_a,i t_i (n, 12), R_B by SciPy, R_a,i by wair.numeric (Rodrigues)."""
    r_b = Rotation.from_euler("ZYX", q[:, [5, 4, 3]]).as_matrix()
    return np.einsum(
        "nij,kjl,nkl->nki", r_b, fan_frames(params.thruster_axes), t_fan.reshape(-1, 4, 3)
    ).reshape(-1, 12)


def plant_xdot(hrom: wair.Hrom, x: np.ndarray, u: np.ndarray, feet: np.ndarray) -> np.ndarray:
    """f(x, u; feet) = [v, foothold_dynamics(q, v, f_t, feet, lam)] with the fan forces f_t rotated
    to the world by hand: the plant's function (leg inverse kinematics of eq. 3, thruster map)."""
    q, v = x[:, 0:6], x[:, 6:12]
    f_t = world_fan_forces(hrom.params, q, u[:, 12:24])
    return np.hstack([v, hrom.foothold_dynamics(q, v, f_t, feet, u[:, 0:12])])


def scaled_error(actual: np.ndarray, expected: np.ndarray) -> float:
    """max over states of max |actual - expected| / max(1, max |expected|) (per state)."""
    n = expected.shape[0]
    err = np.abs(actual - expected).reshape(n, -1).max(axis=1)
    return float((err / np.maximum(1.0, np.abs(expected).reshape(n, -1).max(axis=1))).max())


# ------------------------------------------------------------------------- the function f


@pytest.mark.parametrize("emitter", EMITTERS)
def test_state_derivative_is_the_plants_foothold_dynamics(emitter, params, points) -> None:
    """foothold_state_derivative (foot forces at the footholds as at body points, no leg
    kinematics) equals foothold_dynamics (J_i of the inverse-kinematics leg states) to 1e-12."""
    hrom = wair.Hrom(params, emitter)
    got = hrom.foothold_state_derivative(points["x"], points["u"], points["feet"])
    assert scaled_error(got, plant_xdot(hrom, points["x"], points["u"], points["feet"])) < 1e-12


# --------------------------------------------------------------------- A, B, c: derivatives


def central_differences(fun, x: np.ndarray, u: np.ndarray, feet: np.ndarray, step: float):
    """(df/dx (n, 12, 12), df/du (n, 12, 24)) by central differences, all 72 points in one call."""
    n, z = x.shape[0], np.hstack([x, u])
    moves = np.concatenate([np.eye(36), -np.eye(36)]) * step  # (72, 36)
    shifted = (z[:, None, :] + moves).reshape(-1, 36)
    f = fun(shifted[:, :12], shifted[:, 12:], np.repeat(feet, 72, axis=0)).reshape(n, 72, 12)
    jac = np.swapaxes((f[:, :36] - f[:, 36:]) / (2 * step), 1, 2)  # (n, 12, 36)
    return jac[..., :12], jac[..., 12:]


#: Step of the central differences (m, rad, m/s, rad/s and N) and the tolerance, relative to
#: max(1, |J|) per state: rounding eps |f| / h ~ 2e-16 * 1e3 / 1e-6 = 2e-7 at |f| ~ 1e3 (rad/s^2
#: with a small inertia) against |J| ~ 1e3, and truncation h^2 / 6 |f'''| of the same order: ~1e-9
#: relative expected (observed ~1e-10), 1e-6 allowed.
FD_STEP, FD_TOL = 1e-6, 1e-6


@pytest.mark.parametrize("emitter", EMITTERS)
def test_linearisation_is_central_differences_of_foothold_dynamics(emitter, params, points) -> None:
    hrom = wair.Hrom(params, emitter)
    x, u, feet = points["x"], points["u"], points["feet"]
    a, b, _ = hrom.linearise(x, u, feet)
    fd_a, fd_b = central_differences(lambda *args: plant_xdot(hrom, *args), x, u, feet, FD_STEP)
    assert scaled_error(a, fd_a) < FD_TOL
    assert scaled_error(b, fd_b) < FD_TOL


@pytest.mark.parametrize("emitter", EMITTERS)
def test_affine_term_makes_the_model_exact_at_the_point(emitter, params, points) -> None:
    """A x + B u + c = f(x, u) to 1e-12; the kinematic rows are exact: [0, I], 0 and 0."""
    hrom = wair.Hrom(params, emitter)
    x, u, feet = points["x"], points["u"], points["feet"]
    a, b, c = hrom.linearise(x, u, feet)
    assert a.shape == (N, 12, 12) and b.shape == (N, 12, 24) and c.shape == (N, 12)
    predicted = np.einsum("nij,nj->ni", a, x) + np.einsum("nij,nj->ni", b, u) + c
    assert scaled_error(predicted, hrom.foothold_state_derivative(x, u, feet)) < 1e-12
    np.testing.assert_array_equal(
        a[:, 0:6], np.broadcast_to(np.hstack([np.zeros((6, 6)), np.eye(6)]), (N, 6, 12))
    )
    np.testing.assert_array_equal(b[:, 0:6], 0.0)
    np.testing.assert_array_equal(c[:, 0:6], 0.0)


# ------------------------------------------------------------------------------ Pinocchio


def complex_step(fun, x: np.ndarray, h: float = 1e-30) -> np.ndarray:
    """d fun / dx (m, n) of an analytic ``fun`` by the complex step, exact to rounding."""
    return np.column_stack([fun(x + 1j * h * e).imag / h for e in np.eye(x.size)])


def _rotation(angles: np.ndarray) -> np.ndarray:
    return body_rotation(angles[None])[0]


def _rates(angles: np.ndarray) -> np.ndarray:
    return euler_rate_matrix(angles[None])[0]


def local_wrench(params, q, lam, t_fan, feet) -> np.ndarray:
    """The feet's and fans' forces as Pinocchio's external force on the body joint: [force,
    moment about the COM], body frame (the joint's local frame)."""
    r_b, lam = _rotation(q[3:6]), lam.reshape(4, 3)
    fans = np.einsum("kij,kj->ki", fan_frames(params.thruster_axes), t_fan.reshape(4, 3))  # body frame
    arms = feet.reshape(4, 3) - q[0:3]
    force = r_b.T @ lam.sum(axis=0) + fans.sum(axis=0)
    moment = r_b.T @ np.cross(arms, lam).sum(axis=0) + np.cross(params.thruster_offsets, fans).sum(axis=0)
    return np.concatenate([force, moment])


def euler_accel(angles: np.ndarray, rates: np.ndarray, a_pin: np.ndarray) -> np.ndarray:
    """This model's vdot = [pddot, Phiddot] from Pinocchio's a = [pddot, omegadot (body)]:
    omega = E Phidot, so Phiddot = E^-1 (omegadot - Edot Phidot)."""
    edot = euler_rate_matrix_dot(angles[None], rates[None])[0]
    return np.concatenate([a_pin[0:3], np.linalg.solve(_rates(angles), a_pin[3:6] - edot @ rates)])


def pinocchio_linearisation(params, model, data, x, u, feet) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(d vdot / dx (6, 12), d vdot / du (6, 24), vdot) from pin.computeABADerivatives.

    Pinocchio's coordinates: q_pin = [p_B, quaternion of R_B], v_pin = [pdot_B, omega = E Phidot]
    (body frame), a_pin = [pddot, omegadot]; its derivatives are taken in the tangent space
    (dR = R [delta]_x: delta = E dPhi) with fext fixed in the local frame. The chain rule gives
    d a_pin / dq = ddq_dq T + ddq_dv d v_pin / dq + Minv J' d fext / dq with T = blockdiag(I, E),
    d a_pin / dv = ddq_dv T, d a_pin / du = Minv J' d fext / du (J the body joint's LOCAL Jacobian),
    then vdot = euler_accel(Phi, Phidot, a_pin) and its partial derivatives. The conversion maps
    are differentiated by the complex step (exact to rounding), Pinocchio's part is analytical.
    """
    q, v, lam, t_fan = x[0:6], x[6:12], u[0:12], u[12:24]
    angles, rates = q[3:6], v[3:6]
    e = _rates(angles)
    q_pin = np.concatenate([q[0:3], pin.Quaternion(_rotation(angles)).coeffs()])
    v_pin = np.concatenate([v[0:3], e @ rates])
    wrench = local_wrench(params, q, lam, t_fan, feet)
    fext = pin.StdVec_Force()
    fext.extend([pin.Force.Zero(), pin.Force.Zero(), pin.Force(wrench[0:3], wrench[3:6])])
    tau = np.zeros(6)
    a_pin = pin.aba(model, data, q_pin, v_pin, tau, fext).copy()
    ddq_dq, ddq_dv, minv = (m.copy() for m in pin.computeABADerivatives(model, data, q_pin, v_pin, tau, fext))
    minv = np.triu(minv) + np.triu(minv, 1).T  # Pinocchio fills the upper triangle
    pin.computeJointJacobians(model, data, q_pin)
    jac_t = pin.getJointJacobian(model, data, 2, pin.ReferenceFrame.LOCAL).T
    tangent = np.eye(6)
    tangent[3:6, 3:6] = e
    dv_pin_dq = np.zeros((6, 6))
    dv_pin_dq[3:6, 3:6] = complex_step(lambda a: _rates(a) @ rates, angles.astype(complex))
    dfext_dq = complex_step(lambda z: local_wrench(params, z, lam, t_fan, feet), q.astype(complex))
    dfext_du = np.hstack(
        [
            complex_step(lambda z: local_wrench(params, q, z, t_fan, feet), lam.astype(complex)),
            complex_step(lambda z: local_wrench(params, q, lam, z, feet), t_fan.astype(complex)),
        ]
    )
    da_dq = ddq_dq @ tangent + ddq_dv @ dv_pin_dq + minv @ jac_t @ dfext_dq
    da_dv, da_du = ddq_dv @ tangent, minv @ jac_t @ dfext_du
    cplx = (angles.astype(complex), rates.astype(complex), a_pin.astype(complex))
    g_phi = complex_step(lambda z: euler_accel(z, cplx[1], cplx[2]), cplx[0])
    g_rates = complex_step(lambda z: euler_accel(cplx[0], z, cplx[2]), cplx[1])
    g_a = complex_step(lambda z: euler_accel(cplx[0], cplx[1], z), cplx[2])
    d_q = g_a @ da_dq + np.hstack([np.zeros((6, 3)), g_phi])
    d_v = g_a @ da_dv + np.hstack([np.zeros((6, 3)), g_rates])
    return np.hstack([d_q, d_v]), g_a @ da_du, euler_accel(angles, rates, a_pin)


def test_linearisation_equals_pinocchio_aba_derivatives(params, points) -> None:
    """The dynamics rows of A and B (both emitters) equal Pinocchio's analytical ABA derivatives,
    converted by the chain rule, to 1e-8 relative to max(1, |J|) at 20 points (observed ~1e-14).

    The body is test_hrom's free body with the quaternion Spherical joint: with its SphericalZYX
    joint, whose motion subspace depends on the angles, Pinocchio 4.1's ABA derivatives are not
    those of its own ``aba`` (ddq_dv off by 0.5 against central differences of ``pin.aba``), while
    they are for the quaternion joint, whose motion subspace is constant (checked below, 1e-6).
    """
    model = pinocchio_model(params, rotation="quaternion")
    data = model.createData()
    models = [wair.Hrom(params, emitter) for emitter in EMITTERS]
    for k in range(20):
        x, u, feet = points["x"][k], points["u"][k], points["feet"][k]
        d_x, d_u, vdot = pinocchio_linearisation(params, model, data, x, u, feet)
        for hrom in models:
            a, b, _ = hrom.linearise(x, u, feet)
            np.testing.assert_allclose(
                hrom.foothold_state_derivative(x, u, feet)[6:], vdot, rtol=0, atol=1e-10
            )
            assert scaled_error(a[None, 6:], d_x[None]) < 1e-8
            assert scaled_error(b[None, 6:], d_u[None]) < 1e-8


def test_pinocchio_derivatives_are_those_of_its_aba() -> None:
    """The reference itself: ddq_dq and ddq_dv of the quaternion model equal central differences
    (along pin.integrate, step 1e-6) of pin.aba with fext fixed in the local frame, to 1e-6."""
    params = wair.HuskyParams()
    model = pinocchio_model(params, rotation="quaternion")
    data = model.createData()
    rng = np.random.default_rng(2)
    q_pin = pin.randomConfiguration(model, -np.ones(7), np.ones(7))
    v_pin, tau = rng.normal(size=6), rng.normal(size=6)
    fext = pin.StdVec_Force()
    fext.extend([pin.Force.Zero(), pin.Force.Zero(), pin.Force(rng.normal(size=3) * 20, rng.normal(size=3))])
    ddq_dq, ddq_dv, _ = (m.copy() for m in pin.computeABADerivatives(model, data, q_pin, v_pin, tau, fext))
    h = 1e-6

    def aba(q, v):
        return pin.aba(model, data, q, v, tau, fext).copy()

    fd_q = np.column_stack(
        [
            (aba(pin.integrate(model, q_pin, h * d), v_pin) - aba(pin.integrate(model, q_pin, -h * d), v_pin))
            / (2 * h)
            for d in np.eye(6)
        ]
    )
    fd_v = np.column_stack(
        [(aba(q_pin, v_pin + h * d) - aba(q_pin, v_pin - h * d)) / (2 * h) for d in np.eye(6)]
    )
    np.testing.assert_allclose(ddq_dq, fd_q, rtol=0, atol=1e-6 * max(1.0, np.abs(fd_q).max()))
    np.testing.assert_allclose(ddq_dv, fd_v, rtol=0, atol=1e-6 * max(1.0, np.abs(fd_v).max()))


# ------------------------------------------------------------------- emitters and numeric


def test_emitters_agree_and_equal_numeric(params, points) -> None:
    """SymPy and CasADi C agree to 1e-12; wair.numeric (Newton-Euler, central differences with
    step 1e-5, ~1e-9) to 1e-7, relative to max(1, |out|) per state."""
    args = (points["x"], points["u"], points["feet"])
    sym, cas = wair.Hrom(params, "sympy").linearise(*args), wair.Hrom(params, "casadi").linearise(*args)
    ref = NumericHrom(params).linearise(*args)
    for a, b, r in zip(sym, cas, ref, strict=True):
        assert scaled_error(a, b) < 1e-12
        assert scaled_error(a, r) < 1e-7


# ---------------------------------------------------------------------------- discretise


def rk4_affine(a, b, c, x, u, dt, steps=200):
    """x(dt) of xdot = A x + B u + c with u held, by RK4 (error ~ (|A| dt / steps)^4, 1e-16 here)."""
    h, drive = dt / steps, b @ u + c
    for _ in range(steps):
        k1 = a @ x + drive
        k2 = a @ (x + h / 2 * k1) + drive
        k3 = a @ (x + h / 2 * k2) + drive
        k4 = a @ (x + h * k3) + drive
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


@pytest.mark.parametrize("emitter", EMITTERS)
def test_discretise_euler_and_zoh(emitter, params, points) -> None:
    """Euler: (I + A dt, B dt, c dt) exactly. ZOH: F x + G u + g is the affine model integrated
    over dt with u held (RK4, 200 steps) to 1e-10 relative; both equal discretise_affine."""
    hrom, dt = wair.Hrom(params, emitter), 0.01
    for k in range(5):
        point = {name: points[name][k] for name in ("x", "u", "feet")}
        a, b, c = hrom.linearise(**point)
        f, g, g0 = hrom.discretise(dt, "euler", **point)
        np.testing.assert_array_equal(f, np.eye(12) + a * dt)
        np.testing.assert_array_equal(g, b * dt)
        np.testing.assert_array_equal(g0, c * dt)
        f, g, g0 = hrom.discretise(dt, "zoh", **point)
        for got, expected in zip((f, g, g0), discretise_affine(a, b, c, dt, "zoh"), strict=True):
            np.testing.assert_array_equal(got, expected)
        x, u = point["x"], point["u"]
        exact = rk4_affine(a, b, c, x, u, dt)
        assert scaled_error((f @ x + g @ u + g0)[None], exact[None]) < 1e-10


def test_discretise_refuses_batches_and_bad_steps() -> None:
    hrom, point = wair.Hrom(), random_points(wair.HuskyParams(), np.random.default_rng(1), 3)
    with pytest.raises(ValueError, match=r"^Hrom.discretise: expected one linearisation point"):
        hrom.discretise(0.01, "zoh", **point)
    one = {name: value[0] for name, value in point.items()}
    with pytest.raises(ValueError, match=r"^method: expected one of \('euler', 'zoh'\)"):
        hrom.discretise(0.01, "rk4", **one)
    for dt in (0.0, -0.01, np.inf, True, "0.01"):
        with pytest.raises(ValueError, match=r"^dt: expected a positive finite time step"):
            hrom.discretise(dt, "euler", **one)
    with pytest.raises(ValueError, match=r"^Hrom.discretise: argument 'u' must have shape \(24,\)"):
        hrom.discretise(0.01, "euler", x=one["x"], u=one["u"][:12], feet=one["feet"])
    numeric = NumericHrom().discretise(0.01, "zoh", **one)
    for got, expected in zip(hrom.discretise(0.01, "zoh", **one), numeric, strict=True):
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8 * max(1.0, np.abs(expected).max()))


# --------------------------------------------------------------------------------- domain


@pytest.mark.parametrize("emitter", EMITTERS)
def test_euler_singularity_is_refused(emitter) -> None:
    hrom = wair.Hrom(emitter=emitter)
    x = np.zeros(12)
    x[2], x[4] = 0.4, np.pi / 2
    u, feet = np.zeros(24), np.zeros(12)
    singular = r"argument 'x' has pitch .* < COS_PITCH_MIN = 0.001: the ZYX Euler chart is singular"
    for method in ("linearise", "foothold_state_derivative"):
        with pytest.raises(ValueError, match=rf"^Hrom.{method}: " + singular):
            getattr(hrom, method)(x, u, feet)
    with pytest.raises(ValueError, match=r"^Hrom.discretise: " + singular):
        hrom.discretise(0.01, "euler", x=x, u=u, feet=feet)


@pytest.mark.parametrize("emitter", EMITTERS)
def test_a_swing_foot_may_be_anywhere(emitter) -> None:
    """No leg kinematics enters: a foot without force (lam_i = 0) may sit at its hip, where
    foothold_dynamics has no leg state; A, c and the other columns of B do not see it."""
    hrom = wair.Hrom(emitter=emitter)
    point = {
        name: value[0] for name, value in random_points(hrom.params, np.random.default_rng(6), 1).items()
    }
    point["u"][3:6] = 0.0  # HR in swing
    moved = dict(point, feet=point["feet"].copy())
    moved["feet"][3:6] = point["x"][0:3] + _rotation(point["x"][3:6]) @ hrom.params.hip_offsets[1]
    a, b, c = hrom.linearise(**point)
    a2, b2, c2 = hrom.linearise(**moved)
    np.testing.assert_allclose(a2, a, rtol=0, atol=1e-12 * np.abs(a).max())
    np.testing.assert_allclose(c2, c, rtol=0, atol=1e-12 * np.abs(c).max())
    keep = np.r_[0:3, 6:24]
    np.testing.assert_allclose(b2[:, keep], b[:, keep], rtol=0, atol=1e-12 * np.abs(b).max())
    q, v = moved["x"][0:6], moved["x"][6:12]
    with pytest.raises(ValueError, match=r"the foothold of leg HR is .* from its hip"):
        hrom.foothold_dynamics(q, v, np.zeros(12), moved["feet"], moved["u"][0:12])
