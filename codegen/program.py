"""A function as a straight-line program, and the two ways it is written: one state, and a batch
vectorised across states (structure of arrays).

Each emitter turns a ``models.functions.Function`` into a ``Program``: statements in order, each
assigning C text to fresh names. One state runs them in order (the SymPy emitter's one-state
function is written from its program; CasADi writes its own from the same algorithm). A batch
runs them on blocks of ``WIDTH`` states: the inputs of a block are transposed into arrays of
``WIDTH`` lanes, each statement computes every lane in a loop that the compiler vectorises, and
the block's outputs, kept state by state, are copied out at once. The statements that need a
function call the compiler cannot vectorise (``atan2``, ``pow``, ...) run lane by lane in loops
of their own, between the vectorised loops: statements are grouped into levels, a level's calls
needing only lower levels. Statements of the parameters alone run once per batch. The operations of each
statement are those of the one-state function, in the same order, so a batch gives the same
bits as one state at a time (there is no contraction into FMA under ``-std=c99``, and no
``-ffast-math``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from models.functions import Function

#: States per block of a batch: four AVX2 vectors of four doubles a statement (measured on M and h:
#: 25 ns a state against 33 with 8 and 39 with 4, 25 with 32).
WIDTH = 16
#: The names a statement's C text refers to: ``name`` or ``name[i]``.
_NAME = re.compile(r"\b([A-Za-z_]\w*)(?:\[(\d+)\])?")

#: Where GCC can dispatch at load time, every batch also has an AVX2 clone (as ``_ext.c``).
CLONES = """
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && defined(__ELF__)
#define {macro} __attribute__((target_clones("avx2", "default")))
#else
#define {macro}
#endif
"""


@dataclass(frozen=True)
class Statement:
    """``targets`` computed from ``text``, C over ``args`` (input entries ``q[3]`` and earlier
    targets; parameters ``p[i]`` and literals appear in the text only).

    ``kind``: "expr" (vectorisable C), "out" (an output entry, ``targets`` = ("M[7]",)), "call"
    (a C library call, lane by lane) or "sincos" (``targets`` = (sine, cosine) of the one name in
    ``text``, by the emitter's vectorisable ``sincos``)."""

    targets: tuple[str, ...]
    kind: str
    text: str
    args: tuple[str, ...]


@dataclass(frozen=True)
class Program:
    """The statements of ``fn``, in an order where every name is assigned before it is used."""

    fn: Function
    statements: tuple[Statement, ...]


def scalar_body(program: Program, sincos: str) -> str:
    """The one-state C body: the statements in order; ``sincos(x, &s, &c)`` for the "sincos" ones."""
    lines = []
    for st in program.statements:
        if st.kind == "out":
            lines.append(f"  {st.targets[0]} = {st.text};")
        elif st.kind == "sincos":
            s, c = st.targets
            lines.append(f"  double {s}, {c};\n  {sincos}({st.text}, &{s}, &{c});")
        else:
            lines.append(f"  const double {st.targets[0]} = {st.text};")
    return "\n".join(lines)


def batch_prototype(prefix: str, fn: Function) -> str:
    """``long <prefix>_<name>_batch(long n, const double *q, long q_stride, ..., const double *p,
    double *out...)``: every input but p (the last) with the stride from one state to the next."""
    args = ["long n"]
    for a in fn.inputs[:-1]:
        args += [f"const double *{a.name}", f"long {a.name}_stride"]
    args.append(f"const double *{fn.inputs[-1].name}")
    args += [f"double *{o.name}" for o in fn.outputs]
    return f"long {prefix}_{fn.name}_batch({', '.join(args)})"


def batch_doc(fn: Function) -> str:
    """The comment of a batch prototype."""
    return (
        f"/* {fn.name} of n states at once, vectorised across states in blocks of {WIDTH}: the inputs of\n"
        " * state k at in + k * in_stride (the stride is the input's size, or 0 for one input shared by\n"
        " * every state), p shared; outputs of state k at out + k * (output size). The same bits as n\n"
        " * calls of the one-state function. No output may overlap an input. Returns -1, or the first\n"
        " * state whose outputs are not all finite (NaN or inf). */"
    )


class _Levels:
    """Where each statement of a batch runs: ``uniform`` names (of the parameters alone, once per
    batch), the ``level`` of the others and the ``stage`` of each statement (kind, level)."""

    def __init__(self, program: Program) -> None:
        self.uniform: set[str] = set()
        self.level: dict[str, int] = {}
        self.stage: dict[int, tuple[str, int]] = {}
        for k, st in enumerate(program.statements):
            if all(a in self.uniform for a in st.args):
                self.uniform.update(st.targets)  # an output entry: written once into its lanes
                continue
            lv = max((self.level.get(a, 0) for a in st.args), default=0)
            if st.kind in ("call", "sincos"):
                lv += 1
            self.level.update(dict.fromkeys(st.targets, lv))
            self.stage[k] = ("block" if st.kind in ("expr", "out") else st.kind, lv)
        uses: dict[str, set[tuple[str, int]]] = {}
        for k, st in enumerate(program.statements):
            for a in st.args:
                if k in self.stage:
                    uses.setdefault(a, set()).add(self.stage[k])
        self.arrays = set()  # names kept in arrays of WIDTH lanes between loops
        for k, st in enumerate(program.statements):
            if k in self.stage and st.kind != "out":
                for t in st.targets:
                    if st.kind != "expr" or uses.get(t, set()) - {self.stage[k]}:
                        self.arrays.add(t)


def _renamer(fn: Function, levels: _Levels):
    """C text of a statement with every name as one lane ``l`` of a block reads it."""
    inputs = {a.name for a in fn.inputs[:-1]}
    outputs = {o.name for o in fn.outputs}
    sizes = {o.name: o.size for o in fn.outputs}

    def name(m: re.Match) -> str:
        ident, index = m.group(1), m.group(2)
        if index is not None and ident in inputs:
            return f"{ident}_[{index}][l]"
        if index is not None and ident in outputs:
            return f"{ident}_[l * {sizes[ident]} + {index}]"
        if index is None and ident in levels.arrays:
            return f"{ident}[l]"
        return m.group(0)

    return lambda text: _NAME.sub(name, text)


def _level_loops(program: Program, levels: _Levels, lane, sincos_lanes: str, sincos_max: str) -> list[str]:
    """The loops over the lanes of a block, level by level: sincos, the library calls, the rest."""
    stmts, w, out = program.statements, WIDTH, []
    for lv in range(max(levels.level.values(), default=0) + 1):
        at = {kind: [st for k, st in enumerate(stmts) if levels.stage.get(k) == (kind, lv)] for kind in
              ("sincos", "call", "block")}  # fmt: skip
        if at["sincos"]:
            out.append(f"    for (l = 0; l < {w}; l++) {{")
            for st in at["sincos"]:
                s, c = st.targets
                out.append(f"      {sincos_lanes}({lane(st.text)}, &{s}[l], &{c}[l]);")
            out.append(f"    }}\n    for (l = 0; l < {w}; l++) {{ /* beyond the range of {sincos_lanes} */")
            for st in at["sincos"]:
                x, (s, c) = lane(st.text), st.targets
                out.append(f"      if (!(fabs({x}) <= {sincos_max})) {{")
                out.append(f"        {s}[l] = sin({x});\n        {c}[l] = cos({x});\n      }}")
            out.append("    }")
        if at["call"]:
            out.append(f"    for (l = 0; l < {w}; l++) {{")
            out += [f"      {st.targets[0]}[l] = {lane(st.text)};" for st in at["call"]]
            out.append("    }")
        if at["block"]:
            out.append(f"    for (l = 0; l < {w}; l++) {{")
            for st in at["block"]:
                t = st.targets[0]
                if st.kind == "out":
                    out.append(f"      {lane(t)} = {lane(st.text)};")
                elif t in levels.arrays:
                    out.append(f"      {t}[l] = {lane(st.text)};")
                else:
                    out.append(f"      const double {t} = {lane(st.text)};")
            out.append("    }")
    return out


def _block_io(fn: Function, inputs: list) -> tuple[list[str], list[str]]:
    """The transposition of a block's inputs into lanes, and the copy of its outputs, which checks
    them on the way (a NaN or inf has every exponent bit set: adding 1 to the exponent field
    carries into the sign bit; integer operations, so that the loop vectorises)."""
    w, into = WIDTH, []
    if inputs:
        into.append(f"    for (l = 0; l < {w}; l++) {{ /* lanes past n repeat the first state */")
        for a in inputs:
            state = f"(k0 + (l < m ? l : 0)) * {a.name}_stride"
            into.append(f"      const double *{a.name}_k = {a.name} + {state};")
            into.append(f"      for (i = 0; i < {a.size}; i++) {a.name}_[i][l] = {a.name}_k[i];")
        into.append("    }")
    out = ["    carry = 0;"]
    for o in fn.outputs:
        out += [
            f"    for (i = 0; i < m * {o.size}; i++) {{",
            f"      memcpy(&bits, &{o.name}_[i], sizeof bits);",
            f"      {o.name}[k0 * {o.size} + i] = {o.name}_[i];",
            "      carry |= (bits & 0x7ff0000000000000ULL) + 0x0010000000000000ULL;",
            "    }",
        ]
    out.append("    for (l = 0; l < m && (carry >> 63) && bad < 0; l++) /* the first state not finite */")
    out.append(f"      for (i = 0; i < {max(o.size for o in fn.outputs)}; i++)")
    conds = [f"(i < {o.size} && !isfinite({o.name}_[l * {o.size} + i]))" for o in fn.outputs]
    out.append(f"        if ({' || '.join(conds)}) bad = k0 + l;")
    return into, out


def batch_source(prefix: str, program: Program, trig: str = "") -> str:
    """The batch function of ``program`` (``batch_prototype``). For "sincos" statements, ``trig``
    names the emitter's ``<trig>_sincos_lanes`` (vectorisable, for |x| <= ``<TRIG>_SINCOS_MAX``;
    beyond, a lane takes ``sin`` and ``cos`` of the C library, as ``<trig>_sincos_one`` does).

    A block's inputs are arrays by entry (``q_[i][l]``, vector loads), its outputs arrays by lane
    (``M_[l * 36 + j]``: one copy of ``m`` states to the output, which checks them too). Returns
    -1, or the first state whose outputs are not all finite."""
    fn, levels, w, stmts = program.fn, _Levels(program), WIDTH, program.statements
    lane = _renamer(fn, levels)
    used = {a.split("[")[0] for st in stmts for a in st.args}
    inputs = [a for a in fn.inputs[:-1] if a.name in used]
    lines = [f"{prefix.upper()}_CLONES\n{batch_prototype(prefix, fn)} {{"]
    lines += [f"  double {a.name}_[{a.size}][{w}];" for a in inputs]
    lines += [f"  double {o.name}_[{w * o.size}];" for o in fn.outputs]
    lines += [f"  double {t}[{w}];" for st in stmts for t in st.targets if t in levels.arrays]
    lines += ["  long k0, bad = -1;", "  int l, i, m;", "  uint64_t bits, carry;"]
    once = tuple(st for k, st in enumerate(stmts) if k not in levels.stage and st.kind != "out")
    if once:
        lines.append(scalar_body(Program(fn, once), f"{trig}_sincos_one"))
    fixed = [st for k, st in enumerate(stmts) if k not in levels.stage and st.kind == "out"]
    if fixed:  # output entries of the parameters alone: in every lane, once
        lines.append(f"  for (l = 0; l < {w}; l++) {{")
        lines += [f"    {lane(st.targets[0])} = {st.text};" for st in fixed]
        lines.append("  }")
    into, out = _block_io(fn, inputs)
    lines += [f"  for (k0 = 0; k0 < n; k0 += {w}) {{", f"    m = n - k0 < {w} ? (int)(n - k0) : {w};", *into]
    lines += _level_loops(program, levels, lane, f"{trig}_sincos_lanes", f"{trig.upper()}_SINCOS_MAX")
    lines += [*out, "  }", "  return bad;", "}"]
    return "\n".join(lines) + "\n"
