"""Dynamics evaluation: M(q), h(q, v) and both, through six implementations side by side.

Implementations: the generated C through ``wair.Hrom`` (SymPy and CasADi emitters), the NumPy
reference ``wair.numeric``, ``sympy.lambdify`` of the same symbolic M and h
(``models.hrom.HromEquations``, parameters substituted by the default numbers), a CasADi
``Function`` built from the same symbolic model (``codegen.casadi_emitter._casadi_function``), and
Pinocchio's ``crba`` + ``nonLinearEffects`` on a translation + spherical-ZYX free body.

Two measurements per (function, implementation):

- one-state calls from Python: 20000 calls, each timed by itself with
  ``time.perf_counter_ns`` after 2000 warm-up calls, cycling through 1000 random states; the
  cost of an empty timed call (timer + the lambda wrapper, measured the same way) is subtracted.
  Median and 99th percentile.
- batch throughput: N = 100000 states in one call (median of 3 runs) where the
  implementation has a batch API (wair: a C loop; numeric and lambdify: vectorised NumPy;
  CasADi: ``Function.map(N, "serial")``, NumPy <-> DM conversion included); Pinocchio has
  none, so its batch is a Python loop of one-state calls.

The bare C kernel time is derived from the wair batch throughput: 1e9 / (states/s) ns per
state, which is the kernel plus the extension's per-state pointer arithmetic (negligible). It
is taken twice: from the N = 100000 batches above (this includes writing 336 B of fresh output
memory per state, page faults and all), and from cache-resident batches of 1000 states (median
of 200 calls), which is the closest to the kernel alone.

Run from the repository root (``make bench``) or anywhere: the root is put on ``sys.path``.
Writes ``benchmarks/results/dynamics.md``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import casadi as cs
import numpy as np
import pinocchio as pin
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from _report import machine, write_result  # noqa: E402

import wair  # noqa: E402
from codegen.casadi_emitter import _casadi_function  # noqa: E402
from models.functions import all_functions  # noqa: E402
from models.hrom import HromEquations  # noqa: E402
from models.parameters import Params  # noqa: E402
from wair.dynamics.numeric import NumericHrom  # noqa: E402

N_CALLS = 20_000
N_WARMUP = 2_000
N_STATES = 1_000
N_BATCH = 100_000
N_BATCH_RUNS = 5
N_SMALL_BATCH = 1_000
N_SMALL_RUNS = 200
ROWS = ("mass_matrix", "bias", "M+h")
REFERENCE = "wair sympy"


def random_states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    q = np.column_stack(
        [
            rng.uniform(-2, 2, (n, 3)),
            rng.uniform(-np.pi, np.pi, n),
            rng.uniform(-1.4, 1.4, n),
            rng.uniform(-3, 3, n),
        ]
    )
    v = np.column_stack([rng.normal(0, 1, (n, 3)), rng.normal(0, 2, (n, 3))])
    return q, v


# --------------------------------------------------------------------- the implementations


# Each implementation: {"one": {row: f(q, v)}, "batch": {row: f(Q, V)}, "args": prepare(q, v)}.
# Every f is a Python function of (q, v), so that each timed call has the same wrapper, whose
# cost is measured with an empty one and subtracted.


def hrom_impl(h: wair.Hrom | NumericHrom) -> dict:
    one = {
        "mass_matrix": lambda q, v: h.mass_matrix(q),
        "bias": lambda q, v: h.bias(q, v),
        "M+h": lambda q, v: h.mass_matrix_and_bias(q, v),
    }
    return {"one": one, "batch": one, "args": lambda q, v: (q, v)}


def lambdify_impl(model: HromEquations, values: dict) -> dict:
    """lambdify with CSE of the entries of M and h, the parameters replaced by numbers.

    One state: the "math" module on Python floats (the fast path for scalars), result turned
    into NumPy arrays. Batch: the "numpy" module on the columns of the batch; entries that are
    constants are broadcast to the batch.
    """
    m_exprs = [e.xreplace(values) for e in model.mass_matrix]
    h_exprs = [e.xreplace(values) for e in model.bias]
    symbols = list(model.q) + list(model.v)

    def make(exprs: list, module: str):
        return sp.lambdify(symbols, exprs, modules=module, cse=True)

    scalar = {
        "mass_matrix": make(m_exprs, "math"),
        "bias": make(h_exprs, "math"),
        "M+h": make(m_exprs + h_exprs, "math"),
    }
    vector = {
        "mass_matrix": make(m_exprs, "numpy"),
        "bias": make(h_exprs, "numpy"),
        "M+h": make(m_exprs + h_exprs, "numpy"),
    }

    def shape(row: str, flat, n: int | None):
        if n is not None:
            flat = np.stack([np.broadcast_to(np.asarray(e, dtype=float), (n,)) for e in flat], axis=1)
        else:
            flat = np.array(flat, dtype=float)
        if row == "mass_matrix":
            return flat.reshape(*flat.shape[:-1], 6, 6)
        if row == "bias":
            return flat
        return flat[..., :36].reshape(*flat.shape[:-1], 6, 6), flat[..., 36:]

    def one_fn(row: str):
        f = scalar[row]
        return lambda q, v: shape(row, f(*q, *v), None)

    def batch_fn(row: str):
        f = vector[row]
        return lambda q, v: shape(row, f(*q.T, *v.T), q.shape[0])

    return {
        "one": {row: one_fn(row) for row in ROWS},
        "batch": {row: batch_fn(row) for row in ROWS},
        "args": lambda q, v: ([float(x) for x in q], [float(x) for x in v]),
        "batch_args": lambda q, v: (q, v),
    }


def casadi_function_impl(p: np.ndarray) -> dict:
    """CasADi SX Functions of the same expressions, called from Python (DM in and out)."""
    fns = {f.name: f for f in all_functions()}
    cf = {
        "mass_matrix": _casadi_function(fns["mass_matrix"]),
        "bias": _casadi_function(fns["bias"]),
        "M+h": _casadi_function(fns["mass_matrix_and_bias"]),
    }
    p_dm = cs.DM(p)
    one_fns = {
        "mass_matrix": lambda q, v: np.array(cf["mass_matrix"](q, p_dm)).reshape(6, 6),
        "bias": lambda q, v: np.array(cf["bias"](q, v, p_dm)).ravel(),
        "M+h": lambda q, v: tuple(np.array(o) for o in cf["M+h"](q, v, p_dm)),  # M flat, row-major
    }
    maps = {row: f.map(N_BATCH, "serial") for row, f in cf.items()}

    def batch(row: str):
        f = maps[row]

        def run(q, v):
            n = q.shape[0]
            q_dm, v_dm = cs.DM(q.T), cs.DM(v.T)
            if row == "mass_matrix":
                return np.array(f(q_dm, p_dm)).T.reshape(n, 6, 6)
            if row == "bias":
                return np.array(f(q_dm, v_dm, p_dm)).T
            m, h = f(q_dm, v_dm, p_dm)
            return np.array(m).T.reshape(n, 6, 6), np.array(h).T

        return run

    return {
        "one": one_fns,
        "batch": {row: batch(row) for row in ROWS},
        "args": lambda q, v: (q, v),
    }


def pinocchio_impl(params: wair.HuskyParams) -> dict:
    """Free body: translation joint then SphericalZYX ([yaw, pitch, roll], velocity = their
    rates); inputs are permuted to Pinocchio's order beforehand (not timed). crba fills the
    upper triangle only; the timing does not include symmetrising it. Both return references
    into Pinocchio's Data (no copies)."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelTranslation(), pin.SE3.Identity(), "translation")
    j = model.addJoint(j, pin.JointModelSphericalZYX(), pin.SE3.Identity(), "rotation")
    model.appendBodyToJoint(j, pin.Inertia(params.mass, np.zeros(3), params.inertia), pin.SE3.Identity())
    model.gravity.linear = np.array([0.0, 0.0, -params.gravity])
    data = model.createData()
    order = [0, 1, 2, 5, 4, 3]
    one = {
        "mass_matrix": lambda q, v: pin.crba(model, data, q),
        "bias": lambda q, v: pin.nonLinearEffects(model, data, q, v),
        "M+h": lambda q, v: (pin.crba(model, data, q), pin.nonLinearEffects(model, data, q, v)),
    }

    def loop(row: str):
        f = one[row]

        def run(q, v):
            return [f(qk, vk) for qk, vk in zip(q, v, strict=True)]

        return run

    permute = lambda q, v: (np.ascontiguousarray(q[..., order]), np.ascontiguousarray(v[..., order]))  # noqa: E731
    return {"one": one, "batch": {row: loop(row) for row in ROWS}, "args": permute, "batch_args": permute}


# ------------------------------------------------------------------------------- measuring


def time_calls(fn, inputs: list, n_calls: int = N_CALLS) -> np.ndarray:
    """ns per call, each call timed by itself, cycling through ``inputs`` (pairs of args)."""
    clock = time.perf_counter_ns
    n = len(inputs)
    for k in range(N_WARMUP):
        fn(*inputs[k % n])
    out = np.empty(n_calls)
    for k in range(n_calls):
        a, b = inputs[k % n]
        t0 = clock()
        fn(a, b)
        out[k] = clock() - t0
    return out


def time_batch(fn, q: np.ndarray, v: np.ndarray, n_runs: int = N_BATCH_RUNS) -> float:
    """Median wall time (s) of ``n_runs`` calls on the whole batch (the median absorbs the
    first, cold, run)."""
    runs = []
    for _ in range(n_runs):
        t0 = time.perf_counter()
        fn(q, v)
        runs.append(time.perf_counter() - t0)
    return float(np.median(runs))


def check_agreement(impls: dict, q: np.ndarray, v: np.ndarray) -> None:
    """Every implementation computes the same M+h (a wrong benchmark is worse than none)."""
    ref_m, ref_h = impls[REFERENCE]["one"]["M+h"](q, v)
    perm = np.eye(6)[[0, 1, 2, 5, 4, 3]]
    for name, impl in impls.items():
        m, h = impl["one"]["M+h"](*impl["args"](q, v))
        m, h = np.asarray(m).reshape(6, 6), np.asarray(h).ravel()
        if name == "Pinocchio":
            m = np.triu(m) + np.triu(m, 1).T
            m, h = perm.T @ m @ perm, perm.T @ h
        for out, ref in ((m, ref_m), (h, ref_h)):
            if not np.allclose(out, ref, rtol=1e-10, atol=1e-10):
                raise AssertionError(f"{name} disagrees with {REFERENCE}")


def main_table(results: dict, names: list) -> list[str]:
    lines = [
        "| function | implementation | median ns/call | p99 ns/call | median ratio "
        "| batch ns/state | batch states/s | batch ratio |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for row in ROWS:
        ref = results[row, REFERENCE]
        for name in names:
            r = results[row, name]
            one = f"{r['median']:,.0f} | {r['p99']:,.0f} | {r['median'] / ref['median']:.2f}"
            batch = (
                f"{r['batch_ns']:,.1f} | {1e9 / r['batch_ns']:,.3g} | {r['batch_ns'] / ref['batch_ns']:.2f}"
            )
            lines.append(f"| {row} | {name} | {one} | {batch} |")
    return lines


def kernel_table(results: dict, impls: dict, q: np.ndarray, v: np.ndarray) -> list[str]:
    """ns/state of the wair C kernels from N = N_BATCH and from cache-resident small batches."""
    lines = [
        f"| function | SymPy C, N = {N_BATCH} | SymPy C, N = {N_SMALL_BATCH} "
        f"| CasADi C, N = {N_BATCH} | CasADi C, N = {N_SMALL_BATCH} |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for row in ROWS:
        cells = []
        for name in ("wair sympy", "wair casadi"):
            fn = impls[name]["batch"][row]
            small = time_batch(fn, q[:N_SMALL_BATCH], v[:N_SMALL_BATCH], N_SMALL_RUNS) / N_SMALL_BATCH
            cells += [f"{results[row, name]['batch_ns']:.0f}", f"{small * 1e9:.0f}"]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    t_start = time.perf_counter()
    rng = np.random.default_rng(0)
    q_one, v_one = random_states(rng, N_STATES)
    q_batch, v_batch = random_states(rng, N_BATCH)
    params = wair.HuskyParams()
    p = params.vector()

    t0 = time.perf_counter()
    symbolic = HromEquations(Params())
    values = dict(zip(symbolic.P.vector, p.tolist(), strict=True))
    impls = {
        "wair sympy": hrom_impl(wair.Hrom(params, "sympy")),
        "wair casadi": hrom_impl(wair.Hrom(params, "casadi")),
        "wair.numeric": hrom_impl(NumericHrom(params)),
        "sympy.lambdify": lambdify_impl(symbolic, values),
        "CasADi Function": casadi_function_impl(p),
        "Pinocchio": pinocchio_impl(params),
    }
    setup_s = time.perf_counter() - t0
    check_agreement(impls, q_one[0], v_one[0])

    overhead = np.median(time_calls(lambda a, b: None, [(q_one[0], v_one[0])]))
    results: dict[tuple[str, str], dict] = {}
    for name, impl in impls.items():
        inputs = [impl["args"](q, v) for q, v in zip(q_one, v_one, strict=True)]
        qb, vb = impl.get("batch_args", impl["args"])(q_batch, v_batch)
        for row in ROWS:
            ns = time_calls(impl["one"][row], inputs) - overhead
            batch_s = time_batch(impl["batch"][row], qb, vb)
            results[row, name] = {
                "median": float(np.median(ns)),
                "p99": float(np.percentile(ns, 99)),
                "batch_ns": batch_s / N_BATCH * 1e9,
            }

    lines = [
        "# Dynamics evaluation: M(q), h(q, v), both",
        "",
        f"Machine: {machine(np, sp, cs, pin)}.",
        "",
        f"One state: {N_CALLS} calls from Python, each timed alone with `time.perf_counter_ns` after "
        f"{N_WARMUP} warm-up calls, over {N_STATES} random states (|pitch| < 1.4); the empty-call "
        f"overhead ({overhead:.0f} ns) is subtracted. Batch: N = {N_BATCH} states in one call, median "
        f"of {N_BATCH_RUNS} runs (Pinocchio: a Python loop, it has no batch API). Ratios are the time "
        f"(per call, or per state in a batch) over that of `{REFERENCE}`; above 1 is slower.",
        "",
        *main_table(results, list(impls)),
        "",
        "Bare C kernel time, derived from the batch throughput as 1e9 / (states/s), in ns/state (the C "
        f"loop of the extension adds only pointer arithmetic per state): from the N = {N_BATCH} batches "
        "above (this includes writing fresh output memory, page faults and all), and from "
        f"cache-resident batches of {N_SMALL_BATCH} states (median of {N_SMALL_RUNS} calls), the "
        "closest to the kernel alone.",
        "",
        *kernel_table(results, impls, q_batch, v_batch),
        "",
        "Notes: one-state wair calls are dominated by the Python/extension boundary (argument checks "
        "and array allocation), not by the kernel. `sympy.lambdify` one-state calls use the `math` "
        "module on Python floats, its batch the `numpy` module. CasADi Function calls include the "
        "NumPy <-> DM conversion and are evaluated by CasADi's SX virtual machine (interpreted, "
        "not compiled C). Pinocchio times exclude symmetrising crba's upper triangle and "
        "the permutation of the inputs to its [yaw, pitch, roll] order. Other processes on the "
        "machine add noise, mostly to the p99 column.",
        "",
        f"Setup (symbolic model, lambdify, CasADi SX) {setup_s:.1f} s; whole run "
        f"{time.perf_counter() - t_start:.0f} s.",
    ]
    write_result("dynamics.md", "\n".join(lines))


if __name__ == "__main__":
    main()
