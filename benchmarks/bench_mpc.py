"""The MPC: one step through the wair API, six QP solvers, the closed loop, the horizon, the hard cases.

All on the paper's scenario (``wair.simulate()``: 40 deg, mu 0.5, horizon 5, dt 0.01 s, 10 s):

0. Side by side, on the run's 1000 recorded steps: ``Mpc.solve`` with the Python reference
   (``engine="python"``) and with the compiled step (``engine="compiled"``, the default), the C
   API's ``wair_mpc_step`` timed in C (``compiled/wair_mpc_replay.c``, clock_gettime around each
   step; built here from the package's sources, ~30 s), and the solver calls alone from Python:
   DAQP on the same QPs and ProxSuite's dense solver (wair's ``ProxQp``, the reference's call);
   the medians over ``PASSES`` passes of each pass's median and 99th percentile; the same with
   ``qp_solver="daqp"`` (DAQP compiled, warm-started) through Python and in C, and DAQP compiled
   alone, warm and cold. Then the closed loop's wall time with either engine, solver and loop
   (the loop in C, ``wair.sim._loop``, the default, or its Python reference).

1. The recorded QP sequence: the 1000 QPs of that run (``record_qp=True``), with their exact
   solutions from quadprog (a dual active-set method, exact to rounding on these small
   strictly convex QPs; DAQP, another exact active-set method, is held against it).
2. One whole MPC step through the wair API: the run's 1000 ``Mpc.solve(x0, x_ref, x_cop)``
   calls replayed through a fresh ``Mpc`` (QP data update + ProxSuite solve + certificate +
   checks + u_0, ``wair.control.mpc``),
   timed by ``MpcResult.solve_time_us``; ``PASSES`` passes, the median of their medians and
   of their 99th percentiles (the machine is shared and noisy; a single pass's p99 is its
   tenth-largest of 1000 samples). The first call (QP construction and a cold solve) is
   reported apart. Accuracy: the largest |u_0 - u_0,exact| over the sequence.
3. The same recorded QPs given to wair's solver object (``wair.control.qp.ProxQp``: ProxSuite
   dense with the MPC's settings, warm-started and with its certificate), ProxSuite cold one-shot,
   DAQP (cold, the exact rescue's solver), quadprog, OSQP (warm-started, polished),
   PIQP (dense, warm object) and Clarabel (one-shot): only the solver call and the extraction
   of the solution are timed (Python wrapper included: that is how wair would call them).
   Tolerances as tight as each solver takes (1e-9 where it has one); agreement against the
   exact solutions.
4. The whole 10 s closed-loop run (``wair.simulate()``, plant and MPC), wall time, median of
   ``PASSES``; the target is 50x faster than real time.
5. The step time against the horizon (5 to 100) for ProxSuite's dense qp_form (condensed QP,
   2N variables: the dense factorisation grows with the cube of N) and its sparse qp_form
   (uncondensed QP, 4N variables and 2N dynamics equalities: linear in N): 2 s runs with the
   velocity step at 1 s; "rescues" counts the steps solved by the exact active-set rescue
   after ProxSuite failed. Plot: ``benchmarks/results/mpc_horizon.png``.
7. The HROM MPC's QPs (36 variables, 58 rows, 36 box bounds, all data new every step) recorded
   from a 3 s run (``HromMpc.qp()``), through ``ProxQp`` and ``CompiledQp`` (issue 12's
   compiled dense QP) with the HROM MPC's settings and variants of ProxSuite's options.
6. The hard cases of issue 8: the dense form at horizon 100 and dt = 0.05 s, and
   ``lambda_x_max = 0`` (statuses and rescues of 10 s runs); and the truthfulness of
   ProxSuite's "solved" (the sparse form, warm-started from state to unrelated state): how
   many u_0 are wrong by more than 1e-6 N with and without the certificate of
   ``wair.control.qp``.

Run with the wair environment (``make bench``). Writes ``benchmarks/results/mpc.md``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import RESULTS, cpu

import wair
from wair.control import mpc as mpc_module
from wair.control.mpc import Mpc, replay_text
from wair.sim.scenario import Scenario
from wair.sim.vlip import simulate

PASSES = 9
HORIZONS = (5, 10, 20, 50, 100)
TARGETS = {"median_us": 20.0, "p99_us": 60.0, "iterations": 10, "force_N": 1e-6, "realtime": 50.0}
# Issue 12: the compiled step through Python, in C, and the closed loop.
COMPILED_TARGETS = {"median_us": 5.0, "p99_us": 12.0, "vs_daqp": 1.0, "c_median_us": 3.0, "realtime": 2000.0}


def _stats(us: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(us)), float(np.percentile(us, 99)), float(np.max(us))


# ---------------------------------------------------------------------------------- 1. sequence
def record():
    run = simulate(record_qp=True)
    return run, run.qps


def exact_solutions(qps) -> np.ndarray:
    import quadprog

    out = []
    for qp in qps:
        n = len(qp.g)
        c = np.vstack([-qp.C, np.eye(n), -np.eye(n)])
        b = np.concatenate([-qp.u, qp.lb, -qp.ub])
        out.append(quadprog.solve_qp(qp.H, -qp.g, c.T, b)[0])
    return np.array(out)


# ---------------------------------------------------------------------------------- 2. wair step
def recorded_steps(run) -> list:
    """The (x0, x_ref, x_cop) of every MPC step of ``run``."""
    sc, log = run.scenario, run.log
    return [
        (np.array([log["x"][k], log["xdot"][k]]), sc.reference_window(k), float(log["x_cop"][k]))
        for k in range(len(log["t"]))
    ]


def scenario_mpc(sc, vlip, engine: str | None, qp_solver: str = "proxsuite") -> Mpc:
    """The scenario's controller with ``engine`` (None: the default) and ``qp_solver``."""
    return Mpc.from_config(vlip, dataclasses.replace(sc.mpc(vlip).config, engine=engine, qp_solver=qp_solver))


def wair_steps(run, exact: np.ndarray, qp_form: str = "dense", engine: str | None = None) -> dict:
    sc = dataclasses.replace(run.scenario, qp_form=qp_form)
    inputs = recorded_steps(run)
    vlip = wair.Vlip(sc.husky_params())
    passes, first, err, iters, relin = [], [], 0.0, None, None
    for _ in range(PASSES):
        mpc = scenario_mpc(sc, vlip, engine)
        us = np.empty(len(inputs))
        it = np.empty(len(inputs), dtype=int)
        rl = np.empty(len(inputs), dtype=bool)
        for k, (x0, xr, xc) in enumerate(inputs):
            res = mpc.solve(x0, xr, xc)
            us[k], it[k], rl[k] = res.solve_time_us, res.iterations, res.relinearised
            err = max(err, float(np.abs(res.u0 - exact[k, :2]).max()))
        first.append(us[0])
        passes.append(us[1:])
        iters, relin = it[1:], rl[1:]
    p = np.array(passes)
    med = np.median([np.median(x) for x in p])
    p99 = np.median([np.percentile(x, 99) for x in p])
    return {
        "median": float(med),
        "p99": float(p99),
        "max": float(p.max()),
        "mean": float(p.mean()),
        "first": float(np.median(first)),
        "it_mean": float(iters.mean()),
        "it_max": int(iters.max()),
        "err": err,
        "relin_n": int(relin.sum()),
        "relin_median": float(np.median(p[:, relin])) if relin.any() else float("nan"),
        "plain_median": float(np.median(p[:, ~relin])),
        "plain_p99": float(np.median([np.percentile(x[~relin], 99) for x in p])),
        "it_median": int(np.median(iters)),
        "multi_iter_n": int(np.sum((iters > np.median(iters) + 1) & ~relin)),
    }


# ---------------------------------------------------------------------------------- 0. side by side
def _summary(passes: list[np.ndarray]) -> tuple[float, float]:
    """Median over passes of each pass's median and 99th percentile (us)."""
    return float(np.median([np.median(p) for p in passes])), float(
        np.median([np.percentile(p, 99) for p in passes])
    )


def _cmeel_include(folder: str, header: str) -> str:
    for entry in sys.path:
        include = Path(entry or ".") / "cmeel.prefix" / "include" / folder
        if (include / header).is_file():
            return str(include)
    raise FileNotFoundError(f"cmeel.prefix/include/{folder}/{header} (the wheels proxsuite and cmeel-eigen)")


def c_replay(steps, mpc: Mpc, exact: np.ndarray) -> dict:
    """``wair_mpc_step`` timed in C: compiled/wair_mpc_replay.c built (as C99) with the objects of
    wair_mpc.cpp, wair_daqp.cpp and DAQP's C (-O3, as setup.py builds them), fed the settings, models
    and steps of ``mpc``."""
    src, daqp = (
        Path(mpc_module.__file__).parent / "compiled",
        Path(__file__).resolve().parents[1] / "third_party/daqp",
    )
    inc = [f"-I{src}", f"-I{daqp / 'include'}", f"-I{_cmeel_include('', 'proxsuite/proxqp/dense/dense.hpp')}",
           f"-I{_cmeel_include('eigen3', 'Eigen/Core')}"]  # fmt: skip
    cc, cxx = shutil.which("gcc") or "cc", shutil.which("g++") or "c++"
    daqp_flags = [
        "-O3",
        "-fwrapv",
        "-fPIC",
        "-DNDEBUG",
        "-fassociative-math",
        "-fno-signed-zeros",
        "-fno-trapping-math",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        exe, data, objects = Path(tmp, "replay"), Path(tmp, "steps.txt"), []
        t0 = time.perf_counter()
        for source in (src / "wair_mpc.cpp", src / "wair_daqp.cpp", *sorted((daqp / "src").glob("*.c"))):
            objects.append(str(Path(tmp, f"{source.stem}.o")))
            cpp = source.suffix == ".cpp"
            flags = ["-std=c++17", "-O3", "-DNDEBUG"] if cpp else daqp_flags
            subprocess.run(
                [cxx if cpp else cc, *flags, *inc, "-c", str(source), "-o", objects[-1]], check=True
            )
        build_s = time.perf_counter() - t0
        main = [cc, "-std=c99", "-O2", *inc, str(src / "wair_mpc_replay.c"), *objects]
        subprocess.run([*main, "-lstdc++", "-lm", "-o", str(exe)], check=True)
        data.write_text(replay_text(mpc, steps))
        out = subprocess.run(
            [str(exe), str(data), str(PASSES)], capture_output=True, text=True, check=True
        ).stdout
    lines = out.splitlines()
    passes = [
        np.array(line.split()[1:], dtype=float)[1:] * 1e-3 for line in lines if line.startswith("time_ns")
    ]
    rows = [line.split() for line in lines if not line.startswith("time_ns")]
    err = max(abs(float(r[4]) - e[0]) + abs(float(r[5]) - e[1]) for r, e in zip(rows, exact, strict=True))
    return {"passes": passes, "err": err, "build_s": build_s}


def mpc_passes(steps, make, exact: np.ndarray) -> dict:
    """``PASSES`` replays of ``steps`` through fresh controllers ``make()``: solve_time_us per step."""
    passes, err = [], 0.0
    for _ in range(PASSES):
        mpc = make()
        res = [mpc.solve(*s) for s in steps]
        passes.append(np.array([r.solve_time_us for r in res[1:]]))
        err = max(err, max(float(np.abs(r.u0 - e[:2]).max()) for r, e in zip(res, exact, strict=True)))
    return {"passes": passes, "err": err, "mpc": mpc}


def solver_passes(fn, qps, exact: np.ndarray) -> dict:
    """``PASSES`` passes of ``fn(k, qp, state)`` over the recorded QPs (the call timed)."""
    passes, err = [], 0.0
    for _ in range(PASSES):
        us, state = [], {}
        for k, qp in enumerate(qps):
            t0 = time.perf_counter_ns()
            x, _, _ = fn(k, qp, state)
            us.append((time.perf_counter_ns() - t0) * 1e-3)
            err = max(err, float(np.abs(np.asarray(x[:2]) - exact[k, :2]).max()))
        passes.append(np.array(us[1:]))
    return {"passes": passes, "err": err}


@contextlib.contextmanager
def engine_of_scenarios(engine: str, qp_solver: str = "proxsuite"):
    """``Scenario.mpc`` building its controller with ``engine`` and ``qp_solver`` (the closed loop's)."""
    original = Scenario.mpc
    Scenario.mpc = lambda self, vlip: Mpc.from_config(
        vlip, dataclasses.replace(original(self, vlip).config, engine=engine, qp_solver=qp_solver)
    )
    try:
        yield
    finally:
        Scenario.mpc = original


def side_by_side(run, qps, exact: np.ndarray, relin: np.ndarray) -> list[str]:
    steps = recorded_steps(run)
    vlip = wair.Vlip(run.scenario.husky_params())
    print("side by side: the reference, the compiled step, DAQP, ProxSuite ...", flush=True)
    ref = mpc_passes(steps, lambda: scenario_mpc(run.scenario, vlip, "python"), exact)
    comp = mpc_passes(steps, lambda: scenario_mpc(run.scenario, vlip, "compiled"), exact)
    comp_daqp = mpc_passes(steps, lambda: scenario_mpc(run.scenario, vlip, "compiled", "daqp"), exact)
    daqp_ = solver_passes(solver_daqp, qps, exact)
    prox = solver_passes(solver_proxsuite_warm(relin), qps, exact)
    print("the C API step (building the C replay) ...", flush=True)
    c, c_daqp = c_replay(steps, comp["mpc"], exact), c_replay(steps, comp_daqp["mpc"], exact)
    daqp_median = _summary(daqp_["passes"])[0]
    rows = [
        ('`Mpc.solve`, engine "python" (the reference)', ref),
        ('`Mpc.solve`, engine "compiled" (the default), through Python', comp),
        ('`Mpc.solve`, engine "compiled", `qp_solver="daqp"`, through Python', comp_daqp),
        ("`wair_mpc_step`, the C API, timed in C", c),
        ('`wair_mpc_step`, the C API, `qp_solver="daqp"`, timed in C', c_daqp),
        ("DAQP's Python `daqp.solve`, the same QPs (solver call only)", daqp_),
        (
            "DAQP compiled (`_mpc.DaqpQp`), warm: g (H at re-linearisation) + solve",
            solver_passes(daqp_compiled(relin, True), qps, exact),
        ),
        (
            "DAQP compiled (`_mpc.DaqpQp`), cold: the same, working set emptied",
            solver_passes(daqp_compiled(relin, False), qps, exact),
        ),
        ("ProxSuite dense from Python (wair's `ProxQp`: update + warm solve + certificate)", prox),
    ]
    lines = [
        "## The MPC step side by side (horizon 5, the run's 1000 recorded steps)",
        "",
        f"Median over {PASSES} passes of each pass's median and 99th percentile (the first step of a pass, "
        "which builds the QP, left out); us.",
        "",
        "| step | median | p99 | median / DAQP's | max abs(u_0 - exact) (N) |",
        "| --- | ---: | ---: | ---: | ---: |",
    ]
    stats = {}
    for name, r in rows:
        med, p99 = stats[name] = _summary(r["passes"])
        lines.append(f"| {name} | {med:.2f} | {p99:.2f} | {med / daqp_median:.2f} | {r['err']:.1e} |")
    t = COMPILED_TARGETS
    cm, cp = _summary(comp["passes"])
    c_med = _summary(c["passes"])[0]
    ref_med = _summary(ref["passes"])[0]

    def ok(value, target):
        return "yes" if value <= target else "NO"

    lines += [
        "",
        f"Targets (issue 12): compiled through Python median <= {t['median_us']:g} us: "
        f"{ok(cm, t['median_us'])} ({cm:.2f}); p99 <= {t['p99_us']:g} us: {ok(cp, t['p99_us'])} ({cp:.2f}); "
        f"<= {t['vs_daqp']:g}x DAQP's Python solve: {ok(cm / daqp_median, t['vs_daqp'])} "
        f"({cm / daqp_median:.2f}x); C API median <= {t['c_median_us']:g} us: {ok(c_med, t['c_median_us'])} "
        f"({c_med:.2f}). The compiled step is {ref_med / cm:.1f}x faster than the reference through Python. "
        f"The C replay's build (the one ProxSuite translation unit, -O3) took {c['build_s']:.0f} s here.",
        "",
    ]
    dm, dp = _summary(comp_daqp["passes"])
    dc = _summary(c_daqp["passes"])[0]
    lines += [
        f'With `qp_solver="daqp"` (the same targets): through Python median {ok(dm, t["median_us"])} '
        f"({dm:.2f}), p99 {ok(dp, t['p99_us'])} ({dp:.2f}), {dm / daqp_median:.2f}x DAQP's Python solve; "
        f"C API median {ok(dc, t['c_median_us'])} ({dc:.2f}); {cm / dm:.1f}x faster than ProxSuite's "
        "compiled step.",
        "",
    ]
    print("closed loop with either engine, solver and loop ...", flush=True)
    return lines + closed_loops(t["realtime"])


def closed_loops(target: float) -> list[str]:
    """``wair.simulate()``'s wall time (its ``summary["wall_time_s"]``: the robot, the MPC with its
    model grid and the loop) by engine, solver and loop, and the set-up alone (the robot and the MPC)."""
    lines = [
        "| closed loop (`wair.simulate()`, 10 s) | wall (ms, median of 9) | x real time | set-up (ms) |",
        "| --- | ---: | ---: | ---: |",
    ]
    cases = [
        ("python", "proxsuite", "python"),
        ("compiled", "proxsuite", "python"),
        ("compiled", "proxsuite", "compiled"),
        ("compiled", "daqp", "python"),
        ("compiled", "daqp", "compiled"),
    ]
    for engine, solver, loop in cases:
        with engine_of_scenarios(engine, solver):
            walls = [simulate(loop=loop).summary["wall_time_s"] for _ in range(PASSES)]
            setup = []
            for _ in range(PASSES):
                t0 = time.perf_counter()
                scenario = wair.Scenario()
                scenario.mpc(wair.Vlip(scenario.husky_params()))
                setup.append(time.perf_counter() - t0)
        wall = float(np.median(walls))
        name = f'engine "{engine}", qp_solver "{solver}", loop "{loop}"'
        lines.append(f"| {name} | {1e3 * wall:.2f} | {10.0 / wall:.0f} | {1e3 * np.median(setup):.2f} |")
    lines += [
        "",
        f'Target (issue 12): >= {target:g}x real time. The loop "compiled" (the default: '
        '`wair.sim._loop`) runs the steps in C; "python" is its reference (the same log, bit for bit).',
        "",
    ]
    return lines
    return lines


# ---------------------------------------------------------------------------------- 3. solvers
def _time(fn, qps, exact, passes=3):
    """fn(k, qp) -> (x, iterations, ok); timed per call; the best pass by median."""
    best = None
    for _ in range(passes):
        us, its, err, fails = [], [], 0.0, 0
        state = {}
        for k, qp in enumerate(qps):
            t0 = time.perf_counter_ns()
            x, it, ok = fn(k, qp, state)
            us.append((time.perf_counter_ns() - t0) * 1e-3)
            its.append(it)
            fails += not ok
            err = max(err, float(np.abs(np.asarray(x[:2]) - exact[k, :2]).max())) if ok else err
        us = np.array(us[1:])  # the first call includes building the solver object
        row = (
            *_stats(us),
            float(np.mean(its)) if its[0] is not None else None,
            max(its) if its[0] is not None else None,
            err,
            fails,
        )
        if best is None or row[0] < best[0]:
            best = row
    return best


def solver_proxsuite_warm(relin):
    from wair.control.mpc_config import MpcConfig
    from wair.control.qp import ProxQp

    def fn(k, qp, st):
        if k == 0:
            q = st["q"] = ProxQp(len(qp.g), 0, len(qp.g), MpcConfig().qp_settings(), box=True)
            q.init(qp.H, qp.g, None, None, qp.C, qp.l, qp.u, qp.lb, qp.ub)
        else:
            q = st["q"]
            q.update(H=qp.H, g=qp.g) if relin[k] else q.update(g=qp.g)
        ok = q.solve() == "solved"
        return q.x[:2].copy(), q.iterations, ok

    return fn


def solver_proxsuite_cold(k, qp, st):
    from proxsuite import proxqp

    r = proxqp.dense.solve(
        qp.H, qp.g, None, None, qp.C, qp.l, qp.u, l_box=qp.lb, u_box=qp.ub, eps_abs=1e-9, eps_rel=0.0,
        check_duality_gap=True, eps_duality_gap_abs=1e-9, eps_duality_gap_rel=1e-12,
    )  # fmt: skip
    return r.x[:2].copy(), r.info.iter, r.info.status == proxqp.PROXQP_SOLVED


def solver_daqp(k, qp, st):
    import daqp

    if k == 0:
        st["sense"] = np.zeros(2 * len(qp.g), dtype=np.int32)
        st["bu"] = np.concatenate([qp.ub, qp.u])
        st["bl"] = np.concatenate([qp.lb, np.full(len(qp.u), -1e30)])
    x, _, flag, info = daqp.solve(
        qp.H, qp.g, qp.C, st["bu"], st["bl"], st["sense"], primal_tol=1e-9, dual_tol=1e-12
    )
    return x, info["iterations"], flag == 1


def daqp_compiled(relin, warm: bool):
    """DAQP compiled (``_mpc.DaqpQp``, the compiled step's ``qp_solver="daqp"``): the Hessian given
    again at re-linearisations only; warm from the last working set, or cold (``forget``)."""
    from wair.control import _mpc

    def fn(k, qp, st):
        if k == 0:
            q = st["q"] = _mpc.DaqpQp(len(qp.g), len(qp.g), 1e-9)
            status, it = q.solve(qp.H, qp.g, qp.C, qp.l, qp.u, qp.lb, qp.ub)
        else:
            q = st["q"]
            if not warm:
                q.forget()
            status, it = q.solve(qp.H if relin[k] else None, qp.g, None, None, None, None, None)
        return q.x(), it, status == "solved"

    return fn


def solver_quadprog(k, qp, st):
    import quadprog

    n = len(qp.g)
    if k == 0:
        st["c"] = np.vstack([-qp.C, np.eye(n), -np.eye(n)]).T.copy()
        st["b"] = np.concatenate([-qp.u, qp.lb, -qp.ub])
    sol = quadprog.solve_qp(qp.H, -qp.g, st["c"], st["b"])
    return sol[0], int(sol[3][0]), True


def solver_osqp(relin):
    import osqp
    import scipy.sparse as sps

    def fn(k, qp, st):
        n = len(qp.g)
        if k == 0:
            a = sps.csc_matrix(np.vstack([qp.C, np.eye(n)]))
            lo = np.concatenate([np.full(n, -np.inf), qp.lb])
            hi = np.concatenate([qp.u, qp.ub])
            p = sps.triu(sps.csc_matrix(qp.H), format="csc")
            o = osqp.OSQP()
            o.setup(
                p, qp.g, a, lo, hi, eps_abs=1e-9, eps_rel=0.0, polishing=True, verbose=False, max_iter=20000
            )
            st["o"], st["triu"] = o, np.triu_indices(n)
        else:
            o = st["o"]
            if relin[k]:
                p = sps.triu(sps.csc_matrix(qp.H), format="csc")
                o.update(q=qp.g, Px=p.data)
            else:
                o.update(q=qp.g)
        r = o.solve()
        return r.x, r.info.iter, r.info.status_val in (1, 2)

    return fn


def solver_piqp(relin):
    import piqp

    def fn(k, qp, st):
        if k == 0:
            s = piqp.DenseSolver()
            s.settings.eps_abs, s.settings.eps_rel = 1e-10, 0.0
            s.settings.eps_duality_gap_abs, s.settings.eps_duality_gap_rel = 1e-10, 0.0
            s.setup(
                np.asfortranarray(qp.H), qp.g, None, None, np.asfortranarray(qp.C), None, qp.u, qp.lb, qp.ub
            )
            st["s"] = s
        else:
            s = st["s"]
            if relin[k]:
                s.update(P=np.asfortranarray(qp.H), c=qp.g)
            else:
                s.update(c=qp.g)
        status = s.solve()
        return s.result.x.copy(), s.result.info.iter, status == piqp.PIQP_SOLVED

    return fn


def solver_clarabel(k, qp, st):
    import clarabel
    import scipy.sparse as sps

    n = len(qp.g)
    if k == 0:
        st["a"] = sps.csc_matrix(np.vstack([qp.C, np.eye(n), -np.eye(n)]))
        st["b"] = np.concatenate([qp.u, qp.ub, -qp.lb])
        st["cones"] = [clarabel.NonnegativeConeT(3 * n)]
        s = clarabel.DefaultSettings()
        s.verbose = False
        s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = 1e-10
        st["s"] = s
    solver = clarabel.DefaultSolver(
        sps.triu(sps.csc_matrix(qp.H), format="csc"), qp.g, st["a"], st["b"], st["cones"], st["s"]
    )
    sol = solver.solve()
    return np.array(sol.x), sol.iterations, str(sol.status) == "Solved"


# ---------------------------------------------------------------------------------- 5. horizon
def horizon_scaling() -> list[dict]:
    rows = []
    for qp_form in ("dense", "sparse"):
        for n in HORIZONS:
            meds, p99s, its, itmax, fails, rescues = [], [], [], 0, 0, 0
            for _ in range(3):
                run = simulate(horizon=n, qp_form=qp_form, duration=2.0, t_step=1.0)
                s = run.summary
                meds.append(s["solve_time_us"]["median"])
                p99s.append(s["solve_time_us"]["p99"])
                its.append(s["iterations"]["mean"])
                itmax = max(itmax, s["iterations"]["max"])
                fails += s["qp_failures"]
                rescues += int(np.sum(run.log["fallback"] == "active_set"))
            rows.append(
                {"qp_form": qp_form, "horizon": n, "median": float(np.median(meds)),
                 "p99": float(np.median(p99s)), "it_mean": float(np.mean(its)), "it_max": itmax,
                 "fails": fails, "rescues": rescues}
            )  # fmt: skip
    return rows


def horizon_plot(rows: list[dict], path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for qp_form, color in (("dense", "tab:blue"), ("sparse", "tab:orange")):
        rs = [r for r in rows if r["qp_form"] == qp_form]
        n = np.array([r["horizon"] for r in rs])
        label = (
            "dense (condensed, 2N variables)" if qp_form == "dense" else "sparse (uncondensed, 4N variables)"
        )
        ax.loglog(n, [r["median"] for r in rs], "o-", color=color, label=f"{label}: median")
        ax.loglog(n, [r["p99"] for r in rs], "s--", color=color, ms=4, alpha=0.7, label=f"{label}: p99")
    n = np.array(HORIZONS, dtype=float)
    dense_med = [r["median"] for r in rows if r["qp_form"] == "dense"]
    top = n[n >= 20]
    ax.loglog(
        top, dense_med[-1] * (top / n[-1]) ** 3, ":", color="0.4", label="~ N^3 (through dense at N = 100)"
    )
    ax.loglog(n, dense_med[0] * (n / n[0]), "-.", color="0.6", label="~ N (through dense at N = 5)")
    ax.set_ylim(bottom=5)
    ax.axhline(10_000, color="tab:red", lw=0.8, ls=":", label="10 ms = the MPC period")
    ax.set_xlabel("horizon N (steps of 0.01 s)")
    ax.set_ylabel("whole MPC step through wair (us)")
    ax.set_title("MPC step time against the horizon, ProxSuite dense and sparse")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)


# ---------------------------------------------------------------------------------- 6. hard cases
def hard_cases() -> list[str]:
    """Issue 8's feasible QPs that failed, and the truthfulness of ProxSuite's "solved"."""
    import math

    from wair.control import qp as qp_module
    from wair.control.mpc import Mpc

    lines = [
        "## Hard cases (issue 8): 10 s runs",
        "",
        "| case | steps | solved | rescued | QP failures | statuses | step median / p99 (us) | RMSE (mm) |",
        "| --- | ---: | ---: | ---: | ---: | --- | ---: | ---: |",
    ]  # fmt: skip
    cases = {
        "dense, horizon 100, dt 0.05 s": {"horizon": 100, "dt": 0.05},
        "sparse, horizon 100, dt 0.05 s": {"horizon": 100, "dt": 0.05, "qp_form": "sparse"},
        "lambda_x_max = 0": {"lambda_x_max": 0.0},
    }
    for name, kw in cases.items():
        run = simulate(**kw)
        st, fb = run.log["status"].astype(str), run.log["fallback"].astype(str)
        kinds = ", ".join(f"{k}: {int(np.sum(st == k))}" for k in sorted(set(st)))
        t = run.summary["solve_time_us"]
        lines.append(
            f"| {name} | {len(st)} | {int(np.sum(st == 'solved'))} | {int(np.sum(fb == 'active_set'))} | "
            f"{run.summary['qp_failures']} | {kinds} | {t['median']:.0f} / {t['p99']:.0f} | "
            f"{1e3 * run.summary['tracking']['position_rmse_m']:.2f} |"
        )
    # ProxSuite warm-started from state to unrelated state (the sparse form: ProxSuite's),
    # u_0 against quadprog, with the certificate and without it.
    import quadprog

    def wrong(certify: bool) -> tuple[int, int]:
        holds = qp_module._Certificate.holds
        if not certify:
            qp_module._Certificate.holds = lambda self: True
        try:
            rng, bad, solved = np.random.default_rng(0), 0, 0
            mpc = Mpc(wair.Vlip(), qp_form="sparse", relinearise_dlambda=math.inf, active_set_rescue=certify)
            for _ in range(3000):
                x = rng.normal(0.0, 0.3, 2)
                t = 0.01 * np.arange(1, 6)
                v = rng.normal(0.2, 0.5)
                res = mpc.solve(
                    x, np.column_stack([x[0] + rng.normal(0, 0.3) + v * t, np.full(5, v)]), rng.normal(0, 0.3)
                )
                if res.status != "solved":
                    continue
                q = mpc.qp()
                lo = np.isfinite(q.l)
                a = np.vstack([q.A, -q.C, q.C[lo]])
                xq = quadprog.solve_qp(q.H, -q.g, a.T, np.concatenate([q.b, -q.u, q.l[lo]]), len(q.b))[0]
                solved += 1
                bad += bool(np.abs(xq[:2] - res.u0).max() > 1e-6)
            return bad, solved
        finally:
            qp_module._Certificate.holds = holds

    (b0, n0), (b1, n1) = wrong(False), wrong(True)
    lines += [
        "",
        f"ProxSuite warm-started from state to unrelated state (sparse form, 3000 solves): {b0} of {n0} "
        f'"solved" u_0 wrong by more than 1e-6 N without the certificate, {b1} of {n1} with it '
        "(rejected answers go to the active-set rescue).",
        "",
    ]
    return lines


# ---------------------------------------------------------------------------------- 7. HROM QPs
def hrom_qps() -> list:
    """The QPs of a 3 s HROM MPC run, as ``HromMpc.qp()`` gives them after each solved step."""
    from wair.control.hrom import HromSettings
    from wair.control.hrom_mpc import HromMpc
    from wair.sim.hrom import run_hrom

    qps, solve = [], HromMpc.solve

    def recording(self, *args, **kwargs):
        res = solve(self, *args, **kwargs)
        if res.status == "solved":
            qps.append(self.qp())
        return res

    HromMpc.solve = recording
    try:
        run_hrom(Scenario(duration=3.0), HromSettings(controller="hrom-mpc"), compare_vlip=False)
    finally:
        HromMpc.solve = solve
    return qps


def hrom_qp_options() -> list[str]:
    from wair.control.hrom_mpc_config import HromMpcSettings
    from wair.control.qp import CompiledQp, ProxQp, QpSettings, solve_exact

    qps, hs = hrom_qps(), HromMpcSettings()
    base = QpSettings(eps_abs=hs.eps_abs, max_iter=hs.max_iter, rescue=hs.rescue)
    parts = ("H", "g", "C", "l", "u")
    exact = [
        solve_exact({**{k: getattr(q, k) for k in parts}, "l_box": q.lb, "u_box": q.ub}, 1e-12)[0]
        for q in qps
    ]

    def run(cls, settings, update_preconditioner=False) -> dict:
        passes = []
        for _ in range(5):
            qp, us, xs, its = None, [], [], []
            for q in qps:
                t0 = time.perf_counter_ns()
                if qp is None:
                    qp = cls(len(q.g), 0, len(q.C), settings, box=True)
                    qp.init(q.H, q.g, None, None, q.C, q.l, q.u, q.lb, q.ub)
                else:
                    qp.update(H=q.H, g=q.g, C=q.C, l=q.l, u=q.u, update_preconditioner=update_preconditioner)
                qp.solve()
                us.append((time.perf_counter_ns() - t0) * 1e-3)
                xs.append(np.array(qp.x[:18]))
                its.append(qp.iterations)
            passes.append(np.array(us[1:]))
        return {"passes": passes, "u0": xs, "it": float(np.mean(its))}

    def extra(**options):
        return dataclasses.replace(base, extra=options)

    variants = [
        ("ProxQp (Python binding), the HROM MPC's settings", ProxQp, base, False),
        ("CompiledQp, the same", CompiledQp, base, False),
        ("CompiledQp, update_preconditioner=True", CompiledQp, base, True),
        ("CompiledQp, default_mu_in=1e-2 (ProxSuite's 1e-1)", CompiledQp, extra(default_mu_in=1e-2), False),
        ("CompiledQp, default_mu_in=1e-3", CompiledQp, extra(default_mu_in=1e-3), False),
        ("CompiledQp, no infeasibility checks (frequence 1e9)", CompiledQp,
         extra(frequence_infeasibility_check=10**9), False),
        ("ProxQp, eps_abs=1e-10", ProxQp, dataclasses.replace(base, eps_abs=1e-10), False),
        ("CompiledQp, eps_abs=1e-10", CompiledQp, dataclasses.replace(base, eps_abs=1e-10), False),
    ]  # fmt: skip
    print(f"HROM MPC QPs ({len(qps)}) through ProxQp and CompiledQp ...", flush=True)
    results = [(name, run(cls, st, up)) for name, cls, st, up in variants]
    ref = results[0][1]["u0"]
    lines = [
        f"## The HROM MPC's QPs: ProxQp and CompiledQp ({len(qps)} QPs of a 3 s run; 36 variables, 58 rows, "
        "a box; update + warm solve + certificate)",
        "",
        "u_0: the first block's 18 inputs (N); exact: DAQP at 1e-12. Medians over 5 passes; us.",
        "",
        "| variant | median | p99 | iterations mean | max abs(u_0 - exact) | max abs(u_0 - ProxQp's) |",
        "| --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, r in results:
        med, p99 = _summary(r["passes"])
        de = max(float(np.abs(a - e[:18]).max()) for a, e in zip(r["u0"], exact, strict=True))
        dr = max(float(np.abs(a - b).max()) for a, b in zip(r["u0"], ref, strict=True))
        lines.append(f"| {name} | {med:.0f} | {p99:.0f} | {r['it']:.2f} | {de:.1e} | {dr:.1e} |")
    lines += [
        "",
        "At eps_abs = 1e-8 every answer is within the tolerance of the exact one and the variants agree to "
        "that (not to 1e-9 N: two solvers stopping at 1e-8 differ by up to it).",
        "",
    ]
    return lines


# ---------------------------------------------------------------------------------- 8. construction
def construction(repeats: int = 50, target_ms: float = 1.5) -> list[str]:
    """The wall time of building the paper's controller, ``Scenario().mpc(vlip)`` (the condensed QPs
    of its whole lambda_y grid, built at construction): median and p99 of ``repeats`` builds."""
    sc = Scenario()
    vlip = wair.Vlip(sc.husky_params())
    sc.mpc(vlip)  # the first build loads the kernels
    ms = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        sc.mpc(vlip)
        ms.append(1e3 * (time.perf_counter() - t0))
    median, p99 = float(np.median(ms)), float(np.percentile(ms, 99))
    return [
        "## Building the controller (`Scenario().mpc(vlip)`, its lambda_y grid of condensed QPs included)",
        "",
        f"Median {median:.2f} ms, p99 {p99:.2f} ms over {repeats} builds "
        f"(target: median <= {target_ms:g} ms: {'yes' if median <= target_ms else 'NO'}).",
        "",
    ]


# ---------------------------------------------------------------------------------- main
def main() -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    lines = [
        "# MPC benchmark (`benchmarks/bench_mpc.py`)",
        "",
        f"Machine: {cpu()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"NumPy {np.__version__}, ProxSuite {__import__('proxsuite').__version__}. "
        f"Times in microseconds; medians over {PASSES} passes where stated.",
        "",
    ]
    print("recording the paper's QP sequence ...", flush=True)
    run, qps = record()
    exact = exact_solutions(qps)
    relin = run.log["relinearised"].astype(bool)

    lines += side_by_side(run, qps, exact, relin)

    print("wair MPC steps ...", flush=True)
    w = wair_steps(run, exact)
    wp = wair_steps(run, exact, engine="python")
    ws = wair_steps(run, exact, qp_form="sparse")

    def ok(value, target):
        return "yes" if value <= target else "NO"

    lines += [
        "## One whole MPC step through the wair API (update + solve + u_0), horizon 5",
        "",
        "| qp_form | median | p99 | max | mean | iterations mean / max | max abs(u_0 - exact), N | 1st |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, r in (
        ("dense, compiled (default)", w),
        ("dense, python (the reference)", wp),
        ("sparse (python)", ws),
    ):
        lines.append(
            f"| {name} | {r['median']:.1f} | {r['p99']:.1f} | {r['max']:.0f} | {r['mean']:.1f} | "
            f"{r['it_mean']:.2f} / {r['it_max']} | {r['err']:.1e} | {r['first']:.0f} |"
        )
    t = TARGETS
    lines += [
        "",
        f"Targets (dense): median <= {t['median_us']:g} us: {ok(w['median'], t['median_us'])}; "
        f"p99 <= {t['p99_us']:g} us: {ok(w['p99'], t['p99_us'])}; "
        f"iterations <= {t['iterations']}: {ok(w['it_max'], t['iterations'])}; "
        f"forces within {t['force_N']:g} N: {ok(w['err'], t['force_N'])}.",
        "",
        f"The tail (dense): {w['relin_n']} of 999 steps re-linearise the model and pass a new Hessian "
        f"(median {w['relin_median']:.0f} us); the other steps have median {w['plain_median']:.1f} us "
        f"and p99 {w['plain_p99']:.1f} us; {w['multi_iter_n']} of them need more than {w['it_median'] + 1} "
        "iterations "
        "(around the velocity step and the COP steps).",
        "",
    ]

    print("solvers on the recorded sequence ...", flush=True)
    solvers = [
        ("ProxSuite dense, warm, certified (wair's ProxQp, MPC settings)", solver_proxsuite_warm(relin)),
        ("ProxSuite dense, cold one-shot", solver_proxsuite_cold),
        ("DAQP (Python, direct)", solver_daqp),
        ("quadprog", solver_quadprog),
        ("OSQP, warm, polished", solver_osqp(relin)),
        ("PIQP dense, warm object", solver_piqp(relin)),
        ("Clarabel, one-shot", solver_clarabel),
    ]
    lines += [
        "## Solvers on the same 1000 recorded QPs (solver call only, from Python)",
        "",
        "| solver | median | p99 | max | iterations mean / max | max abs(u_0 - exact) (N) | failures |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for name, fn in solvers:
        try:
            med, p99, mx, itm, itx, err, fails = _time(fn, qps, exact)
        except Exception as e:  # a solver missing or failing must not stop the benchmark
            lines.append(f"| {name} | - | - | - | - | - | error: {type(e).__name__}: {e} |")
            continue
        its = "-" if itm is None else f"{itm:.2f} / {itx}"
        lines.append(f"| {name} | {med:.1f} | {p99:.1f} | {mx:.0f} | {its} | {err:.1e} | {fails} |")
    import daqp

    x_daqp = []
    for qp in qps:
        bl = np.concatenate([qp.lb, np.full(len(qp.u), -1e30)])
        x_daqp.append(daqp.solve(qp.H, qp.g, qp.C, np.concatenate([qp.ub, qp.u]), bl)[0])
    agree = np.abs(np.array(x_daqp) - exact).max()
    lines += ["", f"Exact references: quadprog and DAQP agree to {agree:.1e} N on the whole plans.", ""]

    print("closed loop ...", flush=True)
    walls = [simulate().summary["wall_time_s"] for _ in range(PASSES)]
    wall = float(np.median(walls))
    lines += [
        "## The whole 10 s closed-loop run (`wair.simulate()`: 10000 RK4 steps of the plant, 1000 MPC steps)",
        "",
        f"Wall time {1e3 * wall:.1f} ms (median of {PASSES}; min {1e3 * min(walls):.1f} ms): "
        f"{10.0 / wall:.0f}x faster than real time (target {t['realtime']:g}x: "
        f"{ok(t['realtime'], 10.0 / wall)}).",
        "",
    ]

    print("controller construction ...", flush=True)
    lines += construction()

    print("horizon scaling ...", flush=True)
    rows = horizon_scaling()
    lines += [
        "## Step time against the horizon (2 s runs, velocity step at 1 s; median of 3 runs)",
        "",
        "| qp_form | horizon | median | p99 | iterations mean / max | QP failures | rescues |",
        "| --- | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r['qp_form']} | {r['horizon']} | {r['median']:.0f} | {r['p99']:.0f} | "
            f"{r['it_mean']:.1f} / {r['it_max']} | {r['fails']} | {r['rescues']} |"
        )
    horizon_plot(rows, RESULTS / "mpc_horizon.png")
    lines += ["", "Plot: `benchmarks/results/mpc_horizon.png`.", ""]
    print("hard cases ...", flush=True)
    lines += hard_cases()
    lines += hrom_qp_options()
    text = "\n".join(lines)
    (RESULTS / "mpc.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
