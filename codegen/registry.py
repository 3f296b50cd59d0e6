"""The registry header and the manifest: what was generated, with which shapes."""

from __future__ import annotations

import json

from models.functions import Function

from .casadi_emitter import PREFIX as CASADI
from .common import banner
from .sympy_emitter import PREFIX as SYMPY

MAX_IN, MAX_OUT = 8, 4


def _kernel(prefix: str, fn: Function) -> str:
    """Adapter from the registry's ``(in[], out[])`` calling convention to the flat signature."""
    args = [f"in[{i}]" for i in range(len(fn.inputs))] + [f"out[{i}]" for i in range(len(fn.outputs))]
    call = f"{prefix}_{fn.name}({', '.join(args)});"
    return f"static void {prefix}_{fn.name}_k(const double **in, double **out) {{ {call} }}"


def registry_header(functions: tuple[Function, ...], source_hash: str) -> str:
    """``wair_registry.h``: a table describing every function and pointing at both emitters.

    Included by exactly one translation unit (the runtime extension); it defines statics.
    """
    lines = [banner("registry", source_hash), "#ifndef WAIR_REGISTRY_H\n#define WAIR_REGISTRY_H\n"]
    lines.append(f'#include "sympy/{SYMPY}.h"\n#include "casadi/{CASADI}.h"\n')
    lines.append(f"#define WAIR_MAX_IN {MAX_IN}\n#define WAIR_MAX_OUT {MAX_OUT}")
    lines.append(f"#define WAIR_N_FUNCTIONS {len(functions)}\n")
    lines.append("typedef void (*wair_kernel)(const double **in, double **out);\n")
    lines.append(
        "typedef struct {\n  const char *name;\n  const char *doc;\n  int n_in;\n"
        "  const char *in_names[WAIR_MAX_IN];\n  int in_sizes[WAIR_MAX_IN];\n  int n_out;\n"
        "  const char *out_names[WAIR_MAX_OUT];\n  int out_ndim[WAIR_MAX_OUT];\n"
        "  int out_shape[WAIR_MAX_OUT][3];\n  wair_kernel sympy;\n  wair_kernel casadi;\n"
        "} wair_function_info;\n"
    )
    for fn in functions:
        lines.append(_kernel(SYMPY, fn))
        lines.append(_kernel(CASADI, fn))
    lines.append("\nstatic const wair_function_info WAIR_FUNCTIONS[WAIR_N_FUNCTIONS] = {")
    for fn in functions:
        assert len(fn.inputs) <= MAX_IN and len(fn.outputs) <= MAX_OUT
        in_names = ", ".join(f'"{a.name}"' for a in fn.inputs)
        in_sizes = ", ".join(str(a.size) for a in fn.inputs)
        out_names = ", ".join(f'"{o.name}"' for o in fn.outputs)
        out_ndim = ", ".join(str(len(o.shape)) for o in fn.outputs)
        out_shape = ", ".join("{" + ", ".join(map(str, o.shape or (1,))) + "}" for o in fn.outputs)
        lines.append(
            f'  {{"{fn.name}", "{fn.doc}", {len(fn.inputs)}, {{{in_names}}}, {{{in_sizes}}}, '
            f"{len(fn.outputs)}, {{{out_names}}}, {{{out_ndim}}}, {{{out_shape}}}, "
            f"{SYMPY}_{fn.name}_k, {CASADI}_{fn.name}_k}},"
        )
    lines.append("};\n\n#endif")
    return "\n".join(lines) + "\n"


def manifest(
    functions: tuple[Function, ...], source_hash: str, ops: dict[str, dict[str, int]], n_params: int
) -> str:
    """``manifest.json``: functions, argument shapes, source hash and operation counts."""
    data = {
        "generator": "make codegen (python -m codegen)",
        "source_hash": source_hash,
        "n_params": n_params,
        "functions": [
            {
                "name": fn.name,
                "doc": fn.doc,
                "inputs": [{"name": a.name, "size": a.size, "doc": a.doc} for a in fn.inputs],
                "outputs": [{"name": o.name, "shape": list(o.shape), "doc": o.doc} for o in fn.outputs],
                "ops": {emitter: counts[fn.name] for emitter, counts in sorted(ops.items())},
            }
            for fn in functions
        ],
    }
    return json.dumps(data, indent=2) + "\n"
