"""The compiled kernels: the bindings of the generated C (``_ext.c``) and the base of the model
classes (emitter choice and the parameter vector)."""

from __future__ import annotations

from importlib.util import find_spec

import numpy as np

from ..params import HuskyParams


def _missing_extension(err: ImportError) -> ImportError:
    """The error of an unbuilt checkout, or of an extension built for another Python or NumPy."""
    built = find_spec(f"{__name__}._ext") is not None
    state = f"cannot be loaded ({err})" if built else "is not built"
    fix = ImportError(
        f"wair's compiled extension {__name__}._ext {state}: build it from the checkout with "
        "`make sim` or `pip install -e .` (needs a C compiler and NumPy)"
    )
    fix.__cause__, fix.__suppress_context__ = (err if built else None), True
    return fix


try:
    from . import _ext
except ImportError as err:
    raise _missing_extension(err)  # noqa: B904 (the cause is set by _missing_extension)

EMITTERS = ("sympy", "casadi")

#: ``states(value, n, label, name)``: ``value`` as every kernel reads an argument ``name`` of n
#: numbers (C-contiguous native float64, shape (n,) or (N, n), finite), or the ValueError a kernel
#: labelled ``label`` raises: for checks of a model's domain made before a kernel is called.
states = _ext.states
#: ``zoh_series(a, dt)``: (e^{a dt}, int_0^dt e^{a s} ds) of a C-contiguous native float64 square
#: array ``a`` (n <= 256) and a step dt > 0 (s), by a scaled Taylor series with doubling in C
#: (``zoh.c``); inf where the result overflows. ``wair.dynamics.vlip.discretise_affine`` checks its inputs.
zoh_series = _ext.zoh_series


class Compiled:
    """Base of the classes that call generated C: holds the emitter and ``params``."""

    def __init__(self, params: HuskyParams | None, emitter: str) -> None:
        if emitter not in EMITTERS:
            raise ValueError(f"emitter: expected one of {EMITTERS}, got {emitter!r}")
        if params is None:
            params = HuskyParams()
        if not isinstance(params, HuskyParams):
            raise ValueError(f"params: expected a wair.HuskyParams or None, got {type(params).__name__}")
        self.params = params
        self.emitter = emitter
        self._p = params.vector()
        self._p.flags.writeable = False

    @property
    def parameter_vector(self) -> np.ndarray:
        """The read-only parameter vector ``p`` every generated function takes last."""
        return self._p

    def kernel(self, name: str, label: str | None = None) -> _ext.Kernel:
        """The generated function ``name`` of this model's emitter, called with its arguments and
        ``parameter_vector`` last: what a hot loop calls directly, without a method wrapper.

        Its error messages start with ``label`` (default ``name``). It checks its arguments and
        refuses a non-finite result; the methods add the checks of the model's domain. It takes
        ``out=`` (an array, or a tuple of one per output) to write its result into.
        """
        return _ext.kernel(name, self.emitter, name if label is None else label)

    def _method_kernel(self, method: str, name: str | None = None) -> _ext.Kernel:
        """The kernel ``name`` (default ``method``) whose errors name the method ``Class.method``."""
        return self.kernel(method if name is None else name, f"{type(self).__name__}.{method}")
