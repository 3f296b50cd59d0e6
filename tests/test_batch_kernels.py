"""Batches vectorised across states (``codegen.program``): the bits of one state at a time, block
remainders and shared inputs included; the SymPy emitter's sincos against mpmath; ``out=``."""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import mpmath
import numpy as np
import pytest

import wair
from wair.dynamics.numeric import NumericHrom
from wair.kernels import EMITTERS, _ext

ROOT = Path(__file__).resolve().parent.parent
PAR = wair.HuskyParams().vector()
VECTORISED = [name for name in _ext.names() if _ext.kernel(name, "sympy").vectorised]


def test_the_dynamics_terms_are_vectorised() -> None:
    assert {"mass_matrix", "bias", "mass_matrix_and_bias", "vlip_linearise"} <= set(VECTORISED)
    assert all(_ext.kernel(name, "casadi").vectorised for name in VECTORISED)
    assert not _ext.kernel("foothold_linearise", "sympy").vectorised
    assert not _ext.kernel("mass_matrix", "sympy", "mass_matrix", False).vectorised


def _args(kernel: _ext.Kernel, rng: np.random.Generator, n: int, shared: int | None = None) -> list:
    """Inputs of ``n`` states: angles and positions in [-3, 3] (pitch, q[4], in [-1.4, 1.4]), the
    input number ``shared`` one state for all."""
    args = []
    for i, (name, size) in enumerate(kernel.signature["inputs"]):
        if name == "p":
            args.append(PAR)
            continue
        value = rng.uniform(-3.0, 3.0, (n, size))
        if name in ("q", "q_d", "x") and size >= 6:
            value[:, 4] = rng.uniform(-1.4, 1.4, n)
        if i == shared:
            value = value[0]
        args.append(value[:, 0] if size == 1 and value.ndim == 2 else value)
    return args


def _tuple(result) -> tuple:
    return result if isinstance(result, tuple) else (result,)


def _one_at_a_time(kernel: _ext.Kernel, args: list, n: int) -> list[tuple]:
    """The one-state kernel on each state of the batch ``args``."""
    return [_tuple(kernel(*[a if a is PAR else a[k] for a in args])) for k in range(n)]


@pytest.mark.parametrize("emitter", EMITTERS)
@pytest.mark.parametrize("name", VECTORISED)
def test_vectorised_batch_is_the_one_state_kernel_to_the_bit(name: str, emitter: str) -> None:
    """Every function with a vectorised batch (the dynamics terms, the kinematics, the VLIP), N = 1
    to 17 (a block is 16 states: every remainder) and 53: each state's outputs are those of the
    one-state kernel to the bit, and so are those of the loop of one-state calls."""
    rng = np.random.default_rng(len(name))
    kernel = _ext.kernel(name, emitter)
    loop = _ext.kernel(name, emitter, name, False)
    for n in [*range(1, 18), 53]:
        args = _args(kernel, rng, n)
        batch, looped = _tuple(kernel(*args)), _tuple(loop(*args))
        for k, row in enumerate(_one_at_a_time(kernel, args, n)):
            for b, o in zip(batch, row, strict=True):
                np.testing.assert_array_equal(b[k], o)
        for b, lo in zip(batch, looped, strict=True):
            np.testing.assert_array_equal(b, lo)


@pytest.mark.parametrize("emitter", EMITTERS)
def test_a_shared_input_is_read_with_stride_zero(emitter: str) -> None:
    """One v for a batch of q (and one q for a batch of v): as broadcasting it first."""
    rng = np.random.default_rng(4)
    kernel = _ext.kernel("mass_matrix_and_bias", emitter)
    for shared in (0, 1):
        args = _args(kernel, rng, 21, shared)
        full = [np.broadcast_to(a, (21, 6)).copy() if a is not PAR else a for a in args]
        for x, y in zip(kernel(*args), kernel(*full), strict=True):
            np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("emitter", EMITTERS)
@pytest.mark.parametrize("bad", [0, 15, 16, 37, 52])
def test_a_result_that_overflows_names_its_output_and_first_state(emitter: str, bad: int) -> None:
    """Rates of 1e200 rad/s at states ``bad`` and 52 of 53: h overflows there (M does not), and
    the vectorised batch, which checks its outputs as it writes them, names 'h' and the first."""
    q, v = np.zeros((53, 6)), np.ones((53, 6))
    v[[bad, 52]] = 1e200
    kernel = _ext.kernel("mass_matrix_and_bias", emitter, "Hrom.mass_matrix_and_bias")
    assert kernel.vectorised
    with pytest.raises(
        ValueError, match=rf"^Hrom.mass_matrix_and_bias: the result 'h' is not finite .* \(state {bad} of"
    ):
        kernel(q, v, PAR)


def test_angles_beyond_the_polynomial_range_take_the_c_library() -> None:
    """|roll| > 1e5 rad: the batch equals the one-state kernel, whose sin and cos are then libm's."""
    kernel = _ext.kernel("mass_matrix", "sympy")
    q = np.zeros((19, 6))
    q[:, 3] = np.linspace(-3e5, 3e5, 19) + 0.25
    q[:, 4] = 0.3
    batch = kernel(q, PAR)
    for k in range(19):
        np.testing.assert_array_equal(batch[k], kernel(q[k], PAR))
    p = wair.HuskyParams()
    roll, pitch = q[0, 3], q[0, 4]
    e = np.array([[1, 0, -np.sin(pitch)], [0, np.cos(roll), np.sin(roll) * np.cos(pitch)],
                  [0, -np.sin(roll), np.cos(roll) * np.cos(pitch)]])  # fmt: skip
    np.testing.assert_allclose(batch[0, 3:, 3:], e.T @ p.inertia @ e, rtol=0, atol=1e-13)


# ----------------------------------------------------------------------------- the sincos


@pytest.fixture(scope="module")
def sincos(tmp_path_factory: pytest.TempPathFactory):
    """``wair_sympy_sincos`` called from C on the doubles of a file, and its results (hex)."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    folder = tmp_path_factory.mktemp("sincos")
    src = folder / "sincos.c"
    src.write_text(
        '#include <stdio.h>\n#include <stdlib.h>\n#include "sympy/wair_sympy.h"\n'
        "int main(void) {\n  double x, s, c;\n"
        '  while (scanf("%la", &x) == 1) {\n    wair_sympy_sincos(x, &s, &c);\n'
        '    printf("%a %a\\n", s, c);\n  }\n  return 0;\n}\n'
    )
    exe = folder / "sincos"
    build = ["gcc", "-std=c99", "-O2", "-Wall", "-Werror", "-I", str(ROOT / "generated"), str(src)]
    subprocess.run([*build, str(ROOT / "generated/sympy/wair_sympy.c"), "-lm", "-o", str(exe)], check=True)

    def run(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        text = "\n".join(float(v).hex() for v in x)
        out = subprocess.run(
            [str(exe)], input=text, capture_output=True, text=True, check=True
        ).stdout.split()
        return np.array([float.fromhex(v) for v in out[0::2]]), np.array(
            [float.fromhex(v) for v in out[1::2]]
        )

    return run


def _ulps(got: np.ndarray, x: np.ndarray, f) -> float:
    """Largest |got - f(x)| in units in the last place of the exact f(x) (mpmath, 40 digits)."""
    worst = 0.0
    with mpmath.workdps(40):
        for g, v in zip(got, x, strict=True):
            exact = f(mpmath.mpf(float(v)))
            worst = max(worst, float(abs(mpmath.mpf(float(g)) - exact) / np.spacing(abs(float(exact)))))
    return worst


def test_sincos_is_within_0_8_ulp(sincos) -> None:
    """Against mpmath on angles of the model's range, up to the polynomial path's bound 1e5 rad,
    next to multiples of pi/2 (where the reduction must not lose the small result) and tiny:
    at most 0.8 ulp (the C library's is 0.5)."""
    rng = np.random.default_rng(9)
    k = np.arange(-300, 301)
    x = np.concatenate([
        rng.uniform(-4.0, 4.0, 3000), rng.uniform(-1e5, 1e5, 1000), k * np.pi / 2,
        k * np.pi / 2 * (1 + 1e-15), 10.0 ** rng.uniform(-300, 0, 300), [0.0, 1e5, -1e5, np.pi / 4],
    ])  # fmt: skip
    s, c = sincos(x)
    assert _ulps(s, x, mpmath.sin) <= 0.8
    assert _ulps(c, x, mpmath.cos) <= 0.8


def test_sincos_beyond_1e5_is_the_c_library(sincos) -> None:
    """Python's math.sin and math.cos are the C library's."""
    x = [1e5 * (1 + 1e-15), -2e5, 1e9, 3e300]
    s, c = sincos(np.array([*x, np.inf, -np.inf, np.nan]))
    np.testing.assert_array_equal(s[:4], [math.sin(v) for v in x])
    np.testing.assert_array_equal(c[:4], [math.cos(v) for v in x])
    assert np.isnan(s[4:]).all() and np.isnan(c[4:]).all()


# ----------------------------------------------------------------------------- out=


def _name(model) -> str:
    return f"{type(model).__name__}-{getattr(model, 'emitter', 'numpy')}"


@pytest.mark.parametrize("model", [wair.Hrom(), wair.Hrom(emitter="casadi"), NumericHrom()], ids=_name)
@pytest.mark.parametrize("n", [None, 1, 7, 16, 33])
def test_out_is_written_and_returned(model, n: int | None) -> None:
    """Each dynamics term into a reused buffer: the same object back, the bits of a fresh result,
    again on the next call."""
    rng = np.random.default_rng(0 if n is None else n)
    batch = () if n is None else (n,)
    buffers = {"mass_matrix": np.empty((*batch, 6, 6)), "mass_matrix_and_bias": (np.empty((*batch, 6, 6)),
               np.empty((*batch, 6)))}  # fmt: skip
    for _ in range(2):
        q = np.concatenate([rng.uniform(-1, 1, (*batch, 4)), rng.uniform(-1.4, 1.4, (*batch, 1)),
                            rng.uniform(-1, 1, (*batch, 1))], axis=-1)  # fmt: skip
        v = rng.normal(size=(*batch, 6))
        for name, args in (("mass_matrix", (q,)), ("coriolis", (q, v)), ("gravity", (q,)), ("bias", (q, v)),
                           ("mass_matrix_and_bias", (q, v))):  # fmt: skip
            out = buffers.setdefault(name, np.empty((*batch, 6)))
            fresh = _tuple(getattr(model, name)(*args))
            got = getattr(model, name)(*args, out=out)
            assert (
                got is out
                if not isinstance(out, tuple)
                else all(g is o for g, o in zip(got, out, strict=True))
            )
            for g, f in zip(_tuple(got), fresh, strict=True):
                np.testing.assert_array_equal(g, f)


def _refusals() -> list[tuple]:
    """(method, args, out, what the message says after "out...") of refused outputs."""
    q, v = np.zeros((3, 6)), np.zeros((3, 6))
    m, h = np.empty((3, 6, 6)), np.empty((3, 6))
    read_only = np.empty((3, 6, 6))
    read_only.flags.writeable = False
    shared = np.empty(3 * 42)
    return [
        ("mass_matrix", (q,), np.empty((3, 36)), "shape"),
        ("mass_matrix", (q,), np.empty((2, 6, 6)), "shape"),
        ("mass_matrix", (q[0],), np.empty((1, 6, 6)), "shape"),
        ("mass_matrix", (q,), np.empty((3, 6, 6), dtype=np.float32), "float64"),
        ("mass_matrix", (q,), np.empty((3, 6, 6), dtype=">f8"), "float64"),
        ("mass_matrix", (q,), np.empty((3, 6, 6), order="F"), "C-contiguous"),
        ("mass_matrix", (q,), np.empty((3, 6, 12))[:, :, ::2], "C-contiguous"),
        ("mass_matrix", (q,), read_only, "writeable"),
        ("mass_matrix", (q,), [[0.0] * 6] * 6, "float64"),
        ("mass_matrix", (q,), np.ma.masked_array(m), "float64"),
        ("gravity", (q,), q, "overlap"),
        ("bias", (q, v), v, "overlap"),
        ("mass_matrix_and_bias", (q, v), m, "tuple"),
        ("mass_matrix_and_bias", (q, v), (m,), "tuple"),
        ("mass_matrix_and_bias", (q, v), (m, h, h), "tuple"),
        ("mass_matrix_and_bias", (q, v), (h, m), "shape"),
        (
            "mass_matrix_and_bias",
            (q, v),
            (shared[:108].reshape(3, 6, 6), shared[100:118].reshape(3, 6)),
            "overlap",
        ),
    ]


@pytest.mark.parametrize("model", [wair.Hrom(), NumericHrom()], ids=_name)
def test_bad_out_is_refused_naming_it(model) -> None:
    for method, args, out, what in _refusals():
        with pytest.raises(ValueError, match=rf"^{type(model).__name__}\.{method}: out.*{what}") as err:
            getattr(model, method)(*args, out=out)
        assert "out" in str(err.value)


def test_a_kernel_takes_out_as_its_only_keyword() -> None:
    kernel = _ext.kernel("gravity", "sympy", "Robot.gravity")
    with pytest.raises(TypeError, match=r"^Robot.gravity: unexpected keyword argument 'into'"):
        kernel(np.zeros(6), PAR, into=np.empty(6))
    with pytest.raises(ValueError, match=r"^Robot.gravity: out must be an array or a tuple of 1 arrays"):
        kernel(np.zeros(6), PAR, out=(np.empty(6), np.empty(6)))
    with pytest.raises(ValueError, match=r"^Robot.gravity: out is not an array: expected a numpy.ndarray"):
        kernel(np.zeros(6), PAR, out=[np.empty(6)])
    out = np.full(6, np.nan)
    assert kernel(np.zeros(6), PAR, out=(out,)) is out and np.isfinite(out).all()
    p = PAR.copy()
    with pytest.raises(ValueError, match=r"^Robot.gravity: out must not overlap the input 'p'"):
        kernel(np.zeros(6), p, out=p[:6])


def _misaligned(a: np.ndarray) -> np.ndarray:
    """``a`` in memory one byte off float64 alignment."""
    copy = np.empty(a.nbytes + 1, np.uint8)[1:].view(np.float64).reshape(a.shape)
    copy[...] = a
    assert not copy.flags.aligned
    return copy


def _layouts(a: np.ndarray) -> dict:
    """The numbers of ``a`` in every layout the kernels read as its native float64 copy."""
    strided = np.empty((*a.shape[:-1], 2 * a.shape[-1]))[..., ::2]
    strided[...] = a
    return {
        "strided": strided,
        "misaligned": _misaligned(a),
        "byte-swapped": a.astype(">f8"),
        "Fortran order": np.asfortranarray(a),
        "list": a.tolist(),
        "subclass": a.view(type("Sub", (np.ndarray,), {})),
    }


@pytest.mark.parametrize("states", [None, 5], ids=["one state", "batch"])
def test_every_layout_gives_the_bits_of_the_native_array(states: int | None) -> None:
    """The exact native C-contiguous arrays take a shorter path than any other layout: both give
    the same bits, and the same error for the same non-finite entry."""
    kernel = _ext.kernel("mass_matrix_and_bias", "sympy", "Hrom.mass_matrix_and_bias")
    rng = np.random.default_rng(4)
    q, v = rng.uniform(-1, 1, (2, states or 1, 6))
    q, v = (q[0], v[0]) if states is None else (q, v)
    want = kernel(q, v, PAR)
    for what, layout in _layouts(v).items():
        for x, y in zip(kernel(q, layout, PAR), want, strict=True):
            assert np.array_equal(x, y), what
    assert all(np.array_equal(x, y) for x, y in zip(kernel(q, v, _misaligned(PAR)), want, strict=True))
    f32 = v.astype(np.float32)
    wide = kernel(q, f32.astype(float), PAR)
    assert all(np.array_equal(x, y) for x, y in zip(kernel(q, f32, PAR), wide, strict=True))
    bad = v.copy()
    bad.flat[-2] = np.nan
    with pytest.raises(ValueError) as native:
        kernel(q, bad, PAR)
    assert "argument 'v' contains NaN or inf (flat index" in str(native.value)
    for what, layout in _layouts(bad).items():
        with pytest.raises(ValueError) as err:
            kernel(q, layout, PAR)
        assert str(err.value) == str(native.value), what


def test_the_first_argument_in_error_is_named_whatever_the_layouts() -> None:
    """A non-finite ``q`` is refused before a ``v`` of the wrong shape, and either before ``out``."""
    kernel = _ext.kernel("mass_matrix_and_bias", "sympy", "K")
    q, v = np.full(6, np.nan), np.zeros(7)
    for args in [(q, v), (q.astype(">f8"), v), (q, np.zeros(6)), (q, _misaligned(np.zeros(6)))]:
        with pytest.raises(ValueError, match=r"^K: argument 'q' contains NaN or inf \(flat index 0\)$"):
            kernel(*args, PAR, out=(np.empty(3), np.empty(6)))
    for v in [np.zeros(7), np.zeros(7).astype(">f8")]:
        with pytest.raises(
            ValueError, match=r"^K: argument 'v' must have shape \(6,\) or \(N, 6\), got \(7,\)$"
        ):
            kernel(np.zeros(6), v, PAR, out=(np.empty(3), np.empty(6)))
    with pytest.raises(ValueError, match=r"^K: argument 'v' has a batch of 3 states, others have 2$"):
        kernel(np.zeros((2, 6)), np.zeros((3, 6)), PAR)


def test_the_dynamics_terms_are_the_class_methods_so_a_patch_reaches_every_model() -> None:
    """A model's dynamics terms are its class's methods (no per-instance copies): a patch of the
    class, as a user's test makes, reaches models made before it and after it."""
    from unittest import mock

    model, q = wair.Hrom(), np.full(6, 0.3)
    with mock.patch.object(wair.Hrom, "gravity", return_value="patched"):
        assert model.gravity(q) == "patched" and wair.Hrom().gravity(q) == "patched"
    assert np.array_equal(model.gravity(q), wair.Hrom.gravity(model, q))
    assert "gravity" not in vars(model)


def test_a_long_batch_names_the_first_input_in_error_before_any_result() -> None:
    """A non-finite input of a long batch is refused (by its flat index) before a later argument,
    ``out`` or a result that is not finite, whatever the layouts."""
    kernel = _ext.kernel("mass_matrix_and_bias", "sympy", "K")
    n = 3000
    q, v = np.zeros((n, 6)), np.zeros((n, 6))
    v[10] = 1e300  # finite, but h overflows at state 10
    with pytest.raises(ValueError, match=r"^K: the result 'h' is not finite .* \(state 10 of the batch\)"):
        kernel(q, v, PAR)
    q[2500, 3] = np.inf
    outs = [
        None,
        (np.empty(3), np.empty(6)),
        (np.empty((n, 6, 6)), q),
        (np.empty((n, 6, 6)), np.empty((n, 6))),
    ]
    for v_ in [v, v[:, :5], v[:-1], v.astype(">f8")]:
        for out in outs:
            with pytest.raises(
                ValueError, match=r"^K: argument 'q' contains NaN or inf \(flat index 15003\)$"
            ):
                kernel(q, v_, PAR, out=out)
    q[2500, 3] = 0.0
    v[2999, 5] = np.nan
    with pytest.raises(ValueError, match=r"^K: argument 'v' contains NaN or inf \(flat index 17999\)$"):
        kernel(q, v, PAR)
