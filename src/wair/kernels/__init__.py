"""The compiled kernels: the bindings of the generated C (``_ext.c``) and the base of the model
classes (emitter choice and the parameter vector)."""

from __future__ import annotations

import numpy as np

from ..params import HuskyParams
from . import _ext

EMITTERS = ("sympy", "casadi")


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

    def kernel(self, name: str) -> _ext.Kernel:
        """The generated function ``name`` of this model's emitter, called with its arguments and
        ``parameter_vector`` last: what a hot loop calls directly, without a method wrapper."""
        return _ext.kernel(name, self.emitter)
