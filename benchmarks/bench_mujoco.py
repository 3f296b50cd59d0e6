"""The controllers in physics no one here wrote: the paper's 10 s climb on the MuJoCo plant.

1. Two independent plants: with legs of 1e-4 kg, stiff contact (impedance 0.9999, time constant
   2 ms) and no fan lag, each controller's MuJoCo run beside its HROM-plant run: the largest
   difference of the COM (mm) and of the attitude (deg, the angle of R_hrom' R_mujoco) over the
   10 s. Target: COM within 1 cm, attitude within 1 deg.
2. The default legs (husky.toml's ``leg_mass``) and fan lag (``fan_time_constant``), 40 deg, mu
   0.5: per controller the verdict, the slip per stance (mean, largest), the mean total thrust
   (sum of the fans' commanded magnitudes) beside the HROM plant's, the largest torque use of
   the legs' motors and the contact force error.
3. Speed: the MuJoCo closed loop's wall time and factor to real time beside the HROM plant's
   (target >= 5x), split into MPC, controller, plant (the engine with its whole-body layer and
   fans) and the rest.

Run with the wair environment (``make bench``). Writes ``benchmarks/results/mujoco.md``.
"""

from __future__ import annotations

import mujoco
import numpy as np
from _report import machine, write_result

from wair.control.hrom import HromSettings
from wair.geometry import rotation_zyx
from wair.params import LEGS
from wair.sim.hrom import run_hrom
from wair.sim.mujoco_loop import run_mujoco
from wair.sim.scenario import Scenario

STIFF = {
    "leg_mass": 1e-4,
    "contact_impedance": 0.9999,
    "contact_time_constant": 0.002,
    "fan_time_constant": 0.0,
}
CONTROLLERS = ("vlip", "hrom-mpc")
COM_MM, ATTITUDE_DEG, REAL_TIME = 10.0, 1.0, 5.0


def _rotations(log: dict) -> np.ndarray:
    return np.stack(
        [rotation_zyx(np.array(a)) for a in zip(log["roll"], log["pitch"], log["yaw"], strict=True)]
    )


def _differences(a: dict, b: dict) -> tuple[float, float]:
    """(largest COM difference, mm; largest attitude difference, deg) of two logs, row by row."""
    n = min(len(a["t"]), len(b["t"]))
    com = np.column_stack([a[f"p_{c}"][:n] - b[f"p_{c}"][:n] for c in "xyz"])
    rel = np.einsum("kji,kjl->kil", _rotations(a)[:n], _rotations(b)[:n])
    angle = np.arccos(np.clip(0.5 * (np.trace(rel, axis1=1, axis2=2) - 1.0), -1.0, 1.0))
    return 1e3 * float(np.linalg.norm(com, axis=1).max()), float(np.degrees(angle.max()))


def _total_thrust(log: dict) -> float:
    return float(np.mean(sum(log[f"thrust_{leg}_norm"] for leg in LEGS)))


def main() -> None:
    lines = [
        "# The controllers on the MuJoCo plant",
        "",
        f"Machine: {machine(np, mujoco)}",
        "",
        "## 1. Two independent plants: near-massless legs, stiff contact, no fan lag",
        "",
        "| controller | MuJoCo verdict | HROM verdict | COM difference max (mm) | attitude max (deg) |",
        "|---|---|---|---|---|",
    ]
    stiff = Scenario(params=STIFF)
    for c in CONTROLLERS:
        s = HromSettings(controller=c)
        mj, hr = run_mujoco(stiff, s), run_hrom(stiff, s, compare_vlip=False)
        com, att = _differences(mj.log, hr.log)
        lines.append(f"| {c} | {mj.summary['success']} | {hr.summary['success']} | {com:.2f} | {att:.2f} |")
    lines += [
        "",
        f"Targets: COM within {COM_MM:g} mm, attitude within {ATTITUDE_DEG:g} deg over the 10 s.",
        "",
        "## 2-3. Default legs and fan lag, 40 deg, mu 0.5",
        "",
        "| controller | verdict | slip per stance mean / max (mm) | mean total thrust, MuJoCo / HROM (N) | "
        "torque use max | contact force error mean (N) | wall s, MuJoCo / HROM | x real time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    scenario = Scenario()
    for c in CONTROLLERS:
        s = HromSettings(controller=c)
        mj, hr = run_mujoco(scenario, s), run_hrom(scenario, s, compare_vlip=False)
        m, failure = mj.summary["mujoco"], mj.summary["failure"]
        verdict = (
            "succeeds"
            if mj.summary["success"]
            else f"fails: {failure['constraint']} at {failure['time_s']:.2f} s"
        )
        slip = m["slip_per_stance_m"]
        w_mj, w_hr = mj.loop.wall_time_s, hr.loop.wall_time_s
        lines.append(
            f"| {c} | {verdict} | {1e3 * slip['mean']:.2f} / {1e3 * slip['max']:.2f} | "
            f"{_total_thrust(mj.log):.1f} / {_total_thrust(hr.log):.1f} | {m['torque_use_max']:.2f} | "
            f"{m['contact_force_error_N']['mean']:.2f} | {w_mj:.2f} / {w_hr:.2f} | "
            f"{scenario.duration / w_mj:.1f} / {scenario.duration / w_hr:.1f} |"
        )
        t = mj.loop.timings
        lines.append(
            f"|  | MuJoCo timings: MPC {t['mpc']:.2f} s, controller {t['controller']:.2f} s, "
            f"plant {t['plant']:.2f} s, other {t['other']:.2f} s |  |  |  |  |  |  |"
        )
    lines += ["", f"Target: the MuJoCo closed loop >= {REAL_TIME:g}x faster than real time."]
    write_result("mujoco.md", "\n".join(lines))


if __name__ == "__main__":
    main()
