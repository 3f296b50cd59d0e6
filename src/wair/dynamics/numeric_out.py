"""``out=`` of the NumPy reference ``NumericHrom``: the contract of ``wair.Hrom``'s dynamics terms
(``src/wair/kernels/_ext.c`` checks it for the generated C), checked here in NumPy."""

from __future__ import annotations

import numpy as np


def written(method: str, results: tuple[np.ndarray, ...], out: object, inputs: tuple[object, ...]):
    """``results`` (one array, or a tuple of them), or, with ``out``, copied into ``out`` and
    ``out`` returned: an array (a tuple of one per result) of each result's shape, float64 in
    native byte order, C-contiguous, writeable, sharing memory with no input nor another of
    ``out``; else ValueError naming ``out``."""
    if out is None:
        return results[0] if len(results) == 1 else results
    outs = out if isinstance(out, tuple) else (out,)
    if len(outs) != len(results) or (len(results) > 1 and not isinstance(out, tuple)):
        got = type(out).__name__
        raise ValueError(f"{method}: out must be a tuple of {len(results)} arrays, one per output, got {got}")
    for j, (o, r) in enumerate(zip(outs, results, strict=True)):
        name = "out" if len(results) == 1 else f"out[{j}]"
        ok = isinstance(o, np.ndarray) and not np.ma.isMaskedArray(o)
        if not (ok and o.dtype == np.float64 and o.dtype.isnative and o.shape == r.shape):
            got = f"{o.dtype} {o.shape}" if isinstance(o, np.ndarray) else type(o).__name__
            raise ValueError(f"{method}: {name} must be float64 of shape {r.shape}, got {got}")
        if not (o.flags.c_contiguous and o.flags.writeable):
            raise ValueError(f"{method}: {name} must be C-contiguous and writeable")
        if any(np.may_share_memory(o, a) for a in (*inputs, *outs[:j]) if isinstance(a, np.ndarray)):
            raise ValueError(f"{method}: {name} must not overlap an input or another output")
    for o, r in zip(outs, results, strict=True):
        o[...] = r
    return outs[0] if len(results) == 1 else outs
