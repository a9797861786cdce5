"""Input drivers: devices and recordings -> typed frames."""

from inputs.driver import Driver
from inputs.errors import InputError, MissingPackage, UnknownInputKind
from inputs.frames import (
    Bone,
    Finger,
    Frame,
    Hand,
    HandFrame,
    MarkerFrame,
    MarkerObservation,
    MasterArm,
    MasterFrame,
    RejectedFrame,
    SessionHeader,
)
from inputs.registry import DriverEntry, create, for_file, kinds, register

__all__ = [
    "Bone",
    "Driver",
    "DriverEntry",
    "Finger",
    "Frame",
    "Hand",
    "HandFrame",
    "InputError",
    "MarkerFrame",
    "MarkerObservation",
    "MasterArm",
    "MasterFrame",
    "MissingPackage",
    "RejectedFrame",
    "SessionHeader",
    "UnknownInputKind",
    "create",
    "for_file",
    "kinds",
    "register",
]
