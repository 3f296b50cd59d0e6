"""The least thrust a climb needs (wair.statics): the closed form, physics sanity, every
constraint of the answer re-checked with NumPy, bad input."""

from __future__ import annotations

import math
import types

import numpy as np
import pytest

import wair
from wair.statics import STANCES, ClimbStatics, FanModel, StaticsSettings

PARAMS = wair.HuskyParams()
W = PARAMS.mass * PARAMS.gravity
FREE = dict(lambda_min=0.0, moment_balance=False, posture_limit=False)


def _statics(deflection_deg: float, max_thrust: float | None = None, **settings) -> ClimbStatics:
    fans = FanModel.from_params(PARAMS, math.radians(deflection_deg), max_thrust)
    return ClimbStatics(PARAMS, fans, StaticsSettings(**settings))


def _closed_form(slope: float, mu: float) -> float:
    """W (sin a - mu cos a) / sqrt(1 + mu^2), or 0 where the feet alone hold."""
    return max(0.0, W * (math.sin(slope) - mu * math.cos(slope)) / math.sqrt(1 + mu * mu))


@pytest.mark.parametrize(
    "slope_deg, mu", [(40, 0.5), (60, 0.3), (90, 1.0), (75, 0.8), (20, 0.5), (10, 1.0), (0, 0.3)]
)
def test_free_direction_thrust_without_moments_is_the_closed_form(slope_deg, mu):
    statics = _statics(180.0, **FREE)
    r = statics.solve(math.radians(slope_deg), mu)
    expected = _closed_form(math.radians(slope_deg), mu)
    assert r.min_total_thrust_N == pytest.approx(expected, rel=1e-6, abs=1e-5)
    assert r.feasible and r.min_max_fan_thrust_N <= r.min_total_thrust_N + 1e-9


def test_the_closed_form_at_40_degrees_is_18_2_newtons():
    r = _statics(180.0, **FREE).solve(math.radians(40), 0.5)
    assert r.min_total_thrust_N == pytest.approx(18.234, abs=1e-3)
    assert r.thrust_to_weight == pytest.approx(18.234 / W, abs=1e-5)


def _leg_ik(d: np.ndarray) -> np.ndarray:
    """[phi, gamma, l] with Ry(phi) Rx(gamma) [0, 0, -l] = d (eq. 3 solved for each leg, (n, 3))."""
    length = np.linalg.norm(d, axis=1)
    return np.column_stack([np.arctan2(-d[:, 0], -d[:, 2]), np.arcsin(d[:, 1] / length), length])


def _check_answer(r, fans: FanModel, settings: StaticsSettings, tol: float = 1e-5) -> None:
    """Every constraint and both balances of a result, from its own arrays, with NumPy."""
    legs = list(STANCES[r.stance])
    g_s = W * np.array([-math.sin(r.slope), 0.0, -math.cos(r.slope)])  # the weight in S
    f, t = r.foot_forces, r.fan_forces
    assert np.allclose(f.sum(axis=0) + t.sum(axis=0) + g_s, 0.0, atol=tol * W)
    moment = np.cross(r.feet, f).sum(axis=0) + np.cross(r.fan_positions, t).sum(axis=0)
    assert np.allclose(moment, 0.0, atol=tol * W)
    assert np.all(f[:, 2] >= settings.lambda_min - tol * W)
    assert np.all(np.hypot(f[:, 0], f[:, 1]) <= r.mu * f[:, 2] + tol * W)
    magnitude = np.linalg.norm(t, axis=1)
    assert np.all(magnitude <= r.fan_thrusts + tol * W)
    assert r.fan_thrusts.sum() == pytest.approx(r.min_total_thrust_N, abs=tol * W)
    if r.feasible:
        assert np.all(r.fan_thrusts <= fans.max_thrust * (1 + 1e-6) + tol * W)
    axes = fans.axes @ r.rotation.T
    cos = np.einsum("ij,ij->i", axes, t) / np.maximum(magnitude, 1e-300)
    reach = min(fans.deflection, math.pi / 2) if fans.deflection < math.pi else math.pi
    used = magnitude > 1e-4 * W  # an idle fan has no direction
    assert np.all(np.arccos(np.clip(cos[used], -1, 1)) <= reach + 1e-4)
    # the posture: R_SB = Ry(pitch) Rx(roll), the feet under the hips, the legs within limits
    cr, sr = math.cos(r.posture_roll), math.sin(r.posture_roll)
    cp, sp = math.cos(r.posture_pitch), math.sin(r.posture_pitch)
    rot = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]]) @ np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    assert np.allclose(r.rotation, rot, atol=1e-12)
    hips = PARAMS.hip_offsets[legs] @ rot.T
    assert np.allclose(r.feet[:, 0], hips[:, 0] - hips[:, 0].mean(), atol=1e-12)
    assert np.allclose(
        r.feet[:, 1:], np.column_stack([PARAMS.hip_offsets[legs, 1], np.full(len(legs), -0.4)])
    )
    if settings.posture_limit:
        q_leg = _leg_ik((r.feet - hips) @ rot)  # foot from its hip, body frame
        assert np.abs(q_leg[:, :2]).max() <= PARAMS.hip_angle_max + 1e-9
        assert (
            PARAMS.leg_length_min - 1e-9
            <= q_leg[:, 2].min()
            <= q_leg[:, 2].max()
            <= PARAMS.leg_length_max + 1e-9
        )


@pytest.mark.parametrize("stance", ["pair", "four"])
@pytest.mark.parametrize("deflection_deg", [0.0, 20.0, 45.0, 120.0, 180.0])
def test_every_constraint_holds_in_the_answer(stance, deflection_deg):
    statics = _statics(deflection_deg)
    for slope_deg, mu in ((40, 0.5), (25, 0.3), (55, 1.0)):
        r = statics.solve(math.radians(slope_deg), mu, stance)
        assert math.isfinite(r.min_total_thrust_N), (slope_deg, mu)
        _check_answer(r, statics.fans, statics.settings)


def test_every_constraint_holds_with_the_roll_searched_and_over_t_max():
    statics = _statics(20.0, roll=None)
    r = statics.solve(math.radians(40), 0.5, "pair")
    assert r.posture_roll != 0.0
    _check_answer(r, statics.fans, statics.settings)
    held = _statics(20.0).solve(math.radians(40), 0.5, "pair")
    assert r.min_total_thrust_N < held.min_total_thrust_N  # the roll helps on a diagonal pair
    small = _statics(45.0, max_thrust=5.0)
    r = small.solve(math.radians(40), 0.5, "pair")
    assert not r.feasible and r.min_max_fan_thrust_N > 5.0
    _check_answer(r, small.fans, small.settings)


def test_the_cap_binds_when_the_least_total_overloads_a_fan():
    free = _statics(20.0).solve(math.radians(40), 0.5, "pair")
    assert free.fan_thrusts.max() > free.min_max_fan_thrust_N + 1e-3  # the least total is uneven
    cap = 0.5 * (free.fan_thrusts.max() + free.min_max_fan_thrust_N)
    statics = _statics(20.0, max_thrust=cap)
    r = statics.solve(math.radians(40), 0.5, "pair")
    assert r.feasible and r.fan_thrusts.max() <= cap * (1 + 1e-6)
    assert r.min_total_thrust_N >= free.min_total_thrust_N - 1e-6
    _check_answer(r, statics.fans, statics.settings)


@pytest.mark.parametrize("deflection_deg", [0.0, 45.0, 180.0])
@pytest.mark.parametrize("mu", [0.3, 1.0])
def test_steeper_never_needs_less(deflection_deg, mu):
    statics = _statics(deflection_deg)
    totals = [statics.solve(math.radians(a), mu).min_total_thrust_N for a in range(0, 91, 10)]
    assert all(b >= a - 1e-6 * W for a, b in zip(totals, totals[1:])), totals


@pytest.mark.parametrize("stance", ["pair", "four"])
def test_more_deflection_never_needs_more(stance):
    deflections = (0.0, 10.0, 20.0, 45.0, 90.0, 135.0, 180.0)
    for slope_deg, mu in ((30, 0.5), (50, 0.3), (70, 1.0)):
        totals = [
            _statics(d).solve(math.radians(slope_deg), mu, stance).min_total_thrust_N for d in deflections
        ]
        assert all(b <= a + 1e-6 * W for a, b in zip(totals, totals[1:])), (slope_deg, mu, totals)


def test_four_feet_never_need_more_than_two():
    """With lambda_min = 0 and the roll held the four-foot stance holds whatever the pair holds:
    the other two feet may carry nothing, Husky's hips are symmetric (FR and HL stand where they do
    in the pair) and so are its legs' pitch limits. With lambda_min > 0 it must also press two more
    feet, and with the roll searched the other two legs bound the roll."""
    for deflection_deg in (0.0, 20.0, 180.0):
        statics = _statics(deflection_deg, lambda_min=0.0)
        for slope_deg, mu in ((20, 0.3), (40, 0.5), (60, 1.0)):
            pair = statics.solve(math.radians(slope_deg), mu, "pair").min_total_thrust_N
            four = statics.solve(math.radians(slope_deg), mu, "four").min_total_thrust_N
            assert four <= pair + 1e-6 * W, (deflection_deg, slope_deg, mu, pair, four)


def test_no_thrust_holds_a_fixed_axis_fan_beyond_the_pitch_limit():
    r = _statics(0.0).solve(math.radians(70), 0.5)
    assert not r.feasible and math.isinf(r.min_total_thrust_N) and math.isinf(r.min_max_fan_thrust_N)
    assert r.posture_pitch is None and r.foot_forces is None


def test_level_ground_needs_no_thrust_in_the_slope_aligned_pose():
    for stance in ("pair", "four"):
        r = _statics(0.0).solve(0.0, 0.5, stance)
        assert r.min_total_thrust_N == 0.0 and r.min_max_fan_thrust_N == 0.0 and r.posture_pitch == 0.0


def test_fans_from_params_with_and_without_fan_fields():
    fans = FanModel.from_params(PARAMS)
    assert fans.deflection == PARAMS.thruster_deflection and fans.max_thrust == PARAMS.thruster_max_thrust
    assert np.allclose(fans.axes, PARAMS.thruster_axes)
    old = types.SimpleNamespace(thruster_offsets=PARAMS.thruster_offsets, thruster_max_thrust=20.0)
    fans = FanModel.from_params(old)
    assert fans.deflection == math.pi and np.allclose(fans.axes, [0, 0, 1]) and fans.max_thrust == 20.0
    assert np.allclose(FanModel([[0, 0, 2.0]], [[0, 0, 0]], 0.1, 1.0).axes, [[0, 0, 1]])


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(axes=[[0, 0, 0]]), "FanModel.axes: the axis of fan 0 has zero length"),
        (dict(deflection=-0.1), "FanModel.deflection"),
        (dict(deflection=3.2), "FanModel.deflection"),
        (dict(deflection=math.nan), "FanModel.deflection"),
        (dict(max_thrust=0.0), "FanModel.max_thrust"),
        (dict(max_thrust=-1.0), "FanModel.max_thrust"),
        (dict(max_thrust=math.inf), "FanModel.max_thrust"),
        (dict(positions=[[0, 0, 0], [1, 0, 0]]), "one shape"),
        (dict(axes=[[0, 0, math.nan]]), "finite"),
    ],
)
def test_bad_fans_are_refused(kwargs, needle):
    args = dict(axes=[[0, 0, 1.0]], positions=[[0.1, 0, 0]], deflection=0.2, max_thrust=10.0) | kwargs
    with pytest.raises(ValueError, match=needle.replace("(", r"\(")):
        FanModel(**args)


@pytest.mark.parametrize(
    "kwargs, needle",
    [
        (dict(lambda_min=-1.0), "lambda_min"),
        (dict(pitch_step=0.0), "pitch_step"),
        (dict(roll_step=math.nan), "roll_step"),
        (dict(pitch_tolerance=1.0), "pitch_tolerance"),
        (dict(roll=2.0), "roll"),
        (dict(lambda_min="1"), "lambda_min"),
    ],
)
def test_bad_settings_are_refused(kwargs, needle):
    with pytest.raises(ValueError, match=f"StaticsSettings.{needle}"):
        StaticsSettings(**kwargs)


@pytest.mark.parametrize(
    "args, needle",
    [
        ((-0.1, 0.5, "pair"), "slope"),
        ((1.6, 0.5, "pair"), "slope"),
        ((math.nan, 0.5, "pair"), "slope"),
        ((0.5, 0.0, "pair"), "mu"),
        ((0.5, -1.0, "pair"), "mu"),
        ((0.5, math.inf, "pair"), "mu"),
        ((0.5, 0.5, "three"), "stance"),
        ((True, 0.5, "pair"), "slope"),
    ],
)
def test_bad_cases_are_refused(args, needle):
    with pytest.raises(ValueError, match=f"^{needle}: expected"):
        _statics(20.0).solve(*args)
