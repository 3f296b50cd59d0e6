"""Property-based tests of the model API (Hypothesis): whatever NumPy can hold, the answer is the
one of its native, C-contiguous float64 copy, or a clear ValueError; never a non-finite result.

Arguments are drawn with random dtypes (float16/32/64 and integers, both byte orders), layouts
(C, Fortran, negative strides, strided, unaligned, read-only, broadcast, lists, 0-d, subclasses
such as np.matrix) and values (huge, tiny, subnormal; NaN and inf in their own test). Bounded by
``max_examples`` so the module runs in a few seconds.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import wair

pytestmark = pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
SETTINGS = settings(
    max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow]
)
PER_METHOD = settings(SETTINGS, max_examples=20)  # x 33 methods
HROM, VLIP = wair.Hrom(), wair.Vlip()
HROM_CASADI = wair.Hrom(emitter="casadi")
NUMERIC = wair.numeric.NumericHrom()

#: Public methods and the sizes of their array arguments, in order.
METHODS = {
    (HROM, "mass_matrix"): (6,),
    (HROM, "coriolis"): (6, 6),
    (HROM, "gravity"): (6,),
    (HROM, "bias"): (6, 6),
    (HROM, "mass_matrix_and_bias"): (6, 6),
    (HROM, "foot_positions"): (18,),
    (HROM, "foot_jacobians"): (18,),
    (HROM, "thruster_positions"): (6,),
    (HROM, "thruster_map"): (6,),
    (HROM, "thrust_generalized_force"): (6, 12),
    (HROM, "wrench_generalized_force"): (6, 6),
    (HROM, "forward_dynamics"): (6, 6, 6, 12, 12),
    (HROM_CASADI, "forward_dynamics"): (6, 6, 6, 12, 12),
    (HROM, "state_derivative"): (36, 18, 12),
    (HROM, "leg_states_from_footholds"): (6, 12),
    (HROM, "foothold_dynamics"): (6, 6, 12, 12, 12),
    (HROM, "fan_rotations"): (6,),
    (HROM, "fan_wrench"): (6, 12),
    (HROM, "fan_wrench_jacobians"): (6, 12),
    (HROM, "fan_generalized_force"): (6, 12),
    (HROM, "fan_generalized_force_jacobians"): (6, 12),
    (HROM, "foothold_state_derivative"): (12, 24, 12),
    (HROM, "linearise"): (12, 24, 12),
    (HROM_CASADI, "linearise"): (12, 24, 12),
    (NUMERIC, "mass_matrix_and_bias"): (6, 6),
    (NUMERIC, "forward_dynamics"): (6, 6, 6, 12, 12),
    (NUMERIC, "leg_states_from_footholds"): (6, 12),
    (NUMERIC, "fan_wrench"): (6, 12),
    (NUMERIC, "linearise"): (12, 24, 12),
    (VLIP, "com_accel"): (2, 2, 1),
    (VLIP, "state_derivative"): (2, 2, 1),
    (VLIP, "thrust"): (2, 2, 1, 1),
    (VLIP, "linearise"): (2, 2, 1),
}
CASES = list(METHODS)
IDS = [f"{type(model).__name__}.{name}[{getattr(model, 'emitter', 'numpy')}]" for model, name in CASES]

FLOAT_DTYPES = ["<f8", ">f8", "<f4", ">f4", "<f2", ">f2"]
INT_DTYPES = ["<i8", ">i4", "<u2", ">i2", "|i1"]
LAYOUTS = [
    "C",
    "F",
    "reversed",
    "strided",
    "unaligned",
    "readonly",
    "broadcast",
    "list",
    "matrix",
    "subclass",
]


class Tagged(np.ndarray):
    """An ndarray subclass with nothing added: it must be read as its base class."""


def _place(a: np.ndarray, layout: str) -> object:
    """``a`` with the same values in another layout or container."""
    if layout == "C":
        return np.ascontiguousarray(a)
    if layout == "F":
        return np.asfortranarray(a)
    if layout == "reversed":
        flip = (slice(None, None, -1),) * a.ndim
        return a[flip].copy()[flip]
    if layout == "strided":
        big = np.zeros((*a.shape[:-1], 2 * a.shape[-1]) if a.ndim else (2,), dtype=a.dtype)
        big[..., ::2] = a
        return big[..., ::2] if a.ndim else big[0]
    if layout == "unaligned" and a.dtype.itemsize > 1:
        buf = np.zeros(a.nbytes + 1, dtype=np.uint8)
        view = buf[1:].view(a.dtype).reshape(a.shape)
        view[...] = a
        assert not view.flags.aligned or a.size == 0
        return view
    if layout == "readonly":
        b = a.copy()
        b.flags.writeable = False
        return b
    if layout == "broadcast" and a.ndim == 2:
        return np.broadcast_to(a[:1], a.shape)
    if layout == "list":
        return a.tolist()
    if layout == "matrix" and a.ndim == 2:
        return np.matrix(a)
    if layout == "subclass":
        return a.view(Tagged)
    return a


@st.composite
def arrays(draw, n: int, batch: int | None) -> np.ndarray:
    """An argument of size ``n`` (one state if ``batch`` is None), random dtype and values."""
    shape = (n,) if batch is None else (batch, n)
    if n == 1:
        shape = draw(st.sampled_from([(), (1,)])) if batch is None else (batch,)
    size = int(np.prod(shape, dtype=int))
    if draw(st.booleans()):
        dtype = np.dtype(draw(st.sampled_from(FLOAT_DTYPES)))
        width = dtype.itemsize * 8
        values = st.floats(allow_nan=False, allow_infinity=False, width=width, allow_subnormal=True)
        moderate = st.floats(-3.0, 3.0, width=width)
        flat = draw(st.lists(st.one_of(moderate, moderate, values), min_size=size, max_size=size))
    else:
        dtype = np.dtype(draw(st.sampled_from(INT_DTYPES)))
        info = np.iinfo(dtype)
        flat = draw(st.lists(st.integers(int(info.min), int(info.max)), min_size=size, max_size=size))
    return np.array(flat, dtype=dtype).reshape(shape)


def _outcome(call) -> tuple[str, object]:
    try:
        return "ok", call()
    except ValueError as err:
        return "error", str(err)


def _native(value: object) -> np.ndarray:
    return np.array(np.asarray(value), dtype=np.float64, order="C")


@pytest.mark.parametrize("case", CASES, ids=IDS)
@PER_METHOD
@given(data=st.data())
def test_any_dtype_and_layout_gives_the_answer_of_the_native_copy(case, data) -> None:
    model, name = case
    batch = data.draw(st.sampled_from([None, None, 0, 1, 3]), label="batch")
    args = [data.draw(arrays(n, batch), label=f"arg{i}") for i, n in enumerate(METHODS[case])]
    layouts = [data.draw(st.sampled_from(LAYOUTS), label=f"layout{i}") for i in range(len(args))]
    placed = [_place(a, layout) for a, layout in zip(args, layouts)]
    method = getattr(model, name)
    with np.errstate(all="ignore"):  # NumericHrom's NumPy may overflow on the way
        expected = _outcome(lambda: method(*[_native(a) for a in placed]))
        got = _outcome(lambda: method(*placed))
    assert got[0] == expected[0], (got, expected)
    if got[0] == "error":
        assert got[1] == expected[1]
        assert got[1].startswith(f"{type(model).__name__}.{name}: "), got[1]
        return
    outs = got[1] if isinstance(got[1], tuple) else (got[1],)
    refs = expected[1] if isinstance(expected[1], tuple) else (expected[1],)
    for out, ref in zip(outs, refs):
        assert type(out) is np.ndarray and out.dtype == np.float64 and out.flags.c_contiguous
        assert np.isfinite(out).all()
        np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("case", CASES, ids=IDS)
@PER_METHOD
@given(data=st.data())
def test_nan_and_inf_are_refused_naming_the_argument(case, data) -> None:
    model, name = case
    sizes = METHODS[case]
    batch = data.draw(st.sampled_from([None, 2]))
    args = [np.zeros((n,) if batch is None else (batch, n)) for n in sizes]
    args = [a[..., 0] if a.shape[-1] == 1 and batch is not None else a for a in args]
    bad = data.draw(st.integers(0, len(args) - 1))
    flat = args[bad].reshape(-1)
    flat[data.draw(st.integers(0, flat.size - 1))] = data.draw(st.sampled_from([np.nan, np.inf, -np.inf]))
    dtype = data.draw(st.sampled_from(FLOAT_DTYPES))
    layout = data.draw(st.sampled_from([lay for lay in LAYOUTS if lay != "broadcast"]))
    args[bad] = _place(args[bad].astype(dtype), layout)
    with pytest.raises(ValueError, match=r"argument '\w+' contains NaN or inf") as err:
        getattr(model, name)(*args)
    assert str(err.value).startswith(f"{type(model).__name__}.{name}: ")


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros(6, dtype=complex),
        np.zeros(6, dtype=bool),
        np.zeros(6, dtype=object),
        np.array(["0"] * 6),
        np.zeros(6, dtype="m8[s]"),
        np.zeros(6, dtype=[("a", float)]),
        np.ma.masked_array(np.zeros(6), mask=[True] + [False] * 5),
        np.ma.masked_array(np.zeros(6)),
        [[0.0] * 6, [0.0] * 5],
        "q",
        None,
    ],
    ids=[
        "complex",
        "bool",
        "object",
        "str",
        "timedelta",
        "structured",
        "masked",
        "unmasked",
        "ragged",
        "text",
        "None",
    ],
)
def test_what_is_not_real_numbers_is_refused(bad) -> None:
    with pytest.raises(ValueError, match=r"^Hrom\.mass_matrix: argument 'q' (must|is a masked array)"):
        HROM.mass_matrix(bad)


@pytest.mark.skipif(np.finfo(np.longdouble).eps == np.finfo(np.float64).eps, reason="longdouble is double")
def test_extended_precision_is_refused_rather_than_rounded() -> None:
    with pytest.raises(ValueError, match=r"argument 'x' must be real numbers convertible to float64"):
        VLIP.com_accel(np.zeros(2, dtype=np.longdouble), np.zeros(2), 0.0)


@pytest.mark.parametrize("case", CASES, ids=IDS)
@PER_METHOD
@given(data=st.data())
def test_extreme_finite_values_give_a_finite_answer_or_a_clear_error(case, data) -> None:
    """Huge, tiny and subnormal inputs: the result is finite, or the call raises ValueError."""
    model, name = case
    extreme = st.one_of(
        st.floats(allow_nan=False, allow_infinity=False),
        st.sampled_from([0.0, -0.0, 5e-324, 1e-300, 1e154, 1e155, 1e300, np.pi / 2, -np.pi / 2]),
    )
    args = [np.array(data.draw(st.lists(extreme, min_size=n, max_size=n))) for n in METHODS[case]]
    try:
        with np.errstate(all="ignore"):  # NumericHrom's NumPy may overflow on the way
            out = getattr(model, name)(*args)
    except ValueError as err:
        assert str(err).startswith(f"{type(model).__name__}.{name}: ")
        return
    for o in out if isinstance(out, tuple) else (out,):
        assert np.isfinite(o).all()


@SETTINGS
@given(
    moments=st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    angles=st.lists(st.floats(-np.pi, np.pi), min_size=3, max_size=3),
)
def test_husky_params_accept_exactly_the_inertias_of_rigid_bodies(moments, angles) -> None:
    """Accepted iff the principal moments are positive and obey I_i + I_j >= I_k (rotations too)."""
    from scipy.spatial.transform import Rotation

    r = Rotation.from_euler("zyx", angles).as_matrix()
    inertia = r @ np.diag(moments) @ r.T
    inertia = (inertia + inertia.T) / 2
    i = np.sort(moments)
    margin = 1e-9 * np.abs(i).sum()  # closer to a boundary, rounding decides: not tested
    if i[0] > margin and i[2] < i[0] + i[1] - margin:
        assert np.allclose(wair.HuskyParams(inertia=inertia).inertia, inertia)
    elif i[0] < -margin or i[2] > i[0] + i[1] + margin:
        with pytest.raises(
            ValueError, match=r"HuskyParams\.inertia: (expected a positive definite|principal)"
        ):
            wair.HuskyParams(inertia=inertia)


@SETTINGS
@given(
    dt=st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(-(10**400), 10**400),
        st.booleans(),
        st.sampled_from([np.float32(0.01), np.int64(1), np.bool_(True), "0.01", None, 1j, np.array(0.01)]),
    ),
    method=st.sampled_from(["euler", "zoh"]),
    lam_y=st.floats(0.0, 1e6),
)
def test_discretise_gives_finite_matrices_or_refuses_dt(dt, method, lam_y) -> None:
    x0, u0 = np.array([0.05, 0.2]), np.array([1.0, lam_y])
    try:
        out = VLIP.discretise(dt, method, x0=x0, u0=u0, x_cop=0.0)
    except ValueError as err:
        assert str(err).startswith("dt: ")
        return
    assert not isinstance(dt, bool | np.bool_ | str | complex | np.ndarray) and dt is not None
    assert float(dt) > 0
    assert all(np.isfinite(m).all() for m in out)


def test_numeric_reads_a_fortran_ordered_batch_as_its_c_ordered_copy() -> None:
    """NumericHrom kept a Fortran-ordered batch in that order, and NumPy's products over it round
    differently: ``linearise``'s c differed from that of the C-ordered copy in the last bit (found
    by the property test above). Every argument is now read as a C-ordered float64 copy."""
    x = np.zeros((3, 12))
    x[0, [3, 4, 11]] = 1.0
    u, feet = np.zeros((3, 24)), np.zeros((3, 12))
    for got, expected in zip(NUMERIC.linearise(np.asfortranarray(x), u, feet), NUMERIC.linearise(x, u, feet)):
        np.testing.assert_array_equal(got, expected)
