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


class Source(enum.StrEnum):
    GESTURE = "gesture"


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
