"""Dynamics evaluation: M(q), h(q, v) and both, through six implementations side by side; the
plants' step over one control period, Python RK4 against the generated RK4.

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

Plant step: one control period of each plant (the paper's: 10 RK4 steps of 1 ms, inputs
held) through the Python RK4 over one generated derivative call per stage, as the simulators
integrated before (``wair.sim.scenario.rk4_step`` / ``rk4_first_order``), and through the
generated RK4 of ``models.functions.Rk4Step`` as the simulators call it now (``sim/vlip.py``:
the kernel; ``HromPlant.integrate``), each call timed alone as above; the two give the same bits
(checked first). The C time per period is that of a batch of ``N_SMALL_BATCH`` states.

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
from wair.geometry import rotation_zyx  # noqa: E402
from wair.kernels import _ext  # noqa: E402
from wair.sim.plant import HromPlant  # noqa: E402
from wair.sim.scenario import rk4_first_order, rk4_step  # noqa: E402

N_CALLS = 20_000
N_WARMUP = 2_000
N_STATES = 1_000
N_BATCH = 100_000
N_BATCH_RUNS = 5
N_SMALL_BATCH = 1_000
N_SMALL_RUNS = 200
ROWS = ("mass_matrix", "bias", "M+h")
REFERENCE = "wair sympy"
N_PERIOD_CALLS = {"Python RK4": 3_000, "generated RK4": 20_000}
SUBSTEPS, PLANT_DT = 10, 1e-3  # one control period of the paper's scenario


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


# ----------------------------------------------------------------- vectorised batches, out=

#: The M and h functions of ``ROWS`` by their generated names.
KERNELS = {"mass_matrix": "mass_matrix", "bias": "bias", "M+h": "mass_matrix_and_bias"}
BATCH_RUNS = {N_SMALL_BATCH: 1000, N_BATCH: 50}
ROUND = 10


def batch_paths(row: str, emitter: str, q: np.ndarray, v: np.ndarray, p: np.ndarray) -> dict:
    """The three batch paths of one function on (q, v): vectorised into reused buffers, vectorised
    into fresh ones, and the loop of one-state kernels (the batch before vectorisation)."""
    name = KERNELS[row]
    vec, loop = _ext.kernel(name, emitter), _ext.kernel(name, emitter, name, False)
    args = (q, p) if row == "mass_matrix" else (q, v, p)
    out = vec(*args)
    pairs = zip(*(r if isinstance(r, tuple) else (r,) for r in (out, loop(*args))), strict=True)
    if not all(np.array_equal(a, b) for a, b in pairs):
        raise AssertionError(f"{row} ({emitter}): the vectorised batch differs from the loop")
    return {
        "vectorised, out=": lambda: vec(*args, out=out),
        "vectorised, fresh output": lambda: vec(*args),
        "loop of one-state calls (before)": lambda: loop(*args),
    }


def batch_table(q: np.ndarray, v: np.ndarray, p: np.ndarray) -> list[str]:
    """Per function, emitter and batch size: ns/state (median and p99 of the runs), states/s and the
    ratio to the loop. The paths take turns by rounds of ``ROUND`` runs (the machine is shared:
    noise hits all; a round keeps a path's own buffers in cache, as a caller's loop would)."""
    lines = [
        "| function | emitter | N | path | median ns/state | p99 ns/state | states/s | ratio to the loop |",
        "| --- | --- | ---: | --- | ---: | ---: | ---: | ---: |",
    ]
    for row in ROWS:
        for emitter in ("sympy", "casadi"):
            for n, runs in BATCH_RUNS.items():
                paths = batch_paths(row, emitter, q[:n], v[:n], p)
                ns: dict[str, list[float]] = {path: [] for path in paths}
                for _ in range(runs // ROUND):
                    for path, fn in paths.items():
                        fn()  # the round's warm-up
                        for _ in range(ROUND):
                            t0 = time.perf_counter_ns()
                            fn()
                            ns[path].append((time.perf_counter_ns() - t0) / n)
                ref = np.median(ns["loop of one-state calls (before)"])
                for path, t in ns.items():
                    med, p99 = np.median(t), np.percentile(t, 99)
                    cells = f"{med:.1f} | {p99:.1f} | {1e9 / med:.3g} | {med / ref:.2f}"
                    lines.append(f"| {row} | {emitter} | {n} | {path} | {cells} |")
    return lines


def one_state_out_table(q_one: np.ndarray, v_one: np.ndarray, overhead: float) -> list[str]:
    """The one-state API calls of ``wair.Hrom`` (SymPy) with fresh results and with ``out=``; and M+h
    by its kernel (``Hrom.kernel``: the same checks and bits, without the method's Python frame)."""
    h = wair.Hrom()
    m, b = np.empty((6, 6)), np.empty(6)
    kernel, p = h.kernel("mass_matrix_and_bias"), h.parameter_vector
    calls = {
        "mass_matrix": (lambda q, v: h.mass_matrix(q), lambda q, v: h.mass_matrix(q, out=m)),
        "bias": (lambda q, v: h.bias(q, v), lambda q, v: h.bias(q, v, out=b)),
        "M+h": (
            lambda q, v: h.mass_matrix_and_bias(q, v),
            lambda q, v: h.mass_matrix_and_bias(q, v, out=(m, b)),
        ),
        "M+h, its kernel itself (`Hrom.kernel`)": (
            lambda q, v: kernel(q, v, p),
            lambda q, v: kernel(q, v, p, out=(m, b)),
        ),
    }
    inputs = list(zip(q_one, v_one, strict=True))
    lines = [
        "| function | fresh median ns | fresh p99 ns | out= median ns | out= p99 ns |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    for row, (fresh, into) in calls.items():
        cells = []
        for fn in (fresh, into):
            ns = time_calls(fn, inputs) - overhead
            cells += [f"{np.median(ns):.0f}", f"{np.percentile(ns, 99):.0f}"]
        lines.append(f"| {row} | " + " | ".join(cells) + " |")
    return lines


# ------------------------------------------------------------------------------ plant step


def python_vlip_period(p: np.ndarray):
    """The VLIP loop's plant before: RK4 on floats, one generated eq. 12 call per stage."""
    f, state, u, cop = (
        _ext.kernel("vlip_com_accel", "sympy"),
        np.empty(2),
        np.array([8.0, 60.0]),
        np.array([0.1]),
    )

    def accel(x: float, xdot: float) -> float:
        state[0], state[1] = x, xdot
        return f(state, u, cop, p).item()

    return lambda x: rk4_step(accel, x[0], x[1], PLANT_DT, SUBSTEPS)


def generated_vlip_period(p: np.ndarray):
    """The VLIP loop's plant now: one call of the generated RK4."""
    step, u, cop = _ext.kernel("vlip_com_accel_rk4", "sympy"), np.array([8.0, 60.0]), np.array([0.1])
    h, n, state = np.array([PLANT_DT]), np.array([float(SUBSTEPS)]), np.empty(2)

    def period(x):
        state[0], state[1] = x
        return step(state, u, cop, h, n, p).tolist()

    return period, lambda xs: step(xs, u, cop, h, n, p)


def python_hrom_period(plant: HromPlant, frame: str, thrust, lam, feet):
    """``HromPlant.integrate`` before (stance FR, HL, no push): RK4 in Python and NumPy around one
    generated derivative call per stage."""
    model, par = plant.model, plant.model.parameter_vector
    if frame == "fan":
        xdot, u, footholds = (
            model.kernel("foothold_state_derivative"),
            np.concatenate([lam, thrust]),
            feet.ravel(),
        )
        return lambda x: rk4_first_order(
            lambda s: xdot(s, u, footholds, par), np.array(x), PLANT_DT, SUBSTEPS
        )
    fdyn = model.kernel("foothold_dynamics")

    def period(x):
        footholds, rot = np.array(feet, dtype=float).reshape(4, 3), plant.chart_rotation(x)
        for i in (1, 2):
            footholds[i] = x[:3] + rot @ (
                np.array(model.params.hip_offsets[i]) - [0.0, 0.0, plant.params.vlip_height]
            )
        footholds = footholds.ravel()
        accel = lambda q, v: fdyn(q, v, thrust, footholds, lam, par)  # noqa: E731
        q, v = rk4_step(accel, np.array(x[:6]), np.array(x[6:]), PLANT_DT, SUBSTEPS)
        return np.concatenate([q, v])

    return period


def time_period(fn, states: list, n_calls: int) -> np.ndarray:
    """us per call of ``fn(state)``, each timed alone, cycling through ``states``, after warm-up."""
    clock, n = time.perf_counter_ns, len(states)
    for k in range(min(n_calls, 500)):
        fn(states[k % n])
    out = np.empty(n_calls)
    for k in range(n_calls):
        x = states[k % n]
        t0 = clock()
        fn(x)
        out[k] = clock() - t0
    return out / 1e3


def generated_hrom_period(plant: HromPlant, frame: str, thrust, lam, feet):
    """``HromPlant.integrate`` now (stance FR, HL, no push), and its kernel on a batch of states."""
    kernel, par = (plant._fan_step if frame == "fan" else plant._world_step), plant.model.parameter_vector
    held = (np.concatenate([lam, thrust]), feet.ravel()) if frame == "fan" else (thrust, feet.ravel(), lam)
    rk4 = (np.full(3, -0.0), np.array([PLANT_DT]), np.array([float(SUBSTEPS)]), par)

    def period(x):
        return plant.integrate(x, thrust, lam, feet, (0, 3), PLANT_DT, SUBSTEPS, frame)

    return period, lambda xs: kernel(xs, *held, *rk4)


def plant_step_row(name: str, paths: tuple, states: list, overhead_ns: float) -> list[str]:
    """Rows of one plant: the Python RK4, the generated RK4 and the C alone, after checking that
    the two give the same bits."""
    old, new, batch = paths
    for x in states[:20]:  # a wrong benchmark is worse than none
        if not np.array_equal(np.ravel(old(x)), np.ravel(new(x))):
            raise AssertionError(f"{name}: the generated RK4 differs from the Python RK4")
    times = {path: time_period(fn, states, N_PERIOD_CALLS[path]) - overhead_ns / 1e3 for path, fn in
             (("Python RK4", old), ("generated RK4", new))}  # fmt: skip
    xs = np.array(states[:N_SMALL_BATCH])
    c_us = time_batch(lambda a, _: batch(a), xs, None, N_SMALL_RUNS) / len(xs) * 1e6
    ref = np.median(times["Python RK4"])
    lines = []
    for path, us in times.items():
        med = np.median(us)
        lines.append(f"| {name} | {path} | {med:.2f} | {np.percentile(us, 99):.2f} | {med / ref:.3f} |")
    lines.append(
        f"| {name} | generated RK4, C alone (batch of {len(xs)}) | {c_us:.2f} | | {c_us / ref:.3f} |"
    )
    return lines


def plant_step_table(params: wair.HuskyParams, rng: np.random.Generator) -> list[str]:
    """The plant step section's table: per plant, the two paths and the C time per period."""
    p = params.vector()
    slope = np.radians(40.0)
    plant, r_ws = HromPlant(params, slope), rotation_zyx([0.0, -slope, 0.0])
    feet = (r_ws @ (params.hip_offsets - [0, 0, params.vlip_height]).T).T
    lam = np.zeros(12)
    lam[[0, 1, 2, 9, 10, 11]] = [3.0, 0.0, 25.0, 3.0, 0.0, 25.0]
    thrust = np.tile([0.0, 0.0, 6.0], 4)
    vlip_states = [rng.normal(0, [0.5, 0.3]) for _ in range(N_STATES)]
    hrom_states = [
        plant.state(
            r_ws @ [0, 0, 0.4], r_ws @ rotation_zyx(rng.normal(0, 0.05, 3)), *rng.normal(0, 0.2, (2, 3))
        )
        for _ in range(N_STATES)
    ]
    overhead = float(np.median(time_period(lambda x: None, [None], N_CALLS))) * 1e3
    lines = [
        "| plant | path | median us/period | p99 us/period | median ratio to the Python RK4 |",
        "| --- | --- | ---: | ---: | ---: |",
        *plant_step_row("VLIP", (python_vlip_period(p), *generated_vlip_period(p)), vlip_states, overhead),
    ]
    for frame in ("fan", "world"):
        paths = (
            python_hrom_period(plant, frame, thrust, lam, feet),
            *generated_hrom_period(plant, frame, thrust, lam, feet),
        )
        lines += plant_step_row(f"HROM, {frame} frame", paths, hrom_states, overhead)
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
    plant_lines = plant_step_table(params, rng)
    batch_lines = batch_table(q_batch, v_batch, p)

    overhead = np.median(time_calls(lambda a, b: None, [(q_one[0], v_one[0])]))
    out_lines = one_state_out_table(q_one, v_one, overhead)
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
        "C time per state of the wair batches (vectorised across states, next section), derived from "
        "the batch throughput as 1e9 / (states/s), in ns/state: from the N = "
        f"{N_BATCH} batches above (this includes writing fresh output memory, page faults and all), "
        f"and from cache-resident batches of {N_SMALL_BATCH} states (median of {N_SMALL_RUNS} calls), "
        "the closest to the kernel alone; both with the extension's checks of inputs and results.",
        "",
        *kernel_table(results, impls, q_batch, v_batch),
        "",
        "Notes: one-state wair calls are dominated by the Python/extension boundary (argument checks "
        "and array allocation: a NumPy array costs ~150 ns on this machine), not by the kernel. "
        "`sympy.lambdify` one-state calls use the `math` "
        "module on Python floats, its batch the `numpy` module. CasADi Function calls include the "
        "NumPy <-> DM conversion and are evaluated by CasADi's SX virtual machine (interpreted, "
        "not compiled C). Pinocchio times exclude symmetrising crba's upper triangle and "
        "the permutation of the inputs to its [yaw, pitch, roll] order. Other processes on the "
        "machine add noise, mostly to the p99 column.",
        "",
        "## Vectorised batches and out=",
        "",
        "The batches of M, h and both run vectorised across states (`codegen/program.py`: blocks of 16 "
        "states in arrays of lanes, sin and cos by the vectorisable `wair_sympy_sincos` for SymPy, the C "
        "library's, lane by lane, for CasADi; the same bits as the one-state kernel, checked first). "
        f"Each path timed alone per call, the three paths taking turns by rounds of {ROUND} runs (after one "
        f"of warm-up), {BATCH_RUNS[N_SMALL_BATCH]} runs at N = {N_SMALL_BATCH} (cache-resident), "
        f"{BATCH_RUNS[N_BATCH]} at N = {N_BATCH} (336 B of output a state for M+h: 34 MB, written "
        "to memory); the output checks of the extension (finite inputs and results) included. The "
        "loop of one-state calls is the batch before vectorisation, with today's one-state kernels.",
        "",
        *batch_lines,
        "",
        "One state through the API (`wair.Hrom`, SymPy), fresh result against `out=` (reused "
        "buffers), timed as in the first table (empty-call overhead subtracted):",
        "",
        *out_lines,
        "",
        "## Plant step",
        "",
        f"One control period of each plant, {SUBSTEPS} RK4 steps of {PLANT_DT * 1e3:g} ms with the inputs "
        "held (the paper's), timed alone per call as above (empty-call overhead subtracted), over "
        f"{N_STATES} random states: the Python RK4 over one generated derivative call per stage (how "
        "the simulators integrated before) against the generated RK4 (`vlip_com_accel_rk4` called as "
        "`sim/vlip.py` does; `HromPlant.integrate`, on a 40 deg slope, stance FR and HL, fan thrusts or "
        "world thruster forces, no push). The two give the same bits (checked on 20 states first). "
        f"C alone: a batch of {N_SMALL_BATCH} states in one kernel call, per state (median of "
        f"{N_SMALL_RUNS} calls).",
        "",
        *plant_lines,
        "",
        f"Setup (symbolic model, lambdify, CasADi SX) {setup_s:.1f} s; whole run "
        f"{time.perf_counter() - t_start:.0f} s.",
    ]
    write_result("dynamics.md", "\n".join(lines))


if __name__ == "__main__":
    main()
