"""The symbolic parameter vector shared by every generated function.

The layout is read from the ``[model]`` table of ``src/wair/data/husky.toml``: entries in file
order, each matrix flattened row-major. The runtime (``wair.params``) reads the same table, so
the two cannot disagree. Values are not baked into the C code: only names and shapes matter here.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

PARAMS_FILE = Path(__file__).resolve().parent.parent / "src" / "wair" / "data" / "husky.toml"


@dataclass(frozen=True)
class ParamEntry:
    """One named entry of the parameter vector: its shape and its slice of the vector."""

    name: str
    shape: tuple[int, ...]
    offset: int

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=int))


def layout(path: Path = PARAMS_FILE) -> list[ParamEntry]:
    """Entries of the ``[model]`` table in file order, with their offsets in the vector."""
    with open(path, "rb") as f:
        table = tomllib.load(f)["model"]
    entries, offset = [], 0
    for name, value in table.items():
        shape = np.shape(value)
        entries.append(ParamEntry(name, tuple(int(s) for s in shape), offset))
        offset += entries[-1].size
    return entries


class Params:
    """Symbols of the parameter vector ``p``, reachable by entry name (``P.mass``, ``P.inertia``)."""

    def __init__(self, path: Path = PARAMS_FILE) -> None:
        self.entries = layout(path)
        self.vector = sp.Matrix(sp.symbols(f"p0:{sum(e.size for e in self.entries)}", real=True))
        for e in self.entries:
            flat = list(self.vector[e.offset : e.offset + e.size])
            value = flat[0] if e.shape == () else sp.Matrix(*e.shape, flat)
            if e.name == "inertia":
                # Symmetric by definition: every entry reads the upper triangle, so the
                # generated code never depends on (and never averages) the lower one.
                value = sp.Matrix([[value[min(i, j), max(i, j)] for j in range(3)] for i in range(3)])
            setattr(self, e.name, value)

    def describe(self) -> str:
        """Layout of ``p`` as text, for the headers of the generated C."""
        rows = []
        for e in self.entries:
            span = f"p[{e.offset}]" if e.size == 1 else f"p[{e.offset}..{e.offset + e.size - 1}]"
            shape = "scalar" if e.shape == () else "x".join(map(str, e.shape)) + " row-major"
            rows.append(f"{span}: {e.name} ({shape})")
        return "\n".join(rows)
