"""wair: generated HROM and VLIP dynamics of Husky, QP-MPC and closed-loop simulation.

``import wair`` loads the compiled extension and NumPy only; the controller, the simulator and
the numeric reference model are imported when first used.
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
    "leg_index",
    "numeric",
    "simulate",
]

_LAZY = {
    "Mpc": ("wair.control.mpc", "Mpc"),
    "simulate": ("wair.sim.vlip", "simulate"),
    "Scenario": ("wair.sim.vlip", "Scenario"),
    "numeric": ("wair.dynamics.numeric", None),
}


def __getattr__(name: str):
    if name in _LAZY:
        module, attr = _LAZY[name]
        mod = import_module(module)
        return mod if attr is None else getattr(mod, attr)
    raise AttributeError(f"module 'wair' has no attribute {name!r}")
