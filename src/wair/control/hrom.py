"""The HROM controller under the VLIP MPC: attitude, posture and the controller itself.

Everything below the VLIP MPC (``wair.Mpc``) in the stack of ``wair.sim.hrom``:

1. ``wair.control.contact``: the foot forces (``ForceDistribution``) and thruster forces
   (``ThrustAllocator``) that realise the MPC's wrench;
2. ``AttitudeLaw``: a PD on SO(3) to a target attitude, and ``posture_pitch`` /
   ``posture_limits`` (on ``wair.geometry.footholds``): the target (thrust vectoring by posture) and the leg
   geometry that bounds it;
3. ``HromController``: 1-2 put together under the MPC, one call per MPC step.

Frames (SI units, radians; rotations from ``wair.geometry``):

- World W: z up, gravity ``-g e_z``. Slope S: W rotated by the slope angle alpha about the
  world y axis, ``R_WS = Ry(-alpha)``, so S-x = [cos a, 0, sin a] points up the slope and
  S-z = [-sin a, 0, cos a] is the slope normal (the VLIP's y). S-y = W-y is lateral. The slope
  surface is the plane S-z = 0 through the world origin.
- Body B: ``R_WB = Rz(yaw) Ry(pitch) Rx(roll)``; the slope-aligned pose is ``R_WB = R_WS``,
  i.e. roll = yaw = 0 and pitch = -alpha.
- The VLIP's ground force (lambda_x, lambda_y) of eq. 10 is the physical force
  ``(-lambda_x, 0, lambda_y)`` in S on the robot (eq. 10: m xddot = -lambda_x - m g sin a + F_x).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dynamics.hrom import Hrom
from ..geometry import cross, footholds, moment, rot_y, rotation_log, slope_rotation
from .contact import Allocation, Distribution, ForceDistribution, ThrustAllocator
from .hrom_mpc_config import HromMpcSettings

#: The controllers of an HROM run: "vlip", the paper's VLIP MPC with ``HromController`` under it;
#: "hrom-mpc", ``wair.control.hrom_mpc.HromMpc`` on the full 3D HROM.
CONTROLLERS = ("vlip", "hrom-mpc")

#: The stance pairs of the diagonal gait (leg indices FR, HR, FL, HL = 0-3): FR+HL, FL+HR.
STANCE_PAIRS = ((0, 3), (2, 1))

# ----------------------------------------------------------------------------- attitude


@dataclass
class AttitudeLaw:
    """World torque that holds the body at a target attitude: a PD on SO(3), scaled by inertia.

    ``tau = I_W (-kp e - kd (omega - omega_ref)) + omega x I_W omega`` with ``e`` the rotation
    vector of ``R_WB R_target'`` (world frame, rad), ``omega`` the world angular velocity
    (rad/s) and ``I_W = R_WB I_B R_WB'``. With the rest of the moments cancelled, the closed
    loop is ``edot ~ omega``, ``omegadot = -kp e - kd omega`` per axis: natural frequency
    ``sqrt(kp)`` rad/s, damping ratio ``kd / (2 sqrt(kp))``. Defaults: 25 rad/s (4 Hz),
    critically damped, well inside the 100 Hz control rate.
    """

    kp: float = 625.0  # 1/s^2
    kd: float = 50.0  # 1/s

    def torque(
        self,
        r_wb: np.ndarray,
        r_target: np.ndarray,
        omega: np.ndarray,
        inertia_b: np.ndarray,
        omega_ref: np.ndarray | None = None,
    ):
        """(torque (3, N m, world), error (3, rad, world rotation vector)); ``omega_ref``
        (rad/s, world) is the target's angular velocity (default 0)."""
        e = rotation_log(r_wb @ r_target.T)
        inertia_w = r_wb @ inertia_b @ r_wb.T
        rate = omega if omega_ref is None else omega - omega_ref
        kp, kd = -self.kp, self.kd  # floats: NumPy is slow on 3-vectors
        accel = np.array([kp * a - kd * b for a, b in zip(e.tolist(), rate.tolist(), strict=True)])
        tau = inertia_w @ accel + cross(omega, inertia_w @ omega)
        return tau, e


# ----------------------------------------------------------------------------- posture


def posture_pitch(centroid: np.ndarray, force_s: np.ndarray, moment_y: float, near: float) -> float:
    """Body pitch psi (rad, about S-y, from the slope-aligned pose) that makes thrust shared
    evenly among the thrusters produce the moment ``moment_y`` (N m, about S-y) about the COM.

    Evenly shared thrust ``F`` (``force_s``, N, slope frame) acts at the thrusters' centroid
    ``c`` (``centroid``, m, body frame), at ``Ry(psi) c`` in S when the body is pitched by psi
    from the slope. Its moment about S-y is ``A cos(psi) - B sin(psi)`` with
    ``A = c_z F_x - c_x F_z`` and ``B = c_x F_x + c_z F_z``; of the two solutions the one nearest
    ``near`` (rad) is returned. If the moment is out of reach of the lever (``|moment_y| >
    |c| |F|``) the pitch of the largest moment of that sign is returned.
    """
    cx, cz = float(centroid[0]), float(centroid[2])
    fx, fz = float(force_s[0]), float(force_s[2])
    a, b = cz * fx - cx * fz, cx * fx + cz * fz
    r = math.hypot(a, b)
    if r < 1e-12:
        return near
    delta = math.atan2(b, a)
    c = math.acos(max(-1.0, min(1.0, moment_y / r)))
    turn = 2 * math.pi
    first = math.remainder(-delta + c - near, turn) + near
    second = math.remainder(-delta - c - near, turn) + near
    return second if abs(second - near) < abs(first - near) else first


def stance_extremes(legs: Hrom, pitch: float, stride: float) -> tuple[float, float, float]:
    """(largest |hip angle| (rad), shortest and longest leg (m)) of the stance legs over a step
    with the body in ``pitch`` (rad) and the COM swinging +-stride/2 about the COP
    (``footholds`` of both ``STANCE_PAIRS``), by the generated leg inverse kinematics of
    ``legs`` (an ``Hrom`` of the robot's own parameters) with the slope frame as its world."""
    p = legs.params
    hips, y0 = p.hip_offsets, p.vlip_height
    feet = np.empty((4, 3))
    for pair in STANCE_PAIRS:
        feet[list(pair)] = footholds(hips, y0, pitch, stride, 0.0, pair)
    offsets = (-0.5 * stride, 0.0, 0.5 * stride)
    q = np.array([[offset, 0.0, y0, 0.0, pitch, 0.0] for offset in offsets])  # R_SB = Ry(pitch)
    q_leg = legs.leg_states_from_footholds(q, np.tile(feet.ravel(), (len(offsets), 1))).reshape(-1, 4, 3)
    return float(np.abs(q_leg[..., :2]).max()), float(q_leg[..., 2].min()), float(q_leg[..., 2].max())


def posture_limits(
    legs: Hrom, stride: float, angle_margin: float = math.radians(5.0), length_margin: float = 0.01
) -> tuple[float, float]:
    """(lowest, highest) posture pitch (rad) that keeps the stance legs of a step inside the
    hip-angle and leg-length limits with the margins (``stance_extremes``), by bisection.
    (0, 0) if even the slope-aligned pose does not fit. ``legs``: as for ``stance_extremes``."""
    params = legs.params

    def fits(pitch: float) -> bool:
        a, lo, hi = stance_extremes(legs, pitch, stride)
        return (
            a <= params.hip_angle_max - angle_margin
            and lo >= params.leg_length_min + length_margin
            and hi <= params.leg_length_max - length_margin
        )

    if not fits(0.0):
        return 0.0, 0.0
    out = []
    for sign in (-1.0, 1.0):
        lo, hi = 0.0, params.hip_angle_max
        if fits(sign * hi):
            out.append(sign * hi)
            continue
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(sign * mid) else (lo, mid)
        out.append(sign * lo)
    return out[0], out[1]


# ----------------------------------------------------------------------------- the controller


@dataclass(frozen=True)
class HromSettings:
    """Settings of the HROM controller and of the checks of a run. SI units, rad.

    ``posture``: the attitude target. "thrust" (default): the slope-aligned pose pitched about
    S-y by the pitch (``posture_pitch``) at which evenly shared thrust also cancels the feet's
    moment about the point over the COP (the mid-step COM): thrust vectoring by posture. The
    gait-periodic rest of the feet's moment, (x_cop - x_com) lambda_y, is left to differential
    thrust: a posture that followed it would have to jump at every touchdown. The pitch is
    low-pass filtered (``posture_time_constant``) and bounded by the legs: the legs' mean
    direction over a step is the slope normal (the COM swings symmetrically about the COP),
    so a leg's hip angle is about -pitch plus its swing, and the default bounds are those of
    ``posture_limits`` (every stance leg 5 deg and 1 cm inside its limits over a step);
    ``posture_pitch_max`` (rad), if set, replaces them by +-that. "slope": the slope-aligned
    pose itself. With body-fixed fans the pitch also turns their axes, though the law does not
    aim them: on the paper's climb (40 deg) it puts them within about 3 deg of the force eq. 10
    asks (42 deg from the slope normal), so 20 deg vanes suffice; where the legs bound the pitch
    short of that direction less the vanes' reach (fixed axes at 40 deg, 20 deg vanes from 60
    deg), no thrust realises the wrench, since the feet, held on lambda_min by the VLIP's cost,
    give no traction to make up the difference.

    ``controller`` (``CONTROLLERS``): "vlip", the stack above; "hrom-mpc", the MPC on the full
    HROM with ``mpc`` (``HromMpcSettings``), which uses the checks' bounds and ``swing_height``,
    ``emitter`` and ``posture_pitch_max`` here, not the stack's gains.
    """

    controller: str = "vlip"
    mpc: HromMpcSettings = field(default_factory=HromMpcSettings)
    posture: str = "thrust"
    posture_pitch_max: float | None = None  # rad; None: from the leg limits (posture_limits)
    posture_time_constant: float = 0.4  # s
    attitude_frequency: float = 25.0  # rad/s, natural frequency of the attitude PD
    attitude_damping: float = 1.0
    com_frequency: float = 10.0  # rad/s, PD of the COM's normal height and lateral offset
    com_damping: float = 1.0
    foot_force_min: float = 0.0  # N, least normal force of a stance foot
    swing_height: float = 0.05  # m, swing-foot lift (drawing and leg limits only)
    attitude_bound: float = math.radians(15.0)  # rad, |attitude - target| beyond it: "attitude"
    offset_bound: float = 0.03  # m, |normal height - y0| or |lateral| beyond it: "tracking"
    divergence_attitude: float = math.radians(60.0)  # rad: the run stops, the body is lost
    divergence_offset: float = 0.5  # m: the run stops
    emitter: str = "sympy"

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(f"controller: expected one of {CONTROLLERS}, got {self.controller!r}")
        if isinstance(self.mpc, dict):  # as asdict writes it (a sweep's workers, a summary)
            object.__setattr__(self, "mpc", HromMpcSettings(**self.mpc))
        if not isinstance(self.mpc, HromMpcSettings):
            raise ValueError(
                f"mpc: expected a wair.control.hrom_mpc_config.HromMpcSettings, got {self.mpc!r}"
            )
        if self.posture not in ("thrust", "slope"):
            raise ValueError(f"posture: expected 'thrust' or 'slope', got {self.posture!r}")
        for name in ("posture_time_constant", "attitude_frequency", "attitude_damping", "com_frequency"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: expected a positive number, got {value!r}")


@dataclass
class ControlStep:
    """What ``HromController.step`` decides for one control interval (held over it).

    ``foot_forces`` (n_stance, 3): foot forces on the robot, N, world; ``distribution``: the
    force-distribution result (forces in S); ``thrust_force_s`` (3): the thrusters' total
    force, N, S; ``wrench`` (6): the thrusters' desired [force, moment about the COM], world;
    ``allocation``: the thruster forces; ``thrust_needed``: the largest thruster force the
    minimum-norm allocation of the desired wrench needs, N (whatever the limit);
    ``attitude_error`` (3): rotation vector of R_WB R_target', rad, world; ``pitch``: the
    posture pitch of the target about S-y, rad.
    """

    foot_forces: np.ndarray
    distribution: Distribution
    thrust_force_s: np.ndarray
    wrench: np.ndarray
    allocation: Allocation
    thrust_needed: float
    attitude_error: np.ndarray
    pitch: float


class HromController:
    """Steps 2 and 3 of the stack under the VLIP MPC, for one robot on one slope.

    Given the MPC's force u0 = [lambda_x, lambda_y] and COP, and the VLIP's COM acceleration
    of eq. 12 under it:

    - the ``ForceDistribution`` QP splits the ground force ``(-lambda_x, 0, lambda_y)`` (S)
      between the stance feet with their COP at x_cop;
    - the thrusters' force is eq. 10's, ``F = m a - m g - sum_i f_i`` in S with ``a =
      [xddot_VLIP, a_lat, a_n]`` and the realised foot forces (equal to eq. 10's F_x, F_y when
      the distribution is exact), where ``a_lat``, ``a_n`` are a PD (``com_frequency``,
      ``com_damping``) holding the COM on the VLIP's plane and at its height y0: zero in the
      nominal motion;
    - the thrusters' moment about the COM is ``-sum_i (p_f,i - p_B) x lambda_i`` (cancelling
      the feet's) plus ``AttitudeLaw`` (a PD on SO(3) to the posture target);
    - the generalised force of that world wrench (``Hrom.wrench_generalized_force``) is
      allocated to the fans by ``ThrustAllocator``: body-fixed fans (``thruster_deflection`` < pi)
      in their own frames, each inside its cone and range, through the generated
      ``fan_generalized_force_jacobians`` and ``fan_rotations``; free-direction fans (pi) as
      world forces through the generated ``thruster_map``.

    ``model`` is the plant's ``Hrom`` (its parameters in the plant's chart, see
    ``HromPlant``): the wrench and thruster maps take the plant's coordinates ``q``.
    """

    def __init__(
        self,
        model,
        params,
        slope: float,
        mu: float,
        settings: HromSettings | None = None,
        stride: float = 0.2,
    ) -> None:
        self.model = model
        self.params = params
        self.slope = float(slope)
        self.settings = s = HromSettings() if settings is None else settings
        self.r_ws = slope_rotation(self.slope)
        self._r_sw = self.r_ws.T  # (a view)
        self.g_s = self.r_ws.T @ np.array([0.0, 0.0, -params.gravity])
        self._weight_s = (params.mass * self.g_s).tolist()  # N, S
        self.distribution = ForceDistribution(mu, 2, s.foot_force_min)
        self.allocator = ThrustAllocator(params.thruster_max_thrust, deflection=params.thruster_deflection)
        self._zero_thrust = np.zeros(12)
        w = s.attitude_frequency
        self.attitude = AttitudeLaw(kp=w * w, kd=2.0 * s.attitude_damping * w)
        self._kp, self._kd = s.com_frequency**2, 2.0 * s.com_damping * s.com_frequency
        self.centroid = np.asarray(params.thruster_offsets, dtype=float).mean(axis=0)
        self.pitch = 0.0  # filtered posture pitch, rad
        if s.posture_pitch_max is None:
            self.pitch_min, self.pitch_max = posture_limits(Hrom(params, s.emitter), stride)
        else:
            self.pitch_min, self.pitch_max = -float(s.posture_pitch_max), float(s.posture_pitch_max)

    def forces(self, p_b, pdot, u0, x_cop: float, xddot: float, feet_s: np.ndarray):
        """(distribution, foot forces world (n, 3), thrust force S (3), feet's moment world (3),
        raw posture pitch (rad)) for the COM at ``p_b`` moving at ``pdot`` (m, m/s, world)."""
        m, y0 = self.params.mass, self.params.vlip_height
        r_ws, r_sw = self.r_ws, self._r_sw
        s_pos, s_vel = (r_sw @ p_b).tolist(), (r_sw @ pdot).tolist()  # floats: NumPy is slow on 3-vectors
        d = self.distribution.solve(feet_s, np.array([-u0[0], 0.0, u0[1]]), x_cop)
        lam_w = d.forces @ r_sw
        kp, kd = self._kp, self._kd
        a_s = (xddot, -kp * s_pos[1] - kd * s_vel[1], -kp * (s_pos[2] - y0) - kd * s_vel[2])
        feet_sum = d.forces.sum(axis=0).tolist()
        f_s = np.array([m * a - w - f for a, w, f in zip(a_s, self._weight_s, feet_sum, strict=True)])
        feet_w = feet_s @ r_sw
        tau_feet = moment(feet_w - p_b, lam_w)
        if self.settings.posture == "thrust":
            mid = r_ws @ np.array([x_cop, s_pos[1], s_pos[2]])  # the point over the COP
            tau_mid = moment(feet_w - mid, lam_w)
            raw = posture_pitch(self.centroid, f_s, -float(tau_mid[1]), self.pitch)
            raw = min(max(raw, self.pitch_min), self.pitch_max)
        else:
            raw = 0.0
        return d, lam_w, f_s, tau_feet, raw

    def start(self, p_b, pdot, u0, x_cop: float, xddot: float, feet_s: np.ndarray) -> float:
        """Settle the posture filter for a start at rest in the posture; returns its pitch (rad)."""
        self.pitch = 0.0
        self.pitch = self.forces(p_b, pdot, u0, x_cop, xddot, feet_s)[4]
        return self.pitch

    def step(
        self,
        q,
        p_b,
        pdot,
        r_wb,
        omega,
        u0,
        x_cop: float,
        xddot: float,
        feet_s,
        dt: float,
    ) -> ControlStep:
        """One control interval of ``dt`` (s): plant coordinates ``q``, COM ``p_b``, ``pdot``
        (world), body rotation ``r_wb`` and angular velocity ``omega`` (world), the MPC's
        ``u0`` and ``x_cop``, the VLIP's ``xddot`` (m/s^2) and the stance feet ``feet_s``
        (n, 3, S)."""
        d, lam_w, f_s, tau_feet, raw = self.forces(p_b, pdot, u0, x_cop, xddot, feet_s)
        self.pitch += min(1.0, dt / self.settings.posture_time_constant) * (raw - self.pitch)
        r_target = self.r_ws @ rot_y(self.pitch)
        tau_att, err = self.attitude.torque(r_wb, r_target, omega, self.params.inertia)
        wrench = np.concatenate([self.r_ws @ f_s, tau_att - tau_feet])
        model = self.model
        u_des = model.wrench_generalized_force(q, wrench)
        rotations = model.fan_rotations(q)
        if self.allocator.free_direction:
            b = model.thruster_map(q)
        else:  # u_e is linear in the fan thrusts: d u_e / d t_fan at any t_fan is the map
            b = model.fan_generalized_force_jacobians(q, self._zero_thrust)[1]
        a = self.allocator.solve(b, u_des, rotations=rotations)
        return ControlStep(lam_w, d, f_s, wrench, a, a.needed, err, self.pitch)
