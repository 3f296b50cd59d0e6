"""The HROM closed loop beside the VLIP run: the paper's 10 s climb on both plants.

1. The whole 10 s closed loop on the HROM (``wair.sim.hrom.closed_loop`` on the paper's
   scenario: 10000 RK4 steps of the generated rigid-body dynamics on footholds
   (``Hrom.foothold_dynamics``: leg inverse kinematics, thruster map and eq. 8 in one C call),
   1000 MPC steps, 1000 force-distribution QPs, 1000 thrust allocations), wall time, median
   of ``PASSES``, split into MPC, controller (distribution, wrench, allocation), plant (RK4)
   and the rest (gait, legs, checks, log); the target is 20x faster than real time. The same
   on the VLIP plant (``wair.simulate()``) beside it.
   The default fans are body-fixed (20 degree vanes, thrust held in the fan frames); the same loop
   with free-direction fans (the model before the fans had axes) beside it.
2. The same HROM loop with free-direction fans limited to 20 N (thrust-to-weight 1.02), where
   the allocation saturates in most steps and solves its QP: what a thrust shortfall costs.
3. The parts, per call: one RK4 step of the plant (thrust held in the world, in the fan frames),
   the force-distribution QP, the thrust allocation (free direction and body-fixed: closed form,
   a cone binding, saturated), ``Hrom.forward_dynamics``.

Run with the wair environment (``make bench``). Writes ``benchmarks/results/hrom.md``. The
machine is shared and noisy: medians of several passes, and the speed of a run scales with it.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np
from _report import RESULTS, cpu

import wair
from wair.control.contact import ForceDistribution, ThrustAllocator
from wair.geometry import rotation_zyx, slope_rotation
from wair.sim.hrom import closed_loop, run_hrom
from wair.sim.plant import HromPlant
from wair.sim.scenario import Scenario
from wair.sim.vlip import simulate

PASSES = 5
FREE = {"thruster_deflection": np.pi}  # free-direction fans: the model before the fans had axes
TARGET = 20.0  # x real time


def _loop(scenario: Scenario) -> tuple[float, dict, dict]:
    """Median wall time of PASSES runs, the timings of the median run and its violation counts."""
    closed_loop(Scenario(duration=0.2))  # warm imports and caches
    runs = [closed_loop(scenario) for _ in range(PASSES)]
    runs.sort(key=lambda r: r.wall_time_s)
    mid = runs[len(runs) // 2]
    return mid.wall_time_s, mid.timings, {k: int(v.sum()) for k, v in mid.flags.items()}


def _per_call(fn, n: int) -> float:
    fn()
    best = []
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best.append((time.perf_counter() - t0) / n * 1e6)
    return float(np.median(best))


def parts() -> dict[str, float]:
    p = wair.HuskyParams()
    slope = np.radians(40.0)
    s = slope_rotation(slope)
    plant = HromPlant(p, slope)
    x = plant.state(s @ [0, 0, 0.4], s @ rotation_zyx([0.0, 0.7, 0.0]), s @ [0.3, 0, 0], np.zeros(3))
    feet = (s @ np.column_stack([p.hip_offsets[:, :2], np.zeros(4)]).T).T
    rng = np.random.default_rng(0)
    f_t, lam = rng.normal(0, 5, 12), np.concatenate([rng.normal(0, 3, 3), np.zeros(6), rng.normal(0, 3, 3)])
    dist = ForceDistribution(0.5)
    feet_s = np.array([[0.25, -0.1, 0.0], [0.05, 0.1, 0.0]])
    free = ThrustAllocator(p.thruster_max_thrust)
    fixed = ThrustAllocator(p.thruster_max_thrust, deflection=p.thruster_deflection)
    q, model = x[:6], plant.model
    b_t, rot = model.thruster_map(q), model.fan_rotations(q)
    b_f = model.fan_generalized_force_jacobians(q, np.zeros(12))[1]

    def u_of(force_s, moment) -> np.ndarray:
        return model.wrench_generalized_force(q, np.concatenate([s @ force_s, moment]))

    u_ok, u_sat = u_of([45.0, 0, 40.0], [0, 0.3, 0]), u_of([50.4, 0, 55.1], [0, 0.9, 0])
    u_cone, u_over = u_of([70.0, 0, 30.0], [0, 0.3, 0]), u_of([90.0, 0, 100.0], [0, 0.9, 0])
    k = [0]

    def jitter(u: np.ndarray) -> np.ndarray:  # a new right-hand side each call, as in the loop
        k[0] += 1
        return u * (1.0 + 1e-4 * (k[0] % 7))

    q_l = np.tile([0.0, 0.0, 0.4], 4)
    v = np.zeros(6)
    return {
        "RK4 step of the plant (2 stance legs), thrust held in the world": _per_call(
            lambda: plant.integrate(x, f_t, lam, feet, (0, 3), 1e-3, 1), 3000
        ),
        "RK4 step of the plant (2 stance legs), thrust held in the fan frames": _per_call(
            lambda: plant.integrate(x, f_t, lam, feet, (0, 3), 1e-3, 1, "fan"), 3000
        ),
        "Hrom.forward_dynamics": _per_call(lambda: plant.model.forward_dynamics(q, v, v, q_l, lam), 20000),
        "force distribution QP (warm, same stance)": _per_call(
            lambda: dist.solve(feet_s, np.array([2.5, 0.0, 5.0]), 0.15), 3000
        ),
        "thrust allocation, free direction, within the limit (closed form)": _per_call(
            lambda: free.solve(b_t, u_ok), 3000
        ),
        "thrust allocation, free direction, saturated (QP)": _per_call(
            lambda: free.solve(b_t, jitter(u_sat)), 1000
        ),
        "thrust allocation, body-fixed, within the cones (closed form)": _per_call(
            lambda: fixed.solve(b_f, u_ok, rotations=rot), 3000
        ),
        "thrust allocation, body-fixed, a cone binding (QP)": _per_call(
            lambda: fixed.solve(b_f, jitter(u_cone), rotations=rot), 1000
        ),
        "thrust allocation, body-fixed, saturated (two QPs)": _per_call(
            lambda: fixed.solve(b_f, jitter(u_over), rotations=rot), 1000
        ),
    }


def _row(name: str, wall: float, timings: dict) -> str:
    parts = " | ".join(f"{timings[k]:.3f}" for k in ("mpc", "controller", "plant", "other"))
    return f"| {name} | {wall:.3f} | {10.0 / wall:.1f} | {parts} |"


def main() -> None:
    p = wair.HuskyParams()
    RESULTS.mkdir(parents=True, exist_ok=True)
    print("VLIP closed loop ...", flush=True)
    simulate(duration=0.2)
    vlip = sorted(simulate().summary["wall_time_s"] for _ in range(PASSES))[PASSES // 2]
    print("HROM closed loop ...", flush=True)
    wall, timings, violations = _loop(Scenario())
    print("HROM closed loop, free-direction fans ...", flush=True)
    wall_free, timings_free, _ = _loop(Scenario(params=FREE))
    print("HROM closed loop, 20 N free-direction fans ...", flush=True)
    wall20, timings20, violations20 = _loop(Scenario(params={"thruster_max_thrust": 20.0} | FREE))
    print("parts ...", flush=True)
    per = parts()
    verdict20 = run_hrom(Scenario(params={"thruster_max_thrust": 20.0} | FREE), compare_vlip=False).summary[
        "failure"
    ]

    def ok(x: float) -> str:
        return "met" if x >= TARGET else "NOT met"

    lines = [
        "# HROM closed loop",
        "",
        f"Machine: {cpu()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"NumPy {np.__version__}. Medians of {PASSES} passes; `python benchmarks/bench_hrom.py`.",
        "",
        "## The paper's 10 s climb (40 deg, mu 0.5, horizon 5, dt 0.01 s, RK4 at 1 kHz)",
        "",
        "| plant | wall time (s) | x real time | MPC (s) | controller (s) | plant RK4 (s) | rest (s) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
        f"| VLIP (`wair.simulate()`) | {vlip:.3f} | {10.0 / vlip:.0f} | | | | |",
        _row("HROM (`wair.sim.hrom.closed_loop`), body-fixed fans", wall, timings),
        _row("HROM, free-direction fans", wall_free, timings_free),
        _row("HROM, free-direction fans of 20 N (saturating)", wall20, timings20),
        "",
        f"Target {TARGET:g}x real time for the HROM loop: {ok(10.0 / wall)} on the paper's climb "
        f"({10.0 / wall:.1f}x); with 20 N thrusters {ok(10.0 / wall20)} ({10.0 / wall20:.1f}x).",
        "",
        f"Steps with the thrust saturated: {violations['thrust']} of 1000 (default fans: "
        f"{p.thruster_max_thrust:g} N, body-fixed, {np.degrees(p.thruster_deflection):.0f} deg vanes), "
        f"{violations20['thrust']} of 1000 "
        "(20 N, free direction). Each saturated step, or one where a body-fixed fan's cone binds, solves "
        "the allocation QP; the rest of the steps take the closed-form minimum-norm allocation.",
        "",
        "Verdict with 20 N free-direction fans: "
        + (
            "succeeded"
            if verdict20 is None
            else f"failed on {verdict20['constraint']} at {verdict20['time_s']:.2f} s: {verdict20['reason']}"
        )
        + ".",
        "",
        "## Parts, per call (us)",
        "",
        "| part | us |",
        "| --- | --- |",
    ]
    lines += [f"| {name} | {us:.1f} |" for name, us in per.items()]
    lines.append("")
    text = "\n".join(lines)
    (RESULTS / "hrom.md").write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
