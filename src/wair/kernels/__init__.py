"""Shared plumbing of the model classes: emitter choice and the parameter vector."""

from __future__ import annotations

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

    def _kernel(self, name: str) -> _ext.Kernel:
        return _ext.kernel(name, self.emitter)
