"""The kinematic hand model: bone lengths, flexion, orientation, mirror symmetry, blending."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from inputs.frames import Bone, Finger
from inputs.hands import HandPose, HandShape, PoseError, interpolate, make_hand

STRAIGHT = (0.0, 0.0, 0.0, 0.0, 0.0)
FIST = (1.0, 1.0, 1.0, 1.0, 1.0)


def _frame(theta: float, phi: float, roll: float) -> tuple[np.ndarray, np.ndarray]:
    """An orthonormal (normal, direction) pair from three angles [rad]."""
    n = np.array([np.sin(theta) * np.cos(phi), np.cos(theta), np.sin(theta) * np.sin(phi)])
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    e1 = np.cross(n, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return n, np.cos(roll) * e1 + np.sin(roll) * e2


angles = st.tuples(st.floats(0.0, np.pi), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi))


@settings(max_examples=40, deadline=None)
@given(size=st.floats(0.8, 1.2), ang=angles, side=st.sampled_from(["left", "right"]))
def test_fist_tip_comes_back_to_about_half(
    size: float, ang: tuple[float, float, float], side: str
) -> None:
    n, d = _frame(*ang)
    shape = HandShape(size)
    straight = HandPose(side, (10.0, 180.0, -20.0), tuple(n), tuple(d), STRAIGHT)
    fist = straight.replace(flexion=FIST)
    hs, hf = make_hand(shape, straight, 1), make_hand(shape, fist, 1)
    for f in (Finger.INDEX, Finger.MIDDLE, Finger.RING, Finger.PINKY):
        r = np.linalg.norm(hf.fingertip_mm(f) - hf.wrist_mm) / np.linalg.norm(
            hs.fingertip_mm(f) - hs.wrist_mm
        )
        assert 0.4 <= r <= 0.55, (f, r)


@settings(max_examples=30, deadline=None)
@given(size=st.floats(0.8, 1.2), ang=angles, flex=st.floats(0.0, 1.0))
def test_bones_have_the_shape_lengths_and_chain(
    size: float, ang: tuple[float, float, float], flex: float
) -> None:
    n, d = _frame(*ang)
    shape = HandShape(size)
    hand = make_hand(
        shape, HandPose("right", (0.0, 200.0, 0.0), tuple(n), tuple(d), (flex,) * 5), 3
    )
    lengths = np.linalg.norm(hand.bones_mm[:, :, 1] - hand.bones_mm[:, :, 0], axis=-1)
    np.testing.assert_allclose(lengths, shape.bone_lengths_mm, atol=1e-9)
    assert lengths[Finger.THUMB, Bone.METACARPAL] == 0.0
    np.testing.assert_allclose(hand.bones_mm[:, 1:, 0], hand.bones_mm[:, :-1, 1])
    np.testing.assert_allclose(
        [hand.palm_normal @ hand.palm_normal, hand.palm_direction @ hand.palm_direction], 1.0
    )
    assert abs(hand.palm_normal @ hand.palm_direction) < 1e-12
    # The wrist lies behind the palm centre.
    assert (hand.palm_position_mm - hand.wrist_mm) @ hand.palm_direction > 30.0 * size


def test_straight_fingers_lie_along_the_palm_direction() -> None:
    pose = HandPose("right", (0.0, 200.0, 0.0), spread=0.0)
    hand = make_hand(HandShape(), pose, 1)
    d = np.asarray(pose.palm_direction)
    for f in range(1, 5):
        for b in range(1, 4):
            v = hand.bones_mm[f, b, 1] - hand.bones_mm[f, b, 0]
            assert v @ d / np.linalg.norm(v) > 1 - 1e-12
    assert all(hand.is_extended) and hand.grab_strength == 0.0


def test_flexion_bends_toward_the_palm_normal() -> None:
    straight = HandPose("left", (0.0, 200.0, 0.0), (0.0, 0.0, 1.0), (0.0, 1.0, 0.0))
    half = straight.replace(flexion=(0.4, 0.6, 0.6, 0.6, 0.6))
    hs, hh = make_hand(HandShape(), straight, 1), make_hand(HandShape(), half, 1)
    n = np.asarray(straight.palm_normal)
    for f in Finger:
        assert (hh.fingertip_mm(f) - hs.fingertip_mm(f)) @ n > 5.0
    assert hh.is_extended == (True, False, False, False, False)
    assert hh.grab_strength == pytest.approx(0.6)


def test_left_and_right_hands_mirror_each_other() -> None:
    n = np.array([0.3, -0.9, 0.2])
    n /= np.linalg.norm(n)
    d = np.cross(n, [1.0, 0.0, 0.0])
    d /= np.linalg.norm(d)
    right = HandPose(
        "right", (60.0, 210.0, 15.0), tuple(n), tuple(d), (0.3, 0.1, 0.5, 0.7, 0.9), 0.6
    )
    left = right.mirrored()
    m = np.array([-1.0, 1.0, 1.0])
    hr, hl = make_hand(HandShape(1.1), right, 1), make_hand(HandShape(1.1), left, 2)
    np.testing.assert_allclose(hl.bones_mm, hr.bones_mm * m, atol=1e-9)
    np.testing.assert_allclose(hl.wrist_mm, hr.wrist_mm * m, atol=1e-9)
    np.testing.assert_allclose(hl.palm_normal, hr.palm_normal * m, atol=1e-12)
    assert hl.type == "left" and hl.grab_strength == hr.grab_strength
    # The thumb is on the thumb side: -x for a right hand palm down, fingers away.
    flat = make_hand(HandShape(), HandPose("right", (0.0, 200.0, 0.0)), 1)
    assert flat.fingertip_mm(Finger.THUMB)[0] < flat.fingertip_mm(Finger.PINKY)[0]


def test_noise_is_seeded_and_keeps_orthonormal_axes() -> None:
    pose = HandPose("right", (0.0, 200.0, 0.0))
    a = make_hand(HandShape(), pose, 1, np.random.default_rng(5), noise_mm=1.0)
    b = make_hand(HandShape(), pose, 1, np.random.default_rng(5), noise_mm=1.0)
    clean = make_hand(HandShape(), pose, 1)
    np.testing.assert_array_equal(a.bones_mm, b.bones_mm)
    err = a.bones_mm - clean.bones_mm
    assert 0.3 < err.std() < 2.0
    assert (
        abs(np.linalg.norm(a.palm_normal) - 1) < 1e-12
        and abs(a.palm_normal @ a.palm_direction) < 1e-12
    )
    with pytest.raises(PoseError):
        make_hand(HandShape(), pose, 1, None, noise_mm=1.0)


def test_interpolate() -> None:
    a = HandPose("right", (0.0, 200.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0), STRAIGHT)
    b = HandPose("right", (100.0, 200.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0), FIST, 1.0)
    assert interpolate(a, b, 0.0) == a and interpolate(a, b, 1.0) == b
    prev = a
    for u in np.linspace(0.05, 0.95, 19):
        m = interpolate(a, b, float(u))
        n, d = np.asarray(m.palm_normal), np.asarray(m.palm_direction)
        assert abs(n @ n - 1) < 1e-9 and abs(n @ d) < 1e-9
        assert m.flexion[2] == pytest.approx(u) and m.palm_position_mm[0] == pytest.approx(100 * u)
        # The palm turns over steadily (a 180 degree turn has no sudden jump).
        step = np.degrees(np.arccos(np.clip(np.asarray(prev.palm_normal) @ n, -1, 1)))
        assert step < 15.0
        prev = m
    with pytest.raises(PoseError):
        interpolate(a, a.mirrored(), 0.5)


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"palm_normal": (0.0, -2.0, 0.0)}, "palm_normal"),
        ({"palm_direction": (0.0, -1.0, 0.0)}, "palm_direction"),
        ({"flexion": (0.0, 1.2, 0.0, 0.0, 0.0)}, "flexion"),
        ({"flexion": (0.0, 0.0)}, "flexion"),
        ({"spread": -0.1}, "spread"),
        ({"palm_position_mm": (0.0, float("nan"), 0.0)}, "palm_position_mm"),
        ({"type": "both"}, "type"),
    ],
)
def test_bad_pose_values(kwargs: dict, field: str) -> None:
    values = {"type": "right", "palm_position_mm": (0.0, 200.0, 0.0), **kwargs}
    with pytest.raises(PoseError) as e:
        HandPose(**values)
    assert e.value.field == field


def test_bad_shape() -> None:
    with pytest.raises(PoseError):
        HandShape(0.1)
    assert HandShape(1.2).palm_width_mm == pytest.approx(1.2 * HandShape().palm_width_mm)
