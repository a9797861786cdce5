"""A fake input: a generator of hand frames held in memory, registered as kind "fake-hands"."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from inputs.driver import Driver
from inputs.errors import InputError
from inputs.frames import Frame, HandFrame
from inputs.registry import DriverEntry, register

FRAMES: dict[str, list[HandFrame]] = {}  # name -> frames, set by the test


@dataclass(frozen=True)
class FakeConfig:
    name: str
    repeat: int = 1


class FakeHandDriver(Driver):
    kind = "fake-hands"

    def __init__(self, config: FakeConfig) -> None:
        self.config = config
        self.opened = 0
        self.closed = 0

    def open(self) -> None:
        if self.config.name not in FRAMES:
            raise InputError(f"no fake session named {self.config.name!r}", path=self.config.name)
        self.opened += 1

    def close(self) -> None:
        self.closed += 1

    def frames(self) -> Iterator[Frame]:
        for _ in range(self.config.repeat):
            yield from FRAMES[self.config.name]


def _from_arg(arg: str | None) -> FakeConfig:
    if not arg:
        raise InputError("fake-hands needs a name: --input fake-hands:NAME")
    return FakeConfig(arg)


ENTRY = register(
    DriverEntry("fake-hands", FakeConfig, FakeHandDriver, _from_arg, help="in-memory frames")
)
