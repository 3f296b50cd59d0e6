"""CasADi emitter: the SymPy model converted to CasADi SX, emitted by CasADi's C generator.

The conversion walks each SymPy expression once per distinct subexpression (memoised), so the
shared structure of the model becomes shared SX nodes; CasADi then applies its own
simplifications and writes its own C. A thin adapter gives every function the same flat
signature as the SymPy emitter.
"""

from __future__ import annotations

import casadi as cs
import sympy as sp

from models.functions import Function

from .common import banner, header, prototype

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
    functions: tuple[Function, ...], source_hash: str, workdir: str
) -> tuple[dict[str, str], dict[str, int]]:
    """C sources and headers for every function; returns ``({file: text}, {function: ops})``."""
    gen = cs.CodeGenerator(
        f"{IMPL}.c", {"with_header": True, "casadi_real": "double", "casadi_int": "long long int"}
    )
    cfuns, ops = [], {}
    for fn in functions:
        f = _casadi_function(fn)
        gen.add(f)
        cfuns.append(f)
        ops[fn.name] = int(f.n_instructions())
    gen.generate(workdir + "/")
    top = banner("casadi", source_hash)
    with open(f"{workdir}/{IMPL}.c") as fc, open(f"{workdir}/{IMPL}.h") as fh:
        impl_c, impl_h = fc.read(), fh.read()
    adapter = [top, f'#include "{IMPL}.h"\n#include "{PREFIX}.h"\n']
    adapter += ["\n" + _adapter(fn, f) for fn, f in zip(functions, cfuns)]
    files = {
        f"casadi/{IMPL}.c": top + impl_c,
        f"casadi/{IMPL}.h": top + impl_h,
        f"casadi/{PREFIX}.c": "".join(adapter),
        f"casadi/{PREFIX}.h": header(PREFIX, functions, "casadi", source_hash),
    }
    return files, ops
