"""SymPy emitter: common-subexpression elimination and SymPy's C99 printer.

No ``simplify``: raw expressions with CSE give faster C than simplified ones, which trade
products for more trig calls, and simplification costs seconds.
"""

from __future__ import annotations

import sympy as sp
from sympy.printing.c import C99CodePrinter

from models.functions import Function, Rk4Step

from .common import banner, header, prototype, rk4_helpers, rk4_ops, rk4_source
from .program import CLONES, Program, Statement, batch_source, scalar_body
from .trig import sincos_header, sincos_prototype, sincos_source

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


def _vectorisable_pow(exp: sp.Expr) -> bool:
    """Powers the printer writes as products, a division or ``sqrt`` (which vectorises)."""
    return bool((exp.is_Integer and 1 <= abs(int(exp)) <= 4) or exp == -1 or exp == sp.S.Half)


#: Functions of the C library that stay calls (``sin`` and ``cos`` are ``<prefix>_sincos``).
_LIBM = (sp.atan2, sp.asin, sp.tan, sp.exp, sp.log)


class _Lifter:
    """Statements of one function: every call lifted out of the expressions into a statement of its
    own, named in order (sine and cosine of one argument share a "sincos" statement)."""

    def __init__(self) -> None:
        self.printer = _Printer()
        self.statements: list[Statement] = []
        self.calls: dict[sp.Expr, sp.Symbol] = {}
        self.sincos: dict[str, tuple[sp.Symbol, sp.Symbol]] = {}
        self.count = 0

    def _fresh(self, letter: str) -> sp.Symbol:
        self.count += 1
        return sp.Symbol(f"{letter}{self.count - 1}")

    def add(self, target: str, kind: str, value: sp.Expr) -> None:
        args = sorted(str(x) for x in value.free_symbols if not str(x).startswith("p["))
        self.statements.append(Statement((target,), kind, self.printer.doprint(value), tuple(args)))

    def _name(self, value: sp.Expr) -> str:
        if not value.is_Symbol:
            symbol = self._fresh("r")
            self.add(str(symbol), "expr", value)
            value = symbol
        return str(value)

    def lift(self, e: sp.Basic) -> sp.Basic:
        """``e`` with each call replaced by the symbol of its result, inner calls first."""
        if e.is_Atom:
            return e
        args = [self.lift(a) for a in e.args]
        if any(a is not b for a, b in zip(args, e.args, strict=True)):
            e = e.func(*args)
        if e.func in (sp.sin, sp.cos):
            x = self._name(e.args[0])
            if x not in self.sincos:
                self.sincos[x] = (self._fresh("s"), self._fresh("c"))
                targets = tuple(map(str, self.sincos[x]))
                self.statements.append(Statement(targets, "sincos", x, () if x.startswith("p[") else (x,)))
            return self.sincos[x][0 if e.func is sp.sin else 1]
        if e.func in _LIBM or (e.is_Pow and not _vectorisable_pow(e.exp)):
            if e not in self.calls:
                self.calls[e] = self._fresh("f")
                self.add(str(self.calls[e]), "call", e)
            return self.calls[e]
        return e


def _program(fn: Function) -> tuple[Program, int]:
    """``fn`` as a ``Program`` after CSE, and its operation count (that of the CSE)."""
    subs = {}
    for a in fn.inputs:
        for i, s in enumerate(a.symbols):
            subs[s] = sp.Symbol(f"{a.name}[{i}]")
    exprs = [e for o in fn.outputs for e in o.exprs]
    temps, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"), order="none")
    ops = sum(sp.count_ops(value) for _, value in temps) + sum(sp.count_ops(e) for e in reduced)
    lifter = _Lifter()
    for sym, value in temps:
        lifter.add(str(sym), "expr", lifter.lift(value.xreplace(subs)))
    values = iter(reduced)
    for o in fn.outputs:
        for i in range(o.size):
            lifter.add(f"{o.name}[{i}]", "out", lifter.lift(next(values).xreplace(subs)))
    return Program(fn, tuple(lifter.statements)), int(ops)


def emit(
    functions: tuple[Function | Rk4Step, ...], source_hash: str
) -> tuple[dict[str, str], dict[str, int]]:
    """C sources and header for every function (``<prefix>.c``), the vectorised batches
    (``<prefix>_batch.c``) and the internal header of the sincos; returns ``({file: text},
    {function: ops})`` (an ``Rk4Step``'s ops are those of one RK4 step)."""
    top = banner("sympy", source_hash)
    includes = f'#include <math.h>\n#include "{PREFIX}.h"\n#include "{PREFIX}_sincos.h"\n'
    one, ops = [top, includes, sincos_source(PREFIX)], {}
    batch = [top, includes, CLONES.format(macro=f"{PREFIX.upper()}_CLONES")]
    steps = [fn for fn in functions if isinstance(fn, Rk4Step)]
    for fn in functions:
        if isinstance(fn, Function):
            program, ops[fn.name] = _program(fn)
            doc = f"/* {fn.doc} Total ops: {ops[fn.name]} */"
            body = scalar_body(program, f"{PREFIX}_sincos_one")
            one.append(f"\n{doc}\n{prototype(PREFIX, fn)} {{\n{body}\n}}\n")
            if fn.vectorised:
                batch.append("\n" + batch_source(PREFIX, program, PREFIX))
    if steps:
        one.append(rk4_helpers(PREFIX))
    for step in steps:
        ops[step.name] = rk4_ops(step, ops[step.derivative.name])
        one.append(rk4_source(PREFIX, step, ops[step.name]))
    files = {
        f"sympy/{PREFIX}.c": "".join(one),
        f"sympy/{PREFIX}_batch.c": "".join(batch),
        f"sympy/{PREFIX}_sincos.h": top + sincos_header(PREFIX),
        f"sympy/{PREFIX}.h": header(PREFIX, functions, "sympy", source_hash, sincos_prototype(PREFIX)),
    }
    return files, ops
