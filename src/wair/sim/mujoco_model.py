"""Husky as a MuJoCo model (MJCF), written by code from ``HuskyParams``: the HROM's rigid body with
legs that have mass, joints, motors and feet that touch an inclined plane.

Frames and units: SI, radians. World W (z up, gravity -z); slope S = W rotated by the slope about
the world y axis (``wair.geometry.slope_rotation``, R_WS = Ry(-slope)): the plane's frame is S,
its surface the plane S-z = 0 through the world origin. Body B: the torso's frame, at the robot's
COM in the nominal pose (below), x forward, y left, z up.

- Torso: a free body of mass ``mass - 4 leg_mass`` whose inertia and COM are what is left of the
  robot's (``params.inertia`` about the body origin, the COM) when the legs in the nominal pose
  are taken out (``torso_inertial``): the whole robot in that pose has ``params.mass`` and
  ``params.inertia`` about the body origin, its COM there. A box of the inertia's size collides
  with the plane (the torso on the ground is a lost run, not a pass-through).
- Legs FR, HR, FL, HL (eq. 2-3): at the hip l_h,i a body with two hinges, phi_i about body y then
  gamma_i about the rotated x (``R_B Ry(phi) Rx(gamma)``, the order of eq. 3), and a body on a
  slide along the leg's -z whose coordinate is the leg length l_i to the foot sphere's centre.
  Mass (``LEG_SPLIT``): 40% a rod from the hip down ``leg_length_min`` (the outer tube, on the
  hip gimbal), 60% a rod of ``leg_length_min`` ending at the foot (the inner tube and foot), both
  1 cm in radius. Nominal pose: phi = gamma = 0, l = vlip_height - foot_radius (the legs along
  body -z, the feet's bottoms y0 below the COM).
- Joint ranges |phi|, |gamma| <= hip_angle_max and l in [leg_length_min, leg_length_max]; one
  motor per joint, torque limits ``hip_torque_max`` (N m) and ``leg_force_max`` (N).
- Feet: spheres of ``foot_radius``, the only leg geometry that collides, with the plane only
  (friction mu, condim 3, the exact (elliptic) cone, MuJoCo's no-slip solver: ``NOSLIP_ITERATIONS``);
  contact softness from ``contact_time_constant`` and ``contact_impedance`` (MuJoCo's solref with
  damping ratio 1, and solimp with that impedance at every penetration: a ramp from a softer
  impedance at touch-down lets a light, force-driven foot plunge through it).
- Timestep ``timestep`` (the scenario's ``plant_dt``, 1 ms: the contact's time constant must be
  at least twice it, so 4 ms by default and 2 ms for the stiff massless-leg limit), semi-implicit
  Euler: the plant (``wair.sim.mujoco_plant``) splits each step (``mj_step1``/``mj_step2``) to set
  the motors and the fans from the step's kinematics, which MuJoCo allows for Euler, not RK4.
"""

from __future__ import annotations

import math

import numpy as np

from ..geometry import slope_rotation
from ..params import LEGS, HuskyParams, real_number

#: Share of a leg's mass on (the outer tube at the hip, the inner tube with the foot).
LEG_SPLIT = (0.4, 0.6)
#: Radius of both leg rods, m (their inertia about the leg's axis).
ROD_RADIUS = 0.01
#: Iterations of MuJoCo's no-slip solver (``option/noslip_iterations``): without it a soft
#: friction constraint creeps (8 mm in 0.5 s for a foot at 1/3 of its cone on the default
#: contact); with it a foot inside its cone stays put (1e-6 m) and slips only outside it.
NOSLIP_ITERATIONS = 5
#: Size of the torso's collision box, m (the box that ``husky.toml``'s inertia assumes).
TORSO_BOX = (0.35, 0.30, 0.15)


def _rod(mass: float, length: float) -> np.ndarray:
    """Inertia (kg m^2) of a solid rod along z about its centre: diag(t, t, axial)."""
    t = mass * (3.0 * ROD_RADIUS**2 + length**2) / 12.0
    return np.diag([t, t, 0.5 * mass * ROD_RADIUS**2])


def _shift(mass: float, c: np.ndarray) -> np.ndarray:
    """Parallel-axis term m (|c|^2 I - c c') of a mass at ``c`` (m)."""
    return mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


def leg_parts(params: HuskyParams, leg_mass: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(mass kg, COM m, inertia about it kg m^2) of the 8 leg rods in the nominal pose, body
    frame, legs in order, outer tube then inner tube (module docstring)."""
    l_min, r = params.leg_length_min, params.foot_radius
    length = params.vlip_height - r
    out = []
    for hip in np.asarray(params.hip_offsets, dtype=float):
        out.append(
            (LEG_SPLIT[0] * leg_mass, hip + [0.0, 0.0, -0.5 * l_min], _rod(LEG_SPLIT[0] * leg_mass, l_min))
        )
        out.append(
            (
                LEG_SPLIT[1] * leg_mass,
                hip + [0.0, 0.0, -length + 0.5 * l_min],
                _rod(LEG_SPLIT[1] * leg_mass, l_min),
            )
        )
    return out


def torso_inertial(params: HuskyParams, leg_mass: float) -> tuple[float, np.ndarray, np.ndarray]:
    """(mass kg, COM m body frame, inertia about its COM kg m^2 body frame) of the torso: the
    robot (``params.mass``, ``params.inertia`` about the body origin, COM there) less the legs in
    the nominal pose (``leg_parts``), so the parts add up to the robot exactly.

    Raises ValueError naming ``leg_mass`` if what is left is not a rigid body's inertia (positive
    definite, the triangle inequality): legs too heavy for ``params.inertia``.
    """
    parts = leg_parts(params, leg_mass)
    mass = params.mass - sum(m for m, _, _ in parts)
    first = sum(m * c for m, c, _ in parts)
    com = -first / mass
    about_origin = np.asarray(params.inertia, dtype=float) - sum(i + _shift(m, c) for m, c, i in parts)
    inertia = about_origin - _shift(mass, com)
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0 or moments[2] > moments[0] + moments[1]:
        raise ValueError(
            f"leg_mass: {leg_mass:g} kg per leg leaves the torso principal moments "
            f"({', '.join(f'{m:.4g}' for m in moments)}) kg m^2, not a rigid body's: expected legs "
            "light enough for HuskyParams.inertia"
        )
    return mass, com, inertia


def _num(values) -> str:
    return " ".join(f"{float(v):.17g}" for v in np.ravel(values))


def _leg(params: HuskyParams, name: str, hip: np.ndarray, leg_mass: float, contact: str) -> str:
    l_min, a_max = params.leg_length_min, params.hip_angle_max
    m_out, m_in = LEG_SPLIT[0] * leg_mass, LEG_SPLIT[1] * leg_mass
    i_out, i_in = np.diag(_rod(m_out, l_min)), np.diag(_rod(m_in, l_min))
    return f"""
      <body name="{name}_thigh" pos="{_num(hip)}">
        <joint name="{name}_phi" type="hinge" axis="0 1 0" range="{-a_max!r} {a_max!r}"/>
        <joint name="{name}_gamma" type="hinge" axis="1 0 0" range="{-a_max!r} {a_max!r}"/>
        <inertial pos="0 0 {-0.5 * l_min!r}" mass="{m_out!r}" diaginertia="{_num(i_out)}"/>
        <body name="{name}_shank">
          <joint name="{name}_l" type="slide" axis="0 0 -1" range="{l_min!r} {params.leg_length_max!r}"/>
          <inertial pos="0 0 {0.5 * l_min!r}" mass="{m_in!r}" diaginertia="{_num(i_in)}"/>
          <geom name="{name}_foot" type="sphere" size="{params.foot_radius!r}" {contact}/>
        </body>
      </body>"""


def mjcf(params: HuskyParams, slope: float, mu: float, timestep: float = 0.001) -> str:
    """The MJCF of Husky (``params``, its legs' mass ``params.leg_mass``) on a plane inclined by
    ``slope`` (rad) with friction ``mu``, stepped by ``timestep`` (s): module docstring.
    Deterministic: the same inputs give the same text. Raises ValueError naming a bad input."""
    if not isinstance(params, HuskyParams):
        raise ValueError(f"params: expected a wair.HuskyParams, got {type(params).__name__}")
    for name, value, ok, expected in (
        ("slope", slope, lambda v: 0.0 <= v <= 0.5 * math.pi, "an angle in [0, pi/2] rad"),
        ("mu", mu, lambda v: v > 0.0, "a friction coefficient > 0"),
        ("timestep", timestep, lambda v: 0.0 < v <= 0.5 * params.contact_time_constant,
         "a step in (0, contact_time_constant / 2] s"),
    ):  # fmt: skip
        real_number(name, value, ok, expected)
    mass, com, inertia = torso_inertial(params, params.leg_mass)
    r_ws = slope_rotation(float(slope))
    d = params.contact_impedance
    contact = (
        f'friction="{float(mu)!r} 0 0" condim="3" solref="{params.contact_time_constant!r} 1" '
        f'solimp="{d!r} {d!r} 0.001 0.5 2"'
    )
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    legs = "".join(
        _leg(params, name, hip, params.leg_mass, f'contype="1" conaffinity="0" {contact}')
        for name, hip in zip(LEGS, np.asarray(params.hip_offsets, dtype=float))
    )
    motors = "".join(
        f'\n    <motor name="{leg}_{j}" joint="{leg}_{j}" ctrlrange="{-lim!r} {lim!r}"/>'
        for leg in LEGS
        for j, lim in (
            ("phi", params.hip_torque_max),
            ("gamma", params.hip_torque_max),
            ("l", params.leg_force_max),
        )
    )
    half = _num(0.5 * np.array(TORSO_BOX))
    return f"""<mujoco model="husky">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{float(timestep)!r}" gravity="0 0 {-params.gravity!r}" integrator="Euler" cone="elliptic"
          noslip_iterations="{NOSLIP_ITERATIONS}"/>
  <worldbody>
    <geom name="slope" type="plane" size="0 0 1" xyaxes="{_num(r_ws[:, 0])} {_num(r_ws[:, 1])}"
          contype="0" conaffinity="1" {contact}/>
    <body name="torso">
      <freejoint name="root"/>
      <inertial pos="{_num(com)}" mass="{mass!r}" fullinertia="{_num(full)}"/>
      <geom name="torso" type="box" size="{half}" contype="1" conaffinity="0" {contact}/>{legs}
    </body>
  </worldbody>
  <actuator>{motors}
  </actuator>
</mujoco>
"""
