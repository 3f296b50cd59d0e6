"""The MPC on the full 3D HROM beside the VLIP MPC: its step, its QP against peers, its closed loop.

1. One step of each MPC, measured like ``Mpc.solve`` (the whole call: linearisation, exact ZOH,
   condensing, the QP, its certificate, the checks), over the 1000 steps of the paper's 10 s climb
   on the HROM plant: median and p99; the VLIP MPC's steps of the same climb beside it (the
   ``--controller vlip`` run); the compiled step with ``qp_solver="daqp"`` (DAQP compiled,
   warm-started from the last step's working set) beside ProxSuite's. Targets: the HROM MPC's
   step median <= 150 us, p99 <= 400 us (issue 8); the compiled step's median <= 50 us (issue 12).
2. Dense (condensed) against sparse: the HROM MPC's step in both forms on the same climb; the
   compiled step (``engine="compiled"``, ``compiled/wair_hrom_mpc.h``) against the Python one on the
   same recorded inputs, the two called in turn on each step (median, p99, their ratio).
3. The QP alone, on the 1000 recorded QPs of the climb, solved in sequence (warm where the solver
   can): ProxSuite (its settings as ``wair.control.qp`` sets them, warm-started, without the
   certificate and the retries; its own C++ setup + solve time too), ``CompiledQp`` (the compiled
   step's QP: the same update, warm -> cold policy and certificate), DAQP compiled (``DaqpQp``,
   the step's ``qp_solver="daqp"``) warm and cold, DAQP through Python (dual active set, cold),
   Clarabel (interior point, cold); medians and p99 and the ratio to ProxSuite.
4. The closed loop: the 10 s climb with each controller, wall time and the factor to real time
   (targets >= 20x, issue 8, and >= 150x, issue 12), split into MPC, controller, plant and the rest.

Run with the wair environment (``make bench``). Writes ``benchmarks/results/hrom_mpc.md``. The
machine is shared and noisy: medians of ``PASSES`` runs, ratios taken within one run.
"""

from __future__ import annotations

import dataclasses
import time

import clarabel
import numpy as np
import proxsuite
from _report import machine, write_result
from scipy import sparse

from wair.control import _mpc
from wair.control.hrom import HromSettings
from wair.control.hrom_mpc import HromMpc
from wair.control.hrom_mpc_config import HromMpcSettings
from wair.control.qp import CompiledQp, QpSettings, solve_exact
from wair.sim.hrom import closed_loop
from wair.sim.hrom_mpc import MpcLoop
from wair.sim.scenario import Scenario

PASSES = 3
STEP_MEDIAN_US, STEP_P99_US, REAL_TIME = 150.0, 400.0, 20.0
COMPILED_MEDIAN_US, COMPILED_REAL_TIME = 50.0, 150.0  # issue 12


def _runs(settings: HromSettings, scenario: Scenario):
    """The median-wall-time run of PASSES closed loops."""
    closed_loop(Scenario(duration=0.2), settings)  # warm imports and caches
    runs = sorted((closed_loop(scenario, settings) for _ in range(PASSES)), key=lambda r: r.wall_time_s)
    return runs[len(runs) // 2]


def _stats(us: np.ndarray) -> str:
    return f"{np.median(us):8.1f} | {np.percentile(us, 99):8.1f} | {np.max(us):9.1f}"


def _recorded(scenario: Scenario) -> tuple[list, list, MpcLoop]:
    """The HROM MPC's QP (dense form) and step arguments (x, refs, stances, feet) of every step of
    the climb, and its loop."""
    loop = MpcLoop(scenario, HromSettings(controller="hrom-mpc"))
    qps, steps, solve = [], [], loop.hmpc.solve

    def recording(x, refs, stances, feet):
        steps.append((np.array(x), np.array(refs), list(stances), np.array(feet)))
        return solve(x, refs, stances, feet)

    loop.hmpc.solve = recording
    for k in range(scenario.steps):
        if loop.step(k) is not None:
            break
        qps.append(loop.hmpc.qp())
    return qps, steps, loop


ENGINES = {"python": {"engine": "python"}, "compiled": {"engine": "compiled"},
           'compiled, qp_solver "daqp"': {"engine": "compiled", "qp_solver": "daqp"}}  # fmt: skip


def _engines(loop: MpcLoop, steps: list) -> dict[str, np.ndarray]:
    """Step times (us, ``solve_time_us``) of each engine (and solver) on the recorded steps, in turn."""
    m, out = loop.hmpc, {name: [] for name in ENGINES}
    mpcs = {
        name: HromMpc(m.model, loop.scenario.slope, m.mu, m.horizon, m.dt, m.pitch_range, m.pitch_target,
                      dataclasses.replace(m.settings, **changes))
        for name, changes in ENGINES.items()
    }  # fmt: skip
    for _ in range(PASSES):
        for mpc in mpcs.values():
            mpc.reset()
        for args in steps:
            for engine, mpc in mpcs.items():
                out[engine].append(mpc.solve(*args).solve_time_us)
    return {engine: np.array(us) for engine, us in out.items()}


def _proxsuite(qps: list) -> tuple[np.ndarray, np.ndarray]:
    """(wall us, ProxSuite's own solve time us) of update + warm solve over the sequence."""
    d0, eps = qps[0], HromMpcSettings().eps_abs
    qp = proxsuite.proxqp.dense.QP(len(d0.g), 0, len(d0.C), True)
    qp.settings.eps_abs, qp.settings.eps_rel, qp.settings.compute_timings = eps, 0.0, True
    # As wair.control.qp sets them: ProxSuite's infeasibility tests misfire on these QPs otherwise.
    qp.settings.eps_primal_inf = qp.settings.eps_dual_inf = 1e-12
    qp.init(d0.H, d0.g, None, None, d0.C, d0.l, d0.u, d0.lb, d0.ub)
    qp.solve()
    qp.settings.initial_guess = proxsuite.proxqp.WARM_START_WITH_PREVIOUS_RESULT
    wall, own = [], []
    for d in qps[1:]:
        t = time.perf_counter_ns()
        qp.update(H=d.H, g=d.g, C=d.C, l=d.l, u=d.u)
        qp.solve()
        wall.append((time.perf_counter_ns() - t) * 1e-3)
        own.append(qp.results.info.solve_time + qp.results.info.setup_time)
    return np.array(wall), np.array(own)


def _compiled_qp(qps: list, settings: QpSettings) -> np.ndarray:
    """Wall us of CompiledQp's update + solve (the compiled step's QP and policy) over the sequence."""
    d0 = qps[0]
    qp = CompiledQp(len(d0.g), 0, len(d0.C), settings, box=True)
    qp.init(d0.H, d0.g, None, None, d0.C, d0.l, d0.u, d0.lb, d0.ub)
    qp.solve()
    out = []
    for d in qps[1:]:
        t = time.perf_counter_ns()
        qp.update(H=d.H, g=d.g, C=d.C, l=d.l, u=d.u)
        qp.solve()
        out.append((time.perf_counter_ns() - t) * 1e-3)
    return np.array(out)


def _daqp_compiled(qps: list, warm: bool) -> np.ndarray:
    """Wall us of DAQP compiled (``_mpc.DaqpQp``, the compiled step's ``qp_solver="daqp"``): every part
    but the constant box given (the Hessian is new every step), warm from the last working set or cold."""
    d0 = qps[0]
    qp = _mpc.DaqpQp(len(d0.g), len(d0.C), HromMpcSettings().eps_abs)
    qp.solve(d0.H, d0.g, d0.C, d0.l, d0.u, d0.lb, d0.ub)
    out = []
    for d in qps[1:]:
        if not warm:
            qp.forget()
        t = time.perf_counter_ns()
        qp.solve(d.H, d.g, d.C, d.l, d.u, None, None)
        out.append((time.perf_counter_ns() - t) * 1e-3)
    return np.array(out)


def _daqp(qps: list) -> np.ndarray:
    out = []
    for d in qps[1:]:
        data = {"H": d.H, "g": d.g, "C": d.C, "l": d.l, "u": d.u, "l_box": d.lb, "u_box": d.ub}
        t = time.perf_counter_ns()
        solve_exact(data)
        out.append((time.perf_counter_ns() - t) * 1e-3)
    return np.array(out)


def _clarabel(qps: list) -> np.ndarray:
    """Clarabel on C W <= u (rows with a finite upper bound), -C W <= -l, and the box."""
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    out = []
    for d in qps[1:]:
        n = len(d.g)
        a = np.vstack([d.C, -d.C, np.eye(n), -np.eye(n)])
        b = np.concatenate([d.u, -d.l, d.ub, -d.lb])
        keep = np.abs(b) < 1e19
        t = time.perf_counter_ns()
        solver = clarabel.DefaultSolver(
            sparse.csc_matrix(np.triu(d.H)),
            d.g,
            sparse.csc_matrix(a[keep]),
            b[keep],
            [clarabel.NonnegativeConeT(int(keep.sum()))],
            settings,
        )
        solver.solve()
        out.append((time.perf_counter_ns() - t) * 1e-3)
    return np.array(out)


def main() -> None:
    scenario = Scenario()
    compiled = HromMpcSettings(engine="compiled")
    runs = {
        "vlip": _runs(HromSettings(), scenario),
        "hrom-mpc": _runs(HromSettings(controller="hrom-mpc"), scenario),
        "hrom-mpc, compiled": _runs(HromSettings(controller="hrom-mpc", mpc=compiled), scenario),
        'hrom-mpc, compiled, qp_solver "daqp"': _runs(
            HromSettings(controller="hrom-mpc", mpc=dataclasses.replace(compiled, qp_solver="daqp")), scenario
        ),
        "hrom-mpc, sparse": _runs(
            HromSettings(controller="hrom-mpc", mpc=HromMpcSettings(qp_form="sparse")), scenario
        ),
    }
    lines = [
        "# The HROM MPC beside the VLIP MPC",
        "",
        f"Machine: {machine(np, proxsuite, clarabel)}",
        "",
        "## 1-2. One MPC step (the whole call), the paper's 10 s climb on the HROM plant",
        "",
        "| controller | median us | p99 us | max us | target |",
        "|---|---|---|---|---|",
    ]
    targets = {
        "hrom-mpc": f"median <= {STEP_MEDIAN_US:g}, p99 <= {STEP_P99_US:g}",
        "hrom-mpc, compiled": f"median <= {COMPILED_MEDIAN_US:g}",
        'hrom-mpc, compiled, qp_solver "daqp"': f"median <= {COMPILED_MEDIAN_US:g}",
    }
    for name, run in runs.items():
        lines.append(f"| {name} | {_stats(run.log['solve_us'])} | {targets.get(name, '')} |")
    vlip_mid, mpc_mid = np.median(runs["vlip"].log["solve_us"]), np.median(runs["hrom-mpc"].log["solve_us"])
    lines += ["", f"HROM MPC / VLIP MPC step, median: {mpc_mid / vlip_mid:.1f}x", ""]
    qps, steps, loop = _recorded(scenario)
    engines = _engines(loop, steps)
    ratio = np.median(engines["python"]) / np.median(engines["compiled"])
    daqp_ratio = np.median(engines["compiled"]) / np.median(engines['compiled, qp_solver "daqp"'])
    lines += [
        f"Both engines on the same {len(steps)} recorded steps, called in turn ({PASSES} passes):",
        "",
        "| engine | median us | p99 us | max us |",
        "|---|---|---|---|",
        *(f"| {name} | {_stats(us)} |" for name, us in engines.items()),
        "",
        f"Python / compiled step, median: {ratio:.2f}x; compiled, ProxSuite / DAQP: {daqp_ratio:.2f}x",
        "",
    ]
    wall, own = _proxsuite(qps)
    peers = {"ProxSuite (update + warm solve)": wall, "ProxSuite's own setup + solve time": own}
    peers["CompiledQp (the compiled step's QP: update, policy, certificate)"] = _compiled_qp(
        qps, loop.hmpc.prediction.qp_settings
    )
    peers |= {
        'DAQP compiled (the step\'s qp_solver "daqp"), warm: update + solve': _daqp_compiled(qps, True),
        "DAQP compiled, cold (the working set emptied)": _daqp_compiled(qps, False),
        "DAQP through Python (cold)": _daqp(qps),
        "Clarabel (cold)": _clarabel(qps),
    }
    d0 = qps[0]
    lines += [
        f"## 3. The QP alone: {len(qps)} recorded QPs, {len(d0.g)} variables, {len(d0.C)} rows, "
        f"{len(d0.g)} bounds",
        "",
        "| solver | median us | p99 us | max us | median / ProxSuite |",
        "|---|---|---|---|---|",
    ]
    for name, us in peers.items():
        lines.append(f"| {name} | {_stats(us)} | {np.median(us) / np.median(wall):.2f} |")
    rest = np.median(engines["compiled"]) - np.median(
        peers[next(k for k in peers if k.startswith("Compiled"))]
    )
    rest_daqp = np.median(engines['compiled, qp_solver "daqp"']) - np.median(
        peers[next(k for k in peers if k.startswith("DAQP compiled"))]
    )
    lines += [
        "",
        f"The compiled step's median less its QP's: {rest:.1f} us with ProxSuite, {rest_daqp:.1f} us with "
        "DAQP (linearise, ZOH, condense, checks)",
    ]
    lines += [
        "",
        "## 4. The closed loop: 10 s of the climb",
        "",
        "| controller | wall s | x real time | MPC s | controller s | plant s | other s | success |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, run in runs.items():
        t = run.timings
        ok = run.stop is None and not any(f.any() for f in run.flags.values())
        lines.append(
            f"| {name} | {run.wall_time_s:.3f} | {scenario.duration / run.wall_time_s:.1f} | "
            f"{t['mpc']:.3f} | {t['controller']:.3f} | {t['plant']:.3f} | {t['other']:.3f} | {ok} |"
        )
    lines += ["", f"Targets: >= {REAL_TIME:g}x real time (issue 8), >= {COMPILED_REAL_TIME:g}x (issue 12)."]
    write_result("hrom_mpc.md", "\n".join(lines))


if __name__ == "__main__":
    main()
