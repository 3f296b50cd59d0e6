"""SymPy emitter: common-subexpression elimination and SymPy's C99 printer.

No ``simplify``: raw expressions with CSE give faster C than simplified ones, which trade
products for more trig calls, and simplification costs seconds.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

from models.functions import Function

from .common import banner, header, prototype

PREFIX = "wair_sympy"


class _Printer(C99CodePrinter):
    """C99 printer that writes small integer powers as products."""

    def _print_Pow(self, expr: sp.Pow) -> str:
        base, exp = expr.base, expr.exp
        if exp.is_Integer and 1 < abs(int(exp)) <= 4:
            prod = "*".join([self.parenthesize(base, 100)] * abs(int(exp)))
            return prod if exp > 0 else f"1.0/({prod})"
        if exp == -1:
            return f"1.0/{self.parenthesize(base, 100)}"
        return super()._print_Pow(expr)

    def _print_Piecewise(self, expr: sp.Piecewise) -> str:
        """One-line nested ternaries (SymPy's span lines); the last branch must be unconditional."""
        if expr.args[-1].cond != sp.true:
            raise ValueError(f"Piecewise without an unconditional last branch: {expr}")
        out = self._print(expr.args[-1].expr)
        for branch in reversed(expr.args[:-1]):
            out = f"(({self._print(branch.cond)}) ? ({self._print(branch.expr)}) : ({out}))"
        return out


def _body(fn: Function) -> tuple[str, int]:
    """Straight-line C for ``fn`` and its operation count after CSE."""
    printer = _Printer()
    subs = {}
    for a in fn.inputs:
        for i, s in enumerate(a.symbols):
            subs[s] = sp.Symbol(f"{a.name}[{i}]")
    exprs = [e for o in fn.outputs for e in o.exprs]
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), order="none")
    lines, ops = [], 0
    for sym, value in temps:
        lines.append(f"  const double {sym} = {printer.doprint(value.xreplace(subs))};")
        ops += sp.count_ops(value)
    k = 0
    for o in fn.outputs:
        for i in range(o.size):
            value = reduced[k].xreplace(subs)
            ops += sp.count_ops(reduced[k])
            lines.append(f"  {o.name}[{i}] = {printer.doprint(value)};")
            k += 1
    return "\n".join(lines), int(ops)


def emit(functions: tuple[Function, ...], source_hash: str) -> tuple[dict[str, str], dict[str, int]]:
    """C source and header for every function; returns ``({file: text}, {function: ops})``."""
    parts, ops = [banner("sympy", source_hash), f'#include <math.h>\n#include "{PREFIX}.h"\n'], {}
    for fn in functions:
        body, ops[fn.name] = _body(fn)
        parts.append(f"\n/* {fn.doc} Total ops: {ops[fn.name]} */\n{prototype(PREFIX, fn)} {{\n{body}\n}}\n")
    files = {
        f"sympy/{PREFIX}.c": "".join(parts),
        f"sympy/{PREFIX}.h": header(PREFIX, functions, "sympy", source_hash),
    }
    return files, ops
