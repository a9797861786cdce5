"""Typed frames that flow from input drivers into the session.

Units are in the names: `_mm`, `_us`, `_mm_s`. Vectors are numpy arrays of float64;
frames are frozen so no stage can change what an earlier stage saw.

Coordinates of hand frames are the Leap Motion device frame: origin on the device,
+x right, +y up, +z toward the operator.

Marker poses are OpenCV's: the camera frame has its origin at the optical centre, +x
right, +y down, +z away from the camera along the optical axis; the marker frame has its
origin at the marker's centre, +x toward its right edge, +y toward its top edge, +z out of
its printed face (so a marker facing the camera has +z toward the camera).

Master-tool samples are in each master's own base frame (for the da Vinci Research Kit,
the base of the MTM that `measured_cp` is reported in; for an imported data set, the frame
it was recorded in), in metres; orientations are unit quaternions (w, x, y, z) taking
tool-tip frame vectors into that base frame.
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
    `stream` is the input stream it belongs to ("hands", "marker" or "master"), or ""
    when that is not known (a line of a multi-stream file that cannot be decoded, or names
    no stream).
    """

    path: str
    line: int
    field: str | None
    reason: str
    timestamp_us: int | None = None
    frame_id: int | None = None
    stream: str = ""

    @property
    def message(self) -> str:
        where = f"{self.path}:{self.line}"
        if self.field:
            where += f": field '{self.field}'"
        return f"{where}: {self.reason}"


@dataclass(frozen=True, eq=False, slots=True)
class MarkerObservation:
    """One ArUco marker seen in one image, with both solutions of its planar pose.

    A square seen by one camera has two poses that explain its corners (IPPE's two
    solutions, mirror images about the line of sight). `rvec`/`tvec_m` is the one the
    pose tracker chose (by continuity with the marker's previous accepted pose, see
    `inputs.marker.pose.PoseTracker`); `rvec_alt`/`tvec_alt_m` is the other.

    Attributes:
        id: the marker's id in its dictionary.
        corners_px: (4, 2) image corners [px] in the order top-left, top-right,
            bottom-right, bottom-left of the marker's own image.
        rvec: (3,) Rodrigues rotation [rad] taking marker-frame vectors to the camera frame.
        tvec_m: (3,) marker centre in the camera frame [m].
        reprojection_error_px: RMS reprojection error of the chosen solution [px].
        rvec_alt: (3,) the other IPPE solution's rotation [rad].
        tvec_alt_m: (3,) the other IPPE solution's translation [m].
        reprojection_error_alt_px: its RMS reprojection error [px].
        ambiguous: True when the pose cannot be trusted to say how the marker moved: the
            two solutions fit about equally well and no earlier pose decides between them,
            or the chosen solution jumped by more than the tracker's flip limit. A
            decoder must not turn an ambiguous observation into a command.
    """

    id: int
    corners_px: npt.NDArray[np.float64]
    rvec: Vec3
    tvec_m: Vec3
    reprojection_error_px: float
    rvec_alt: Vec3
    tvec_alt_m: Vec3
    reprojection_error_alt_px: float
    ambiguous: bool = False


@dataclass(frozen=True, eq=False, slots=True)
class MarkerFrame:
    """One camera image: the markers found in it (possibly none), at one time.

    Attributes:
        frame_id: index of the image in its source (0-based).
        timestamp_us: time of the image [us] (video: frame index / fps; image folder:
            index / the configured rate; live camera: a monotonic clock since opening).
        markers: the markers seen, in ascending id order.
        source: where the image came from (a file name, "camera:0"), for messages.
        image_width_px: width of the image [px].
        image_height_px: height of the image [px].
    """

    frame_id: int
    timestamp_us: int
    markers: tuple[MarkerObservation, ...]
    source: str = ""
    image_width_px: int = 0
    image_height_px: int = 0

    def marker(self, id_: int) -> MarkerObservation | None:
        for m in self.markers:
            if m.id == id_:
                return m
        return None


@dataclass(frozen=True, eq=False, slots=True)
class MasterArm:
    """One master tool (one hand's manipulator) at one time, in its base frame.

    Attributes:
        position_m: (3,) tool-tip position in the master's base frame [m].
        orientation_wxyz: (4,) unit quaternion (w, x, y, z) of the tool-tip frame: it
            rotates tool-tip frame vectors into the base frame.
        gripper_rad: the gripper's opening angle [rad] (the dVRK's
            `gripper/measured_js` position; larger is more open).
    """

    position_m: Vec3
    orientation_wxyz: npt.NDArray[np.float64]
    gripper_rad: float


@dataclass(frozen=True, eq=False, slots=True)
class MasterFrame:
    """One sample of a master console: both tools and the pedals at one time.

    Attributes:
        frame_id: the sample's counter in its source (gaps are allowed).
        timestamp_us: time of the sample [us].
        left: the left master tool, or None when it was not reported.
        right: the right master tool, or None when it was not reported.
        clutch: the clutch pedal is held (the masters move without moving the robot).
        operator_present: the operator's head is in the console (teleoperation allowed).
        surgeme: the label of the surgical motion this sample belongs to (e.g. "S3" of
            the ring-transfer vocabulary, "G1".."G15" of JIGSAWS), or None.
        line: the line of the recording it was read from (0: not from a file).
    """

    frame_id: int
    timestamp_us: int
    left: MasterArm | None
    right: MasterArm | None
    clutch: bool
    operator_present: bool
    surgeme: str | None = None
    line: int = 0

    def arm(self, side: HandType) -> MasterArm | None:
        """The left or right master tool."""
        return self.left if side == "left" else self.right


Frame = HandFrame | MarkerFrame | MasterFrame | RejectedFrame


@dataclass(frozen=True, slots=True)
class SessionHeader:
    """Line 1 of a recorded session."""

    format: str
    version: int
    units: str
    source: str
    extra: dict[str, object] = field(default_factory=dict)
