"""The application: the `contactless` command, the session loop, decoding, the debounced
command machines, the viewer, recording and measurement."""

from console.commands import Command, EventKind, Reason, Source
from console.decode.gestures import GestureDecoder, GestureTable, load_gesture_table
from console.machines import DebouncedMachine, Event, Progress
from console.session import Loaded, Session, SessionConfig

__all__ = [
    "Command",
    "DebouncedMachine",
    "Event",
    "EventKind",
    "GestureDecoder",
    "GestureTable",
    "Loaded",
    "Progress",
    "Reason",
    "Session",
    "SessionConfig",
    "Source",
    "load_gesture_table",
]
