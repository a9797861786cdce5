"""Decoders: one input frame -> this frame's candidate command."""

from console.decode.gestures import (
    Candidate,
    GestureDecoder,
    GestureTable,
    HandRule,
    HandState,
    PalmDirection,
    extension_ratios,
    finger_states,
    load_gesture_table,
    palm_direction,
)

__all__ = [
    "Candidate",
    "GestureDecoder",
    "GestureTable",
    "HandRule",
    "HandState",
    "PalmDirection",
    "extension_ratios",
    "finger_states",
    "load_gesture_table",
    "palm_direction",
]
