"""CasADi emitter: the SymPy model converted to CasADi SX, emitted by CasADi's C generator.

The conversion walks each SymPy expression once per distinct subexpression (memoised), so the
shared structure of the model becomes shared SX nodes; CasADi then applies its own
simplifications and writes its own C. A thin adapter gives every function the same flat
signature as the SymPy emitter.
"""

from __future__ import annotations

import math

import casadi as cs
import sympy as sp

from models.functions import Function, Rk4Step

from .common import banner, header, prototype, rk4_helpers, rk4_ops, rk4_source
from .program import CLONES, Program, Statement, batch_source

PREFIX = "wair_casadi"
IMPL = f"{PREFIX}_impl"

_UNARY = {sp.sin: cs.sin, sp.cos: cs.cos, sp.tan: cs.tan, sp.exp: cs.exp, sp.log: cs.log, sp.asin: cs.asin}
_RELATIONAL = {
    sp.GreaterThan: lambda a, b: a >= b,
    sp.StrictGreaterThan: lambda a, b: a > b,
    sp.LessThan: lambda a, b: a <= b,
    sp.StrictLessThan: lambda a, b: a < b,
}


class _Converter:
    """Memoised SymPy -> SX conversion."""

    def __init__(self, symbols: dict[sp.Symbol, cs.SX]) -> None:
        self.memo: dict[sp.Basic, cs.SX] = dict(symbols)

    def __call__(self, e: sp.Basic) -> cs.SX:
        if e in self.memo:
            return self.memo[e]
        if e.is_Number:
            out = cs.SX(float(e))
        elif e.is_Add:
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out + self(a)
        elif e.is_Mul:
            out = self(e.args[0])
            for a in e.args[1:]:
                out = out * self(a)
        elif e.is_Pow:
            base, exp = self(e.base), e.exp
            if exp == sp.S.Half:
                out = cs.sqrt(base)
            elif exp.is_Integer and int(exp) == -1:
                out = 1 / base
            elif exp.is_Integer and int(exp) == 2:
                out = base * base
            elif exp.is_Integer:
                out = cs.constpow(base, cs.SX(int(exp)))
            else:
                out = cs.power(base, self(exp))
        elif e.func in _UNARY:
            out = _UNARY[e.func](self(e.args[0]))
        elif e.func == sp.atan2:
            out = cs.atan2(self(e.args[0]), self(e.args[1]))
        elif e.func in _RELATIONAL:
            out = _RELATIONAL[e.func](self(e.lhs), self(e.rhs))
        elif isinstance(e, sp.Piecewise) and e.args[-1].cond == sp.true:
            out = self(e.args[-1].expr)  # branches of a parameter's sign (models.fans): if_else
            for branch in reversed(e.args[:-1]):
                out = cs.if_else(self(branch.cond), self(branch.expr), out)
        else:
            raise TypeError(f"no CasADi conversion for {e.func.__name__} in {e}")
        self.memo[e] = out
        return out


def _casadi_function(fn: Function) -> cs.Function:
    """``fn`` as a CasADi Function of dense column inputs and dense, row-major outputs."""
    ins, symbols = [], {}
    for a in fn.inputs:
        sx = cs.SX.sym(a.name, a.size)
        ins.append(sx)
        symbols.update({s: sx[i] for i, s in enumerate(a.symbols)})
    conv = _Converter(symbols)
    outs = [cs.densify(cs.vertcat(*[conv(e) for e in o.exprs])) for o in fn.outputs]
    return cs.Function(
        f"{IMPL}_{fn.name}", ins, outs, [a.name for a in fn.inputs], [o.name for o in fn.outputs]
    )


#: CasADi's operations as its C generator writes them (operands in ``instruction_input`` order):
#: the same operations give the same bits.
_OPS = {
    cs.OP_ASSIGN: "{0}", cs.OP_ADD: "({0}+{1})", cs.OP_SUB: "({0}-{1})", cs.OP_MUL: "({0}*{1})",
    cs.OP_DIV: "({0}/{1})", cs.OP_NEG: "(-{0})", cs.OP_TWICE: "(2.*{0})", cs.OP_SQ: "({0}*{0})",
    cs.OP_INV: "(1./{0})", cs.OP_SQRT: "sqrt({0})", cs.OP_LE: "({0}<={1})", cs.OP_LT: "({0}<{1})",
    cs.OP_NOT: "(!{0})", cs.OP_IF_ELSE_ZERO: "({0}?{1}:0)", cs.OP_FABS: "fabs({0})",
}  # fmt: skip
#: Operations that are calls of the C library, lane by lane in a batch.
_CALLS = {
    cs.OP_SIN: "sin({0})", cs.OP_COS: "cos({0})", cs.OP_TAN: "tan({0})", cs.OP_EXP: "exp({0})",
    cs.OP_LOG: "log({0})", cs.OP_ASIN: "asin({0})", cs.OP_ATAN2: "atan2({0},{1})",
    cs.OP_CONSTPOW: "pow({0},{1})", cs.OP_POW: "pow({0},{1})",
}  # fmt: skip


def _program(fn: Function, f: cs.Function) -> Program:
    """CasADi's algorithm of ``f`` (``fn`` converted) as a ``Program``, one statement a work entry
    written, named afresh each time (CasADi reuses them)."""
    work: dict[int, str] = {}  # work entry -> the name or text holding its value
    names: set[str] = set()  # names of statements and entries of inputs, not of p
    statements = []
    for k in range(f.n_instructions()):
        op, ins, outs = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == cs.OP_INPUT:
            a = fn.inputs[ins[0]]
            work[outs[0]] = f"{a.name}[{ins[1]}]"
            if a is not fn.inputs[-1]:
                names.add(work[outs[0]])
        elif op == cs.OP_CONST:
            value = float(f.instruction_constant(k))
            assert math.isfinite(value), value
            text = repr(value) if ("." in repr(value) or "e" in repr(value)) else f"{value!r}.0"
            work[outs[0]] = f"({text})"
        elif op == cs.OP_OUTPUT:
            o = fn.outputs[outs[0]]
            args = (work[ins[0]],) if work[ins[0]] in names else ()
            statements.append(Statement((f"{o.name}[{outs[1]}]",), "out", work[ins[0]], args))
        else:
            operands = [work[i] for i in ins]
            target = f"a{len(statements)}"
            kind, template = ("call", _CALLS[op]) if op in _CALLS else ("expr", _OPS[op])
            args = tuple(sorted({x for x in operands if x in names}))
            statements.append(Statement((target,), kind, template.format(*operands), args))
            work[outs[0]] = target
            names.add(target)
    return Program(fn, tuple(statements))


def _adapter(fn: Function, f: cs.Function) -> str:
    """Flat-signature wrapper around CasADi's ``(arg, res, iw, w, mem)`` entry point."""
    n_arg, n_res, n_iw, n_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
    lines = [f"{prototype(PREFIX, fn)} {{"]
    lines.append(f"  const casadi_real *arg_[{max(n_arg, 1)}];")
    lines.append(f"  casadi_real *res_[{max(n_res, 1)}];")
    lines.append(f"  casadi_int iw_[{max(n_iw, 1)}];")
    lines.append(f"  casadi_real w_[{max(n_w, 1)}];")
    lines += [f"  arg_[{i}] = {a.name};" for i, a in enumerate(fn.inputs)]
    lines += [f"  res_[{i}] = {o.name};" for i, o in enumerate(fn.outputs)]
    lines.append(f"  {IMPL}_{fn.name}(arg_, res_, iw_, w_, 0);")
    lines.append("}")
    return "\n".join(lines) + "\n"


def emit(
    functions: tuple[Function | Rk4Step, ...], source_hash: str, workdir: str
) -> tuple[dict[str, str], dict[str, int]]:
    """C sources and headers for every function; returns ``({file: text}, {function: ops})`` (an
    ``Rk4Step``'s ops are those of one RK4 step, CasADi's instructions for the derivative). The
    ``Rk4Step`` loops go in the adapter file, around the adapters."""
    gen = cs.CodeGenerator(
        f"{IMPL}.c", {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}
    )
    exprs = [fn for fn in functions if isinstance(fn, Function)]
    steps = [fn for fn in functions if isinstance(fn, Rk4Step)]
    cfuns, ops = [], {}
    for fn in exprs:
        f = _casadi_function(fn)
        gen.add(f)
        cfuns.append(f)
        ops[fn.name] = int(f.n_instructions())
    gen.generate(workdir + "/")
    top = banner("casadi", source_hash)
    with open(f"{workdir}/{IMPL}.c") as fc, open(f"{workdir}/{IMPL}.h") as fh:
        impl_c, impl_h = fc.read(), fh.read()
    adapter = [top, f'#include <math.h>\n#include "{IMPL}.h"\n#include "{PREFIX}.h"\n']
    adapter += ["\n" + _adapter(fn, f) for fn, f in zip(exprs, cfuns, strict=True)]
    batch = [top, f'#include <math.h>\n#include <stdint.h>\n#include <string.h>\n#include "{PREFIX}.h"\n']
    batch.append(CLONES.format(macro=f"{PREFIX.upper()}_CLONES"))
    batch += ["\n" + batch_source(PREFIX, _program(fn, f)) for fn, f in zip(exprs, cfuns) if fn.vectorised]
    if steps:
        adapter.append(rk4_helpers(PREFIX))
    for step in steps:
        ops[step.name] = rk4_ops(step, ops[step.derivative.name])
        adapter.append(rk4_source(PREFIX, step, ops[step.name]))
    files = {
        f"casadi/{IMPL}.c": top + impl_c,
        f"casadi/{IMPL}.h": top + impl_h,
        f"casadi/{PREFIX}.c": "".join(adapter),
        f"casadi/{PREFIX}_batch.c": "".join(batch),
        f"casadi/{PREFIX}.h": header(PREFIX, functions, "casadi", source_hash),
    }
    return files, ops
