"""The closed vocabulary of commands and event kinds, with one table of their meanings."""

from __future__ import annotations

import enum


class Command(enum.StrEnum):
    """Coarse gesture commands (paper 2.3, Fig. 6). Values are the names used in YAML and JSON."""

    FORWARD = "forward"
    BACKWARD = "backward"
    UP = "up"
    DOWN = "down"
    LEFT = "left"
    RIGHT = "right"


class FineCommand(enum.StrEnum):
    """Fine marker commands (paper 2.4.3, 2.5.1, eqs. 6-8): one flag of the status byte.

    Translations are along the camera axes (x right, y down, z away from the camera);
    rotations are about the marker's own neutral axes (pitch: x, yaw: y, roll: z, the
    marker normal). Values are the names used in YAML and JSON.
    """

    X_POS = "x+"
    X_NEG = "x-"
    Y_POS = "y+"
    Y_NEG = "y-"
    Z_POS = "z+"
    Z_NEG = "z-"
    PITCH_POS = "pitch+"
    PITCH_NEG = "pitch-"
    ROLL_POS = "roll+"
    ROLL_NEG = "roll-"
    YAW_POS = "yaw+"
    YAW_NEG = "yaw-"


class Source(enum.StrEnum):
    GESTURE = "gesture"
    MARKER = "marker"
    # Master tools: no debounced commands; the master motion itself drives the robot.
    MASTER = "master"


class EventKind(enum.StrEnum):
    ENGAGE = "engage"
    RELEASE = "release"


class Reason(enum.StrEnum):
    """Why a frame matched no command, or why a command was released."""

    MATCH = "match"
    NO_MATCH = "no_match"
    NOT_ENABLED = "not_enabled"
    HAND_LOST = "hand_lost"
    REJECTED = "rejected"
    TIMEOUT = "timeout"
    ESTOP = "estop"
    NOT_REACHABLE = "not_reachable"
    END = "end"
    MARKER_LOST = "marker_lost"
    # Two or more status flags at once, or a pose the tracker could not trust (a flip).
    AMBIGUOUS = "ambiguous"
    # No neutral marker pose captured yet: nothing to measure a move against.
    NEUTRAL = "no_neutral"
    # Another input moves the robot (two-stage operation, see console.handover).
    NOT_OWNER = "not_owner"
    # The GUI switched the input that moves the robot while this command was engaged.
    HANDOVER = "handover"
