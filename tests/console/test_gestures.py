"""Finger-state and palm-direction decoding, and the shipped gesture table, over hand sizes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from console.commands import Command, Reason
from console.decode.gestures import (
    GestureDecoder,
    PalmDirection,
    finger_states,
    load_gesture_table,
    palm_direction,
)
from console.operator import LEFT_PALM_MM, RIGHT_PALM_MM, pose_for_rule
from inputs.frames import HandFrame, RejectedFrame
from inputs.hands.model import AVERAGE_BONE_LENGTHS_MM, HandPose, HandShape, make_hand
from sim.errors import ConfigError

TABLE = load_gesture_table()
DECODER = GestureDecoder(TABLE)


def shape(size: float, finger_scales=(1.0, 1.0, 1.0, 1.0, 1.0)) -> HandShape:
    base = np.asarray(AVERAGE_BONE_LENGTHS_MM) * np.asarray(finger_scales)[:, None]
    return HandShape(size=size, base_bone_lengths_mm=tuple(map(tuple, base)))


def frame(*hands) -> HandFrame:
    return HandFrame(frame_id=1, timestamp_us=1000, hands=tuple(hands))


def hand_for(pose: HandPose, hand_shape: HandShape, hand_id: int = 1, noise_mm=0.0, seed=0):
    return make_hand(hand_shape, pose, hand_id, rng=np.random.default_rng(seed), noise_mm=noise_mm)


sizes = st.floats(0.8, 1.2)
finger_scales = st.tuples(*[st.floats(0.8, 1.2)] * 5)


@settings(max_examples=60, deadline=None)
@given(size=sizes, scales=finger_scales, pattern=st.tuples(*[st.sampled_from([0, 1])] * 4))
def test_finger_states_hold_for_small_to_large_hands(size, scales, pattern):
    """Eq. 1 with a length-relative threshold: finger lengths ±20 % around average."""
    pose = HandPose(
        type="right",
        palm_position_mm=(80.0, 200.0, 0.0),
        flexion=(0.5, *[0.0 if s else 1.0 for s in pattern]),
    )
    h = hand_for(pose, shape(size, scales), noise_mm=0.5)
    assert finger_states(h, TABLE.extended_ratio) == pattern


@pytest.mark.parametrize(
    "normal, expected",
    [
        ((0, -1, 0), PalmDirection.DOWN),
        ((0, 1, 0), PalmDirection.UP),
        ((-1, 0, 0), PalmDirection.LEFT),
        ((1, 0, 0), PalmDirection.RIGHT),
        ((0, 0, 1), PalmDirection.TOWARD),
        ((0, 0, -1), PalmDirection.AWAY),
        ((-0.7071, -0.7071, 0), PalmDirection.NONE),  # halfway between down and inward
        ((0, 0, 0), PalmDirection.NONE),
    ],
)
def test_palm_direction_by_cosine_similarity(normal, expected):
    assert palm_direction(np.array(normal, float), 0.75) == expected


def test_palm_direction_tolerates_a_tilted_palm():
    tilt = np.deg2rad(30)
    n = np.array([np.sin(tilt), -np.cos(tilt), 0.0])
    assert palm_direction(n, 0.75) == PalmDirection.DOWN


@settings(max_examples=30, deadline=None)
@given(size=sizes, command=st.sampled_from(list(Command)), seed=st.integers(0, 1000))
def test_every_command_of_the_shipped_table_decodes_for_any_hand_size(size, command, seed):
    hs = shape(size)
    left = hand_for(pose_for_rule(TABLE.enabling, LEFT_PALM_MM), hs, 1, 0.5, seed)
    right = hand_for(pose_for_rule(TABLE.rule_for(command), RIGHT_PALM_MM), hs, 2, 0.5, seed + 1)
    c = DECODER.decode(frame(left, right))
    assert (c.command, c.reason) == (command, Reason.MATCH)


def test_without_the_enabling_fist_nothing_matches():
    hs = shape(1.0)
    open_left = hand_for(
        HandPose(type="left", palm_position_mm=LEFT_PALM_MM, flexion=(0, 0, 0, 0, 0)), hs
    )
    right = hand_for(pose_for_rule(TABLE.rule_for(Command.FORWARD), RIGHT_PALM_MM), hs, 2)
    assert DECODER.decode(frame(open_left, right)).reason == Reason.NOT_ENABLED
    assert DECODER.decode(frame(right)).reason == Reason.HAND_LOST


def test_missing_right_hand_is_hand_lost_and_unknown_gesture_is_no_match():
    hs = shape(1.0)
    left = hand_for(pose_for_rule(TABLE.enabling, LEFT_PALM_MM), hs)
    assert DECODER.decode(frame(left)).reason == Reason.HAND_LOST
    fist_right = hand_for(
        HandPose(type="right", palm_position_mm=RIGHT_PALM_MM, flexion=(1, 1, 1, 1, 1)), hs, 2
    )
    assert DECODER.decode(frame(left, fist_right)).reason == Reason.NO_MATCH


def test_low_confidence_counts_as_not_tracked():
    hs = shape(1.0)
    left = make_hand(hs, pose_for_rule(TABLE.enabling, LEFT_PALM_MM), 1, confidence=0.05)
    right = hand_for(pose_for_rule(TABLE.rule_for(Command.UP), RIGHT_PALM_MM), hs, 2)
    assert DECODER.decode(frame(left, right)).reason == Reason.HAND_LOST


def test_rejected_frame_matches_nothing():
    bad = RejectedFrame(path="x.jsonl", line=3, field="hands", reason="bad")
    assert DECODER.decode(bad).reason == Reason.REJECTED


@pytest.mark.parametrize(
    "text, field",
    [
        (
            "extended_ratio: 0.7\nmin_palm_similarity: 0.7\ncommands:\n  forward: {hand: right, palm: sideways, fingers: [1,0,0,0]}\n",
            "commands.forward.palm",
        ),
        (
            "extended_ratio: 0.7\nmin_palm_similarity: 0.7\ncommands:\n  jump: {hand: right, palm: down, fingers: [1,0,0,0]}\n",
            "commands.jump",
        ),
        (
            "extended_ratio: 0.7\nmin_palm_similarity: 0.7\ncommands:\n  forward: {hand: right, palm: down, fingers: [1,0,0]}\n",
            "commands.forward.fingers",
        ),
        (
            "extended_ratio: 0.7\nmin_palm_similarity: 0.7\ncommands:\n  forward: {hand: right, palm: down, fingers: [1,0,0,0]}\n  up: {hand: right, palm: down, fingers: [1,0,0,0]}\n",
            "commands.up",
        ),
        ("extended_ratio: high\nmin_palm_similarity: 0.7\ncommands: {}\n", "extended_ratio"),
    ],
)
def test_bad_gesture_table_names_file_line_and_field(tmp_path, text, field):
    p = tmp_path / "g.yaml"
    p.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_gesture_table(p)
    assert str(p) in str(e.value) and f"'{field}'" in str(e.value)
    assert e.value.line is not None
