"""The generated VLIP (paper eqs. 10-13) against its definition and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import wair

P = wair.HuskyParams()
M, G, Y0 = P.mass, P.gravity, P.vlip_height


def _random_points(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-0.5, 0.5, n), rng.uniform(-1, 1, n)])
    u = np.column_stack([rng.uniform(-40, 40, n), rng.uniform(5, 120, n)])
    return x, u, rng.uniform(-0.3, 0.3, n)


@pytest.mark.parametrize("emitter", wair.kernels.EMITTERS)
def test_com_accel_is_eq_12(emitter: str) -> None:
    v = wair.Vlip(emitter=emitter)
    x, u, cop = _random_points(100)
    expected = -(cop - x[:, 0]) * u[:, 1] / (M * Y0) - u[:, 0] / M
    np.testing.assert_allclose(v.com_accel(x, u, cop), expected, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(
        v.state_derivative(x, u, cop), np.column_stack([x[:, 1], expected]), rtol=1e-12, atol=1e-12
    )


def test_thrust_completes_the_motion_of_eq_10() -> None:
    """With F from eq. 10, m xddot = -lambda_x - m g sin a + F_x and 0 = lambda_y - m g cos a + F_y."""
    v = wair.Vlip()
    x, u, cop = _random_points(100, seed=1)
    alpha = np.random.default_rng(2).uniform(0, np.pi / 2, 100)
    f = v.thrust(x, u, cop, alpha)
    xdd = v.com_accel(x, u, cop)
    np.testing.assert_allclose(M * xdd, -u[:, 0] - M * G * np.sin(alpha) + f[:, 0], atol=1e-11)
    np.testing.assert_allclose(0.0, u[:, 1] - M * G * np.cos(alpha) + f[:, 1], atol=1e-11)


def test_linearisation_equals_central_differences() -> None:
    """A, B: central differences of eq. 12, step 1e-6, to 1e-7; c makes the model exact at x0."""
    v = wair.Vlip()
    xs, us, cops = _random_points(50, seed=3)
    h = 1e-6
    for x0, u0, cop in zip(xs, us, cops):
        a, b, c = v.linearise(x0, u0, cop)
        fd_a = np.column_stack(
            [
                (v.state_derivative(x0 + h * e, u0, cop) - v.state_derivative(x0 - h * e, u0, cop)) / (2 * h)
                for e in np.eye(2)
            ]
        )
        fd_b = np.column_stack(
            [
                (v.state_derivative(x0, u0 + h * e, cop) - v.state_derivative(x0, u0 - h * e, cop)) / (2 * h)
                for e in np.eye(2)
            ]
        )
        np.testing.assert_allclose(a, fd_a, atol=1e-7)
        np.testing.assert_allclose(b, fd_b, atol=1e-7)
        np.testing.assert_allclose(a @ x0 + b @ u0 + c, v.state_derivative(x0, u0, cop), atol=1e-12)


def test_linearisation_differs_from_printed_eq_13_where_the_paper_slips() -> None:
    """Printed eq. 13: A[1,0] = -lambda_y0/(m y0), B[1] = [-1, -(x_cop - x0)/y0], no c.

    The derived A[1,0] has the opposite sign, B[1] carries 1/m, and c is not zero: the printed
    model predicts a different acceleration from the nonlinear eq. 12 at the linearisation point.
    """
    v = wair.Vlip()
    x0, u0, cop = np.array([0.1, 0.3]), np.array([2.0, 40.0]), -0.05
    a, b, c = v.linearise(x0, u0, cop)
    assert a[1, 0] == pytest.approx(u0[1] / (M * Y0), rel=1e-14)
    np.testing.assert_allclose(b[1], [-1 / M, -(cop - x0[0]) / (M * Y0)], rtol=1e-14)
    np.testing.assert_allclose(c, [0.0, -x0[0] * u0[1] / (M * Y0)], rtol=1e-14)
    a_paper = np.array([[0, 1], [-u0[1] / (M * Y0), 0]])
    b_paper = np.array([[0, 0], [-1, -(cop - x0[0]) / Y0]])
    paper = a_paper @ x0 + b_paper @ u0
    assert abs(paper[1] - v.com_accel(x0, u0, cop)) > 1.0


@pytest.mark.parametrize("method", ["euler", "zoh"])
def test_discretise_matches_the_continuous_model(method: str) -> None:
    """Euler is I + A dt; ZOH equals RK4 of the linear model with u held (to 1e-10)."""
    v = wair.Vlip()
    x0, u0, cop = np.array([0.05, 0.2]), np.array([1.0, 30.0]), 0.0
    a, b, c = v.linearise(x0, u0, cop)
    dt = 0.01
    f, g, gc = v.discretise(dt, method, x0=x0, u0=u0, x_cop=cop)
    if method == "euler":
        np.testing.assert_allclose(f, np.eye(2) + a * dt, rtol=1e-15)
        np.testing.assert_allclose(g, b * dt, rtol=1e-15)
        np.testing.assert_allclose(gc, c * dt, rtol=1e-15)
    else:
        x = x0.copy()
        n = 1000
        for _ in range(n):

            def rhs(z):  # noqa: E306
                return a @ z + b @ u0 + c

            k1 = rhs(x)
            k2 = rhs(x + dt / n / 2 * k1)
            k3 = rhs(x + dt / n / 2 * k2)
            k4 = rhs(x + dt / n * k3)
            x = x + dt / n / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        np.testing.assert_allclose(f @ x0 + g @ u0 + gc, x, atol=1e-10)


def test_zoh_and_euler_agree_as_dt_goes_to_zero() -> None:
    v = wair.Vlip()
    x0, u0, cop = np.array([0.05, 0.2]), np.array([1.0, 30.0]), 0.02
    gaps = []
    for dt in (1e-2, 1e-3, 1e-4):
        e = v.discretise(dt, "euler", x0=x0, u0=u0, x_cop=cop)
        z = v.discretise(dt, "zoh", x0=x0, u0=u0, x_cop=cop)
        gaps.append(max(np.abs(pe - pz).max() / dt for pe, pz in zip(e, z)))
    assert gaps[1] < gaps[0] / 5 and gaps[2] < gaps[1] / 5  # the per-step gap is O(dt)


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda v: v.com_accel(np.zeros(3), np.zeros(2), 0.0),
            r"^Vlip.com_accel: argument 'x' must have shape \(2,\) or \(N, 2\)",
        ),
        (lambda v: v.com_accel(np.zeros(2), [1.0, np.nan], 0.0), r"argument 'u' contains NaN"),
        (lambda v: v.com_accel(np.zeros(2), np.zeros(2), np.inf), r"argument 'x_cop' contains NaN or inf"),
        (lambda v: v.com_accel(np.zeros((3, 2)), np.zeros((4, 2)), 0.0), r"batch of 4 states, others have 3"),
        (
            lambda v: v.thrust(np.zeros(2), np.zeros(2), 0.0, "steep"),
            r"argument 'slope' must be real numbers",
        ),
        (lambda v: v.discretise(-0.01, x0=np.zeros(2), u0=np.ones(2), x_cop=0.0), r"dt: expected a positive"),
        (lambda v: v.discretise(True, x0=np.zeros(2), u0=np.ones(2), x_cop=0.0), r"dt: expected a positive"),
        (lambda v: v.discretise(np.bool_(1), x0=np.zeros(2), u0=np.ones(2), x_cop=0.0), r"dt: expected"),
        (lambda v: v.discretise(10**400, x0=np.zeros(2), u0=np.ones(2), x_cop=0.0), r"dt: expected"),
        (
            lambda v: v.discretise(1e3, "zoh", x0=np.zeros(2), u0=np.array([0.0, 20.0]), x_cop=0.0),
            r"dt: the zoh discretisation over dt = 1000 s is not finite .* take a smaller dt",
        ),
        (
            lambda v: v.discretise(0.01, x0=np.zeros((3, 2)), u0=np.ones(2), x_cop=0.0),
            r"Vlip.discretise: expected one linearisation point",
        ),
        (
            lambda v: v.discretise(0.01, x0=np.zeros(3), u0=np.ones(2), x_cop=0.0),
            r"^Vlip.discretise: argument 'x0' must have shape \(2,\)",
        ),
        (
            lambda v: wair.discretise_affine(np.eye(2), np.eye(2), np.zeros(3), 0.01),
            r"a, b, c: expected shapes \(n, n\), \(n, m\), \(n,\)",
        ),
        (
            lambda v: wair.discretise_affine(np.eye(2), np.eye(2), [np.nan, 0], 0.01),
            r"c: expected finite real",
        ),
        (
            lambda v: v.com_accel(np.array([1e300, 0.0]), np.array([0.0, 1e300]), 0.0),
            r"^Vlip.com_accel: the result 'xddot' is not finite .* although every input is finite",
        ),
        (
            lambda v: v.discretise(0.01, "rk4", x0=np.zeros(2), u0=np.ones(2), x_cop=0.0),
            r"method: expected one of",
        ),
        (lambda v: wair.Vlip(emitter="numba"), r"emitter: expected one of"),
        (lambda v: wair.Vlip(params={"mass": 8}), r"params: expected a wair.HuskyParams"),
        (lambda v: wair.HuskyParams(vlip_height=-0.4), r"vlip_height: expected a positive value"),
        (lambda v: wair.HuskyParams(mass="8"), r"mass: expected real numbers of shape \(\)"),
        (
            lambda v: v.thrust(np.zeros(2), np.zeros(2), 0.0, np.zeros((2, 2))),
            r"^Vlip.thrust: argument 'slope'",
        ),
        (lambda v: v.linearise(np.zeros(2), np.zeros(3), 0.0), r"^Vlip.linearise: argument 'u0'"),
        (lambda v: v.com_accel(["0", "1"], np.zeros(2), 0.0), r"argument 'x' must be real numbers.*str"),
        (lambda v: v.com_accel([True, False], np.zeros(2), 0.0), r"argument 'x' must be real numbers.*bool"),
    ],
)
def test_bad_input_raises_a_clear_error(call, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call(wair.Vlip())


def test_params_are_immutable_so_a_built_model_cannot_go_stale() -> None:
    import dataclasses

    p = wair.HuskyParams()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass = 100.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        p.inertia[0, 0] = 1.0
    heavier = dataclasses.replace(p, mass=10.0)
    assert wair.Vlip(heavier).com_accel(np.zeros(2), np.array([10.0, 0.0]), 0.0) == pytest.approx(-1.0)


def test_big_endian_and_odd_layouts_are_read_as_their_native_copy() -> None:
    """'>f8' arrays were read with the wrong byte order (com_accel gave -1e-321 for -0.3125)."""
    v = wair.Vlip()
    x, u = np.array([0.0, 0.3]), np.array([0.0, 20.0])
    expected = v.com_accel(x, u, 0.05)
    assert expected == pytest.approx(-0.05 * 20.0 / (M * Y0), rel=1e-15)
    assert v.com_accel(x.astype(">f8"), u.astype(">f8"), np.array(0.05, ">f8")) == expected
    xs, us = np.tile(x, (4, 1)).astype(">f8"), np.asfortranarray(np.tile(u, (4, 1)).astype(">f4"))
    np.testing.assert_array_equal(
        v.linearise(xs[::-1], us, 0.05)[0], v.linearise(np.tile(x, (4, 1)), np.tile(u, (4, 1)), 0.05)[0]
    )


@pytest.mark.parametrize("dt", [np.int64(1), np.float32(0.01), 1, 0.01])
def test_discretise_takes_any_real_time_step(dt) -> None:
    v = wair.Vlip()
    f, g, gc = v.discretise(dt, "zoh", x0=np.zeros(2), u0=np.array([0.0, 20.0]), x_cop=0.0)
    assert np.isfinite(f).all() and np.isfinite(g).all() and np.isfinite(gc).all()
