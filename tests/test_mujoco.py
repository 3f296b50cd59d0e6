"""The MuJoCo plant: its model adds up to husky.toml's robot, its legs are eq. 3's, its fans lag as
stated, its whole-body layer puts the commanded foot forces on the ground, it agrees with the
HROM plant in the massless-leg limit, and both controllers' closed loops run on it."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from wair.control.hrom import HromSettings
from wair.dynamics.hrom import Hrom
from wair.geometry import rotation_zyx, skew, slope_rotation
from wair.params import HuskyParams
from wair.sim.mujoco_loop import MUJOCO_COLUMNS, MujocoLoop, run_mujoco
from wair.sim.mujoco_model import LEG_SPLIT, leg_parts, mjcf, torso_inertial
from wair.sim.mujoco_plant import Fans, MujocoPlant
from wair.sim.scenario import Scenario

SLOPE = math.radians(40.0)
#: Near-massless legs on a near-hard contact: the HROM plant's limit.
MASSLESS = {
    "leg_mass": 1e-4,
    "contact_impedance": 0.9999,
    "contact_time_constant": 0.002,
    "fan_time_constant": 0.0,
}


def _compile(params: HuskyParams) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(mjcf(params, SLOPE, 0.5))
    return model, mujoco.MjData(model)


def test_mjcf_compiles_and_is_deterministic() -> None:
    p = HuskyParams()
    text = mjcf(p, SLOPE, 0.5)
    assert text == mjcf(HuskyParams(), SLOPE, 0.5)
    assert text != mjcf(p, SLOPE, 0.6)
    model, _ = _compile(p)
    assert (model.nq, model.nv, model.nu) == (19, 18, 12)
    plane = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "slope")
    normal = np.zeros(9)
    mujoco.mju_quat2Mat(normal, model.geom_quat[plane])
    assert np.allclose(normal.reshape(3, 3)[:, 2], slope_rotation(SLOPE)[:, 2], atol=1e-12)  # S-z
    limits = model.actuator_ctrlrange[:, 1].reshape(4, 3)
    assert np.all(limits == [p.hip_torque_max, p.hip_torque_max, p.leg_force_max])


@pytest.mark.parametrize("leg_mass", [1e-4, 0.05])
def test_masses_and_inertias_add_up_to_husky_toml(leg_mass: float) -> None:
    """In the nominal pose the whole robot has params.mass, its COM at the torso frame's origin
    and params.inertia about it (MuJoCo's own composite of the compiled bodies)."""
    p = replace(HuskyParams(), leg_mass=leg_mass)
    model, data = _compile(p)
    assert mujoco.mj_getTotalmass(model) == pytest.approx(p.mass, rel=1e-12)
    data.qpos[3] = 1.0
    data.qpos[7:] = np.tile([0.0, 0.0, p.vlip_height - p.foot_radius], 4)
    mujoco.mj_forward(model, data)
    assert np.allclose(data.subtree_com[1], 0.0, atol=1e-12)
    total = np.zeros((3, 3))
    for b in range(1, model.nbody):
        r, c = data.ximat[b].reshape(3, 3), data.xipos[b]
        total += r @ np.diag(model.body_inertia[b]) @ r.T + model.body_mass[b] * (
            c @ c * np.eye(3) - np.outer(c, c)
        )
    assert np.allclose(total, p.inertia, rtol=0, atol=1e-12)
    masses = [m for m, _, _ in leg_parts(p, leg_mass)]
    assert masses[:2] == pytest.approx([LEG_SPLIT[0] * leg_mass, LEG_SPLIT[1] * leg_mass])


def test_legs_too_heavy_for_the_inertia_are_refused() -> None:
    with pytest.raises(ValueError, match="leg_mass"):
        torso_inertial(HuskyParams(), 0.08)
    bad = {"leg_mass": 2.5, "fan_time_constant": -0.01, "contact_impedance": 1.0, "foot_radius": 0.3}
    for field, value in (bad | {"hip_torque_max": 0.0, "contact_time_constant": 0.0}).items():
        with pytest.raises(ValueError, match=field):
            HuskyParams(**{field: value})
    with pytest.raises(ValueError, match="timestep"):
        mjcf(HuskyParams(), SLOPE, 0.5, timestep=0.003)
    with pytest.raises(ValueError, match="slope"):
        mjcf(HuskyParams(), -0.1, 0.5)


def test_leg_joints_are_eq_3() -> None:
    """Hinge phi about body y, then gamma about the rotated x, then the slide: the feet (sphere
    centres) of random poses are the generated ``Hrom.foot_positions``."""
    p = HuskyParams()
    model, data = _compile(p)
    rng = np.random.default_rng(3)
    feet = [
        mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{leg}_foot") for leg in ("FR", "HR", "FL", "HL")
    ]
    hrom = Hrom(p)
    for _ in range(5):
        q = np.concatenate([rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.6, 0.6, 3)])
        legs = np.column_stack([rng.uniform(-0.9, 0.9, (4, 2)), rng.uniform(0.25, 0.5, 4)])
        mujoco.mju_mat2Quat(data.qpos[3:7], rotation_zyx(q[3:]).ravel())
        data.qpos[:3], data.qpos[7:] = q[:3], legs.ravel()
        mujoco.mj_kinematics(model, data)
        assert np.allclose(
            data.geom_xpos[feet], hrom.foot_positions(np.concatenate([q, legs.ravel()])), atol=1e-12
        )


def test_fan_lag_reaches_63_percent_at_its_time_constant() -> None:
    p = HuskyParams()
    h, n = 0.001, round(p.fan_time_constant / 0.001)
    fans = Fans(p, np.tile(np.eye(3), (4, 1, 1)), np.asarray(p.thruster_offsets), h)
    fans.command(np.zeros((4, 3)), "fan", n)  # spun up at rest
    fans.finish()
    step = np.tile([0.0, 0.0, 10.0], (4, 1))
    fans.command(step, "fan", n)
    applied = [fans.wrench(j, np.eye(3))[2, 0] for j in range(n)]  # total force along the axes, N
    fans.finish()
    assert fans.thrust[2] == pytest.approx(10.0 * (1.0 - math.exp(-1.0)), rel=1e-12)
    tau = p.fan_time_constant  # each step's force is the lag's mean over it: the sum is the integral
    assert sum(applied) * h == pytest.approx(40.0 * (n * h - tau * (1.0 - math.exp(-n * h / tau))), rel=1e-12)
    fans.command(np.tile([0.0, 0.0, 100.0], (4, 1)), "fan", n)
    assert np.all(fans.target.reshape(4, 3)[:, 2] == p.thruster_max_thrust)


def test_fans_wrench_is_the_generated_fan_wrench() -> None:
    """Thrusts in the fans' frames give the chart model's ``fan_wrench`` (moment moved from p_B
    to the torso's COM), with deflected axes too."""
    p = replace(
        HuskyParams(), thruster_axes=[[0.3, 0.0, 1.0], [-0.2, 0.1, 1.0], [0.0, 0.4, 1.0], [0.1, -0.3, 1.0]]
    )
    plant = MujocoPlant(p, SLOPE, 0.5)
    rng = np.random.default_rng(5)
    x = np.concatenate([[0.1, 0.0, 0.4], rng.uniform(-0.4, 0.4, 3), np.zeros(6)])
    t_fan = rng.uniform(0.0, 10.0, (4, 3))
    plant.fans.command(t_fan, "fan", 1)
    r_wb = plant.hrom.body_rotation(x)
    w = plant.fans.wrench(0, r_wb)
    ref = plant.hrom.model.fan_wrench(x[:6], t_fan.ravel())
    arm = r_wb @ plant.com  # torso COM from p_B, world
    assert np.allclose(w[:, 0], ref[:3], atol=1e-12)
    assert np.allclose(w[:, 1] + skew(arm[None])[0] @ w[:, 0], ref[3:], atol=1e-12)
    forces = rng.uniform(-10.0, 10.0, (4, 3))  # free-direction fans: world forces at the thrusters
    plant.fans.command(forces, "world", 1)
    w = plant.fans.wrench(0, r_wb)
    arms = np.asarray(p.thruster_offsets) @ r_wb.T
    assert np.allclose(w[:, 0], forces.sum(axis=0), atol=1e-12)
    assert np.allclose(w[:, 1] + skew(arm[None])[0] @ w[:, 0], np.cross(arms, forces).sum(axis=0), atol=1e-12)


def _static_stance(params: HuskyParams):
    """A diagonal stance at rest on the slope, the body aligned with it: foot forces inside their
    cones and fans (body-frame vectors) that balance force and moment about the COM."""
    plant = MujocoPlant(params, SLOPE, 0.5)
    r_ws, y0 = slope_rotation(SLOPE), params.vlip_height
    feet_s = np.asarray(params.hip_offsets) * [1.0, 1.0, 0.0]
    x = plant.hrom.state(r_ws @ [0.0, 0.0, y0], r_ws, np.zeros(3), np.zeros(3))
    plant.reset(x, feet_s @ r_ws.T)
    lam_s = np.zeros((4, 3))
    lam_s[[0, 3]] = [5.0, 1.0, 15.0]
    weight_s = r_ws.T @ [0.0, 0.0, -params.mass * params.gravity]
    fan_map = np.zeros((6, 12))
    for i, arm in enumerate(np.asarray(params.thruster_offsets)):
        fan_map[:3, 3 * i : 3 * i + 3], fan_map[3:, 3 * i : 3 * i + 3] = np.eye(3), skew(arm[None])[0]
    feet_b = feet_s - [0.0, 0.0, y0]
    need = np.concatenate([-weight_s - lam_s.sum(axis=0), -np.cross(feet_b, lam_s).sum(axis=0)])
    thrusts = np.linalg.lstsq(fan_map, need, rcond=None)[0].reshape(4, 3)

    class Stand:
        stance = (0, 3)

        def foot_positions(self, x_com: float) -> np.ndarray:
            out = feet_s.copy()
            out[[1, 2], 2] += 0.05  # the other pair held up
            return out

    return plant, x, lam_s, thrusts, Stand()


def test_static_stance_puts_the_commanded_forces_on_the_ground() -> None:
    """tau = -J' lam + b: the ground pushes the robot with lam (slope frame) within 0.01 N
    (measured 4e-4 N) and the feet do not slip (the no-slip solver). The balance is not stable
    open loop (the fans turn with the body, the contact's first milliseconds push it off): the
    body only stays within 5 mm and 0.05 rad of its pose over 0.3 s."""
    params = HuskyParams()
    plant, x, lam_s, thrusts, gait = _static_stance(params)
    r_ws = slope_rotation(SLOPE)
    for _ in range(30):
        plant.step((lam_s @ r_ws.T).ravel(), thrusts, "fan", gait, 0.01, 10)
    measured = plant.contact_forces @ r_ws
    assert np.allclose(measured[[0, 3]], lam_s[[0, 3]], atol=0.01)
    assert np.all(measured[[1, 2]] == 0.0)
    assert np.nanmax(plant.slip) < 1e-4 and np.isnan(plant.slip[[1, 2]]).all()
    assert np.abs(plant.state()[:3] - x[:3]).max() < 5e-3 and np.abs(plant.state()[3:6] - x[3:6]).max() < 0.05
    assert 0.0 < plant.torque_use < 1.0


def test_one_control_period_agrees_with_the_hrom_plant() -> None:
    """Near-massless legs (1e-4 kg) on a near-hard contact, fans without lag: from the same state
    (the engine's, 0.15 s into the VLIP stack's climb) with the controller's input held over one
    control period, the engine and ``HromPlant.integrate`` (RK4, the feet on the engine's contact
    points) agree to 1e-6 m, 1e-4 m/s, 1e-5 rad and 1e-3 rad/s (measured: 3e-8 m, 4e-6 m/s,
    2e-6 rad, 3e-5 rad/s): what is left is the contact's compliance and the Euler step."""
    s = Scenario(duration=0.25, params=MASSLESS)
    loop = MujocoLoop(s, HromSettings())
    seen, step = {}, loop._integrate

    def capture(t, out, push=None):
        feet = loop.gait.feet @ loop.r_ws.T
        if loop._started:
            eng = loop.engine
            mujoco.mj_kinematics(eng.model, eng.data)
            for i in loop.gait.stance:
                feet[i] = eng.data.geom_xpos[eng.body.feet[i]] - eng.params.foot_radius * eng.body.normal
        seen.update(x=loop.x.copy(), out=out, lam=loop.lam.copy(), stance=loop.gait.stance, feet=feet)
        return step(t, out, push)

    loop._integrate = capture
    errors = []
    for k in range(s.steps):
        assert loop.step(k) is None
        if k >= 15:
            a = seen["out"].allocation
            args = (seen["lam"], seen["feet"], seen["stance"], s.dt / s.substeps, s.substeps, a.frame)
            x_h = loop.plant.integrate(seen["x"], a.thrusts.ravel(), *args)
            errors.append(np.abs(x_h - loop.x))
    e = np.max(errors, axis=0)
    assert e[:3].max() < 1e-6 and e[6:9].max() < 1e-4
    assert e[3:6].max() < 1e-5 and e[9:].max() < 1e-3


@pytest.mark.parametrize("controller", ["vlip", "hrom-mpc"])
def test_closed_loops_run_and_log_finite_columns(controller: str) -> None:
    run = run_mujoco(Scenario(duration=0.4), HromSettings(controller=controller))
    s, log = run.summary, run.log
    assert s["plant"] == "mujoco" and s["controller"] == controller and s["success"], s["failure"]
    assert len(log["t"]) == 40 and set(MUJOCO_COLUMNS) <= set(log)
    for name in MUJOCO_COLUMNS:
        if not name.startswith("slip_"):
            assert np.all(np.isfinite(log[name])), name
    for leg in ("FR", "HR", "FL", "HL"):
        stance = log[f"contact_{leg}"] > 0
        assert np.all(np.isnan(log[f"slip_{leg}"][~stance]))
        assert np.isfinite(log[f"slip_{leg}"][stance][1:]).all()
        assert np.all(log[f"mj_f_{leg}_z"][stance][1:] > 0.0)
    assert s["mujoco"]["slip_per_stance_m"]["max"] < 0.02
    assert s["mujoco"]["torque_clipped_steps"] == 0
