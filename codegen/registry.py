"""The registry header and the manifest: what was generated, with which shapes."""

from __future__ import annotations

import json

from models.functions import KINDS, MAX_SUBSTEPS, Function, Rk4Step

from .casadi_emitter import PREFIX as CASADI
from .common import banner
from .sympy_emitter import PREFIX as SYMPY

MAX_IN, MAX_OUT = 8, 4


def _kernel(prefix: str, fn: Function | Rk4Step) -> str:
    """Adapter from the registry's ``(in[], out[])`` calling convention to the flat signature:
    returns the status of an ``Rk4Step``, 0 for the others."""
    args = [f"in[{i}]" for i in range(len(fn.inputs))] + [f"out[{i}]" for i in range(len(fn.outputs))]
    call = f"{prefix}_{fn.name}({', '.join(args)})"
    body = f"return {call};" if isinstance(fn, Rk4Step) else f"{call}; return 0;"
    return f"static int {prefix}_{fn.name}_k(const double **in, double **out) {{ {body} }}"


def _batch(prefix: str, fn: Function) -> str:
    """Adapter from ``(n, in[], stride[], out[])`` to a ``Function``'s batch (``codegen.program``)."""
    args = ["n"]
    for i in range(len(fn.inputs) - 1):
        args += [f"in[{i}]", f"stride[{i}]"]
    args += [f"in[{len(fn.inputs) - 1}]"] + [f"out[{j}]" for j in range(len(fn.outputs))]
    return (
        f"static long {prefix}_{fn.name}_b(long n, const double **in, const long *stride, double **out) "
        f"{{ return {prefix}_{fn.name}_batch({', '.join(args)}); }}"
    )


def registry_header(functions: tuple[Function | Rk4Step, ...], source_hash: str) -> str:
    """``wair_registry.h``: a table describing every function and pointing at both emitters.

    Included by exactly one translation unit (the runtime extension); it defines statics.
    """
    lines = [banner("registry", source_hash), "#ifndef WAIR_REGISTRY_H\n#define WAIR_REGISTRY_H\n"]
    lines.append(f'#include "sympy/{SYMPY}.h"\n#include "casadi/{CASADI}.h"\n')
    lines.append(f"#define WAIR_MAX_IN {MAX_IN}\n#define WAIR_MAX_OUT {MAX_OUT}")
    lines.append(f"#define WAIR_N_FUNCTIONS {len(functions)}")
    lines.append(f"#define WAIR_MAX_SUBSTEPS {MAX_SUBSTEPS}\n")
    kinds = ", ".join(f"WAIR_{kind.upper()} = {i}" for i, kind in enumerate(KINDS))
    names = ", ".join(f'"{kind}"' for kind in KINDS)
    lines.append(
        "/* What an input holds: finite numbers; a time step > 0; a whole number 1..WAIR_MAX_SUBSTEPS. */\n"
        f"enum {{ {kinds} }};\nstatic const char *const WAIR_KIND_NAMES[] = {{{names}}};\n"
    )
    lines.append(
        "/* Returns 0, or an Rk4Step's status (models/functions.py): k >= 1 not finite at step k. */\n"
        "typedef int (*wair_kernel)(const double **in, double **out);\n"
        "/* n states; input i of state k at in[i] + k * stride[i] (the last, p, shared); outputs packed.\n"
        " * Returns -1, or the first state whose outputs are not all finite. */\n"
        "typedef long (*wair_batch)(long n, const double **in, const long *stride, double **out);\n"
    )
    lines.append(
        "typedef struct {\n  const char *name;\n  const char *doc;\n  int n_in;\n"
        "  const char *in_names[WAIR_MAX_IN];\n  int in_sizes[WAIR_MAX_IN];\n"
        "  int in_kinds[WAIR_MAX_IN];\n  int n_out;\n"
        "  const char *out_names[WAIR_MAX_OUT];\n  int out_ndim[WAIR_MAX_OUT];\n"
        "  int out_shape[WAIR_MAX_OUT][3];\n  wair_kernel sympy;\n  wair_kernel casadi;\n"
        "  wair_batch sympy_batch; /* NULL: the runtime loops over the states */\n"
        "  wair_batch casadi_batch;\n"
        "} wair_function_info;\n"
    )
    for fn in functions:
        lines.append(_kernel(SYMPY, fn))
        lines.append(_kernel(CASADI, fn))
        if isinstance(fn, Function) and fn.vectorised:
            lines.append(_batch(SYMPY, fn))
            lines.append(_batch(CASADI, fn))
    lines.append("\nstatic const wair_function_info WAIR_FUNCTIONS[WAIR_N_FUNCTIONS] = {")
    for fn in functions:
        assert len(fn.inputs) <= MAX_IN and len(fn.outputs) <= MAX_OUT
        in_names = ", ".join(f'"{a.name}"' for a in fn.inputs)
        in_sizes = ", ".join(str(a.size) for a in fn.inputs)
        in_kinds = ", ".join(f"WAIR_{a.kind.upper()}" for a in fn.inputs)
        out_names = ", ".join(f'"{o.name}"' for o in fn.outputs)
        out_ndim = ", ".join(str(len(o.shape)) for o in fn.outputs)
        out_shape = ", ".join("{" + ", ".join(map(str, o.shape or (1,))) + "}" for o in fn.outputs)
        vectorised = isinstance(fn, Function) and fn.vectorised
        batches = f"{SYMPY}_{fn.name}_b, {CASADI}_{fn.name}_b" if vectorised else "NULL, NULL"
        lines.append(
            f'  {{"{fn.name}", "{fn.doc}", {len(fn.inputs)}, {{{in_names}}}, {{{in_sizes}}}, {{{in_kinds}}}, '
            f"{len(fn.outputs)}, {{{out_names}}}, {{{out_ndim}}}, {{{out_shape}}}, "
            f"{SYMPY}_{fn.name}_k, {CASADI}_{fn.name}_k, {batches}}},"
        )
    lines.append("};\n\n#endif")
    return "\n".join(lines) + "\n"


def _entry(fn: Function | Rk4Step, ops: dict[str, dict[str, int]]) -> dict:
    """A function's manifest entry; an ``Rk4Step`` names its derivative, its ops are per RK4 step."""
    entry = {
        "name": fn.name,
        "doc": fn.doc,
        "inputs": [{"name": a.name, "size": a.size, "kind": a.kind, "doc": a.doc} for a in fn.inputs],
        "outputs": [{"name": o.name, "shape": list(o.shape), "doc": o.doc} for o in fn.outputs],
        "ops": {emitter: counts[fn.name] for emitter, counts in sorted(ops.items())},
    }
    if isinstance(fn, Rk4Step):
        entry["rk4_of"] = fn.derivative.name
    else:
        entry["vectorised"] = fn.vectorised
    return entry


def manifest(
    functions: tuple[Function | Rk4Step, ...], source_hash: str, ops: dict[str, dict[str, int]], n_params: int
) -> str:
    """``manifest.json``: functions, argument shapes, source hash and operation counts."""
    data = {
        "generator": "make codegen (python -m codegen)",
        "source_hash": source_hash,
        "n_params": n_params,
        "functions": [_entry(fn, ops) for fn in functions],
    }
    return json.dumps(data, indent=2) + "\n"
