"""The input side of a session: frames -> candidate command -> debounced events.

Shared by the full session (`console.session`) and by `contactless decode`, so both put
frames on the same clock and release on timeouts at the same instants. `FrontEnd` serves
the hands (gesture decoder, a machine over the gesture table's commands); `MarkerFrontEnd`
the ArUco marker (marker decoder, a machine over the fine commands). Both debounce the
same way (paper 2.5.2).
"""

from __future__ import annotations

from typing import cast

from console.commands import Command, FineCommand, Reason, Source
from console.decode.gestures import Candidate, GestureDecoder, GestureTable
from console.decode.marker import MarkerCandidate, MarkerConfig, MarkerDecoder
from console.machines import DebouncedMachine, Event
from inputs.frames import Frame


class FrameClock:
    """Session time from the frames' own timestamps: seconds since the first timestamped
    frame of any stream; never earlier than the previous frame's, so a frame without a
    usable timestamp (a rejected line) happens at the time of the last one.

    Several front ends share one clock when a session takes several streams (hands and
    marker) recorded on one time base.
    """

    def __init__(self) -> None:
        self.t0_us: int | None = None
        self.t_s = 0.0

    def time_of(self, frame: Frame) -> float:
        ts = frame.timestamp_us
        if ts is not None:
            if self.t0_us is None:
                self.t0_us = ts
            t = (ts - self.t0_us) * 1e-6
            if t > self.t_s:
                self.t_s = t
        return self.t_s


class _Clocked:
    """The frames' own clock and the machine's timeout, common to every front end."""

    machine: DebouncedMachine

    def __init__(self, clock: FrameClock | None = None) -> None:
        self.frame_clock = clock or FrameClock()

    @property
    def t_s(self) -> float:
        return self.frame_clock.t_s

    def clock(self, frame: Frame) -> float:
        """The session time of `frame` [s] (never earlier than the previous frame's)."""
        return self.frame_clock.time_of(frame)

    def timeout_before(self, t_s: float) -> float | None:
        """The deadline of a timeout that fires before a frame at `t_s`, if one does."""
        deadline = self.machine.deadline_s()
        return deadline if deadline is not None and t_s > deadline else None

    def release_on_timeout(self, t_s: float) -> list[Event]:
        return self.machine.check_timeout(t_s)

    @staticmethod
    def _frame_id(frame: Frame) -> int:
        return frame.frame_id if frame.frame_id is not None else -1


class FrontEnd(_Clocked):
    """Gesture decoder and debounced machine on the frames' own clock.

    Time is seconds since the first timestamped frame; a frame without a usable
    timestamp (a rejected line) happens at the time of the last one.

    Args:
        table: the gesture table.
        required_frames: N consecutive matching frames to engage.
        timeout_s: release when frames stop for longer than this [s].
    """

    def __init__(
        self,
        table: GestureTable,
        required_frames: int,
        timeout_s: float,
        clock: FrameClock | None = None,
    ) -> None:
        super().__init__(clock)
        self.decoder = GestureDecoder(table)
        self.machine = DebouncedMachine(table.commands, Source.GESTURE, required_frames, timeout_s)

    def feed(
        self, frame: Frame, forced: Reason | None = None, *, owner: bool = True
    ) -> tuple[Candidate, list[Event]]:
        """Decode one frame (or, with `forced`, count it as matching nothing for that
        reason) and run it through the machine. Not the `owner` (another input moves the
        robot), the frame is decoded, for the viewer, but counts as matching nothing."""
        cand = Candidate(None, forced) if forced is not None else self.decoder.decode(frame)
        if not owner:
            return cand, self.machine.update(
                None, Reason.NOT_OWNER, self._frame_id(frame), self.t_s
            )
        return cand, self.machine.update(cand.command, cand.reason, self._frame_id(frame), self.t_s)


class MarkerFrontEnd(_Clocked):
    """Marker decoder and debounced machine (source "marker") on the frames' own clock.

    The same clock, debounce and releases as `FrontEnd`; events carry a `FineCommand`.

    Args:
        config: the marker decoder configuration.
        required_frames: N consecutive matching frames to engage.
        timeout_s: release when frames stop for longer than this [s].
    """

    def __init__(
        self,
        config: MarkerConfig,
        required_frames: int,
        timeout_s: float,
        clock: FrameClock | None = None,
    ) -> None:
        super().__init__(clock)
        self.decoder = MarkerDecoder(config)
        # The machine is vocabulary-agnostic; its annotations name the gesture commands.
        self.machine = DebouncedMachine(
            cast("list[Command]", list(FineCommand)), Source.MARKER, required_frames, timeout_s
        )

    def recapture_neutral(self) -> None:
        """Capture the neutral pose again (from the GUI); an engaged command releases on
        the next frame (reason no_neutral)."""
        self.decoder.recapture_neutral()

    def feed(
        self, frame: Frame, forced: Reason | None = None, *, owner: bool = True
    ) -> tuple[MarkerCandidate, list[Event]]:
        """Decode one frame (or, with `forced`, count it as matching nothing for that
        reason) and run it through the machine. Not the `owner`, the frame is decoded (so
        the neutral pose is captured and the viewer shows the status byte) but counts as
        matching nothing."""
        cand = MarkerCandidate(None, forced) if forced is not None else self.decoder.decode(frame)
        if not owner:
            return cand, self.machine.update(
                None, Reason.NOT_OWNER, self._frame_id(frame), self.t_s
            )
        command = cast("Command | None", cand.command)
        return cand, self.machine.update(command, cand.reason, self._frame_id(frame), self.t_s)
