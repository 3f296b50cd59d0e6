"""The HROM controller stack's geometry and QPs (wair.control.hrom, wair.control.contact)."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from reference import leg_ik

import wair
from wair.control import contact, hrom
from wair.geometry import footholds, rot_y


@pytest.fixture(scope="module")
def legs():
    return wair.Hrom()


def _extremes_by_numpy_ik(params, pitch: float, stride: float):
    """stance_extremes written with the NumPy inverse kinematics (``leg_ik``) instead of the generated one."""
    hips, y0 = params.hip_offsets, params.vlip_height
    worst_a, l_min, l_max = 0.0, math.inf, 0.0
    for pair in hrom.STANCE_PAIRS:
        feet = footholds(hips, y0, pitch, stride, 0.0, pair)
        for offset in (-0.5 * stride, 0.0, 0.5 * stride):
            d = (feet - [offset, 0.0, y0]) @ rot_y(pitch) - hips[list(pair)]
            q = leg_ik(d)
            worst_a = max(worst_a, float(np.abs(q[:, :2]).max()))
            l_min, l_max = min(l_min, float(q[:, 2].min())), max(l_max, float(q[:, 2].max()))
    return worst_a, l_min, l_max


@pytest.mark.parametrize("pitch", [-0.6, -0.2, 0.0, 0.3, 0.7])
@pytest.mark.parametrize("stride", [0.1, 0.2, 0.35])
def test_stance_extremes_use_the_generated_leg_kinematics(legs, pitch, stride):
    got = hrom.stance_extremes(legs, pitch, stride)
    np.testing.assert_allclose(got, _extremes_by_numpy_ik(legs.params, pitch, stride), rtol=0, atol=1e-12)


def test_posture_limits_keep_the_legs_inside_their_limits(legs):
    p = legs.params
    lo, hi = hrom.posture_limits(legs, 0.2)
    assert lo < 0.0 < hi
    for pitch in (lo, hi):
        a, l_min, l_max = hrom.stance_extremes(legs, pitch, 0.2)
        assert a <= p.hip_angle_max - math.radians(5.0) + 1e-9
        assert p.leg_length_min + 0.01 - 1e-9 <= l_min and l_max <= p.leg_length_max - 0.01 + 1e-9


FEET = np.array([[0.12, 0.0, 0.0], [-0.1, 0.0, 0.0]])


def test_distribution_status_and_exactness():
    d = contact.ForceDistribution(0.5).solve(FEET, np.array([-3.0, 0.0, 40.0]), 0.01)
    assert d.status == "solved" and d.feasible
    np.testing.assert_allclose(d.forces.sum(axis=0), [-3.0, 0.0, 40.0], atol=1e-8)


def test_distribution_shared_by_threads_is_consistent():
    """One ForceDistribution called from several threads: each gets the forces of its own call."""
    shared = contact.ForceDistribution(0.5)
    rng = np.random.default_rng(0)
    jobs = [
        (np.array([-rng.uniform(-5, 5), 0.0, rng.uniform(10, 60)]), rng.uniform(-0.05, 0.05))
        for _ in range(200)
    ]
    want = [contact.ForceDistribution(0.5).solve(FEET, f, c).forces for f, c in jobs]
    got = {}

    def work(part):
        for i in part:
            got[i] = shared.solve(FEET, *jobs[i]).forces

    threads = [threading.Thread(target=work, args=(range(k, len(jobs), 3),)) for k in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert max(float(np.abs(got[i] - want[i]).max()) for i in range(len(jobs))) < 1e-6
