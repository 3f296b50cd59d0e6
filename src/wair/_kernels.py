"""Shared plumbing of the model classes: backend choice and the parameter vector."""

from __future__ import annotations

from . import _ext
from .params import HuskyParams

BACKENDS = ("sympy", "casadi")


class Compiled:
    """Base of the classes that call generated C: holds the backend and ``params``."""

    def __init__(self, params: HuskyParams | None, backend: str) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
        if params is None:
            params = HuskyParams()
        if not isinstance(params, HuskyParams):
            raise ValueError(f"params: expected a wair.HuskyParams or None, got {type(params).__name__}")
        self.params = params
        self.backend = backend
        self._p = params.vector()

    def _kernel(self, name: str) -> _ext.Kernel:
        return _ext.kernel(name, self.backend)
