"""The generated HROM (``wair.Hrom``, both emitters) is right.

It is held against three independent references: the first-principles NumPy model
(``wair.numeric``), Pinocchio's rigid-body algorithms, and finite differences / work
balances of its own outputs. Emitters are held against each other, batches against loops.

Tolerances are stated in each test. Unless a test says otherwise, "to tol" means, per state,
``max |actual - expected| <= tol * max(1, max |expected|)`` over the entries of that state's
output (SI units; the factor only matters for outputs larger than 1).
"""

from __future__ import annotations

import inspect

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

import wair
from wair.dynamics.numeric import NumericHrom, body_rotation, euler_rate_matrix

N_STATES = 1000
EMITTERS = ("sympy", "casadi")
HIP_ANGLE_MAX = 1.0472  # rad
PITCH_MAX = 1.4  # rad, away from the Euler singularity at +-pi/2


# ----------------------------------------------------------------------------------- helpers


def assert_close(actual: np.ndarray, expected: np.ndarray, tol: float) -> None:
    """Per state (first axis): max |actual - expected| <= tol * max(1, max |expected|)."""
    actual, expected = np.asarray(actual), np.asarray(expected)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    n = expected.shape[0]
    err = np.abs(actual - expected).reshape(n, -1).max(axis=1, initial=0.0)
    scale = np.maximum(1.0, np.abs(expected).reshape(n, -1).max(axis=1, initial=0.0))
    worst = int(np.argmax(err / scale))
    assert np.all(err <= tol * scale), (
        f"state {worst}: error {err[worst]:.3e}, scale {scale[worst]:.3e}, tol {tol}"
    )


def random_states(rng: np.random.Generator, n: int = N_STATES) -> dict[str, np.ndarray]:
    """n random states and inputs (SI): |pitch| < PITCH_MAX, legs within the joint limits."""
    q = np.column_stack(
        [
            rng.uniform(-2, 2, (n, 3)),  # p_B, m
            rng.uniform(-np.pi, np.pi, n),  # roll
            rng.uniform(-PITCH_MAX, PITCH_MAX, n),  # pitch
            rng.uniform(-np.pi, np.pi, n),  # yaw
        ]
    )
    legs = np.stack(
        [
            rng.uniform(-HIP_ANGLE_MAX, HIP_ANGLE_MAX, (n, 4)),
            rng.uniform(-HIP_ANGLE_MAX, HIP_ANGLE_MAX, (n, 4)),
            rng.uniform(0.2, 0.55, (n, 4)),
        ],
        axis=-1,
    ).reshape(n, 12)
    v = np.column_stack([rng.normal(0, 1, (n, 3)), rng.normal(0, 2, (n, 3))])  # m/s, rad/s
    s = {"q": q, "v": v, "q_L": legs, "qdot_L": rng.normal(0, 1, (n, 12))}
    s["q_d"] = np.concatenate([q, legs], axis=1)
    s["u_e"] = np.column_stack([rng.normal(0, 20, (n, 3)), rng.normal(0, 2, (n, 3))])
    s["u_L"] = rng.normal(0, 5, (n, 12))
    s["lam"] = rng.normal(0, 20, (n, 12))
    s["f_t"] = rng.normal(0, 10, (n, 12))
    s["feet"] = wair.Hrom().foot_positions(s["q_d"]).reshape(n, 12)  # footholds of the leg states
    s["w"] = np.column_stack([rng.normal(0, 20, (n, 3)), rng.normal(0, 2, (n, 3))])
    s["x"] = np.concatenate([q, legs, v, s["qdot_L"]], axis=1)
    s["u"] = np.concatenate([s["u_e"], s["u_L"]], axis=1)
    s["t_fan"] = rng.normal(0, 10, (n, 12))  # fan thrusts, N, fan frames
    s["x12"] = np.concatenate([q, v], axis=1)  # the state of Hrom.linearise
    s["u24"] = np.concatenate([s["lam"], s["t_fan"]], axis=1)  # its input
    return s


def random_inertia(rng: np.random.Generator, mass: float) -> np.ndarray:
    """A full (rotated) inertia of a uniform box of random size, kg m^2, exactly symmetric."""
    a, b, c = rng.uniform(0.05, 0.5, 3)
    principal = mass / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    r = Rotation.random(random_state=rng).as_matrix()
    inertia = r @ np.diag(principal) @ r.T
    return (inertia + inertia.T) / 2


def random_params(rng: np.random.Generator) -> wair.HuskyParams:
    """Every model parameter random: mass, gravity, full inertia, hip and thruster offsets."""
    mass = rng.uniform(2, 20)
    return wair.HuskyParams(
        mass=mass,
        gravity=rng.uniform(1, 20),
        inertia=random_inertia(rng, mass),
        hip_offsets=rng.uniform(-0.3, 0.3, (4, 3)),
        thruster_offsets=rng.uniform(-0.3, 0.3, (4, 3)),
    )


@pytest.fixture(params=["default", "random"])
def params(request) -> wair.HuskyParams:
    """The Husky defaults (diagonal inertia) and a robot with every parameter random."""
    return wair.HuskyParams() if request.param == "default" else random_params(np.random.default_rng(7))


@pytest.fixture
def states() -> dict[str, np.ndarray]:
    return random_states(np.random.default_rng(42))


#: Every public method of wair.Hrom and the names of its arguments in ``random_states``.
METHODS = {
    "mass_matrix": ("q",),
    "coriolis": ("q", "v"),
    "gravity": ("q",),
    "bias": ("q", "v"),
    "mass_matrix_and_bias": ("q", "v"),
    "foot_positions": ("q_d",),
    "foot_position": ("q_d", "leg"),
    "foot_jacobian": ("q_d", "leg"),
    "foot_jacobians": ("q_d",),
    "thruster_positions": ("q",),
    "thruster_map": ("q",),
    "thrust_generalized_force": ("q", "f_t"),
    "wrench_generalized_force": ("q", "w"),
    "forward_dynamics": ("q", "v", "u_e", "q_L", "lam"),
    "state_derivative": ("x", "u", "lam"),
    "leg_states_from_footholds": ("q", "feet"),
    "foothold_dynamics": ("q", "v", "f_t", "feet", "lam"),
    "fan_rotations": ("q",),
    "fan_wrench": ("q", "t_fan"),
    "fan_wrench_jacobians": ("q", "t_fan"),
    "fan_generalized_force": ("q", "t_fan"),
    "fan_generalized_force_jacobians": ("q", "t_fan"),
    "foothold_state_derivative": ("x12", "u24", "feet"),
    "linearise": ("x12", "u24", "feet"),
}
#: Tested apart, since its arguments are not states: ``discretise`` (tests/test_hrom_linearisation.py).
OTHER_METHODS = {"discretise"}
SIZES = {"q": 6, "v": 6, "q_d": 18, "f_t": 12, "w": 6, "u_e": 6, "q_L": 12, "lam": 12, "x": 36, "u": 18}
SIZES.update(feet=12, t_fan=12, x12=12, u24=24)
#: The argument names of the keys of ``random_states`` that are not named as their argument.
ARGUMENT = {"x12": "x", "u24": "u"}


def call(model, method: str, s: dict, index=slice(None), leg: int | str = "HL"):
    """``model.method`` on the states ``s[...][index]``; returns a tuple of outputs."""
    args = [leg if name == "leg" else s[name][index] for name in METHODS[method]]
    out = getattr(model, method)(*args)
    return out if isinstance(out, tuple) else (out,)


def test_method_table_covers_hrom() -> None:
    """The tables below test every public model method of wair.Hrom, and NumericHrom has them all
    (``kernel``, the raw access for hot loops, is the base class's and not a model method)."""
    public = {n for n, _ in inspect.getmembers(wair.Hrom, inspect.isfunction) if not n.startswith("_")}
    public -= {"kernel"}
    assert public == set(METHODS) | OTHER_METHODS
    for name in public:
        assert inspect.signature(getattr(NumericHrom, name)) == inspect.signature(getattr(wair.Hrom, name))


# ------------------------------------------------------------------- (a) M is symmetric PD


@pytest.mark.parametrize("emitter", EMITTERS)
def test_mass_matrix_symmetric_positive_definite(emitter, params, states) -> None:
    """At 1000 states with |pitch| < 1.4: M = M' to 1e-15 (relative), blocks exact, M > 0.

    Positive definite means Cholesky succeeds and the smallest eigenvalue is at least
    lambda_min(I_B) cos(pitch)^2 / 9: sigma_min(E) >= |det E| / sigma_max(E)^2 >= cos(pitch) / 3,
    since det E = cos(pitch) and sigma_max(E) <= |E|_F = sqrt(3). Minus 1e-12 for rounding.
    """
    m = wair.Hrom(params, emitter).mass_matrix(states["q"])
    assert m.shape == (N_STATES, 6, 6)
    assert_close(m, np.swapaxes(m, 1, 2), 1e-15)
    np.testing.assert_array_equal(m[:, 0:3, 0:3], np.broadcast_to(params.mass * np.eye(3), (N_STATES, 3, 3)))
    np.testing.assert_array_equal(m[:, 0:3, 3:6], 0.0)
    np.testing.assert_array_equal(m[:, 3:6, 0:3], 0.0)
    np.linalg.cholesky(m)  # raises LinAlgError unless positive definite
    smallest = np.linalg.eigvalsh(m).min(axis=1)
    bound = np.linalg.eigvalsh(params.inertia).min() * np.cos(states["q"][:, 4]) ** 2 / 9
    assert np.all(smallest >= bound - 1e-12)


# ----------------------------------------------------- (b) generated == first-principles NumPy


@pytest.mark.parametrize("emitter", EMITTERS)
def test_dynamics_equal_numeric(emitter, params, states) -> None:
    """M, Coriolis, gravity, h and (M, h) equal wair.numeric to 1e-10 at 1000 states.

    Both sides are exact up to rounding (no finite differences enter these); the observed
    error is ~1e-16.
    """
    hrom, ref = wair.Hrom(params, emitter), NumericHrom(params)
    for method in ("mass_matrix", "coriolis", "gravity", "bias", "mass_matrix_and_bias"):
        for out, expected in zip(call(hrom, method, states), call(ref, method, states), strict=True):
            assert_close(out, expected, 1e-10)


@pytest.mark.parametrize("emitter", EMITTERS)
def test_kinematics_equal_numeric(emitter, params, states) -> None:
    """Foot and thruster positions and the wrench map equal wair.numeric to 1e-12 (exact).

    The Jacobians of wair.numeric are central differences with step 1e-5, accurate to about
    1e-10 (see its docstring): foot Jacobians, thruster map and thrust force are compared to
    1e-9; forward dynamics and xdot, where M^-1 amplifies that error (|M^-1| up to
    ~1/(lambda_min(I_B) cos^2 pitch)), to 1e-7.
    """
    hrom, ref = wair.Hrom(params, emitter), NumericHrom(params)
    tolerances = {
        "foot_positions": 1e-12,
        "foot_position": 1e-12,
        "thruster_positions": 1e-12,
        "wrench_generalized_force": 1e-12,
        "foot_jacobians": 1e-9,
        "foot_jacobian": 1e-9,
        "thruster_map": 1e-9,
        "thrust_generalized_force": 1e-9,
        "forward_dynamics": 1e-7,
        "state_derivative": 1e-7,
    }
    for method, tol in tolerances.items():
        (out,), (expected,) = call(hrom, method, states), call(ref, method, states)
        assert_close(out, expected, tol)


def test_foot_positions_equal_scipy_rotation(params, states) -> None:
    """p_f,i = p_B + R_B (l_h,i + Ry(phi) Rx(gamma) [0, 0, -l]) with SciPy's rotations, to 1e-12.

    Intrinsic "ZYX" Euler angles [yaw, pitch, roll] give R = Rz(yaw) Ry(pitch) Rx(roll).
    """
    q, legs = states["q"], states["q_L"].reshape(-1, 4, 3)
    r_body = Rotation.from_euler("ZYX", q[:, [5, 4, 3]]).as_matrix()  # (N, 3, 3)
    feet = np.empty((N_STATES, 4, 3))
    for i in range(4):
        r_leg = Rotation.from_euler("YX", legs[:, i, 0:2]).as_matrix()  # Ry(phi) Rx(gamma)
        down = np.zeros((N_STATES, 3))
        down[:, 2] = -legs[:, i, 2]
        in_body = params.hip_offsets[i] + np.einsum("nij,nj->ni", r_leg, down)
        feet[:, i] = q[:, 0:3] + np.einsum("nij,nj->ni", r_body, in_body)
    thrusters = q[:, None, 0:3] + np.einsum("nij,kj->nki", r_body, params.thruster_offsets)
    for emitter in EMITTERS:
        hrom = wair.Hrom(params, emitter)
        assert_close(hrom.foot_positions(states["q_d"]), feet, 1e-12)
        assert_close(hrom.thruster_positions(q), thrusters, 1e-12)


# ------------------------------------------------------------------------- (c) == Pinocchio


def pinocchio_model(params: wair.HuskyParams, rotation: str = "zyx") -> pin.Model:
    """Free body: a translation joint (pdot in the world frame), then a spherical joint, the body
    (at the COM) on it: joint 2's local frame is the body frame.

    ``rotation="zyx"``: SphericalZYX, whose configuration is [yaw, pitch, roll] with R = Rz Ry Rx,
    and whose velocity is the time derivative of those three angles (Pinocchio's
    joint-spherical-ZYX.hpp: the motion subspace S maps [yawdot, pitchdot, rolldot] to the body
    angular velocity). So Pinocchio's coordinates are ours permuted, no velocity transformation is
    needed: with the permutation matrix P (q_pin = P q, v_pin = P v), M_ours = P' M_pin P and
    h_ours = P' h_pin. Both facts are checked numerically in ``test_pinocchio_conventions``.
    ``rotation="quaternion"``: Spherical, configuration a unit quaternion, velocity the body
    angular velocity (for the derivatives: tests/test_hrom_linearisation.py says why).
    """
    joints = {"zyx": pin.JointModelSphericalZYX, "quaternion": pin.JointModelSpherical}
    model = pin.Model()
    trans = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "base_translation")
    rot = model.addJoint(trans, joints[rotation](), pin.SE3.Identity(), "base_rotation")
    model.appendBodyToJoint(rot, pin.Inertia(params.mass, np.zeros(3), params.inertia), pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
    return model


PIN_ORDER = [0, 1, 2, 5, 4, 3]  # q_pin = q[PIN_ORDER]: [x, y, z, yaw, pitch, roll]


def test_pinocchio_conventions(params, states) -> None:
    """Pinocchio's velocity is the Euler angle rates: checked, to 1e-14, at 1000 states.

    (1) the body angular velocity Pinocchio computes from v_pin equals E(Phi) Phidot (body
    frame), (2) its rotation equals R_B, (3) integrating v_pin adds v_pin dt to the angles.
    """
    model = pinocchio_model(params)
    data = model.createData()
    for q, v in zip(states["q"], states["v"], strict=True):
        q_pin, v_pin = q[PIN_ORDER], v[PIN_ORDER]
        pin.forwardKinematics(model, data, q_pin, v_pin)
        omega = euler_rate_matrix(q[3:6]) @ v[3:6]
        np.testing.assert_allclose(data.v[2].angular, omega, rtol=0, atol=1e-14 * max(1, np.abs(omega).max()))
        np.testing.assert_allclose(data.oMi[2].rotation, body_rotation(q[3:6]), rtol=0, atol=1e-14)
        np.testing.assert_allclose(
            pin.integrate(model, q_pin, v_pin * 1e-3), q_pin + v_pin * 1e-3, rtol=0, atol=1e-14
        )


def test_dynamics_equal_pinocchio(params, states) -> None:
    """M (pin.crba, upper triangle symmetrised) and h (pin.nonLinearEffects) equal the
    generated model (both emitters) and wair.numeric to 1e-10 at 1000 states."""
    model = pinocchio_model(params)
    data = model.createData()
    perm = np.eye(6)[PIN_ORDER]  # q_pin = perm @ q
    m_pin, h_pin = np.empty((N_STATES, 6, 6)), np.empty((N_STATES, 6))
    for k, (q, v) in enumerate(zip(states["q"], states["v"], strict=True)):
        upper = np.triu(pin.crba(model, data, q[PIN_ORDER]))
        m_pin[k] = perm.T @ (upper + np.triu(upper, 1).T) @ perm
        h_pin[k] = perm.T @ pin.nonLinearEffects(model, data, q[PIN_ORDER], v[PIN_ORDER])
    for hrom in (*(wair.Hrom(params, b) for b in EMITTERS), NumericHrom(params)):
        m, h = hrom.mass_matrix_and_bias(states["q"], states["v"])
        assert_close(m, m_pin, 1e-10)
        assert_close(h, h_pin, 1e-10)


# ------------------------------------------------- (d) Jacobians and maps by finite differences


def central_difference(fun, x: np.ndarray, step: float) -> np.ndarray:
    """d fun / dx at the rows of x (N, n) by central differences: (N, *out, n)."""
    n_states, n = x.shape
    columns = []
    for j in range(n):
        dx = np.zeros(n)
        dx[j] = step
        columns.append((fun(x + dx) - fun(x - dx)) / (2 * step))
    return np.stack(columns, axis=-1)


FD_STEP = 1e-6  # m and rad
FD_TOL = 1e-8  # truncation ~step^2/6 |p'''| ~ 1e-13, rounding ~eps |p| / step ~ 1e-9 for |p| ~ 3 m


@pytest.mark.parametrize("emitter", EMITTERS)
def test_foot_jacobians_are_derivatives_of_foot_positions(emitter, params, states) -> None:
    """J_i = d p_f,i / d q_d: central differences of foot_positions, step 1e-6, to 1e-8."""
    hrom = wair.Hrom(params, emitter)
    fd = central_difference(hrom.foot_positions, states["q_d"], FD_STEP)  # (N, 4, 3, 18)
    assert_close(hrom.foot_jacobians(states["q_d"]), fd, FD_TOL)
    for i, leg in enumerate(wair.LEGS):
        np.testing.assert_array_equal(
            hrom.foot_jacobian(states["q_d"], leg), hrom.foot_jacobian(states["q_d"], i)
        )
        assert_close(hrom.foot_jacobian(states["q_d"], leg), fd[:, i], FD_TOL)


@pytest.mark.parametrize("emitter", EMITTERS)
def test_thruster_map_is_transposed_thruster_jacobian(emitter, params, states) -> None:
    """B_t[:, 3i:3i+3] = (d p_t,i / dq)': central differences, step 1e-6, to 1e-8; and
    thrust_generalized_force = B_t f_t to 1e-12."""
    hrom = wair.Hrom(params, emitter)
    fd = central_difference(hrom.thruster_positions, states["q"], FD_STEP)  # (N, 4, 3, 6)
    expected = fd.transpose(0, 3, 1, 2).reshape(N_STATES, 6, 12)
    b_t = hrom.thruster_map(states["q"])
    assert_close(b_t, expected, FD_TOL)
    u_e = hrom.thrust_generalized_force(states["q"], states["f_t"])
    assert_close(u_e, np.einsum("nij,nj->ni", b_t, states["f_t"]), 1e-12)


@pytest.mark.parametrize("emitter", EMITTERS)
def test_wrench_generalized_force_does_the_work_of_the_wrench(emitter, params, states) -> None:
    """u_e . v = F . pdot + tau . omega_world (power, W), to 1e-8 relative.

    omega_world comes from SciPy's rotation, not from E: skew(omega) = Rdot R', with Rdot the
    central difference of R along the Euler rates, step 1e-6 s.
    """
    q, v, w = states["q"], states["v"], states["w"]
    hrom = wair.Hrom(params, emitter)

    def rotation(euler: np.ndarray) -> np.ndarray:
        return Rotation.from_euler("ZYX", euler[:, ::-1]).as_matrix()

    dt = 1e-6
    r_dot = (rotation(q[:, 3:6] + dt * v[:, 3:6]) - rotation(q[:, 3:6] - dt * v[:, 3:6])) / (2 * dt)
    skew = r_dot @ np.swapaxes(rotation(q[:, 3:6]), 1, 2)
    omega_world = np.column_stack([skew[:, 2, 1], skew[:, 0, 2], skew[:, 1, 0]])
    power = np.sum(w[:, 0:3] * v[:, 0:3], axis=1) + np.sum(w[:, 3:6] * omega_world, axis=1)
    u_e = hrom.wrench_generalized_force(q, w)
    assert_close(np.sum(u_e * v, axis=1)[:, None], power[:, None], 1e-8)
    np.testing.assert_array_equal(u_e[:, 0:3], w[:, 0:3])  # the force enters unchanged


# ------------------------------------------------------------- (e) the two emitters agree


@pytest.mark.parametrize("method", list(METHODS))
def test_emitters_agree(method, params, states) -> None:
    """sympy and casadi C agree to 1e-12 on every method, one state and a batch of 1000.

    Observed: ~1e-16 relative; up to ~1e-12 absolute on forward dynamics, whose entries reach
    ~1e3 (rad/s^2) when the foot forces act at a large lever over a small inertia.
    """
    a, b = wair.Hrom(params, "sympy"), wair.Hrom(params, "casadi")
    for index in (slice(None), 0, 1, 2):
        for out_a, out_b in zip(call(a, method, states, index), call(b, method, states, index), strict=True):
            if not isinstance(index, slice):
                out_a, out_b = out_a[None], out_b[None]
            assert_close(out_a, out_b, 1e-12)


# ------------------------------------------------------------------ (f) batch == loop of one


@pytest.mark.parametrize("model", ["sympy", "casadi", "numeric"])
@pytest.mark.parametrize("method", list(METHODS))
def test_batch_equals_loop(model, method, states) -> None:
    """A batch of 50 equals 50 one-state calls: bit for bit for the generated C (the same C
    function runs per state); to 1e-12 for wair.numeric (NumPy's stacked linear algebra may
    round differently). One state broadcast against a batch equals the same loop."""
    hrom = NumericHrom() if model == "numeric" else wair.Hrom(emitter=model)
    n = 50
    batch = call(hrom, method, states, slice(0, n))
    loop = [np.array([call(hrom, method, states, k)[j] for k in range(n)]) for j in range(len(batch))]
    for out, expected in zip(batch, loop, strict=True):
        assert out.shape == expected.shape
        if model == "numeric":
            assert_close(out, expected, 1e-12)
        else:
            np.testing.assert_array_equal(out, expected)
    # first argument batched, the others one state (broadcast)
    names = [a for a in METHODS[method] if a != "leg"]
    if len(names) > 1:
        args = [states[names[0]][0:n]] + [states[a][0] for a in names[1:]]
        args += ["HL"] if "leg" in METHODS[method] else []
        mixed = getattr(hrom, method)(*args)
        mixed = mixed if isinstance(mixed, tuple) else (mixed,)
        single = [getattr(hrom, method)(states[names[0]][k], *args[1:]) for k in range(n)]
        single = [s if isinstance(s, tuple) else (s,) for s in single]
        for j, out in enumerate(mixed):
            assert_close(out, np.array([s[j] for s in single]), 0.0 if model != "numeric" else 1e-12)


# ---------------------------------------------------------------- (g) free flight, energy


def energy(hrom: wair.Hrom, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total energy 1/2 v' M v + m g z and its rotational part 1/2 Phidot' M_22 Phidot, J."""
    m = hrom.mass_matrix(q)
    total = 0.5 * np.einsum("ni,nij,nj->n", v, m, v) + hrom.params.mass * hrom.params.gravity * q[:, 2]
    rot = 0.5 * np.einsum("ni,nij,nj->n", v[:, 3:6], m[:, 3:6, 3:6], v[:, 3:6])
    return total, rot


def tilted_params() -> wair.HuskyParams:
    """The default inertia turned by 0.3 rad about [1, 2, 3]: a full inertia whose axes stay
    close to the body axes, so that tumbling keeps the pitch away from +-pi/2."""
    r = Rotation.from_rotvec(0.3 * np.array([1.0, 2.0, 3.0]) / np.sqrt(14)).as_matrix()
    inertia = r @ wair.HuskyParams().inertia @ r.T
    return wair.HuskyParams(inertia=(inertia + inertia.T) / 2)


@pytest.mark.parametrize("which", ["default", "tilted"])
@pytest.mark.parametrize("emitter", EMITTERS)
def test_free_flight_conserves_energy(emitter, which) -> None:
    """RK4 on forward_dynamics (u_e = 0, lam = 0, gravity on), 10 s at dt = 1 ms, three
    tumbling bodies: max |E(t) - E(0)| / |E(0)| < 1e-8 for the total energy and for the
    rotational energy alone (torque-free, so it is conserved by itself).

    Observed ~1e-10 and ~1e-12. The initial states keep the pitch away from +-pi/2 over the
    10 s (asserted), where the Euler rates blow up; with the diagonal default inertia and with
    a full one (``tilted_params``).
    """
    hrom = wair.Hrom(wair.HuskyParams() if which == "default" else tilted_params(), emitter)
    q = np.array([[0, 0, 0.4, 0.1, -0.2, 0.3], [0, 0, 1.0, 0.5, 0.3, -1.0], [1, 2, 1.0, 0, 0, 0]])
    v = np.array([[0.5, -0.3, 2.0, 0.8, -0.5, 3.0], [1, 0, 5, 2, 1, -1.5], [0, 0, 0, 3.0, 0.2, 0.1]])
    zero6, zero12 = np.zeros(6), np.zeros(12)

    def f(x: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [x[:, 6:], hrom.forward_dynamics(x[:, :6], x[:, 6:], zero6, zero12, zero12)], axis=1
        )

    x, dt = np.concatenate([q, v], axis=1), 1e-3
    e0, r0 = energy(hrom, q, v)
    drift, rot_drift, max_pitch = 0.0, 0.0, 0.0
    for _ in range(10_000):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        e, r = energy(hrom, x[:, :6], x[:, 6:])
        drift = max(drift, np.max(np.abs(e - e0) / np.abs(e0)))
        rot_drift = max(rot_drift, np.max(np.abs(r - r0) / r0))
        max_pitch = max(max_pitch, np.abs(x[:, 4]).max())
    assert max_pitch < PITCH_MAX
    assert drift < 1e-8, drift
    assert rot_drift < 1e-8, rot_drift


# ------------------------------------------------------- (h) forward dynamics and xdot


@pytest.mark.parametrize("emitter", EMITTERS)
def test_forward_dynamics_solves_the_equations_of_motion(emitter, params, states) -> None:
    """vdot = solve(M, u_e + sum_i J_i[:, :6]' lam_i - h) with the model's own M, J, h (NumPy's
    LU against the generated Cholesky), to 1e-10; xdot = [v, qdot_L, vdot, u_L] to 1e-12."""
    hrom = wair.Hrom(params, emitter)
    s = states
    m, h = hrom.mass_matrix_and_bias(s["q"], s["v"])
    jac = hrom.foot_jacobians(s["q_d"])[..., 0:6]  # (N, 4, 3, 6)
    rhs = s["u_e"] - h + np.einsum("nlij,nli->nj", jac, s["lam"].reshape(-1, 4, 3))
    vdot = hrom.forward_dynamics(s["q"], s["v"], s["u_e"], s["q_L"], s["lam"])
    assert_close(vdot, np.linalg.solve(m, rhs[..., None])[..., 0], 1e-10)
    xdot = hrom.state_derivative(s["x"], s["u"], s["lam"])
    assert_close(xdot, np.concatenate([s["v"], s["qdot_L"], vdot, s["u_L"]], axis=1), 1e-12)


# ---------------------------------------------------------------------- (i) bad inputs


def models() -> list:
    return [wair.Hrom(emitter="sympy"), wair.Hrom(emitter="casadi"), NumericHrom()]


BAD_VALUES = {
    "wrong shape": lambda n: np.zeros(n + 1),
    "wrong batch shape": lambda n: np.zeros((3, n - 1)),
    "3-d": lambda n: np.zeros((2, 2, n)),
    "string": lambda n: "not a state",
    "strings": lambda n: ["x"] * n,
    "complex": lambda n: np.full(n, 1 + 2j),
    "nan": lambda n: np.r_[np.zeros(n - 1), np.nan],
    "inf": lambda n: np.r_[-np.inf, np.zeros(n - 1)],
}


@pytest.mark.parametrize("kind", list(BAD_VALUES))
@pytest.mark.parametrize("model", range(3), ids=["sympy", "casadi", "numeric"])
def test_bad_arguments_raise(model, kind, states) -> None:
    """Every argument of every method, made bad in turn, raises ValueError naming it (and,
    for shape and type errors, the expected shape)."""
    hrom = models()[model]
    for method, names in METHODS.items():
        for bad in (a for a in names if a != "leg"):
            args = ["FR" if a == "leg" else states[a][0] for a in names]
            args[names.index(bad)] = BAD_VALUES[kind](SIZES[bad])
            n, name = SIZES[bad], ARGUMENT.get(bad, bad)
            if kind in ("nan", "inf"):
                pattern = rf"argument '{name}' contains NaN or inf"
            else:
                pattern = rf"argument '{name}' must .*shape \({n},\) or \(N, {n}\)"
            with pytest.raises(ValueError, match=pattern):
                getattr(hrom, method)(*args)


@pytest.mark.parametrize("model", range(3), ids=["sympy", "casadi", "numeric"])
def test_mismatched_batches_raise(model, states) -> None:
    hrom = models()[model]
    with pytest.raises(ValueError, match=r"argument 'v' has a batch of 4 states"):
        hrom.bias(states["q"][:3], states["v"][:4])
    with pytest.raises(ValueError, match=r"argument 'lam' has a batch of 2 states"):
        hrom.forward_dynamics(
            states["q"][:5], states["v"][0], states["u_e"][:5], states["q_L"][0], states["lam"][:2]
        )


@pytest.mark.parametrize("leg", ["XX", "fr", 4, -1, True, 1.0, None])
@pytest.mark.parametrize("model", range(3), ids=["sympy", "casadi", "numeric"])
def test_unknown_leg_raises(model, leg, states) -> None:
    hrom = models()[model]
    for method in ("foot_position", "foot_jacobian"):
        with pytest.raises(
            ValueError, match=r"leg: expected an index 0-3 or one of \('FR', 'HR', 'FL', 'HL'\)"
        ):
            getattr(hrom, method)(states["q_d"][0], leg)


def test_bad_emitter_and_params_raise() -> None:
    with pytest.raises(ValueError, match=r"emitter: expected one of \('sympy', 'casadi'\), got 'numpy'"):
        wair.Hrom(emitter="numpy")
    for cls in (wair.Hrom, NumericHrom):
        with pytest.raises(ValueError, match=r"params: expected a wair.HuskyParams or None, got dict"):
            cls({"mass": 8.0})


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        ({"mass": -1.0}, r"HuskyParams.mass: expected a positive value"),
        ({"mass": 0.0}, r"HuskyParams.mass: expected a positive value"),
        ({"mass": 1e308}, r"HuskyParams.mass: expected a positive value <= 1000, got 1e\+308"),
        ({"gravity": 1e3}, r"HuskyParams.gravity: expected a positive value <= 100"),
        ({"gravity": np.nan}, r"HuskyParams.gravity: contains NaN or inf"),
        ({"mass": "heavy"}, r"HuskyParams.mass: expected real numbers of shape \(\)"),
        ({"mass": [8.0, 1.0]}, r"HuskyParams.mass: expected shape \(\), got \(2,\)"),
        ({"inertia": np.eye(2)}, r"HuskyParams.inertia: expected shape \(3, 3\), got \(2, 2\)"),
        (
            {"inertia": [[0.1, 0.01, 0], [0, 0.1, 0], [0, 0, 0.1]]},
            r"HuskyParams.inertia: expected a symmetric",
        ),
        ({"inertia": np.diag([0.1, -0.1, 0.1])}, r"HuskyParams.inertia: expected a positive definite"),
        ({"inertia": np.diag([0.1, 0.1, 0.0])}, r"HuskyParams.inertia: expected a positive definite"),
        (
            {"inertia": np.diag([1.0, 0.1, 0.1])},
            r"HuskyParams.inertia: principal moments \(0.1, 0.1, 1\) kg m\^2 are not those of a rigid body",
        ),
        ({"hip_angle_max": 100.0}, r"HuskyParams.hip_angle_max: expected an angle in \(0, pi\] rad"),
        ({"hip_angle_max": -0.1}, r"HuskyParams.hip_angle_max: expected a positive value"),
        ({"leg_length_max": 0.1}, r"HuskyParams.leg_length_max: expected a value above leg_length_min"),
        ({"vlip_height": 1e-6}, r"HuskyParams.vlip_height: expected a COM height the legs reach"),
        ({"vlip_height": 0.6}, r"HuskyParams.vlip_height: expected a COM height the legs reach"),
        (
            {"hip_offsets": np.zeros((3, 3))},
            r"HuskyParams.hip_offsets: expected shape \(4, 3\), got \(3, 3\)",
        ),
        (
            {"thruster_offsets": np.zeros(12)},
            r"HuskyParams.thruster_offsets: expected shape \(4, 3\), got \(12,\)",
        ),
    ],
)
def test_bad_params_raise(kwargs, pattern) -> None:
    with pytest.raises(ValueError, match=pattern):
        wair.HuskyParams(**kwargs)


# --------------------------------------------------------------------- footholds (inverse eq. 3)
@pytest.mark.parametrize("emitter", ["sympy", "casadi"])
def test_leg_states_from_footholds_invert_the_foot_kinematics(emitter: str) -> None:
    """q_L from the feet of random leg states gives the same leg states back (1e-12), and the
    feet of the recovered states are the footholds (1e-12 m); |gamma| < pi/2 and |phi| < pi."""
    rng = np.random.default_rng(21)
    h = wair.Hrom(emitter=emitter)
    n = 500
    q = np.column_stack([rng.uniform(-1, 1, (n, 3)), rng.uniform(-1.2, 1.2, (n, 3))])
    q_l = np.tile([0.0, 0.0, 0.4], (n, 4)) + rng.uniform(-1, 1, (n, 12)) * np.tile([0.9, 0.9, 0.15], 4)
    feet = h.foot_positions(np.hstack([q, q_l])).reshape(n, 12)
    back = h.leg_states_from_footholds(q, feet)
    np.testing.assert_allclose(back, q_l, rtol=0, atol=1e-12)
    np.testing.assert_allclose(
        h.foot_positions(np.hstack([q, back])).reshape(n, 12), feet, rtol=0, atol=1e-12
    )


@pytest.mark.parametrize("emitter", ["sympy", "casadi"])
def test_foothold_dynamics_is_forward_dynamics_on_the_footholds(emitter: str) -> None:
    """One call equals forward_dynamics(q, v, B_t f_t, q_L(footholds), lam) to 1e-10 relative."""
    rng = np.random.default_rng(22)
    h = wair.Hrom(emitter=emitter)
    n = 300
    q = np.column_stack([rng.uniform(-1, 1, (n, 3)), rng.uniform(-1.2, 1.2, (n, 3))])
    v, f_t, lam = rng.normal(size=(n, 6)), rng.normal(0, 10, (n, 12)), rng.normal(0, 20, (n, 12))
    q_l = np.tile([0.1, -0.1, 0.4], (n, 4)) + rng.normal(0, 0.1, (n, 12))
    feet = h.foot_positions(np.hstack([q, q_l])).reshape(n, 12)
    expected = h.forward_dynamics(q, v, h.thrust_generalized_force(q, f_t), q_l, lam)
    got = h.foothold_dynamics(q, v, f_t, feet, lam)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())


def test_foothold_dynamics_equals_newton_euler_with_foot_wrenches(states) -> None:
    """wair.Hrom (foot Jacobians of the inverse-kinematics leg states) against NumericHrom (foot
    forces as COM wrenches, no leg kinematics): q_L to 1e-12, vdot to 1e-8 relative (the numeric
    thruster map is a central difference, ~1e-10)."""
    h, n = wair.Hrom(), NumericHrom()
    np.testing.assert_allclose(
        h.leg_states_from_footholds(states["q"], states["feet"]),
        n.leg_states_from_footholds(states["q"], states["feet"]),
        rtol=0,
        atol=1e-12,
    )
    args = [states[k] for k in ("q", "v", "f_t", "feet", "lam")]
    a, b = h.foothold_dynamics(*args), n.foothold_dynamics(*args)
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-8 * max(1.0, np.abs(b).max()))


def test_rigid_body_limits_are_accepted() -> None:
    """A lamina (I_z = I_x + I_y), a hip range of pi and the extremes of vlip_height are robots."""
    wair.HuskyParams(inertia=np.diag([0.03, 0.05, 0.08]), hip_angle_max=np.pi)
    wair.HuskyParams(vlip_height=0.55)
    wair.HuskyParams(vlip_height=0.2 * np.cos(1.0472) ** 2 + 1e-9)


# --------------------------------------------------------------------- the model's domain
@pytest.mark.parametrize("emitter", EMITTERS)
@pytest.mark.parametrize("pitch", [np.pi / 2, -np.pi / 2, np.pi / 2 + 5e-4, 3 * np.pi / 2])
def test_inverting_m_at_the_euler_singularity_is_refused(emitter: str, pitch: float) -> None:
    """At pitch = +-pi/2 forward_dynamics returned 2e17 (SymPy) or 3e14 (CasADi): now a
    ValueError that says why. Just outside the bound the answer solves M vdot = rhs to 1e-9."""
    h = wair.Hrom(emitter=emitter)
    q, v = np.array([0.0, 0.0, 0.4, 0.05, pitch, 0.0]), np.ones(6)
    u_e, q_l, lam = np.zeros(6), np.tile([0.0, 0.0, 0.4], 4), np.zeros(12)
    x = np.concatenate([q, q_l, v, np.zeros(12)])
    feet = h.foot_positions(np.concatenate([q, q_l])).ravel()
    singular = r"has pitch .* < COS_PITCH_MIN = 0.001: the ZYX Euler chart is singular"
    with pytest.raises(ValueError, match=r"^Hrom.forward_dynamics: argument 'q' " + singular):
        h.forward_dynamics(q, v, u_e, q_l, lam)
    with pytest.raises(ValueError, match=r"^Hrom.forward_dynamics: argument 'q' .*\(state 1 of the batch\)"):
        h.forward_dynamics(np.vstack([q * 0, q]), v, u_e, q_l, lam)
    with pytest.raises(ValueError, match=r"^Hrom.state_derivative: argument 'x' " + singular):
        h.state_derivative(x, np.zeros(18), lam)
    with pytest.raises(ValueError, match=r"^Hrom.foothold_dynamics: argument 'q' " + singular):
        h.foothold_dynamics(q, v, np.zeros(12), feet, lam)
    near = q.copy()
    near[4] = np.arccos(1.01 * wair.dynamics.domain.COS_PITCH_MIN)
    vdot = h.forward_dynamics(near, v, u_e, q_l, lam)
    m, bias = h.mass_matrix_and_bias(near, v)
    np.testing.assert_allclose(m @ vdot, -bias, rtol=0, atol=1e-9 * np.abs(bias).max())


@pytest.mark.parametrize("emitter", EMITTERS)
def test_a_foot_at_its_hip_is_refused_naming_the_leg(emitter: str) -> None:
    """foothold_dynamics returned NaN with a foot at its hip (x / sqrt(x^2 + y^2) at 0), and
    leg_states_from_footholds an arbitrary direction: a leg of zero length has none."""
    h = wair.Hrom(emitter=emitter)
    q = np.array([0.0, 0.0, 0.4, 0.0, 0.0, 0.0])
    good = h.foot_positions(np.concatenate([q, np.tile([0.1, -0.1, 0.4], 4)])).ravel()
    feet = good.copy()
    feet[3:6] = q[:3] + h.params.hip_offsets[1]  # HR exactly at its hip (level body: exact)
    zero = r"the foothold of leg HR{} is 0 m from its hip, less than MIN_LEG_LENGTH_FOR_ANGLES = 1e-06 m"
    with pytest.raises(
        ValueError, match=r"^Hrom.leg_states_from_footholds: argument 'feet': " + zero.format("")
    ):
        h.leg_states_from_footholds(q, feet)
    with pytest.raises(ValueError, match=r"^Hrom.foothold_dynamics: argument 'feet': " + zero.format("")):
        h.foothold_dynamics(q, np.zeros(6), np.zeros(12), feet, np.zeros(12))
    batch = np.vstack([feet + [0.0, 0.0, -0.01] * 4, feet])
    with pytest.raises(ValueError, match=zero.format(" of state 1 of the batch")):
        h.leg_states_from_footholds(q, batch)
    sideways = good.copy()
    sideways[0:3] = q[:3] + h.params.hip_offsets[0] + [0.0, -0.3, 0.0]  # FR along its hip's y axis
    with pytest.raises(ValueError, match=r"foothold of leg FR lies on its hip's y axis \(gamma = -1.57"):
        h.foothold_dynamics(q, np.zeros(6), np.zeros(12), sideways, np.zeros(12))
    # Without the method's check the generated code gives NaN: the extension refuses it too.
    raw = h.kernel("foothold_dynamics")
    with pytest.raises(ValueError, match=r"^foothold_dynamics: the result 'vdot' is not finite"):
        raw(q, np.zeros(6), np.zeros(12), feet, np.zeros(12), h.parameter_vector)


def test_errors_name_the_method_that_was_called() -> None:
    h = wair.Hrom()
    q_d = np.zeros(18)
    for call, method in [
        (lambda: h.mass_matrix(np.zeros(5)), "mass_matrix"),
        (lambda: h.foot_position(q_d[:17], "FR"), "foot_position"),
        (lambda: h.foot_jacobian(q_d[:17], "FR"), "foot_jacobian"),
        (lambda: h.foot_jacobians(q_d[:17]), "foot_jacobians"),
        (lambda: h.coriolis(np.zeros(6), np.full(6, 1e200)), "coriolis"),
    ]:
        with pytest.raises(ValueError, match=rf"^Hrom\.{method}: "):
            call()
