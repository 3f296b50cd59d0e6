"""The shapes of a run's data: the columns of the logs of both runs (types, units and frames)
and the HROM loop's result.

A log is a dict column name -> array with one row per MPC step: the state at the sample time
t, the inputs held over [t, t + dt]. The VLIP run's log has ``LOG_COLUMNS``; the HROM run's
has ``LOG_COLUMNS`` (for the HROM's COM along the slope) followed by ``hrom_columns()``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import LEGS

#: Columns of the VLIP run's log, in order (units and frames in ``COLUMN_DOC``).
LOG_COLUMNS = (
    "t", "x", "xdot", "x_ref", "xdot_ref", "x_cop", "lambda_x", "lambda_y", "F_x", "F_y", "xddot",
    "solve_us", "iterations", "status", "fallback", "relinearised",
)  # fmt: skip
#: Columns holding text, and integers; every other column holds floats.
TEXT_COLUMNS = ("status", "fallback")
INTEGER_COLUMNS = ("iterations", "relinearised")

#: Units and frames of the columns (by name or prefix), slope frame S unless said otherwise.
COLUMN_DOC = {
    "t": "time of the sample, s",
    "x, xdot": "COM position (m) and velocity (m/s) along the slope at the sample",
    "x_ref, xdot_ref": "reference position (m) and velocity (m/s)",
    "x_cop": "COP along the slope, m (the midpoint of the stance footholds)",
    "lambda_x, lambda_y": "ground reaction applied over the step, N, with the signs of eq. 10",
    "F_x, F_y": "thrust of eq. 10 (yddot = 0), N, along and normal to the slope",
    "xddot": "COM acceleration of eq. 12 at the sample, m/s^2",
    "solve_us": "wall time of the whole MPC step, us",
    "iterations": "ProxSuite iterations",
    "status": 'the MPC step: "solved" or why not',
    "fallback": '"" (the solution), "plan" or "hold" (see wair.control.mpc)',
    "relinearised": "1 if the MPC re-linearised its model at this step",
    # The HROM's columns.
    "p_": "body COM position, m, world",
    "roll, pitch, yaw": "body ZYX Euler angles (the paper's Phi_B), rad",
    "att_": "attitude error, rotation vector of R_WB R_target', rad, world",
    "posture_pitch": "attitude target: pitch about S-y from the slope-aligned pose, rad",
    "v_": "COM velocity, m/s, world",
    "omega_": "body angular velocity, rad/s, world",
    "com_s_, comdot_s_": "COM lateral (y) and normal (z) position and velocity in the slope frame S, m, m/s",
    "stance_pair": "0: FR+HL in stance, 1: FL+HR",
    "contact_<leg>": "1 if the leg is in stance",
    "f_<leg>_": "foot force on the robot, N, slope frame (x along, y lateral, z normal); 0 in swing",
    "cone_margin_<leg>": "mu f_z - |f_t| of the exact friction cone, N (NaN in swing)",
    "dist_": "force-distribution QP: max |residual| (N, N m), iterations, wall time (us); 0 under"
    " hrom-mpc, whose MPC chooses the foot forces itself",
    "foot_<leg>_": "foot position, m, world (stance: the foothold; swing: the swing path)",
    "phi_, gamma_, l_": "leg states (eq. 2): rad, rad, m",
    "leg_margin_<leg>": "least margin to the leg limits, min(l - l_min, l_max - l, a_max - |phi|,"
    " a_max - |gamma|), m or rad (< 0: violated)",
    "thrust_<k>_x/y/z, _norm": "fan k's force, N, world, at the sample, and its magnitude",
    "thrust_<k>_angle": "angle of fan k's force from its axis (R_WB thruster_axes[k]), rad",
    "thrust_needed_max": "largest fan thrust the desired wrench asks for whatever the limit, N (the"
    " minimum-norm allocation; body-fixed fans outside their cones: the allocation within them)",
    "thrust_saturated": "1 if the desired wrench was beyond the fans (their limit or cones)",
    "alloc_": "thrust-allocation: max |residual| (N, N m), QP iterations (0: closed form), wall time"
    " (us); 0 under hrom-mpc, whose MPC chooses the thrusts itself",
    "thrust_F_s_": "thrusters' total desired force, N, slope frame (x, z: eq. 10's F_x, F_y)",
    "wrench_": "thrusters' desired wrench about the COM, N and N m, world",
    "model_pred_x": "the controller's model's prediction of x at the next row from this row's state and"
    " input, m: the VLIP's (eq. 12) under --controller vlip, the linearised HROM's under hrom-mpc",
    "model_pred_error": "the HROM's x at the next row minus that prediction, m",
    # The MuJoCo plant's columns (wair.sim.mujoco_loop.MUJOCO_COLUMNS).
    "mj_f_<leg>_": "the engine's measured contact force on the foot, N, slope frame, mean over the step",
    "slip_<leg>": "slip of a stance foot since touch-down, m (NaN in swing or before touch-down)",
    "mj_torque_use": "largest |requested joint torque| / its limit of the stance legs over the step",
    "mj_thrust_sum": "sum of the fans' realised (lagged) thrust magnitudes at the end of the step, N",
}


def hrom_columns() -> list[str]:
    """Names of the HROM columns of the log, after ``LOG_COLUMNS`` (units in ``COLUMN_DOC``)."""
    cols = ["p_x", "p_y", "p_z", "roll", "pitch", "yaw", "att_x", "att_y", "att_z", "posture_pitch"]
    cols += ["v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z"]
    cols += ["com_s_y", "com_s_z", "comdot_s_y", "comdot_s_z", "stance_pair"]
    for leg in LEGS:
        cols += [f"contact_{leg}", f"f_{leg}_x", f"f_{leg}_y", f"f_{leg}_z", f"cone_margin_{leg}"]
    cols += ["dist_residual", "dist_iterations", "dist_solve_us"]
    for leg in LEGS:
        cols += [f"foot_{leg}_x", f"foot_{leg}_y", f"foot_{leg}_z"]
    for leg in LEGS:
        cols += [f"phi_{leg}", f"gamma_{leg}", f"l_{leg}"]
    cols += [f"leg_margin_{leg}" for leg in LEGS]
    for k in LEGS:
        cols += [f"thrust_{k}_x", f"thrust_{k}_y", f"thrust_{k}_z", f"thrust_{k}_norm", f"thrust_{k}_angle"]
    cols += ["thrust_needed_max", "thrust_saturated", "alloc_residual", "alloc_iterations", "alloc_solve_us"]
    cols += ["thrust_F_s_x", "thrust_F_s_y", "thrust_F_s_z"]
    cols += ["wrench_F_x", "wrench_F_y", "wrench_F_z", "wrench_tau_x", "wrench_tau_y", "wrench_tau_z"]
    cols += ["model_pred_x", "model_pred_error"]
    return cols


@dataclass
class LoopResult:
    """What ``closed_loop`` returns.

    ``log``: column -> array, one row per MPC step (state at t, input held over [t, t + dt]),
    columns ``LOG_COLUMNS`` then ``hrom_columns()``; ``flags``: check -> bool per row (the checks
    of ``HROM_CHECKS`` but "divergence"); ``stop``: (time (s), why) the run was stopped because
    the body was lost, or None if it ran to the end; ``steps``: gait steps taken;
    ``wall_time_s``; ``timings``: wall time (s) spent in the MPC, the controller (distribution,
    wrench, allocation), the plant (RK4) and the rest (gait, legs, checks, log).
    """

    log: dict[str, np.ndarray]
    flags: dict[str, np.ndarray]
    stop: tuple[float, str] | None
    steps: int
    wall_time_s: float
    timings: dict[str, float]
