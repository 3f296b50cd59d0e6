"""The HROM's linearisation (A, B, c of x = [q, v], u = [foot forces, fan thrusts]): five ways.

Side by side, one run, one machine:

- ``wair.Hrom.linearise``, SymPy and CasADi emitters (the generated ``foothold_linearise``);
- Pinocchio's analytical ``computeABADerivatives`` with the foot and fan forces as ``fext``, on
  the same body (translation + quaternion spherical joint: see tests/test_hrom_linearisation.py
  for why not SphericalZYX). It gives ddq/dq, ddq/dv and M^-1 in Pinocchio's coordinates; the
  chain rule to (A, B) in this model's (untimed here) costs more NumPy than the call itself;
- a CasADi ``Function`` of the jacobian of the same model (``foothold_state_derivative`` turned
  into SX by the casadi emitter's converter, ``casadi.jacobian`` with respect to [x, u], and f),
  called from Python: NumPy -> DM -> CasADi's SX virtual machine -> DM -> NumPy;
- central differences of the generated ``foothold_dynamics`` (the plant's function): the 72
  perturbed points in one batched call, the fan thrusts rotated to the world by one batched
  ``fan_rotations`` call.

One-point calls from Python, each timed alone with ``time.perf_counter_ns`` after warm-up calls,
cycling through 1000 random points (|pitch| < 1.2, footholds of leg states within the joint
limits); the empty-call overhead is subtracted. Before timing, every implementation is checked
against ``wair sympy`` (a wrong benchmark is worse than none). Then the bare C kernel (from
cache-resident batches) and the code generation: time to derive and emit the linearisation, and
the C's ns per call, for the implicit differentiation ``make codegen`` uses and for SymPy's
``.jacobian`` of the whole unrolled forward dynamics.

Run from the repository root (``make bench``) or anywhere. Writes ``benchmarks/results/linearise.md``.
"""

from __future__ import annotations

import multiprocessing
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import casadi as cs
import numpy as np
import pinocchio as pin
import sympy as sp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from _report import C_CLOCK, machine, write_result  # noqa: E402
from test_hrom import pinocchio_model  # noqa: E402
from test_hrom_linearisation import local_wrench, pinocchio_linearisation, random_points  # noqa: E402

import wair  # noqa: E402
from codegen import sympy_emitter  # noqa: E402
from codegen.casadi_emitter import _casadi_function  # noqa: E402
from models.fans import FanEquations  # noqa: E402
from models.functions import Function, _arg, _out, all_functions  # noqa: E402
from models.hrom import HromEquations  # noqa: E402
from models.linearisation import HromLinearisation  # noqa: E402
from models.parameters import Params  # noqa: E402
from wair.geometry import euler_rate_matrix, rotation_zyx  # noqa: E402

N_POINTS = 1_000
N_CALLS = {"fast": 20_000, "slow": 2_000}
N_WARMUP = 500
N_SMALL_BATCH, N_SMALL_RUNS = 1_000, 100
REFERENCE = "wair sympy"


# --------------------------------------------------------------------- the implementations
# Each: (prepare(x, u, feet) -> args, call(*args) -> (A, B) or what the library gives, "fast"|"slow").


def wair_impl(hrom: wair.Hrom) -> tuple:
    return (lambda x, u, feet: (x, u, feet)), hrom.linearise, "fast"


def pinocchio_impl(params: wair.HuskyParams) -> tuple:
    model = pinocchio_model(params, rotation="quaternion")
    data = model.createData()
    tau = np.zeros(6)

    def prepare(x, u, feet):
        q, v = x[0:6], x[6:12]
        rot = rotation_zyx(q[3:6])
        w = local_wrench(params, q, u[0:12], u[12:24], feet)
        fext = pin.StdVec_Force()
        fext.extend([pin.Force.Zero(), pin.Force.Zero(), pin.Force(w[0:3], w[3:6])])
        v_pin = np.concatenate([v[0:3], euler_rate_matrix(q[3:6]) @ v[3:6]])
        return np.concatenate([q[0:3], pin.Quaternion(rot).coeffs()]), v_pin, fext

    return prepare, (lambda q, v, fext: pin.computeABADerivatives(model, data, q, v, tau, fext)), "fast"


def casadi_impl(p: np.ndarray) -> tuple:
    fn = next(f for f in all_functions() if f.name == "foothold_state_derivative")
    f = _casadi_function(fn)
    x, u, feet, par = (cs.SX.sym(n, a.size) for n, a in zip("xufp", fn.inputs, strict=True))
    xdot = f(x, u, feet, par)
    jac = cs.Function("linearisation", [x, u, feet, par], [cs.jacobian(xdot, cs.vertcat(x, u)), xdot])
    p_dm = cs.DM(p)

    def call(x, u, feet):
        j, _ = jac(x, u, feet, p_dm)
        j = np.array(j)
        return j[:, :12], j[:, 12:]

    return (lambda x, u, feet: (x, u, feet)), call, "slow"


def central_difference_impl(hrom: wair.Hrom, step: float = 1e-6) -> tuple:
    fdyn, rot, p = hrom.kernel("foothold_dynamics"), hrom.kernel("fan_rotations"), hrom.parameter_vector
    moves = np.concatenate([np.eye(36), -np.eye(36)]) * step

    def call(x, u, feet):
        z = np.concatenate([x, u]) + moves  # (72, 36)
        q, t = z[:, 0:6], z[:, 24:36].reshape(72, 4, 3)
        f_t = np.einsum("nkij,nkj->nki", rot(q, p), t).reshape(72, 12)
        vdot = fdyn(q, z[:, 6:12], f_t, feet, z[:, 12:24], p)
        jac = (vdot[:36] - vdot[36:]).T / (2 * step)  # (6, 36): the dynamics rows
        return jac[:, :12], jac[:, 12:]

    return (lambda x, u, feet: (x, u, feet)), call, "fast"


# ------------------------------------------------------------------------------- measuring


def time_calls(fn, inputs: list, n_calls: int) -> np.ndarray:
    """ns per call, each call timed by itself, cycling through ``inputs`` (tuples of args)."""
    clock, n = time.perf_counter_ns, len(inputs)
    for k in range(N_WARMUP):
        fn(*inputs[k % n])
    out = np.empty(n_calls)
    for k in range(n_calls):
        args = inputs[k % n]
        t0 = clock()
        fn(*args)
        out[k] = clock() - t0
    return out


def check_agreement(impls: dict, params: wair.HuskyParams, x, u, feet) -> dict[str, float]:
    """max |A_dyn - A_ref|, |B_dyn - B_ref| relative to max(1, |ref|) of each implementation at one
    point; Pinocchio's through the chain rule of tests/test_hrom_linearisation.py."""
    a, b, _ = impls[REFERENCE][1](x, u, feet)
    ref = np.hstack([a[6:], b[6:]])
    scale = max(1.0, np.abs(ref).max())
    errors = {}
    for name, (prepare, call, _) in impls.items():
        if name.startswith("Pinocchio"):
            model = pinocchio_model(params, rotation="quaternion")
            d_x, d_u, _ = pinocchio_linearisation(params, model, model.createData(), x, u, feet)
            got = np.hstack([d_x, d_u])
        else:
            out = call(*prepare(x, u, feet))
            got = np.hstack([out[0][-6:], out[1][-6:]])
        errors[name] = float(np.abs(got - ref).max() / scale)
        if errors[name] > 1e-5:
            raise AssertionError(f"{name} disagrees with {REFERENCE}: {errors[name]:.3g}")
    return errors


def kernel_ns(hrom: wair.Hrom, points: dict) -> float:
    """ns/state of the bare C kernel: cache-resident batches of N_SMALL_BATCH points, median."""
    k, p = hrom.kernel("foothold_linearise"), hrom.parameter_vector
    args = [points[n][:N_SMALL_BATCH] for n in ("x", "u", "feet")]
    runs = []
    for _ in range(N_SMALL_RUNS):
        t0 = time.perf_counter_ns()
        k(*args, p)
        runs.append(time.perf_counter_ns() - t0)
    return float(np.median(runs)) / N_SMALL_BATCH


HARNESS = (
    C_CLOCK
    + r"""int main(void) {
  double x[12] = {0.1, -0.2, 0.4, 0.3, -0.6, 0.2, 0.3, 0.1, -0.2, 1.0, -0.5, 0.7};
  double u[24], feet[12], p[] = {PARAMS}, A[144], B[288], c[12], sink = 0.0;
  for (int i = 0; i < 24; i++) u[i] = 0.3 * i - 2.0;
  for (int i = 0; i < 12; i++) feet[i] = 0.05 * i - 0.3;
  for (int r = 0; r < 15; r++) {
    double t0 = now();
    for (int k = 0; k < 50000; k++) {
      x[3] += 1e-9;
      wair_sympy_foothold_linearise(x, u, feet, p, A, B, c);
      sink += A[100] + B[200] + c[11];
    }
    printf("%.3f\n", (now() - t0) / 50000 * 1e9);
  }
  fprintf(stderr, "%g\n", sink);
  return 0;
}
"""
)


def codegen_variant(direct: bool) -> tuple[float, int, float]:
    """(s to derive and emit, ops after CSE, median C ns/call) of foothold_linearise, derived by
    implicit differentiation (``models.linearisation``) or by ``.jacobian`` of the unrolled vdot.

    Run in a fresh process (``main``): the time is from a cold SymPy cache, M and h included."""
    sys.setrecursionlimit(100_000)
    t0 = time.perf_counter()
    params = Params()
    h = HromEquations(params)
    lin = HromLinearisation(h, FanEquations(h))
    if direct:
        jac = lin.accel.jacobian(lin.state.col_join(lin.input))
        a = sp.zeros(6, 6).row_join(sp.eye(6)).col_join(jac[:, 0:12])
        b = sp.zeros(6, 24).col_join(jac[:, 12:36])
        c = lin.state_derivative.xreplace({s: sp.S.Zero for s in lin.input}) - a * lin.state
    else:
        a, b, c = lin.linearisation
    inputs = tuple(_arg(n, s, "") for n, s in (("x", lin.state), ("u", lin.input), ("feet", h.feet)))
    outputs = (_out("A", a, ""), _out("B", b, ""), _out("c", c, ""))
    fn = Function("foothold_linearise", "", (*inputs, _arg("p", params.vector, "")), outputs)
    files, ops = sympy_emitter.emit((fn,), "benchmark")
    seconds = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        for rel, text in files.items():
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / rel).write_text(text)
        values = ", ".join(repr(float(v)) for v in wair.HuskyParams().vector())
        (folder / "main.c").write_text(HARNESS.replace("PARAMS", values))
        cmd = ["gcc", "-O3", "-fno-math-errno", "-std=c99", "-I", d, f"{d}/main.c", f"{d}/sympy/wair_sympy.c"]
        subprocess.run([*cmd, "-lm", "-o", f"{d}/bench"], check=True)
        out = subprocess.run([f"{d}/bench"], check=True, capture_output=True, text=True).stdout.split()
    return seconds, ops[fn.name], sorted(map(float, out))[len(out) // 2]


def main() -> None:
    t_start = time.perf_counter()
    params = wair.HuskyParams()
    points = random_points(params, np.random.default_rng(0), N_POINTS)
    impls = {
        "wair sympy": wair_impl(wair.Hrom(params, "sympy")),
        "wair casadi": wair_impl(wair.Hrom(params, "casadi")),
        "Pinocchio computeABADerivatives": pinocchio_impl(params),
        "CasADi jacobian Function": casadi_impl(params.vector()),
        "central differences of foothold_dynamics": central_difference_impl(wair.Hrom(params)),
    }
    errors = check_agreement(impls, params, *(points[n][0] for n in ("x", "u", "feet")))
    overhead = float(np.median(time_calls(lambda *a: None, [(1, 2, 3)], N_CALLS["fast"])))
    rows = {}
    for name, (prepare, call, speed) in impls.items():
        inputs = [prepare(*(points[n][k] for n in ("x", "u", "feet"))) for k in range(N_POINTS)]
        ns = time_calls(call, inputs, N_CALLS[speed]) - overhead
        rows[name] = (float(np.median(ns)), float(np.percentile(ns, 99)), N_CALLS[speed])
    kernels = {e: kernel_ns(wair.Hrom(params, e), points) for e in ("sympy", "casadi")}
    spawn = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(1, mp_context=spawn, max_tasks_per_child=1) as pool:
        implicit, direct = pool.map(codegen_variant, (False, True))

    ref = rows[REFERENCE][0]
    table = [
        "| implementation | median ns/call | p99 ns/call | ratio | calls | agreement with wair sympy |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, (median, p99, calls) in rows.items():
        table.append(
            f"| {name} | {median:,.0f} | {p99:,.0f} | {median / ref:.2f} | {calls} | {errors[name]:.1e} |"
        )
    lines = [
        "# The HROM's linearisation: A (12x12), B (12x24), c",
        "",
        f"Machine: {machine(np, sp, cs, pin)}.",
        "",
        f"One point: calls from Python, each timed alone with `time.perf_counter_ns` after {N_WARMUP} "
        f"warm-up calls, cycling through {N_POINTS} random points; the empty-call overhead "
        f"({overhead:.0f} ns) is subtracted. Ratio: median over that of `{REFERENCE}`. Agreement: "
        "max |difference| of the dynamics rows of [A, B] over max(1, |A, B|) at one point (Pinocchio's "
        "converted by the chain rule of tests/test_hrom_linearisation.py; central differences with "
        "step 1e-6).",
        "",
        *table,
        "",
        "What each returns: wair, (A, B, c) in this model's coordinates; Pinocchio, ddq/dq, ddq/dv and "
        "M^-1 in its own (the chain rule to A, B and the input derivatives M^-1 J' dfext/du are not "
        "timed); CasADi, the 12x36 jacobian and f; central differences, the 6x36 dynamics rows.",
        "",
        f"Bare C kernel (cache-resident batches of {N_SMALL_BATCH} points, median of {N_SMALL_RUNS}): "
        f"SymPy emitter {kernels['sympy']:.0f} ns/point, CasADi emitter {kernels['casadi']:.0f} ns/point; "
        "a one-point API call adds the Python boundary (argument checks, three output arrays).",
        "",
        "Code generation of `foothold_linearise` (derive with SymPy from a cold cache in a fresh "
        "process, M and h included, + emit with CSE, SymPy emitter; the C timed in a C loop, median "
        "of 15 runs of 50000 calls):",
        "",
        "| derivation | derive + emit | ops after CSE | C ns/call |",
        "| --- | ---: | ---: | ---: |",
        f"| implicit: M^-1 (dr/dz - dM/dz vdot), one Cholesky (`make codegen`) | {implicit[0]:.1f} s "
        f"| {implicit[1]} | {implicit[2]:.0f} |",
        f"| `.jacobian` of the unrolled forward dynamics | {direct[0]:.1f} s | {direct[1]} "
        f"| {direct[2]:.0f} |",
        "",
        f"Whole run {time.perf_counter() - t_start:.0f} s.",
    ]
    write_result("linearise.md", "\n".join(lines))


if __name__ == "__main__":
    main()
