"""Typed frames that flow from input drivers into the session.

Units are in the names: `_mm`, `_us`, `_mm_s`. Vectors are numpy arrays of float64;
frames are frozen so no stage can change what an earlier stage saw.

Coordinates of hand frames are the Leap Motion device frame: origin on the device,
+x right, +y up, +z toward the operator.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

Vec3 = npt.NDArray[np.float64]  # (3,)
HandType = Literal["left", "right"]


class Finger(enum.IntEnum):
    """Digit order of LeapC's LEAP_HAND.digits."""

    THUMB = 0
    INDEX = 1
    MIDDLE = 2
    RING = 3
    PINKY = 4


class Bone(enum.IntEnum):
    """Bone order of LeapC's LEAP_DIGIT.bones."""

    METACARPAL = 0
    PROXIMAL = 1
    INTERMEDIATE = 2
    DISTAL = 3


@dataclass(frozen=True, eq=False, slots=True)
class Hand:
    """One tracked hand (LeapC LEAP_HAND), in mm in the device frame.

    Attributes:
        bones_mm: (5, 4, 2, 3) joint positions: [digit, bone, 0 = prev_joint / 1 = next_joint, xyz].
            The fingertip of digit d is `bones_mm[d, 3, 1]`.
        bone_widths_mm: (5, 4) bone widths.
        is_extended: (5,) the device's own extended flags (kept, not used by the decoder).
    """

    id: int
    type: HandType
    confidence: float
    palm_position_mm: Vec3
    palm_normal: Vec3
    palm_direction: Vec3
    palm_velocity_mm_s: Vec3
    palm_width_mm: float
    wrist_mm: Vec3
    grab_strength: float
    pinch_strength: float
    bones_mm: npt.NDArray[np.float64]
    bone_widths_mm: npt.NDArray[np.float64]
    is_extended: tuple[bool, bool, bool, bool, bool]

    def fingertip_mm(self, finger: Finger) -> Vec3:
        return self.bones_mm[int(finger), int(Bone.DISTAL), 1]


@dataclass(frozen=True, eq=False, slots=True)
class HandFrame:
    """One tracking frame: 0 to 2 hands at one device time."""

    frame_id: int
    timestamp_us: int
    hands: tuple[Hand, ...]
    line: int = 0

    def hand(self, type_: HandType) -> Hand | None:
        for h in self.hands:
            if h.type == type_:
                return h
        return None


@dataclass(frozen=True, slots=True)
class RejectedFrame:
    """A frame that could not be used; it counts as a frame that matches no command.

    `timestamp_us` is the best time known for it (the line's own when it could be read
    and is usable, else that of the last good frame), so the session can place it in time.
    """

    path: str
    line: int
    field: str | None
    reason: str
    timestamp_us: int | None = None
    frame_id: int | None = None

    @property
    def message(self) -> str:
        where = f"{self.path}:{self.line}"
        if self.field:
            where += f": field '{self.field}'"
        return f"{where}: {self.reason}"


Frame = HandFrame | RejectedFrame


@dataclass(frozen=True, slots=True)
class SessionHeader:
    """Line 1 of a recorded session."""

    format: str
    version: int
    units: str
    source: str
    extra: dict[str, object] = field(default_factory=dict)
