"""The summary of a run (JSON-ready: no NaN, a value that does not apply is null) and its verdict.

Every run, on either plant, has one verdict in one vocabulary:

- ``success`` (bool): the run went to its end and no failing check was violated;
- ``failure``: null, or ``{"constraint": name, "time_s": t, "reason": text}`` for the check
  that failed first (ties in the order of the plant's checks; a diverged run that stopped says
  so in the reason);
- ``checks``: per check, ``violation_steps`` (rows violating it), ``first_violation_s`` and
  ``margin``, the worst normalised margin over the run (1 far from the limit, 0 at it, < 0
  beyond; null where there is no margin, e.g. for the MPC's status).

Checks (``VLIP_CHECKS``, ``HROM_CHECKS``): "mpc" (an MPC step not solved), "friction" (VLIP:
|lambda_x| > mu lambda_y; HROM: a foot outside its exact cone, or the feet unable to realise
the MPC's force and COP), "force_bounds" (VLIP: a force outside the MPC's bounds), "thrust"
(VLIP: the eq. 10 thrust beyond the four thrusters' sum; HROM: the desired wrench beyond the
fans, their limit or their cones), "fan_cone" (HROM: a fan's force more than ``FAN_ANGLE_TOL``
outside its cone about its axis, or beyond its thrust limit), "leg_length", "hip_angle",
"attitude" (HROM), "tracking" (the COM beyond
``Scenario.tracking_bound`` from the reference along the slope; HROM: or beyond
``HromSettings.offset_bound`` off the VLIP's height or plane) and "divergence" (the state left
the bounded region about the reference, see ``Scenario.diverged``, or the body was lost: the
run stopped). "thrust" is reported and does not fail a run (``REPORTED_ONLY``): a VLIP does
not model the thrusters' limit, and the HROM's allocation then keeps the moment and gives up
force, and the run shows what that costs. Force checks have a tolerance of ``CHECK_TOL``.

Every summary names its ``controller`` ("vlip": the VLIP MPC, alone on the VLIP plant or with
``HromController`` under it on the HROM; "hrom-mpc": ``wair.control.hrom_mpc.HromMpc``) and has a
``thrust`` block, the fans' total thrust against the statics' least (``thrust_block``).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict

import numpy as np

from ..control.hrom import posture_limits
from ..control.hrom_mpc_config import HromMpcSettings
from ..dynamics.hrom import Hrom
from ..params import LEGS, HuskyParams
from ..statics import ClimbStatics, StaticsSettings
from .scenario import SPEED_ERROR_MAX, Scenario
from .schema import LoopResult

#: Force tolerance of the constraint checks, N.
CHECK_TOL = 1e-6
VLIP_CHECKS = ("mpc", "friction", "force_bounds", "thrust", "tracking", "divergence")
HROM_CHECKS = (
    "mpc", "friction", "thrust", "fan_cone", "leg_length", "hip_angle", "attitude", "tracking", "divergence",
)  # fmt: skip
#: How far (rad) a fan's force may leave its cone before "fan_cone" fails (its rounding: the
#: allocation puts every thrust into its cone).
FAN_ANGLE_TOL = 1e-9
REPORTED_ONLY = ("thrust",)


def stats(a: np.ndarray) -> dict:
    """Mean, median, p99 and max of the finite entries of ``a`` (None for each if there are none)."""
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    if a.size == 0:
        return dict.fromkeys(("mean", "median", "p99", "max"))
    return {"mean": float(a.mean()), "median": float(np.median(a)), "p99": float(np.percentile(a, 99)),
            "max": float(a.max())}  # fmt: skip


def finite(x) -> float | None:
    """``float(x)``, or None where it is not finite."""
    return x if math.isfinite(x := float(x)) else None


def settling_time(t: np.ndarray, err: np.ndarray, t_from: float, band: float) -> float | None:
    """Time after ``t_from`` from which |err| stays within ``band`` to the end (None: never)."""
    after = t >= t_from - 1e-12
    if not after.any():
        return None
    ta, ea = t[after], np.abs(err[after])
    out = np.nonzero(ea > band)[0]
    if len(out) == 0:
        return 0.0
    if out[-1] == len(ea) - 1:
        return None
    return float(ta[out[-1] + 1] - t_from)


# ----------------------------------------------------------------------------- the verdict


def verdict(
    t: np.ndarray,
    order: tuple[str, ...],
    flags: dict[str, np.ndarray],
    margins: dict[str, float | None],
    reasons: dict[str, str],
    stop: tuple[float, str] | None,
) -> dict:
    """``success``, ``failure`` and ``checks`` (see the module docstring) of a run.

    ``flags``: check -> bool per log row (every check of ``order`` but "divergence", which is
    ``stop``: (time, why) the run stopped, or None); ``reasons``: check -> what was violated at
    its first violation.
    """
    checks = {}
    for name in order:
        if name == "divergence":
            steps, first = (0, None) if stop is None else (1, float(stop[0]))
        else:
            idx = np.flatnonzero(flags[name])
            steps, first = int(idx.size), (float(t[idx[0]]) if idx.size else None)
        margin = finite_or_none(margins[name])
        checks[name] = {"violation_steps": steps, "first_violation_s": first, "margin": margin}
    failing = [n for n in order if n not in REPORTED_ONLY and checks[n]["first_violation_s"] is not None]
    failure = None
    if failing:
        name = min(failing, key=lambda n: (checks[n]["first_violation_s"], order.index(n)))
        when = checks[name]["first_violation_s"]
        reason = stop[1] if name == "divergence" else reasons[name]
        for other in REPORTED_ONLY:
            first = checks.get(other, {}).get("first_violation_s")
            if first is not None and first <= when:
                reason += f" ({other} beyond its limit since {first:.3f} s)"
        if stop is not None and name != "divergence":
            reason += f"; the run stopped at {stop[0]:.3f} s: {stop[1]}"
        failure = {"constraint": name, "time_s": when, "reason": reason}
    return {"success": failure is None, "failure": failure, "checks": checks}


def finite_or_none(x: float | None) -> float | None:
    return None if x is None else finite(x)


def _first(mask: np.ndarray) -> int:
    idx = np.flatnonzero(mask)
    return int(idx[0]) if idx.size else -1


# ----------------------------------------------------------------------------- the thrust


@functools.lru_cache(maxsize=16)
def _statics(params_json: str, stride: float, pitch_max: float | None, lambda_min: float):
    """(``ClimbStatics``, pitch range (rad)) of ``controller_statics``: once per robot and settings."""
    params = HuskyParams(**json.loads(params_json))
    pitch_range = posture_limits(Hrom(params), stride) if pitch_max is None else (-pitch_max, pitch_max)
    settings = StaticsSettings(lambda_min=lambda_min, pitch_range=pitch_range)
    return ClimbStatics(params, settings=settings), pitch_range


def controller_statics(scenario: Scenario, pitch_max: float | None = None, lambda_min: float | None = None):
    """(the statics' least thrust, the pitch range (rad) searched) of ``scenario``'s climb: its robot
    and fans on the diagonal pair, ``lambda_min`` (N, default ``HromMpcSettings.foot_force_min``) a
    foot, the pitch within the controllers' range, ``posture_limits`` of the stride, or +-``pitch_max``
    (rad, ``HromSettings.posture_pitch_max``); (None, None) where no posture fits."""
    key = json.dumps(scenario.to_dict()["params"], sort_keys=True)
    lam = HromMpcSettings().foot_force_min if lambda_min is None else float(lambda_min)
    try:
        pitch_max = None if pitch_max is None else float(pitch_max)
        statics, pitch_range = _statics(key, scenario.stride, pitch_max, lam)
        return statics.solve(scenario.slope, scenario.mu, "pair"), pitch_range
    except ValueError:  # no posture within the range fits the legs, or a range beyond +-pi/2
        return None, None


def thrust_block(total: np.ndarray, per_fan_max: float | None, least, pitch_range) -> dict:
    """A summary's ``thrust`` from ``total`` (N per MPC step: the sum of the four fans' thrust
    magnitudes |t_i|; on the VLIP plant, whose thrust is one vector, |F|), the largest fan (N; None
    on the VLIP plant) and ``controller_statics``'s (least, pitch range): ``mean_total_N`` and
    ``max_total_N`` over the steps, ``max_per_fan_N``, ``static_minimum_N`` the statics' least of
    that total, ``static_feasible`` (no fan beyond T_max), ``static_pitch_range_deg`` and
    ``mean_over_static_minimum``; null where one does not apply (no posture fits, no thrust holds
    the robot, or the feet alone do)."""
    total = np.asarray(total, dtype=float)
    total = total[np.isfinite(total)]
    mean, top = (float(total.mean()), float(total.max())) if total.size else (None, None)
    static = None if least is None else finite(least.min_total_thrust_N)
    feasible = None if least is None else bool(least.feasible)
    pitch = None if pitch_range is None else [math.degrees(a) for a in pitch_range]
    return {"mean_total_N": mean, "max_total_N": top, "max_per_fan_N": finite_or_none(per_fan_max),
            "static_minimum_N": static, "static_feasible": feasible, "static_pitch_range_deg": pitch,
            "mean_over_static_minimum": mean / static if mean is not None and static else None}  # fmt: skip


# ----------------------------------------------------------------------------- the VLIP run


def vlip_checks(scenario: Scenario, log: dict, params: HuskyParams) -> tuple[dict, dict, dict]:
    """(flags, margins, reasons) of the checks of ``VLIP_CHECKS`` on a log of the VLIP's columns."""
    lx, ly = log["lambda_x"], log["lambda_y"]
    ex, ev = log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    mu, s = scenario.mu, scenario
    cone = mu * ly - np.abs(lx)
    bounds = np.minimum.reduce(
        [ly - s.lambda_min, s.lambda_y_max - ly, s.lambda_x_max - np.abs(lx)]
    )  # N, >= 0
    f_total = np.hypot(log["F_x"], log["F_y"])
    capacity = 4.0 * params.thruster_max_thrust
    flags = {
        "mpc": log["status"] != "solved",
        "friction": cone < -CHECK_TOL,
        "force_bounds": bounds < -CHECK_TOL,
        "thrust": f_total > capacity,
        "tracking": np.abs(ex) > s.tracking_bound,
    }
    span = max(s.lambda_y_max - s.lambda_min, s.lambda_x_max, 1e-300)
    margins = {
        "mpc": None,
        "friction": float(np.min(cone / np.maximum(mu * ly, 1e-300))),
        "force_bounds": float(np.min(bounds) / span),
        "thrust": float(1.0 - f_total.max() / capacity),
        "tracking": float(1.0 - np.abs(ex).max() / s.tracking_bound),
        "divergence": 1.0 - max(np.abs(ex).max() / s.divergence_bound, np.abs(ev).max() / SPEED_ERROR_MAX),
    }
    k = {name: _first(flag) for name, flag in flags.items()}
    reasons = {
        "mpc": f"MPC step not solved ({log['status'][k['mpc']]}), fallback {log['fallback'][k['mpc']]!r}",
        "friction": f"|lambda_x| = {abs(lx[k['friction']]):.6g} N beyond mu lambda_y = "
        f"{mu * ly[k['friction']]:.6g} N",
        "force_bounds": f"(lambda_x, lambda_y) = ({lx[k['force_bounds']]:.6g}, "
        f"{ly[k['force_bounds']]:.6g}) N outside the MPC's bounds",
        "thrust": f"|F| = {f_total[k['thrust']]:.4g} N beyond 4 x {params.thruster_max_thrust:g} N",
        "tracking": f"|x - x_ref| = {abs(ex[k['tracking']]):.3g} m beyond {s.tracking_bound:g} m",
    }
    return flags, margins, reasons


def motion_summary(
    scenario: Scenario, log: dict, params: HuskyParams, wall_time_s: float, substep_s: float
) -> dict:
    """The fields every run's summary has, from the columns of the VLIP's log (``LOG_COLUMNS``):
    inputs, MPC figures, tracking, friction cone, forces and the eq. 10 thrust."""
    t, status = log["t"], log["status"]
    ex, ev = log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    lx, ly, fx, fy = log["lambda_x"], log["lambda_y"], log["F_x"], log["F_y"]
    failures = status != "solved"
    kinds, counts = np.unique(status[failures].astype(str), return_counts=True)
    fb = log["fallback"].astype(str)
    ratio = np.abs(lx) / np.maximum(ly, 1e-300)
    margin = scenario.mu * ly - np.abs(lx)
    f_total = np.hypot(fx, fy)
    capacity = 4.0 * params.thruster_max_thrust
    band, t_step = 0.05 * abs(scenario.v_final - scenario.v_initial) or 0.01, scenario.step_time
    settle = None if t_step is None or t_step >= t[-1] + scenario.dt else settling_time(t, ev, t_step, band)
    a = scenario.slope
    weight_share = (fx * math.sin(a) + fy * math.cos(a)) / (params.mass * params.gravity)
    return {
        "inputs": scenario.to_dict() | {"plant_substep_s": substep_s},
        "steps": int(len(t)),
        "planned_steps": scenario.steps,
        "qp_failures": int(failures.sum()),
        "qp_failure_statuses": {str(k): int(c) for k, c in zip(kinds, counts, strict=True)},
        "fallbacks": {kind: int((fb == kind).sum()) for kind in ("plan", "hold", "active_set")},
        "relinearisations": int(np.sum(log["relinearised"])),
        "solve_time_us": stats(log["solve_us"]),
        "iterations": {"mean": float(np.mean(log["iterations"])), "max": int(np.max(log["iterations"]))},
        "tracking": {"bound_m": scenario.tracking_bound, "position_rmse_m": float(np.sqrt(np.mean(ex**2))),
                     "velocity_rmse_mps": float(np.sqrt(np.mean(ev**2))),
                     "position_max_abs_m": float(np.max(np.abs(ex))),
                     "velocity_max_abs_mps": float(np.max(np.abs(ev))), "settle_band_mps": float(band),
                     "velocity_settling_time_s": settle,
                     "final_position_error_m": float(ex[-1]), "final_velocity_error_mps": float(ev[-1])},
        "friction_cone": {"mu": scenario.mu, "max_ratio": float(ratio.max()),
                          "mean_ratio": float(ratio.mean()), "min_margin_N": float(margin.min()),
                          "violations": int(np.sum(margin < -CHECK_TOL))},
        "min_normal_force_N": float(ly.min()),
        "max_normal_force_N": float(ly.max()),
        "max_tangential_force_N": float(np.max(np.abs(lx))),
        "thrust_N": {"max_along": float(np.max(np.abs(fx))), "max_normal": float(np.max(np.abs(fy))),
                     "max_total": float(f_total.max()), "mean_total": float(f_total.mean()),
                     "capacity": capacity,
                     "steps_over_capacity": int(np.sum(f_total > capacity)),
                     "weight_share_mean": float(weight_share.mean())},
        "wall_time_s": float(wall_time_s),
        "realtime_factor": float(len(t) * scenario.dt / wall_time_s),
    }  # fmt: skip


def vlip_summary(
    scenario: Scenario,
    log: dict,
    params: HuskyParams,
    wall_time_s: float,
    substep_s: float,
    stop: tuple[float, str] | None,
) -> dict:
    """The summary of a VLIP run: its verdict (``VLIP_CHECKS``), ``thrust`` (of |F|, the eq. 10
    thrust) and ``motion_summary``."""
    flags, margins, reasons = vlip_checks(scenario, log, params)
    head = {"plant": "vlip", "controller": "vlip"}
    head |= verdict(log["t"], VLIP_CHECKS, flags, margins, reasons, stop)
    head["completed"] = stop is None and len(log["t"]) == scenario.steps
    thrust = thrust_block(np.hypot(log["F_x"], log["F_y"]), None, *controller_statics(scenario))
    return head | {"thrust": thrust} | motion_summary(scenario, log, params, wall_time_s, substep_s)


# ----------------------------------------------------------------------------- the HROM run


def _columns(log: dict, pattern: str) -> np.ndarray:
    """(n, 4) of the per-leg columns ``pattern.format(leg)``."""
    return np.column_stack([log[pattern.format(leg)] for leg in LEGS])


def hrom_checks(
    scenario: Scenario, settings, log: dict, params: HuskyParams, flags: dict[str, np.ndarray]
) -> tuple[dict, dict]:
    """(margins, reasons) of ``HROM_CHECKS`` on an HROM log and the loop's ``flags``."""
    att = _attitude_error(log)
    lengths, angles, cones, normals, contact = _legs(log)
    ex, ev = log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    offset = np.maximum(np.abs(log["com_s_z"] - params.vlip_height), np.abs(log["com_s_y"]))
    f_max, a_max = params.thruster_max_thrust, params.hip_angle_max
    l_min, l_max = params.leg_length_min, params.leg_length_max
    length_margin = np.minimum(lengths - l_min, l_max - lengths)
    friction = np.nanmin(cones / np.maximum(scenario.mu * normals, 1e-9)) if contact.any() else None
    lost = [np.max(np.abs(ex)) / scenario.divergence_bound, np.max(np.abs(ev)) / SPEED_ERROR_MAX]
    lost += [np.max(att) / settings.divergence_attitude, np.max(offset) / settings.divergence_offset]
    margins = {
        "mpc": None,
        "friction": finite_or_none(friction),
        "thrust": float(1.0 - np.max(log["thrust_needed_max"]) / f_max),
        "fan_cone": _fan_cone_margin(log, params),
        "leg_length": float(np.min(length_margin) / (l_max - l_min)),
        "hip_angle": float(1.0 - np.max(angles) / a_max),
        "attitude": float(1.0 - np.max(att) / settings.attitude_bound),
        "tracking": 1.0
        - max(np.max(np.abs(ex)) / scenario.tracking_bound, np.max(offset) / settings.offset_bound),
        "divergence": float(1.0 - max(lost)),
    }
    k = {name: max(_first(flag), 0) for name, flag in flags.items()}  # first violations
    k_f, k_l, k_a, k_t = k["friction"], k["leg_length"], k["hip_angle"], k["tracking"]
    leg_l, leg_a = int(np.argmin(length_margin[k_l])), int(np.argmax(angles[k_a]))
    fan_angles, fan_norms, k_c = (
        _columns(log, "thrust_{}_angle"),
        _columns(log, "thrust_{}_norm"),
        k["fan_cone"],
    )
    over = np.maximum(fan_angles[k_c] - params.thruster_deflection, fan_norms[k_c] / f_max - 1)
    leg_c = int(np.argmax(over))
    reasons = {
        "mpc": f"MPC step not solved ({log['status'][k['mpc']]}), fallback {log['fallback'][k['mpc']]!r}",
        "friction": f"foot cone margin {np.nanmin(cones[k_f]):.3g} N, residual of the MPC's force and COP "
        f"{log['dist_residual'][k_f]:.3g}",
        "thrust": f"a thruster needs {log['thrust_needed_max'][k['thrust']]:.4g} N, limit {f_max:g} N",
        "fan_cone": f"fan {LEGS[leg_c]} at {math.degrees(fan_angles[k_c, leg_c]):.6g} deg from its axis "
        f"({fan_angles[k_c, leg_c] - params.thruster_deflection:.3g} rad beyond its cone of "
        f"{math.degrees(params.thruster_deflection):g} deg), {fan_norms[k_c, leg_c]:.6g} N "
        f"(limit {f_max:g} N)",
        "leg_length": f"leg {LEGS[leg_l]} length {lengths[k_l, leg_l]:.4g} m outside "
        f"[{l_min:g}, {l_max:g}] m",
        "hip_angle": f"leg {LEGS[leg_a]} hip angle {math.degrees(angles[k_a, leg_a]):.1f} deg beyond "
        f"{math.degrees(a_max):.1f} deg",
        "attitude": f"attitude error {math.degrees(att[k['attitude']]):.1f} deg beyond "
        f"{math.degrees(settings.attitude_bound):g} deg",
        "tracking": f"COM {abs(ex[k_t]):.3g} m from the reference along the slope (bound "
        f"{scenario.tracking_bound:g} m), {offset[k_t]:.3g} m off the VLIP's height or plane (bound "
        f"{settings.offset_bound:g} m)",
    }
    return margins, reasons


def _fan_cone_margin(log: dict, params: HuskyParams) -> float:
    """The least of 1 - angle / deflection (free-direction fans: none) and 1 - |t| / T_max."""
    norms = _columns(log, "thrust_{}_norm")
    margin = 1.0 - float(np.max(norms)) / params.thruster_max_thrust
    if params.thruster_deflection < math.pi:
        angles = _columns(log, "thrust_{}_angle")
        margin = min(margin, 1.0 - float(np.max(angles)) / max(params.thruster_deflection, FAN_ANGLE_TOL))
    return margin


def _attitude_error(log: dict) -> np.ndarray:
    """|attitude error| per row, rad."""
    return np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2)


def _legs(log: dict) -> tuple[np.ndarray, ...]:
    """(n, 4) per leg: lengths (m), hip angles max(|phi|, |gamma|) (rad), cone margins and normal
    forces (N), stance (bool)."""
    angles = np.maximum(np.abs(_columns(log, "phi_{}")), np.abs(_columns(log, "gamma_{}")))
    cones, normals = _columns(log, "cone_margin_{}"), _columns(log, "f_{}_z")
    return _columns(log, "l_{}"), angles, cones, normals, _columns(log, "contact_{}") > 0


def _hrom_attitude(log: dict, settings) -> dict:
    att, posture, pitch = _attitude_error(log), np.degrees(log["posture_pitch"]), np.degrees(log["pitch"])
    omega = np.sqrt(log["omega_x"] ** 2 + log["omega_y"] ** 2 + log["omega_z"] ** 2)
    return {"bound_deg": math.degrees(settings.attitude_bound), "max_error_deg": float(np.degrees(att.max())),
            "rms_error_deg": float(np.degrees(np.sqrt(np.mean(att**2)))),
            "posture_pitch_deg": {"min": float(posture.min()), "max": float(posture.max()),
                                  "mean": float(posture.mean())},
            "body_pitch_deg": {"min": float(pitch.min()), "max": float(pitch.max())},
            "max_roll_deg": float(np.degrees(np.abs(log["roll"]).max())),
            "max_angular_velocity_rad_s": float(omega.max())}  # fmt: skip


def _hrom_legs_and_feet(log: dict, params: HuskyParams, mu: float, qps: bool) -> dict:
    """Legs and feet; ``qps`` False (hrom-mpc: no distribution QP) nulls the distribution's figures."""
    lengths, angles, cones, normals, contact = _legs(log)
    tangential = np.hypot(_columns(log, "f_{}_x"), _columns(log, "f_{}_y"))
    use = np.where(contact, tangential / np.maximum(mu * normals, 1e-300), np.nan)
    on = contact.any()
    return {
        "legs": {"length_range_m": [float(lengths.min()), float(lengths.max())],
                 "length_limits_m": [params.leg_length_min, params.leg_length_max],
                 "max_hip_angle_deg": float(np.degrees(angles.max())),
                 "hip_angle_limit_deg": math.degrees(params.hip_angle_max)},
        "feet": {"mu": mu, "min_cone_margin_N": finite(np.nanmin(cones)) if on else None,
                 "max_friction_use": finite(np.nanmax(use)) if on else None,
                 "min_normal_force_N": finite(np.nanmin(np.where(contact, normals, np.nan))) if on else None,
                 "distribution_max_residual": float(np.max(log["dist_residual"])) if qps else None,
                 "distribution_time_us": stats(log["dist_solve_us"]) if qps else None},
    }  # fmt: skip


def _hrom_thrust(log: dict, params: HuskyParams, saturated_steps: int, qps: bool) -> dict:
    """The fans: their model, the thrust and angles used, what the task needed and saturation;
    ``max_resultant_N`` the largest |sum_i t_i| (the fans' total force); ``qps`` False (hrom-mpc:
    no allocation QP) nulls the allocation's figures.

    A step where no thrust within the fans' cones realises the desired wrench needs inf
    (``cone_limited_steps`` counts them): ``needed_max_N`` is the largest finite need (null if
    none), ``needed_median_N`` and ``needed_over_limit`` null if inf."""
    f_max = params.thruster_max_thrust
    norms, angles = _columns(log, "thrust_{}_norm"), _columns(log, "thrust_{}_angle")
    free = params.thruster_deflection >= math.pi
    total = sum(np.column_stack([log[f"thrust_{leg}_{a}"] for a in "xyz"]) for leg in LEGS)
    needed = log["thrust_needed_max"]
    return {
        "limit_per_thruster_N": f_max,
        "fan_model": {"axes_body": np.asarray(params.thruster_axes).tolist(),
                      "deflection_deg": math.degrees(params.thruster_deflection), "max_thrust_N": f_max,
                      "model": "free direction" if free else "body-fixed",
                      "held_in": "world" if free else "fan frames"},
        "max_angle_deg": finite(np.degrees(np.nanmax(angles))) if np.isfinite(angles).any() else None,
        "max_per_thruster_N": float(norms.max()),
        "total_median_N": float(np.median(norms.sum(axis=1))),
        "needed_max_N": stats(needed)["max"],
        "needed_median_N": finite(np.median(needed)),
        "needed_over_limit": finite(np.max(needed) / f_max),
        "cone_limited_steps": int(np.sum(np.isinf(needed))),
        "saturated_steps": int(saturated_steps),
        "saturated_fraction": float(saturated_steps / max(len(needed), 1)),
        "max_resultant_N": float(np.linalg.norm(total, axis=1).max()),
        "weight_share_mean": float(np.mean(total[:, 2]) / (params.mass * params.gravity)),
        "max_wrench_residual": float(np.max(log["alloc_residual"])) if qps else None,
        "allocation_time_us": stats(log["alloc_solve_us"]) if qps else None,
    }  # fmt: skip


def _hrom_com(log: dict, scenario: Scenario, settings, params: HuskyParams, vlip_log: dict | None) -> dict:
    x_err = log["x"] - log["x_ref"]
    vs_vlip_max = vs_vlip_rms = None
    if vlip_log is not None:
        k = min(len(log["t"]), len(vlip_log["t"]))
        vs_vlip = log["x"][:k] - vlip_log["x"][:k]
        vs_vlip_max, vs_vlip_rms = float(np.abs(vs_vlip).max()), float(np.sqrt(np.mean(vs_vlip**2)))
    pred = log["model_pred_error"]
    return {
        "tracking_max_abs_m": float(np.abs(x_err).max()),
        "tracking_bound_m": scenario.tracking_bound,
        "vs_vlip_run_max_abs_m": vs_vlip_max,
        "vs_vlip_run_rms_m": vs_vlip_rms,
        "model_one_step_prediction_max_abs_m": stats(np.abs(pred))["max"],
        "normal_offset_max_abs_m": float(np.abs(log["com_s_z"] - params.vlip_height).max()),
        "lateral_offset_max_abs_m": float(np.abs(log["com_s_y"]).max()),
        "offset_bound_m": settings.offset_bound,
    }  # fmt: skip


def hrom_summary(scenario: Scenario, settings, loop: LoopResult, params: HuskyParams, vlip_log=None) -> dict:
    """The summary of an HROM run: its verdict (``HROM_CHECKS``), ``thrust`` (of the fans' |t_i|),
    ``motion_summary`` of the HROM's COM and the "hrom" block (SI units, angles in degrees)."""
    log, n, qps = loop.log, len(loop.log["t"]), settings.controller != "hrom-mpc"
    margins, reasons = hrom_checks(scenario, settings, log, params, loop.flags)
    head = {"plant": "hrom", "controller": settings.controller}
    head |= verdict(log["t"], HROM_CHECKS, loop.flags, margins, reasons, loop.stop)
    head["completed"] = loop.stop is None and n == scenario.steps
    body = motion_summary(scenario, log, params, loop.wall_time_s, scenario.dt / scenario.substeps)
    saturated = head["checks"]["thrust"]["violation_steps"]
    # On the HROM a step is over capacity when one thruster saturates, not only when the total
    # eq. 10 thrust exceeds the four thrusters' sum (the VLIP run's test).
    body["thrust_N"]["steps_over_capacity"] = saturated
    settings_dict = {k: (float(v) if isinstance(v, float) else v) for k, v in asdict(settings).items()}
    hrom = {
        "settings": settings_dict,
        "gait_steps": int(loop.steps),
        "attitude": _hrom_attitude(log, settings),
    }
    hrom |= _hrom_legs_and_feet(log, params, scenario.mu, qps)
    hrom["thrust"] = _hrom_thrust(log, params, saturated, qps)
    hrom["com"] = _hrom_com(log, scenario, settings, params, vlip_log)
    hrom["timings_s"] = {k: float(v) for k, v in loop.timings.items()}
    norms = _columns(log, "thrust_{}_norm")
    least = controller_statics(scenario, settings.posture_pitch_max, settings.mpc.foot_force_min)
    thrust = thrust_block(norms.sum(axis=1), np.nanmax(norms) if np.isfinite(norms).any() else None, *least)
    return head | {"thrust": thrust} | body | {"hrom": hrom}
