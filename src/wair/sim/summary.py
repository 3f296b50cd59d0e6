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
"""

from __future__ import annotations

import math

import numpy as np

from ..params import LEGS, HuskyParams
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
        return {"mean": None, "median": None, "p99": None, "max": None}
    return {
        "mean": float(a.mean()),
        "median": float(np.median(a)),
        "p99": float(np.percentile(a, 99)),
        "max": float(a.max()),
    }


def finite(x) -> float | None:
    """``float(x)``, or None where it is not finite."""
    x = float(x)
    return x if math.isfinite(x) else None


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
        checks[name] = {
            "violation_steps": steps,
            "first_violation_s": first,
            "margin": finite_or_none(margins[name]),
        }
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


# ----------------------------------------------------------------------------- the VLIP run


def vlip_checks(scenario: Scenario, log: dict, params: HuskyParams) -> tuple[dict, dict, dict]:
    """(flags, margins, reasons) of the checks of ``VLIP_CHECKS`` on a log of the VLIP's columns."""
    lx, ly = log["lambda_x"], log["lambda_y"]
    ex = log["x"] - log["x_ref"]
    ev = log["xdot"] - log["xdot_ref"]
    mu, s = scenario.mu, scenario
    cone = mu * ly - np.abs(lx)
    bounds = np.minimum.reduce(
        [ly - s.lambda_min, s.lambda_y_max - ly, s.lambda_x_max - np.abs(lx)]
    )  # N, >= 0 inside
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
        "divergence": float(
            1.0 - max(np.abs(ex).max() / s.divergence_bound, np.abs(ev).max() / SPEED_ERROR_MAX)
        ),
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
    t = log["t"]
    ex = log["x"] - log["x_ref"]
    ev = log["xdot"] - log["xdot_ref"]
    lx, ly = log["lambda_x"], log["lambda_y"]
    fx, fy = log["F_x"], log["F_y"]
    status = log["status"]
    failures = status != "solved"
    kinds, counts = np.unique(status[failures].astype(str), return_counts=True)
    fb = log["fallback"].astype(str)
    ratio = np.abs(lx) / np.maximum(ly, 1e-300)
    margin = scenario.mu * ly - np.abs(lx)
    f_total = np.hypot(fx, fy)
    capacity = 4.0 * params.thruster_max_thrust
    band = 0.05 * abs(scenario.v_final - scenario.v_initial) or 0.01
    stepped = scenario.t_step < t[-1] + scenario.dt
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
        "tracking": {
            "bound_m": scenario.tracking_bound,
            "position_rmse_m": float(np.sqrt(np.mean(ex**2))),
            "velocity_rmse_mps": float(np.sqrt(np.mean(ev**2))),
            "position_max_abs_m": float(np.max(np.abs(ex))),
            "velocity_max_abs_mps": float(np.max(np.abs(ev))),
            "settle_band_mps": float(band),
            "velocity_settling_time_s": settling_time(t, ev, scenario.t_step, band) if stepped else None,
            "final_position_error_m": float(ex[-1]),
            "final_velocity_error_mps": float(ev[-1]),
        },
        "friction_cone": {
            "mu": scenario.mu,
            "max_ratio": float(ratio.max()),
            "mean_ratio": float(ratio.mean()),
            "min_margin_N": float(margin.min()),
            "violations": int(np.sum(margin < -CHECK_TOL)),
        },
        "min_normal_force_N": float(ly.min()),
        "max_normal_force_N": float(ly.max()),
        "max_tangential_force_N": float(np.max(np.abs(lx))),
        "thrust_N": {
            "max_along": float(np.max(np.abs(fx))),
            "max_normal": float(np.max(np.abs(fy))),
            "max_total": float(f_total.max()),
            "mean_total": float(f_total.mean()),
            "capacity": capacity,
            "steps_over_capacity": int(np.sum(f_total > capacity)),
            "weight_share_mean": float(weight_share.mean()),
        },
        "wall_time_s": float(wall_time_s),
        "realtime_factor": float(len(t) * scenario.dt / wall_time_s),
    }


def vlip_summary(
    scenario: Scenario,
    log: dict,
    params: HuskyParams,
    wall_time_s: float,
    substep_s: float,
    stop: tuple[float, str] | None,
) -> dict:
    """The summary of a VLIP run: its verdict (``VLIP_CHECKS``) and ``motion_summary``."""
    flags, margins, reasons = vlip_checks(scenario, log, params)
    head = {"plant": "vlip"} | verdict(log["t"], VLIP_CHECKS, flags, margins, reasons, stop)
    head["completed"] = stop is None and len(log["t"]) == scenario.steps
    return head | motion_summary(scenario, log, params, wall_time_s, substep_s)


# ----------------------------------------------------------------------------- the HROM run


def _columns(log: dict, pattern: str) -> np.ndarray:
    """(n, 4) of the per-leg columns ``pattern.format(leg)``."""
    return np.column_stack([log[pattern.format(leg)] for leg in LEGS])


def hrom_checks(
    scenario: Scenario, settings, log: dict, params: HuskyParams, flags: dict[str, np.ndarray]
) -> tuple[dict, dict]:
    """(margins, reasons) of ``HROM_CHECKS`` on an HROM log and the loop's ``flags``."""
    att = np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2)
    cones, normals = _columns(log, "cone_margin_{}"), _columns(log, "f_{}_z")
    contact = _columns(log, "contact_{}") > 0
    lengths = _columns(log, "l_{}")
    angles = np.maximum(np.abs(_columns(log, "phi_{}")), np.abs(_columns(log, "gamma_{}")))
    ex, ev = log["x"] - log["x_ref"], log["xdot"] - log["xdot_ref"]
    offset = np.maximum(np.abs(log["com_s_z"] - params.vlip_height), np.abs(log["com_s_y"]))
    f_max, a_max = params.thruster_max_thrust, params.hip_angle_max
    l_min, l_max = params.leg_length_min, params.leg_length_max
    length_margin = np.minimum(lengths - l_min, l_max - lengths)
    margins = {
        "mpc": None,
        "friction": float(np.nanmin(cones / np.maximum(scenario.mu * normals, 1e-9)))
        if contact.any()
        else None,
        "thrust": float(1.0 - np.max(log["thrust_needed_max"]) / f_max),
        "fan_cone": _fan_cone_margin(log, params),
        "leg_length": float(np.min(length_margin) / (l_max - l_min)),
        "hip_angle": float(1.0 - np.max(angles) / a_max),
        "attitude": float(1.0 - np.max(att) / settings.attitude_bound),
        "tracking": float(
            1.0 - max(np.max(np.abs(ex)) / scenario.tracking_bound, np.max(offset) / settings.offset_bound)
        ),
        "divergence": float(
            1.0
            - max(
                np.max(np.abs(ex)) / scenario.divergence_bound,
                np.max(np.abs(ev)) / SPEED_ERROR_MAX,
                np.max(att) / settings.divergence_attitude,
                np.max(offset) / settings.divergence_offset,
            )
        ),
    }
    k = {name: max(_first(flag), 0) for name, flag in flags.items()}  # first violations
    k_f, k_l, k_a, k_t = k["friction"], k["leg_length"], k["hip_angle"], k["tracking"]
    leg_l, leg_a = int(np.argmin(length_margin[k_l])), int(np.argmax(angles[k_a]))
    fan_angles, fan_norms, k_c = (
        _columns(log, "thrust_{}_angle"),
        _columns(log, "thrust_{}_norm"),
        k["fan_cone"],
    )
    leg_c = int(
        np.argmax(np.maximum(fan_angles[k_c] - params.thruster_deflection, fan_norms[k_c] / f_max - 1))
    )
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


def _hrom_attitude(log: dict, settings) -> dict:
    att = np.sqrt(log["att_x"] ** 2 + log["att_y"] ** 2 + log["att_z"] ** 2)
    posture = np.degrees(log["posture_pitch"])
    omega = np.sqrt(log["omega_x"] ** 2 + log["omega_y"] ** 2 + log["omega_z"] ** 2)
    return {
        "bound_deg": math.degrees(settings.attitude_bound),
        "max_error_deg": float(np.degrees(att.max())),
        "rms_error_deg": float(np.degrees(np.sqrt(np.mean(att**2)))),
        "posture_pitch_deg": {
            "min": float(posture.min()),
            "max": float(posture.max()),
            "mean": float(posture.mean()),
        },
        "body_pitch_deg": {
            "min": float(np.degrees(log["pitch"].min())),
            "max": float(np.degrees(log["pitch"].max())),
        },
        "max_roll_deg": float(np.degrees(np.abs(log["roll"]).max())),
        "max_angular_velocity_rad_s": float(omega.max()),
    }


def _hrom_legs_and_feet(log: dict, params: HuskyParams, mu: float) -> dict:
    lengths = _columns(log, "l_{}")
    angles = np.maximum(np.abs(_columns(log, "phi_{}")), np.abs(_columns(log, "gamma_{}")))
    cones, normals = _columns(log, "cone_margin_{}"), _columns(log, "f_{}_z")
    tangential = np.hypot(_columns(log, "f_{}_x"), _columns(log, "f_{}_y"))
    contact = _columns(log, "contact_{}") > 0
    use = np.where(contact, tangential / np.maximum(mu * normals, 1e-300), np.nan)
    return {
        "legs": {
            "length_range_m": [float(lengths.min()), float(lengths.max())],
            "length_limits_m": [params.leg_length_min, params.leg_length_max],
            "max_hip_angle_deg": float(np.degrees(angles.max())),
            "hip_angle_limit_deg": math.degrees(params.hip_angle_max),
        },
        "feet": {
            "mu": mu,
            "min_cone_margin_N": finite(np.nanmin(cones)) if contact.any() else None,
            "max_friction_use": finite(np.nanmax(use)) if contact.any() else None,
            "min_normal_force_N": finite(np.nanmin(np.where(contact, normals, np.nan)))
            if contact.any()
            else None,
            "distribution_max_residual": float(np.max(log["dist_residual"])),
            "distribution_time_us": stats(log["dist_solve_us"]),
        },
    }


def _hrom_thrust(log: dict, params: HuskyParams, saturated_steps: int) -> dict:
    """The fans: their model, the thrust and angles used, what the task needed and saturation.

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
        "fan_model": {
            "axes_body": np.asarray(params.thruster_axes).tolist(),
            "deflection_deg": math.degrees(params.thruster_deflection),
            "max_thrust_N": f_max,
            "model": "free direction" if free else "body-fixed",
            "held_in": "world" if free else "fan frames",
        },
        "max_angle_deg": finite(np.degrees(np.nanmax(angles))) if np.isfinite(angles).any() else None,
        "max_per_thruster_N": float(norms.max()),
        "total_median_N": float(np.median(norms.sum(axis=1))),
        "needed_max_N": stats(needed)["max"],
        "needed_median_N": finite(np.median(needed)),
        "needed_over_limit": finite(np.max(needed) / f_max),
        "cone_limited_steps": int(np.sum(np.isinf(needed))),
        "saturated_steps": int(saturated_steps),
        "saturated_fraction": float(saturated_steps / max(len(needed), 1)),
        "max_total_N": float(np.linalg.norm(total, axis=1).max()),
        "weight_share_mean": float(np.mean(total[:, 2]) / (params.mass * params.gravity)),
        "max_wrench_residual": float(np.max(log["alloc_residual"])),
        "allocation_time_us": stats(log["alloc_solve_us"]),
    }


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
        "model_one_step_prediction_max_abs_m": finite(np.nanmax(np.abs(pred)))
        if np.isfinite(pred).any()
        else None,
        "normal_offset_max_abs_m": float(np.abs(log["com_s_z"] - params.vlip_height).max()),
        "lateral_offset_max_abs_m": float(np.abs(log["com_s_y"]).max()),
        "offset_bound_m": settings.offset_bound,
    }


def hrom_summary(scenario: Scenario, settings, loop: LoopResult, params: HuskyParams, vlip_log=None) -> dict:
    """The summary of an HROM run: its verdict (``HROM_CHECKS``), ``motion_summary`` of the
    HROM's COM and the "hrom" block (SI units, angles in degrees)."""
    from dataclasses import asdict

    log, n = loop.log, len(loop.log["t"])
    margins, reasons = hrom_checks(scenario, settings, log, params, loop.flags)
    head = {"plant": "hrom"} | verdict(log["t"], HROM_CHECKS, loop.flags, margins, reasons, loop.stop)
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
    hrom |= _hrom_legs_and_feet(log, params, scenario.mu)
    hrom["thrust"] = _hrom_thrust(log, params, saturated)
    hrom["com"] = _hrom_com(log, scenario, settings, params, vlip_log)
    hrom["timings_s"] = {k: float(v) for k, v in loop.timings.items()}
    return head | body | {"hrom": hrom}
