"""Clocks: everything timed takes one, so tests and replays never depend on the wall."""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now_s(self) -> float: ...


class WallClock:
    """Monotonic wall time, for live pacing."""

    def now_s(self) -> float:
        return time.monotonic()


class SimClock:
    """A clock that moves only when told to (replays, tests)."""

    def __init__(self, t_s: float = 0.0) -> None:
        self.t_s = t_s

    def now_s(self) -> float:
        return self.t_s

    def advance(self, dt_s: float) -> None:
        self.t_s += dt_s
