"""Incremental master -> slave mapping: scaling, re-anchoring, orientation, the twist."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from mapping.master import (
    ArmMapping,
    MasterMappingConfig,
    quat_to_matrix,
    rotation_vector,
    servo_twist,
)

I3 = np.eye(3)
W = np.array([1.0, 0.0, 0.0, 0.0])


def _quat(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    return np.array([math.cos(angle / 2), *(a * math.sin(angle / 2))])


def test_quaternion_and_log_map_agree_with_hand_worked_rotations():
    r = quat_to_matrix(_quat((0, 0, 1), math.pi / 2))
    assert np.allclose(r, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    assert np.allclose(rotation_vector(r), (0, 0, math.pi / 2))
    assert np.allclose(
        rotation_vector(quat_to_matrix(_quat((1, 1, 0), 3.1))),
        3.1 * np.array([1, 1, 0]) / math.sqrt(2),
        atol=1e-6,
    )


@given(
    st.lists(
        st.tuples(st.floats(-0.01, 0.01), st.floats(-0.01, 0.01), st.floats(-0.01, 0.01)),
        min_size=2,
        max_size=40,
    ),
    st.lists(st.floats(0.1, 0.6), min_size=40, max_size=40),
    st.lists(st.booleans(), min_size=40, max_size=40),
)
def test_the_target_moves_by_the_ratio_times_each_engaged_step_and_never_jumps(
    steps, ratios, clutch
):
    arm = ArmMapping(np.zeros(3))
    m = np.zeros(3)
    expected = np.zeros(3)
    prev_engaged = False
    for i, d in enumerate(steps):
        m = m + np.asarray(d)
        engaged = not clutch[i]
        before = arm.target_m.copy()
        arm.update(m.copy(), W, engaged, ratios[i], I3, True)
        if engaged and prev_engaged:
            expected = expected + ratios[i] * np.asarray(d)
        # The first engaged sample after a clutch only re-anchors: the target stays.
        if not (engaged and prev_engaged):
            assert np.allclose(arm.target_m, before)
        prev_engaged = engaged
    assert np.allclose(arm.target_m, expected, atol=1e-12)


def test_orientation_follows_the_master_unscaled():
    arm = ArmMapping(np.zeros(3))
    arm.update(np.zeros(3), W, True, 0.2, I3, True)
    arm.update(np.zeros(3), _quat((0, 0, 1), 0.3), True, 0.2, I3, True)
    assert np.allclose(rotation_vector(arm.target_rot), (0, 0, 0.3))


def test_the_twist_is_feedforward_plus_pull_within_the_limits():
    c = MasterMappingConfig(gain_1_s=10.0, max_speed_m_s=0.5)
    arm = ArmMapping(np.array([0.01, 0.0, 0.0]))
    tw = servo_twist(arm, np.zeros(3), I3, 0.01, c)
    assert tw.frame == "base" and tw.linear_m_s == pytest.approx((0.1, 0.0, 0.0))
    arm.target_m = np.array([1.0, 0.0, 0.0])
    assert servo_twist(arm, np.zeros(3), I3, 0.01, c).linear_m_s[0] == pytest.approx(0.5)
    arm.target_m = np.zeros(3)
    assert servo_twist(arm, np.zeros(3), I3, 0.01, c).is_zero


@pytest.mark.parametrize("gap_mm", [0.2, 1.0, 5.0, 20.0, 80.0])
@pytest.mark.parametrize("master_speed_m_s", [0.0, 0.05, 0.3])
def test_the_slave_is_never_asked_faster_toward_its_target_than_it_can_stop_there(
    gap_mm, master_speed_m_s
):
    # The master runs ahead toward +x and the slave lags `gap_mm` behind its target: the
    # speed asked along the gap lets the slave brake to rest at the target.
    c = MasterMappingConfig()
    arm = ArmMapping(np.array([gap_mm * 1e-3, 0.0, 0.0]))
    arm.last_step_m = np.array([master_speed_m_s * 0.01, 0.0, 0.0])
    v = servo_twist(arm, np.zeros(3), I3, 0.01, c).linear_m_s[0]
    assert 0.0 < v <= math.sqrt(2.0 * c.brake_m_s2 * gap_mm * 1e-3) + 1e-12
    assert v <= c.max_speed_m_s
