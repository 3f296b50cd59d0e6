"""The MuJoCo plant: Husky (``wair.sim.mujoco_model``) with legs that have mass, feet that touch
the slope and can slip, fans that lag, and the whole-body layer that turns the controllers' foot
forces into joint torques.

Frames and units: SI, radians. World W (z up, gravity -z), slope S (``wair.geometry``), body B.
The controllers read and write the HROM plant's quantities (``HromPlant``): the chart state
``x = [p_B (m, world), Phi_C (rad), pdot_B (m/s), Phidot_C (rad/s)]`` (12), the foot forces on the
robot ``lam`` (12, N, world) of the stance legs and the fans' thrusts (4, 3, N) in their frames
(or, for free-direction fans, world forces). Here p_B is the torso frame's origin, the robot's COM
in the nominal pose (the legs move the true COM by at most 4 leg_mass / mass of their travel).

Every physics step (``MujocoPlant.step``, the model's timestep, ``mj_step1`` then ``mj_step2``):

- fans (``Fans``): each thrust vector follows its command by a first-order lag of
  ``fan_time_constant`` (exact for a command held over the step: the force applied is the lag's
  mean over the step), its magnitude within ``thruster_max_thrust``, applied to the torso through
  ``xfrc_applied`` as the force and its moment about the torso's COM;
- whole-body layer (``WholeBody``): a stance leg whose foot touches the slope (a contact of its
  foot geom and the plane in ``data.contact``) gets ``tau = -J' lam + b``, J the 3x3 block of the
  leg's joints in the Jacobian of the contact point (the ground pushes the robot with lam, the leg
  pushes the ground with -lam) and b the leg joints' part of ``qfrc_bias`` (gravity and Coriolis
  of the legs: the body's acceleration through the legs' inertia, M_lb qddot_b, is not
  compensated); every other leg, a swing leg or a stance leg not yet down, gets a joint PD
  (``SWING_FREQUENCY``, scaled by the leg joints' diagonal inertia, so that it is the same for any
  leg mass) plus b, to the joint angles of the generated inverse kinematics (eq. 3) of its target
  (``DiagonalGait.foot_positions``: a swing leg's path, a stance leg's foothold) pressed
  ``PRESS_DEPTH`` into the slope, the foot sphere's centre ``foot_radius`` above that point: a
  swing foot touches down just before its path ends, a stance foot not yet down presses until it
  is. The motors clip the torques at their limits;
- measured: each foot's contact force on the robot (mean over the control period, world) and
  each stance foot's slip since touch-down, the tangential displacement of the foot's material
  point at the contact: the integral of the contact's sliding velocity (the friction rows of
  MuJoCo's ``efc_vel``), not of the contact point's motion, which a rolling sphere moves without
  slipping (the leg turns about 0.5 rad in a stance: 5 mm at the foot's 1 cm radius).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..geometry import skew, slope_rotation
from ..params import LEGS, HuskyParams
from .mujoco_model import mjcf, torso_inertial
from .plant import HromPlant

#: Natural frequency (rad/s) and damping ratio of the legs' joint PD (swing, touch-down).
SWING_FREQUENCY, SWING_DAMPING = 40.0, 1.0
#: How far (m) below the gait's foot path (along the slope's normal) the PD aims a foot.
PRESS_DEPTH = 0.005


class Fans:
    """Four fans with first-order spin-up (module docstring) on a physics step ``h`` (s).

    ``rotations`` (4, 3, 3): each fan's frame to the body; ``arms`` (4, 3): the thrusters from
    the torso's COM, m, body frame. ``thrust`` (12): the lag's state in the command's frame.
    Over a control period of n steps with the command ``target`` held, the state after j steps
    is ``target + (t_0 - target) (1 - alpha)^j`` and the mean over step j is ``target + (t_0 -
    target) beta (1 - alpha)^j`` (``alpha = 1 - exp(-h / tau)``, ``beta = tau alpha / h``).
    """

    def __init__(self, params: HuskyParams, rotations: np.ndarray, arms: np.ndarray, h: float) -> None:
        self.tau, self.h = params.fan_time_constant, h
        self.limit = params.thruster_max_thrust
        self.thrust, self.target = np.zeros(12), np.zeros(12)
        self.frame = "fan"
        self.spun_up = False

        def wrench_map(rot: np.ndarray) -> np.ndarray:  # (6, 12): [force, moment] body frame
            w = np.zeros((6, 12))
            for i in range(4):
                w[:3, 3 * i : 3 * i + 3] = rot[i]
                w[3:, 3 * i : 3 * i + 3] = skew(arms[i : i + 1])[0] @ rot[i]
            return w

        self._maps = {"fan": wrench_map(rotations), "world": wrench_map(np.tile(np.eye(3), (4, 1, 1)))}
        self._decays: dict[int, tuple[np.ndarray, float]] = {}
        self._decay: tuple[np.ndarray, float] = (np.zeros(0), 1.0)
        self._steps, self._thrust_gap = np.zeros((0, 3, 2)), np.zeros(12)

    def command(self, thrusts: np.ndarray, frame: str, n: int) -> None:
        """Hold ``thrusts`` (4, 3, N, in ``frame``: "fan" or "world"), each clipped to the limit,
        over the next ``n`` physics steps; the first command after ``spun_up`` is cleared, or in
        another frame than the last, is taken as reached (the fans were running)."""
        if frame not in self._maps:
            raise ValueError(f"frame: expected 'fan' or 'world', got {frame!r}")
        t = np.array(thrusts, dtype=float).reshape(4, 3)
        norms = np.sqrt((t * t).sum(axis=1))
        t *= np.minimum(1.0, self.limit / np.maximum(norms, 1e-300))[:, None]
        if not self.spun_up or frame != self.frame:  # the lag's state is in the command's frame
            self.thrust[:] = t.ravel()
            self.spun_up = True
        self.target, self.frame = t.ravel(), frame
        if n not in self._decays:
            self._decays[n] = self.decay(n)
        self._decay = self._decays[n]
        gap = self.thrust - self.target
        self._thrust_gap = gap
        if frame == "fan":  # linear in the thrusts: the body-frame wrench of every step at once
            base, lag = self._maps["fan"] @ self.target, self._maps["fan"] @ gap
            steps = base + self._decay[0][:, None] * lag
            self._steps = np.ascontiguousarray(steps.reshape(n, 2, 3).transpose(0, 2, 1))  # (n, 3, 2)
        else:
            self._steps = self.target + self._decay[0][:, None] * gap  # world forces

    def decay(self, n: int) -> tuple[np.ndarray, float]:
        """(the lag's mean over each of ``n`` steps, its state after them) per unit of initial gap."""
        if self.tau == 0.0:
            return np.zeros(n), 0.0
        alpha = -math.expm1(-self.h / self.tau)
        beta = self.tau * alpha / self.h
        return beta * (1.0 - alpha) ** np.arange(n), (1.0 - alpha) ** n

    def wrench(self, j: int, r_wb: np.ndarray) -> np.ndarray:
        """(3, 2): the force (N) and the moment about the torso's COM (N m) in the world, columns,
        over physics step ``j`` of the period on the body at ``r_wb`` (body to world)."""
        if self.frame == "fan":
            return r_wb @ self._steps[j]
        w = self._maps["world"] @ (self._steps[j].reshape(4, 3) @ r_wb).ravel()
        return r_wb @ w.reshape(2, 3).T

    def finish(self) -> None:
        """The lag's state at the end of the period."""
        self.thrust = self.target + self._decay[1] * self._thrust_gap


class WholeBody:
    """The whole-body layer (module docstring) on MuJoCo's ``model``/``data`` of one plant.

    Hot path: every physics step ``torques`` runs on views of the engine's arrays made once.
    """

    def __init__(self, model, data, plant: HromPlant, params: HuskyParams) -> None:
        self.m, self.d, self.plant = model, data, plant
        name = lambda kind, n: mujoco.mj_name2id(model, kind, n)  # noqa: E731
        self.feet = [name(mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in LEGS]
        self.shanks = [name(mujoco.mjtObj.mjOBJ_BODY, f"{leg}_shank") for leg in LEGS]
        self.plane = name(mujoco.mjtObj.mjOBJ_GEOM, "slope")
        self.leg_of = [-1] * model.ngeom
        for i, g in enumerate(self.feet):
            self.leg_of[g] = i
        self.diag = model.M_rowadr[6:18] + model.M_rownnz[6:18] - 1  # M's diagonal, leg dofs
        self.normal = slope_rotation(plant.slope)[:, 2]
        self.lift = params.foot_radius * self.normal
        self.kp, self.kd = SWING_FREQUENCY**2, 2.0 * SWING_DAMPING * SWING_FREQUENCY
        self.jac = np.zeros((3, model.nv))
        self.lam = np.zeros((4, 3))
        self.stance: tuple[int, ...] = ()
        self.contacts = [-1, -1, -1, -1]
        self.signs = [1.0, 1.0, 1.0, 1.0]  # +1: the plane is the contact's geom1 (force on the foot)
        self._q, self._qd, self._bias = data.qpos[7:19], data.qvel[6:18], data.qfrc_bias[6:18]
        self._kp = self._kd = np.zeros(12)
        self._targets = np.zeros((0, 12))
        self.inv_hip, self.inv_leg = 1.0 / params.hip_torque_max, 1.0 / params.leg_force_max
        self.use = 0.0

    def plan(
        self, x: np.ndarray, x_next: np.ndarray, lam: np.ndarray, stance, now, after, dt: float, n: int
    ) -> None:
        """Targets over one control period of ``dt`` (s), ``n`` physics steps, from the state
        ``x`` (chart) to the predicted ``x_next``: foot forces ``lam`` (12, world) of the legs in
        ``stance``, and the feet's ground points (4, 3, world) at the start (``now``) and end
        (``after``). The PD's inertia scale is the legs' diagonal of M at the start."""
        self.lam[:] = np.asarray(lam, dtype=float).reshape(4, 3)
        self.stance = tuple(stance)
        aim = self.lift - PRESS_DEPTH * self.normal
        q_from = self.plant.leg_states(x, now + aim).ravel()
        q_to = self.plant.leg_states(x_next, after + aim).ravel()
        inertia = self.d.M[self.diag]
        self._kp, self._kd = self.kp * inertia, self.kd * inertia
        s = np.arange(n)[:, None] / n  # each step's fraction of the period at its start
        self._targets = self._kp * (q_from + s * (q_to - q_from)) + self._kd * (q_to - q_from) / dt

    def find_contacts(self) -> list[int]:
        """Index in ``data.contact`` of each foot's contact with the slope (-1: none)."""
        out = [-1, -1, -1, -1]
        n = self.d.ncon
        if n:
            plane, leg_of = self.plane, self.leg_of
            for c, (g1, g2) in enumerate(self.d.contact.geom.tolist()):
                leg = leg_of[g2] if g1 == plane else leg_of[g1] if g2 == plane else -1
                if leg >= 0:
                    out[leg] = c
                    self.signs[leg] = 1.0 if g1 == plane else -1.0
        self.contacts = out
        return out

    def torques(self, j: int) -> np.ndarray:
        """Joint torques (12, N m and N) of physics step ``j`` of the control period, after
        ``mj_step1`` (which made the contacts and ``qfrc_bias``); ``use`` is the largest
        |torque| / limit of the stance legs in contact (the PD's torques are small)."""
        m, d, bias = self.m, self.d, self._bias
        tau = self._targets[j] - self._kp * self._q - self._kd * self._qd + bias
        contacts = self.find_contacts()
        self.use = 0.0
        if self.stance and max(contacts) >= 0:
            pos = d.contact.pos
            for i in self.stance:
                c = contacts[i]
                if c >= 0:
                    mujoco.mj_jac(m, d, self.jac, None, pos[c], self.shanks[i])
                    k = 3 * i
                    leg = bias[k : k + 3] - self.lam[i] @ self.jac[:, 6 + k : 9 + k]
                    tau[k : k + 3] = leg
                    t0, t1, t2 = leg.tolist()
                    self.use = max(self.use, max(abs(t0), abs(t1)) * self.inv_hip, abs(t2) * self.inv_leg)
        return tau


class MujocoPlant:
    """Husky on MuJoCo (module docstring) for the controllers of the HROM plant.

    ``params`` (leg mass, fan lag, limits and contact from it), ``slope`` (rad), ``mu``,
    ``timestep`` (s, the physics step). ``hrom`` is the HROM plant of the same robot and slope:
    its chart, state conversion, leg inverse kinematics and fan frames are the controllers'.
    After ``step``: ``contact_forces`` (4, 3, N, world, on the robot, mean over the step),
    ``slip`` (4, m, NaN for a leg not in stance or not yet down) and ``torque_use`` (the largest
    |requested torque| / limit of a stance leg's joints in contact over the step; > 1: clipped).
    """

    def __init__(
        self, params: HuskyParams, slope: float, mu: float, timestep: float = 0.001, emitter: str = "sympy"
    ) -> None:
        self.params = params
        self.hrom = HromPlant(params, slope, emitter)
        self.xml = mjcf(params, slope, mu, timestep)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        self.torso = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self.com = torso_inertial(params, params.leg_mass)[1]
        fan_c = self.hrom.model.fan_rotations(np.zeros(6))  # R_WF at R_WC = I, where R_WB = R_BC'
        rotations = np.einsum("ij,kjl->kil", self.hrom.r_bc, fan_c)  # fan frames to body
        arms = np.asarray(params.thruster_offsets, dtype=float) - self.com
        self.fans = Fans(params, rotations, arms, timestep)
        self.body = WholeBody(self.model, self.data, self.hrom, params)
        self.r_ws = slope_rotation(slope)
        self.contact_forces = np.zeros((4, 3))
        self.slip = np.full(4, np.nan)
        self.torque_use = 0.0
        self._slip = np.zeros((4, 3))
        self._down = np.zeros(4, dtype=bool)
        self._rot = np.zeros(9)
        self._state: np.ndarray | None = None

    def body_rotation(self) -> np.ndarray:
        """R_WB of the engine's state (from its quaternion: ``xmat`` lags a step behind)."""
        mujoco.mju_quat2Mat(self._rot, self.data.qpos[3:7])
        return self._rot.reshape(3, 3).copy()

    def state(self) -> np.ndarray:
        """The chart state (12) of the engine's torso: ``HromPlant.state`` of its pose and rates
        (computed once after each ``reset`` or ``step``)."""
        if self._state is None:
            d, r = self.data, self.body_rotation()
            self._state = self.hrom.state(d.qpos[:3], r, d.qvel[:3], r @ d.qvel[3:6])
        return self._state.copy()

    def reset(self, x: np.ndarray, feet: np.ndarray) -> None:
        """Put the torso at the chart state ``x`` and the feet (4, 3, m, world, ground points) on
        ``feet``, each foot still: the legs' rates cancel the torso's motion at the foot."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._state = None
        r = self.hrom.body_rotation(x)
        mujoco.mju_mat2Quat(d.qpos[3:7], r.ravel())
        d.qpos[:3] = x[:3]
        d.qpos[7:19] = self.hrom.leg_states(x, np.asarray(feet, dtype=float) + self.body.lift).ravel()
        d.qvel[:3] = x[6:9]
        d.qvel[3:6] = r.T @ self.hrom.angular_velocity(x)
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        jac = self.body.jac
        for i in range(4):
            mujoco.mj_jac(m, d, jac, None, d.geom_xpos[self.body.feet[i]], self.body.shanks[i])
            k = slice(6 + 3 * i, 9 + 3 * i)
            d.qvel[k] = -np.linalg.solve(jac[:, k], jac[:, :6] @ d.qvel[:6])
        mujoco.mj_forward(m, d)
        self.fans.spun_up = False
        self._down[:] = False
        self._slip[:] = 0.0
        self.body.stance = ()

    def step(self, lam, thrusts, frame: str, gait, dt: float, substeps: int, push=None) -> None:
        """Advance the engine by ``substeps`` physics steps of ``dt / substeps`` (s) holding the
        foot forces ``lam`` (12, N, world) of ``gait.stance``, the fans' ``thrusts`` (4, 3, N, in
        ``frame``) and the ``push`` (3, N, world, at p_B, or None); the swing legs follow
        ``gait``'s path (``DiagonalGait``, slope frame)."""
        h = self.model.opt.timestep
        if not (isinstance(substeps, int) and substeps >= 1 and abs(dt / substeps - h) <= 1e-9 * h):
            raise ValueError(
                f"dt, substeps: expected substeps >= 1 steps of the plant's timestep {h:g} s, got {dt!r} / "
                f"{substeps!r}"
            )
        body = self.body
        x = self.state()
        x_next = np.concatenate([x[:6] + dt * x[6:], x[6:]])
        along = (self.r_ws.T @ x[:3])[0], (self.r_ws.T @ x[6:9])[0]
        now = gait.foot_positions(along[0]) @ self.r_ws.T
        after = gait.foot_positions(along[0] + along[1] * dt) @ self.r_ws.T
        new = list(set(gait.stance) - set(body.stance))
        self._down[new], self._slip[new] = False, 0.0
        body.plan(x, x_next, lam, gait.stance, now, after, dt, substeps)
        self.fans.command(thrusts, frame, substeps)
        unstable = self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        self._state = None
        self._run(substeps, None if push is None else np.asarray(push, dtype=float))
        self.fans.finish()
        if self.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > unstable:
            raise ValueError("the engine's accelerations were not finite: MuJoCo reset its state")

    def _run(self, substeps: int, push: np.ndarray | None) -> None:
        """The physics steps of ``step``; the measurements (contact-frame sums in floats: NumPy's
        per-call cost dominates on 3-vectors)."""
        m, d, body, fans, torso = self.model, self.data, self.body, self.fans, self.torso
        h, xmat, xfrc, ctrl = m.opt.timestep, d.xmat[torso], d.xfrc_applied[torso], d.ctrl
        forces, slips = [[0.0, 0.0, 0.0] for _ in range(4)], [[0.0, 0.0] for _ in range(4)]
        frames, use, stance = [None] * 4, 0.0, body.stance
        for j in range(substeps):
            mujoco.mj_step1(m, d)
            ctrl[:] = body.torques(j)
            use = max(use, body.use)
            w = fans.wrench(j, xmat.reshape(3, 3))
            if push is not None:
                w[:, 0] += push
                w[:, 1] += np.cross(d.xpos[torso] - d.xipos[torso], push)
            xfrc[:3], xfrc[3:] = w[:, 0], w[:, 1]
            mujoco.mj_step2(m, d)
            if max(body.contacts) >= 0:
                adr, efc_force, efc_vel = d.contact.efc_address.tolist(), d.efc_force, d.efc_vel
                for i, c in enumerate(body.contacts):
                    if c >= 0:
                        a, f, sign = adr[c], forces[i], body.signs[i]
                        f0, f1, f2 = efc_force[a : a + 3].tolist()
                        f[0], f[1], f[2] = f[0] + sign * f0, f[1] + sign * f1, f[2] + sign * f2
                        if frames[i] is None:
                            frames[i] = d.contact.frame[c].reshape(3, 3).copy()
                        if i in stance:
                            v1, v2 = efc_vel[a + 1 : a + 3].tolist()
                            slips[i][0] += h * v1
                            slips[i][1] += h * v2
                            self._down[i] = True
        self._measure(np.array(forces) / substeps, np.array(slips), frames)
        self.torque_use = use

    def _measure(self, forces: np.ndarray, slips: np.ndarray, frames: list) -> None:
        """World contact forces and the stance feet's slip from contact-frame sums (a plane's
        contact frame is the same at every step: its normal and the plane's axes)."""
        self.contact_forces[:] = 0.0
        self.slip[:] = np.nan
        for i in range(4):
            if frames[i] is not None:
                self.contact_forces[i] = forces[i] @ frames[i]
                self._slip[i] += slips[i] @ frames[i][1:]
        for i in self.body.stance:
            if self._down[i]:
                self.slip[i] = math.sqrt(float(self._slip[i] @ self._slip[i]))
