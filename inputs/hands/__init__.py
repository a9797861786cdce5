"""Hand tracking input: the recorded session format, its driver, a hand model, a synthesizer.

`inputs.hands.driver` registers the input kind "hands" (file format "hand-frames").
"""

from inputs.hands.driver import (
    DIGIT_NAMES,
    HandFileConfig,
    HandFileDriver,
    HandSessionWriter,
    frame_from_json,
    frame_to_json,
    hand_from_json,
    hand_to_json,
    parse_header,
)
from inputs.hands.model import (
    AVERAGE_BONE_LENGTHS_MM,
    AVERAGE_PALM_WIDTH_MM,
    HandPose,
    HandShape,
    PoseError,
    digit_joints_mm,
    interpolate,
    make_hand,
)
from inputs.hands.synth import (
    HandScript,
    HandStream,
    ScriptStep,
    SynthConfig,
    synthesize,
    write_session,
)

__all__ = [
    "AVERAGE_BONE_LENGTHS_MM",
    "AVERAGE_PALM_WIDTH_MM",
    "DIGIT_NAMES",
    "HandFileConfig",
    "HandFileDriver",
    "HandPose",
    "HandScript",
    "HandSessionWriter",
    "HandShape",
    "HandStream",
    "PoseError",
    "ScriptStep",
    "SynthConfig",
    "digit_joints_mm",
    "frame_from_json",
    "frame_to_json",
    "hand_from_json",
    "hand_to_json",
    "interpolate",
    "make_hand",
    "parse_header",
    "synthesize",
    "write_session",
]
