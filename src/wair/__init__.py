"""wair: generated HROM and VLIP dynamics of Husky, QP-MPC and closed-loop simulation.

``import wair`` loads the compiled extension and NumPy only; the controller (``Mpc``), the
simulator (``simulate``, ``Scenario``) and the numeric reference model (``numeric``) are imported
when first used.
"""

from __future__ import annotations

from importlib import import_module

from .dynamics.hrom import Hrom, leg_index
from .dynamics.vlip import Vlip, discretise_affine
from .params import LEGS, HuskyParams

__all__ = [
    "LEGS",
    "Hrom",
    "HuskyParams",
    "Mpc",
    "Scenario",
    "Vlip",
    "discretise_affine",
    "get_include",
    "leg_index",
    "load",
    "numeric",
    "simulate",
]

#: Public names loaded on first use: name -> (module, attribute; None for the module itself).
_LAZY = {
    "Mpc": ("wair.control.mpc", "Mpc"),
    "simulate": ("wair.sim.vlip", "simulate"),
    "Scenario": ("wair.sim.scenario", "Scenario"),
    "load": ("wair.report.load", "load"),
    "get_include": ("wair.kernels.export", "get_include"),
    "numeric": ("wair.dynamics.numeric", None),
}


def __getattr__(name: str):
    if name == "__version__":
        from .report.provenance import version

        return version()
    if name in _LAZY:
        module, attr = _LAZY[name]
        mod = import_module(module)
        value = mod if attr is None else getattr(mod, attr)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module 'wair' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
