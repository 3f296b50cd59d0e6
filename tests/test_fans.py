"""Body-fixed fans (``wair.Hrom.fan_*``, both emitters): their parameters, frames, wrench,
generalised force and Jacobians.

References: SciPy's rotations and hand-written Newton-Euler sums (the fan-frame thrusts rotated
to the world in the test), the existing ``thrust_generalized_force`` and
``wrench_generalized_force``, ``wair.numeric`` (Rodrigues fan frames), and central differences.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import wair
from wair.dynamics.numeric import NumericHrom

EMITTERS = ("sympy", "casadi")
N = 300
FLIP = np.diag([1.0, -1.0, -1.0])  # Rx(pi)


def unit_rows(a: np.ndarray) -> np.ndarray:
    return a / np.linalg.norm(a, axis=1, keepdims=True)


#: Fan axes (body frame) exercising both branches of the frame and their edges: +z (default),
#: -z (the degenerate case of the smallest rotation), a_z = 0 exactly (the branch point), random.
AXES = {
    "default": np.tile([0.0, 0.0, 1.0], (4, 1)),
    "edges": np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.3, -0.4, -1e-300]]),
    "random": unit_rows(np.random.default_rng(5).normal(size=(4, 3))),
    "tilted": unit_rows(np.array([[0.3, 0.0, 1.0], [-0.3, 0.0, 1.0], [0.3, 0.2, -1.0], [0.0, 0.5, 0.5]])),
}


@pytest.fixture(params=list(AXES))
def params(request) -> wair.HuskyParams:
    return wair.HuskyParams(thruster_axes=AXES[request.param])


@pytest.fixture
def states() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(8)
    q = np.column_stack([rng.uniform(-2, 2, (N, 3)), rng.uniform(-1.4, 1.4, (N, 3))])
    return q, rng.normal(0, 10, (N, 12))


def fan_frame_by_hand(axis: np.ndarray) -> np.ndarray:
    """R_a (fan to body) by SciPy: the rotation about z x a by the angle between z and a, after
    the flip Rx(pi) when a_z < 0 (the convention of models/fans.py)."""
    first = np.eye(3) if axis[2] >= 0 else FLIP
    target = first @ axis
    k = np.cross([0.0, 0.0, 1.0], target)
    angle = np.arctan2(np.linalg.norm(k), target[2])
    turn = np.eye(3) if angle == 0 else Rotation.from_rotvec(angle * k / np.linalg.norm(k)).as_matrix()
    return first @ turn


def world_forces_by_hand(params: wair.HuskyParams, q: np.ndarray, t_fan: np.ndarray) -> np.ndarray:
    """f_i = R_B R_a,i t_i (N, 12, world), R_B from SciPy's intrinsic ZYX [yaw, pitch, roll]."""
    r_b = Rotation.from_euler("ZYX", q[:, [5, 4, 3]]).as_matrix()
    frames = np.array([fan_frame_by_hand(a) for a in params.thruster_axes])
    return np.einsum("nij,kjl,nkl->nki", r_b, frames, t_fan.reshape(-1, 4, 3)).reshape(-1, 12)


# ------------------------------------------------------------------------------- parameters


def test_default_fans_and_unchanged_robot() -> None:
    """Fans on the back blowing down (+z), 20 deg of vanes; every other default is as before."""
    p = wair.HuskyParams()
    np.testing.assert_array_equal(p.thruster_axes, np.tile([0.0, 0.0, 1.0], (4, 1)))
    assert p.thruster_deflection == pytest.approx(np.radians(20), abs=1e-4)
    assert (p.mass, p.gravity, p.vlip_height, p.thruster_max_thrust) == (8.0, 9.81, 0.40, 30.0)
    assert (p.leg_length_min, p.leg_length_max, p.hip_angle_max) == (0.20, 0.55, 1.0472)
    np.testing.assert_array_equal(np.diag(p.inertia), [0.0750, 0.0967, 0.1417])
    vector = p.vector()  # the [model] table in file order: the axes follow the thruster offsets
    np.testing.assert_array_equal(vector[35:47], p.thruster_axes.ravel())
    assert vector.size == 48 and vector[47] == p.vlip_height


def test_axes_are_normalised() -> None:
    """Any nonzero length is a direction (a subnormal one too): stored as a unit vector."""
    raw = np.array([[0.0, 0.0, 2.0], [3.0, 4.0, 0.0], [5e-324, 0.0, 0.0], [-1e300, 1e300, 0.0]])
    p = wair.HuskyParams(thruster_axes=raw)
    expected = np.array([[0, 0, 1.0], [0.6, 0.8, 0], [1.0, 0, 0], [-np.sqrt(0.5), np.sqrt(0.5), 0]])
    np.testing.assert_allclose(p.thruster_axes, expected, rtol=0, atol=1e-15)
    assert not p.thruster_axes.flags.writeable


@pytest.mark.parametrize(
    ("kwargs", "pattern"),
    [
        (
            {"thruster_axes": np.array([[0, 0, 1.0], [0, 0, 0], [0, 0, 1], [0, 0, 1]])},
            r"^HuskyParams.thruster_axes: the axis of thruster HR \(row 1\) has zero length; expected a "
            r"direction in the body frame",
        ),
        ({"thruster_axes": np.zeros((4, 2))}, r"^HuskyParams.thruster_axes: expected shape \(4, 3\)"),
        ({"thruster_axes": np.full((4, 3), np.nan)}, r"^HuskyParams.thruster_axes: contains NaN or inf"),
        ({"thruster_deflection": -1e-9}, r"^HuskyParams.thruster_deflection: expected a cone half-angle in "),
        ({"thruster_deflection": np.pi + 1e-9}, r"in \[0, pi\] rad \(0: a fixed axis, pi: any direction\)"),
        ({"thruster_deflection": 180.0}, r"^HuskyParams.thruster_deflection: .* got 180.0"),
        ({"thruster_max_thrust": 0.0}, r"^HuskyParams.thruster_max_thrust: expected a positive value"),
        ({"thruster_max_thrust": -5.0}, r"^HuskyParams.thruster_max_thrust: expected a positive value"),
    ],
)
def test_bad_fans_are_refused(kwargs, pattern) -> None:
    with pytest.raises(ValueError, match=pattern):
        wair.HuskyParams(**kwargs)


def test_deflection_limits_are_accepted() -> None:
    """0 (fixed axis) and pi (any direction: the free-direction model before fans had axes)."""
    assert wair.HuskyParams(thruster_deflection=0.0).thruster_deflection == 0.0
    assert wair.HuskyParams(thruster_deflection=np.pi).thruster_deflection == np.pi


# ------------------------------------------------------------------------------ fan frames


@pytest.mark.parametrize("emitter", EMITTERS)
def test_fan_frames_are_rotations_about_the_axes(emitter, params, states) -> None:
    """R_B R_a,i is a rotation (R'R = I, det 1, to 1e-14) whose third column is the world axis
    R_B a_i, and equals SciPy's R_B times the hand-made R_a,i and wair.numeric's, to 1e-14."""
    q, _ = states
    rot = wair.Hrom(params, emitter).fan_rotations(q)
    assert rot.shape == (N, 4, 3, 3)
    np.testing.assert_allclose(
        np.swapaxes(rot, -1, -2) @ rot, np.broadcast_to(np.eye(3), rot.shape), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, rtol=0, atol=1e-14)
    r_b = Rotation.from_euler("ZYX", q[:, [5, 4, 3]]).as_matrix()
    np.testing.assert_allclose(rot[..., 2], np.einsum("nij,kj->nki", r_b, params.thruster_axes), atol=1e-14)
    by_hand = np.einsum("nij,kjl->nkil", r_b, np.array([fan_frame_by_hand(a) for a in params.thruster_axes]))
    np.testing.assert_allclose(rot, by_hand, rtol=0, atol=1e-14)
    np.testing.assert_allclose(rot, NumericHrom(params).fan_rotations(q), rtol=0, atol=1e-14)


def test_fan_frames_of_the_special_axes() -> None:
    """+z gives the body frame itself, -z the body turned by pi about its x axis."""
    q = np.array([0.3, -0.1, 0.5, 0.2, -0.4, 1.1])
    r_b = Rotation.from_euler("ZYX", q[[5, 4, 3]]).as_matrix()
    axes = np.array([[0, 0, 1.0], [0, 0, -1.0], [0, 0, 1.0], [0, 0, -1.0]])
    for emitter in EMITTERS:
        rot = wair.Hrom(wair.HuskyParams(thruster_axes=axes), emitter).fan_rotations(q)
        for i, expected in enumerate((r_b, r_b @ FLIP, r_b, r_b @ FLIP)):
            np.testing.assert_allclose(rot[i], expected, rtol=0, atol=1e-15)


# -------------------------------------------------------------------- wrench and u_e


@pytest.mark.parametrize("emitter", EMITTERS)
def test_fan_generalized_force_is_the_thrust_of_the_rotated_forces(emitter, params, states) -> None:
    """u_e = thrust_generalized_force(q, f) with f the fan-frame thrusts rotated to the world by
    hand (SciPy), to 1e-12 relative; the wrench is [sum f_i, sum (p_t,i - p_B) x f_i] to 1e-12
    and its generalised force (``wrench_generalized_force``) is u_e again."""
    q, t_fan = states
    hrom = wair.Hrom(params, emitter)
    forces = world_forces_by_hand(params, q, t_fan)
    u_e = hrom.fan_generalized_force(q, t_fan)
    scale = np.abs(u_e).max()
    np.testing.assert_allclose(u_e, hrom.thrust_generalized_force(q, forces), rtol=0, atol=1e-12 * scale)
    arms = hrom.thruster_positions(q) - q[:, None, 0:3]
    f = forces.reshape(N, 4, 3)
    wrench = np.concatenate([f.sum(axis=1), np.cross(arms, f).sum(axis=1)], axis=1)
    np.testing.assert_allclose(hrom.fan_wrench(q, t_fan), wrench, rtol=0, atol=1e-12 * scale)
    np.testing.assert_allclose(
        hrom.wrench_generalized_force(q, hrom.fan_wrench(q, t_fan)), u_e, rtol=0, atol=1e-12 * scale
    )


@pytest.mark.parametrize("emitter", EMITTERS)
def test_thrust_along_the_axis_has_no_deflection(emitter, params, states) -> None:
    """t_i = [0, 0, T_i] pushes along R_B a_i with magnitude T_i, to 1e-13 N."""
    q, _ = states
    thrust = np.random.default_rng(3).uniform(0, 30, (N, 4))
    t_fan = np.zeros((N, 4, 3))
    t_fan[..., 2] = thrust
    r_b = Rotation.from_euler("ZYX", q[:, [5, 4, 3]]).as_matrix()
    axes = np.einsum("nij,kj->nki", r_b, params.thruster_axes)
    expected = (axes * thrust[..., None]).sum(axis=1)
    np.testing.assert_allclose(
        wair.Hrom(params, emitter).fan_wrench(q, t_fan.reshape(N, 12))[:, 0:3], expected, atol=1e-13
    )


def central_difference(fun, x: np.ndarray, step: float) -> np.ndarray:
    """d fun / dx at the rows of x (N, n): (N, *out, n)."""
    cols = []
    for j in range(x.shape[1]):
        dx = np.zeros(x.shape[1])
        dx[j] = step
        cols.append((fun(x + dx) - fun(x - dx)) / (2 * step))
    return np.stack(cols, axis=-1)


#: Central-difference steps: in q (m, rad) the error is ~h^2/6 |d^3 w| + eps |w| / h ~ 1e-8 for
#: |w| ~ 50; in t_fan (N) the functions are linear, so only rounding, eps |w| / h ~ 1e-11.
Q_STEP, T_STEP = 1e-5, 1e-3
FD_TOL = 1e-8  # relative to max(1, |J|)


@pytest.mark.parametrize("emitter", EMITTERS)
@pytest.mark.parametrize("which", ["fan_wrench", "fan_generalized_force"])
def test_jacobians_are_central_differences(emitter, which, params, states) -> None:
    """d/dq and d/dt_fan of the wrench and of u_e: central differences (steps above) to 1e-8 of
    max(1, |J|); d/dt_fan is exact: the function is linear in t_fan (J_t t_fan to 1e-12)."""
    q, t_fan = states
    hrom = wair.Hrom(params, emitter)
    fun = getattr(hrom, which)
    d_q, d_t = getattr(hrom, which + "_jacobians")(q, t_fan)
    assert d_q.shape == (N, 6, 6) and d_t.shape == (N, 6, 12)
    for got, fd in (
        (d_q, central_difference(lambda z: fun(z, t_fan), q, Q_STEP)),
        (d_t, central_difference(lambda z: fun(q, z), t_fan, T_STEP)),
    ):
        np.testing.assert_allclose(got, fd, rtol=0, atol=FD_TOL * max(1.0, np.abs(fd).max()))
    value = fun(q, t_fan)
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", d_t, t_fan), value, rtol=0, atol=1e-12 * np.abs(value).max()
    )


def test_emitters_and_numeric_agree(params, states) -> None:
    """SymPy and CasADi C to 1e-12; wair.numeric (Newton-Euler, central-difference Jacobians with
    step 1e-5: ~1e-9) to 1e-12 on values and 1e-8 on Jacobians, relative to max(1, |out|)."""
    q, t_fan = states
    a, b, ref = wair.Hrom(params, "sympy"), wair.Hrom(params, "casadi"), NumericHrom(params)
    for method, tol in [
        ("fan_rotations", 1e-12),
        ("fan_wrench", 1e-12),
        ("fan_generalized_force", 1e-12),
        ("fan_wrench_jacobians", 1e-8),
        ("fan_generalized_force_jacobians", 1e-8),
    ]:
        args = (q,) if method == "fan_rotations" else (q, t_fan)
        outs = [m(*args) for m in (getattr(a, method), getattr(b, method), getattr(ref, method))]
        outs = [o if isinstance(o, tuple) else (o,) for o in outs]
        for x, y, z in zip(*outs, strict=True):
            scale = max(1.0, np.abs(z).max())
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-12 * scale)
            np.testing.assert_allclose(x, z, rtol=0, atol=tol * scale)
