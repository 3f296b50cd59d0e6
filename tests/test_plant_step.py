"""The plants' generated RK4 (``models.functions.Rk4Step``): the Python RK4 over the generated
derivative, bit for bit, for every plant mode; the two emitters against each other; the checks."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import wair
from wair.kernels import EMITTERS, _ext
from wair.sim.plant import HromPlant
from wair.sim.scenario import rk4_first_order, rk4_step
from wair.sim.vlip import simulate

ROOT = Path(__file__).resolve().parent.parent
P = wair.HuskyParams()
PAR = P.vector()
STEPS = (1, 2, 7, 10)


def _arr(value: float) -> np.ndarray:
    return np.array([float(value)])


# ----------------------------------------------------------------------------- the Python paths
# What the plants computed before the generated steps (sim/vlip.py, sim/plant.py): RK4 in Python
# over one generated derivative call per stage.


def _python_vlip(emitter: str, x, u, x_cop, h: float, n: int) -> np.ndarray:
    """The VLIP loop's RK4 on floats over the generated eq. 12."""
    f, state, cop = _ext.kernel("vlip_com_accel", emitter), np.empty(2), _arr(x_cop)

    def accel(a: float, b: float) -> float:
        state[0], state[1] = a, b
        return f(state, u, cop, PAR).item()

    return np.array(rk4_step(accel, float(x[0]), float(x[1]), h, n))


def _python_fan(emitter: str, x, u, feet, force, h: float, n: int, mass: float = P.mass) -> np.ndarray:
    """The HROM plant's "fan" frame: RK4 of foothold_state_derivative on the whole state."""
    xdot = _ext.kernel("foothold_state_derivative", emitter)
    if force is None:
        return rk4_first_order(lambda s: xdot(s, u, feet, PAR), np.array(x), h, n)
    push = np.concatenate([np.zeros(6), np.asarray(force) / mass, np.zeros(3)])
    return rk4_first_order(lambda s: xdot(s, u, feet, PAR) + push, np.array(x), h, n)


def _python_world(emitter: str, x, f_t, feet, lam, force, h: float, n: int) -> np.ndarray:
    """The HROM plant's "world" frame: RK4 of foothold_dynamics on (q, v)."""
    fdyn = _ext.kernel("foothold_dynamics", emitter)
    push = None if force is None else np.concatenate([np.asarray(force) / P.mass, np.zeros(3)])

    def accel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        a = fdyn(q, v, f_t, feet, lam, PAR)
        return a if push is None else a + push

    q, v = rk4_step(accel, np.array(x[:6]), np.array(x[6:]), h, n)
    return np.concatenate([q, v])


def _body_state(rng: np.random.Generator) -> np.ndarray:
    q = np.concatenate([rng.uniform(-0.2, 0.2, 2), [0.4], rng.uniform(-0.4, 0.4, 3)])
    return np.concatenate([q, rng.normal(0, 0.5, 3), rng.normal(0, 1.0, 3)])


def _body_inputs(rng: np.random.Generator) -> dict:
    """Forces of a stance (FR, HL loaded), thrusts, footholds below the hips, a push or none."""
    lam = np.zeros(12)
    lam[[0, 1, 2, 9, 10, 11]] = rng.normal([0, 0, 20, 0, 0, 20], 5)
    feet = (P.hip_offsets + rng.normal(0, 0.03, (4, 3)) - [0, 0, P.vlip_height]).ravel()
    return {"lam": lam, "thrust": rng.normal(0, 8, 12), "feet": feet, "force": rng.normal(0, 10, 3)}


# ----------------------------------------------------------------------------- equal to the bit


@pytest.mark.parametrize("emitter", EMITTERS)
@pytest.mark.parametrize("n", STEPS)
def test_vlip_step_is_the_python_rk4_to_the_bit(emitter: str, n: int) -> None:
    rng = np.random.default_rng(n)
    step = _ext.kernel("vlip_com_accel_rk4", emitter)
    for _ in range(20):
        x, u, x_cop = rng.normal(0, [1.0, 0.5]), rng.uniform([-20, 0], [20, 120]), rng.normal(0, 0.2)
        h = rng.uniform(1e-4, 2e-3)
        got = step(x, u, _arr(x_cop), _arr(h), _arr(n), PAR)
        np.testing.assert_array_equal(got, _python_vlip(emitter, x, u, x_cop, h, n))


@pytest.mark.parametrize("emitter", EMITTERS)
@pytest.mark.parametrize("n", STEPS)
@pytest.mark.parametrize("pushed", [False, True])
def test_hrom_steps_are_the_python_rk4_to_the_bit(emitter: str, n: int, pushed: bool) -> None:
    """Both frames, with and without a push; without one the C adds -0.0, which changes no bit."""
    rng = np.random.default_rng(10 * n + pushed)
    fan = _ext.kernel("foothold_state_derivative_rk4", emitter)
    world = _ext.kernel("foothold_dynamics_rk4", emitter)
    for _ in range(5):
        x, d, h = _body_state(rng), _body_inputs(rng), rng.uniform(2e-4, 2e-3)
        force = d["force"] if pushed else None
        push = force if pushed else np.full(3, -0.0)
        u = np.concatenate([d["lam"], d["thrust"]])
        got = fan(x, u, d["feet"], push, _arr(h), _arr(n), PAR)
        np.testing.assert_array_equal(got, _python_fan(emitter, x, u, d["feet"], force, h, n))
        got = world(x, d["thrust"], d["feet"], d["lam"], push, _arr(h), _arr(n), PAR)
        expected = _python_world(emitter, x, d["thrust"], d["feet"], d["lam"], force, h, n)
        np.testing.assert_array_equal(got, expected)


def _python_integrate(plant: HromPlant, x, thrust, lam, feet, stance, dt, n, frame, force) -> np.ndarray:
    """HromPlant.integrate as it was in Python: the chart model's derivatives, the swing legs'
    footholds of the "world" frame put under their hips in the pose at the start."""
    model = plant.model
    if frame == "fan":
        footholds, u = np.ravel(feet), np.concatenate([lam, thrust])
        xdot = model.kernel("foothold_state_derivative")
        push = np.zeros(12) if force is None else np.concatenate([np.zeros(6), force / P.mass, np.zeros(3)])
        return rk4_first_order(lambda s: xdot(s, u, footholds, model.parameter_vector) + push, x, dt, n)
    footholds, rot = np.array(feet, dtype=float).reshape(4, 3), plant.chart_rotation(x)
    for i in set(range(4)) - set(stance):
        footholds[i] = x[:3] + rot @ (np.array(model.params.hip_offsets[i]) - [0.0, 0.0, P.vlip_height])
    fdyn = model.kernel("foothold_dynamics")
    push = np.zeros(6) if force is None else np.concatenate([force / P.mass, np.zeros(3)])
    par, footholds = model.parameter_vector, footholds.ravel()
    q, v = rk4_step(lambda q, v: fdyn(q, v, thrust, footholds, lam, par) + push, x[:6], x[6:], dt, n)
    return np.concatenate([q, v])


@pytest.mark.parametrize("frame", ["fan", "world"])
@pytest.mark.parametrize("pushed", [False, True])
def test_plant_integrate_is_its_python_path_to_the_bit(frame: str, pushed: bool) -> None:
    """HromPlant.integrate on a slope (the chart model's parameters) against its Python path."""
    rng = np.random.default_rng(3 + pushed)
    plant = HromPlant(P, slope=0.7)
    for _ in range(4):
        x, d = _body_state(rng), _body_inputs(rng)
        force = d["force"] if pushed else None
        feet = d["feet"].reshape(4, 3) + rng.normal(0, 0.3, (4, 3))  # swing feet anywhere
        args = (x, d["thrust"], d["lam"], feet, (0, 3), 1e-3, 10, frame, force)
        np.testing.assert_array_equal(plant.integrate(*args), _python_integrate(plant, *args))


@pytest.mark.parametrize("plant_dt", [0.001, 0.0007])
def test_vlip_run_steps_as_the_python_rk4_did(plant_dt: float) -> None:
    """Every logged state of a run is the Python RK4 over eq. 12 of the previous row's logged state,
    force and COP, to the bit (0.0007 s: 15 substeps of dt / 15)."""
    run = simulate(duration=0.5, plant_dt=plant_dt)
    log, sc = run.log, run.scenario
    for k in range(len(log["t"]) - 1):
        u = np.array([log["lambda_x"][k], log["lambda_y"][k]])
        x = (log["x"][k], log["xdot"][k])
        expected = _python_vlip("sympy", x, u, log["x_cop"][k], sc.dt / sc.substeps, sc.substeps)
        np.testing.assert_array_equal([log["x"][k + 1], log["xdot"][k + 1]], expected)


# ----------------------------------------------------------------------------- the emitters agree


@pytest.mark.parametrize("n", [1, 10, 100])
def test_emitters_agree_on_every_plant_step(n: int) -> None:
    """SymPy's and CasADi's steps, each around its own derivative, agree to 1e-12 of the scale."""
    rng = np.random.default_rng(20 + n)
    for _ in range(5):
        x, d, h = _body_state(rng), _body_inputs(rng), _arr(1e-3)
        u = np.concatenate([d["lam"], d["thrust"]])
        calls = {
            "vlip_com_accel_rk4": (x[:2], rng.uniform(0, 60, 2), _arr(0.1), h, _arr(n), PAR),
            "foothold_state_derivative_rk4": (x, u, d["feet"], d["force"], h, _arr(n), PAR),
            "foothold_dynamics_rk4": (x, d["thrust"], d["feet"], d["lam"], d["force"], h, _arr(n), PAR),
        }
        for name, args in calls.items():
            a, b = (_ext.kernel(name, e)(*args) for e in EMITTERS)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(a).max()))


# ----------------------------------------------------------------------------- refusals


@pytest.mark.parametrize(
    ("dt", "n_steps", "message"),
    [
        (0.0, 1, r"argument 'dt' must be a time step > 0 \(s\), got 0$"),
        (-1e-3, 1, r"argument 'dt' must be a time step > 0 \(s\), got -0\.001$"),
        (np.nan, 1, r"argument 'dt' contains NaN or inf"),
        (1e-3, 0, r"argument 'n_steps' must be a whole number from 1 to 1000000, got 0$"),
        (1e-3, 2.5, r"argument 'n_steps' must be a whole number from 1 to 1000000, got 2\.5$"),
        (1e-3, 2e6, r"argument 'n_steps' must be a whole number from 1 to 1000000, got 2000000$"),
        (1e-3, -3, r"argument 'n_steps' must be a whole number"),
        (1e-3, True, r"argument 'n_steps' must be real numbers"),
        (1e-3, "3", r"argument 'n_steps' must be real numbers"),
    ],
)
def test_bad_steps_are_refused_naming_the_argument(dt, n_steps, message: str) -> None:
    plant, x = HromPlant(P), _body_state(np.random.default_rng(0))
    for frame in ("fan", "world"):
        with pytest.raises(ValueError, match=r"^HromPlant.integrate: " + message):
            plant.integrate(x, np.zeros(12), np.zeros(12), np.zeros((4, 3)), (), dt, n_steps, frame)
    with pytest.raises(ValueError, match=r"^vlip_com_accel_rk4: " + message):
        _ext.kernel("vlip_com_accel_rk4", "sympy")(np.zeros(2), np.zeros(2), 0.0, dt, n_steps, PAR)


def test_a_batch_of_steps_names_the_bad_entry() -> None:
    step = _ext.kernel("vlip_com_accel_rk4", "casadi")
    with pytest.raises(ValueError, match=r"'n_steps' must be a whole number .*, got 1\.5 \(flat index 2\)$"):
        step(np.zeros((3, 2)), np.zeros(2), 0.0, 1e-3, [1.0, 2.0, 1.5], PAR)


def test_bad_plant_inputs_are_refused_naming_the_argument() -> None:
    plant, x = HromPlant(P), _body_state(np.random.default_rng(1))
    zero, feet = np.zeros(12), np.zeros((4, 3))
    with pytest.raises(ValueError, match=r"^frame: expected 'fan' or 'world', got 'body'$"):
        plant.integrate(x, zero, zero, feet, (), 1e-3, 1, "body")
    with pytest.raises(ValueError, match=r"^HromPlant.integrate: argument 'force' must have shape \(3,\)"):
        plant.integrate(x, zero, zero, feet, (), 1e-3, 1, "fan", np.zeros(2))
    bad = x.copy()
    bad[7] = np.inf
    with pytest.raises(ValueError, match=r"^HromPlant.integrate: argument 'x' contains NaN or inf \(flat"):
        plant.integrate(bad, zero, zero, feet, (), 1e-3, 1, "world")


def _vlip_blowup() -> tuple:
    """Eq. 12 unstable at 100 1/s (lambda_y / (m y0) = 1e4) over steps of 0.1 s: RK4 multiplies the
    state by ~640 a step, past float64 within about 110 steps."""
    return np.array([1.0, 0.0]), np.array([0.0, 1e4 * P.mass * P.vlip_height]), _arr(0.0), _arr(0.1)


@pytest.mark.parametrize("emitter", EMITTERS)
def test_a_state_that_overflows_is_refused_at_its_rk4_step(emitter: str) -> None:
    """The step named is the first after which the Python RK4 is not finite (or refuses a stage)."""
    x, u, cop, h = _vlip_blowup()
    with pytest.raises(ValueError, match=r"at RK4 step (\d+) although every input is finite") as err:
        _ext.kernel("vlip_com_accel_rk4", emitter)(x, u, cop, h, _arr(1000), PAR)
    k = int(re.search(r"at RK4 step (\d+)", str(err.value)).group(1))
    assert 50 < k < 200
    state = _python_vlip(emitter, x, u, cop[0], h[0], k - 1)
    assert np.isfinite(state).all()
    with np.errstate(over="ignore", invalid="ignore"):
        try:
            assert not np.isfinite(_python_vlip(emitter, state, u, cop[0], h[0], 1)).all()
        except ValueError as e:  # the Python path refused a stage
            assert "not finite" in str(e) or "NaN or inf" in str(e)


def test_the_c_api_returns_the_status(tmp_path: Path) -> None:
    """Called from C: 0 and the kernel's bits; -1 for a dt or n_steps out of range; the RK4 step
    at which the state overflowed."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    x, u, cop, h = _vlip_blowup()
    src = tmp_path / "steps.c"
    src.write_text(
        '#include <stdio.h>\n#include "sympy/wair_sympy.h"\n'
        "int main(void) {\n"
        f"  double p[{PAR.size}] = {{{', '.join(map(repr, PAR.tolist()))}}};\n"
        "  double x[2] = {0.1, 0.2}, u[2] = {3.0, 50.0}, cop = 0.05, dt = 1e-3, n = 10, y[2];\n"
        f"  double xb[2] = {{1.0, 0.0}}, ub[2] = {{0.0, {float(u[1])!r}}}, cb = 0.0, hb = 0.1, nb = 1000;\n"
        "  double zero = 0.0, half = 2.5;\n"
        "  int ok = wair_sympy_vlip_com_accel_rk4(x, u, &cop, &dt, &n, p, y);\n"
        '  printf("%d %.17g %.17g\\n", ok, y[0], y[1]);\n'
        '  printf("%d\\n", wair_sympy_vlip_com_accel_rk4(x, u, &cop, &zero, &n, p, y));\n'
        '  printf("%d\\n", wair_sympy_vlip_com_accel_rk4(x, u, &cop, &dt, &half, p, y));\n'
        '  printf("%d\\n", wair_sympy_vlip_com_accel_rk4(xb, ub, &cb, &hb, &nb, p, y));\n'
        "  return 0;\n}\n"
    )
    exe = tmp_path / "steps"
    build = ["gcc", "-std=c99", "-O1", "-Wall", "-Werror", "-pedantic", "-I", str(ROOT / "generated")]
    build += [str(src), str(ROOT / "generated/sympy/wair_sympy.c"), "-lm", "-o", str(exe)]
    subprocess.run(build, check=True, capture_output=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split("\n")
    status, *state = lines[0].split()
    expected = _ext.kernel("vlip_com_accel_rk4", "sympy")(
        [0.1, 0.2], [3.0, 50.0], 0.05, _arr(1e-3), _arr(10), PAR
    )
    assert status == "0"
    np.testing.assert_array_equal(np.array(state, dtype=float), expected)
    assert lines[1:3] == ["-1", "-1"]
    with pytest.raises(ValueError, match=rf"at RK4 step {lines[3]} "):
        _ext.kernel("vlip_com_accel_rk4", "sympy")(x, u, cop, h, _arr(1000), PAR)
