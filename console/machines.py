"""The debounced command state machines (paper 2.5.2, Fig. 5).

Per command, a counter rises on each consecutive frame whose candidate is that command;
any frame that does not match sets it to 0. The command engages on exactly the N-th
consecutive matching frame (N = 30 by default). A stop is never debounced: an engaged
command releases on the first frame that no longer matches, when its hand is lost, when
frames stop arriving for longer than a timeout, and on the emergency stop.

Frame-driven and deterministic: time enters only as the frames' own timestamps and the
`now_s` given to `check_timeout`, so a replay and a live run behave the same.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from console.commands import Command, EventKind, Reason, Source


@dataclass(frozen=True, slots=True)
class Event:
    """A command engaging or releasing.

    Attributes:
        frame_id: the frame that caused it (the last frame seen, for a timeout).
        t_s: session time [s] since the first frame.
        kind: engage or release.
        command: the command.
        source: which input's machine.
        reason: why (match for an engage; mismatch, hand lost, timeout, estop for a release).
    """

    frame_id: int
    t_s: float
    kind: EventKind
    command: Command
    source: Source
    reason: Reason

    def to_json(self) -> dict[str, object]:
        return {
            "frame_id": self.frame_id,
            "t": round(self.t_s, 6),
            "event": self.kind.value,
            "command": self.command.value,
            "source": self.source.value,
        }


@dataclass(frozen=True, slots=True)
class Progress:
    """The command building up, for the viewer's debounce bar."""

    command: Command | None
    count: int
    required: int

    @property
    def fraction(self) -> float:
        return min(1.0, self.count / self.required) if self.command is not None else 0.0


class DebouncedMachine:
    """One machine per input source, over a vocabulary of commands.

    Args:
        commands: the vocabulary.
        source: the input this machine listens to.
        required_frames: N, the consecutive matching frames that engage a command.
        timeout_s: an engaged command releases when no frame arrives for longer than this.
    """

    def __init__(
        self,
        commands: Iterable[Command],
        source: Source,
        required_frames: int = 30,
        timeout_s: float = 0.25,
    ) -> None:
        if required_frames < 1:
            raise ValueError(f"required_frames must be >= 1, not {required_frames}")
        if not timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0, not {timeout_s}")
        self.source = source
        self.required_frames = int(required_frames)
        self.timeout_s = float(timeout_s)
        self.counters: dict[Command, int] = {c: 0 for c in commands}
        self.engaged: Command | None = None
        # A command released because the robot could not follow it re-engages only after
        # the operator has let go of it (a frame that does not match it).
        self.inhibited: Command | None = None
        self._last_frame_id = -1
        self._last_t_s: float | None = None

    def reset(self) -> None:
        for c in self.counters:
            self.counters[c] = 0
        self.engaged = None
        self.inhibited = None
        self._last_frame_id = -1
        self._last_t_s = None

    @property
    def progress(self) -> Progress:
        best, count = None, 0
        for c, n in self.counters.items():
            if n > count:
                best, count = c, n
        return Progress(best, count, self.required_frames)

    def _release(self, reason: Reason, frame_id: int, t_s: float) -> list[Event]:
        if self.engaged is None:
            return []
        ev = Event(frame_id, t_s, EventKind.RELEASE, self.engaged, self.source, reason)
        self.engaged = None
        return [ev]

    def update(
        self, command: Command | None, reason: Reason, frame_id: int, t_s: float
    ) -> list[Event]:
        """Feed one frame's candidate (None with its reason when it matches nothing)."""
        self._last_frame_id = frame_id
        self._last_t_s = t_s
        events: list[Event] = []
        if self.engaged is not None and command != self.engaged:
            events += self._release(reason if command is None else Reason.NO_MATCH, frame_id, t_s)
        if self.inhibited is not None and command != self.inhibited:
            self.inhibited = None
        for c in self.counters:
            if c == command and c != self.inhibited:
                self.counters[c] += 1
                if self.counters[c] == self.required_frames and self.engaged is None:
                    self.engaged = c
                    events.append(
                        Event(frame_id, t_s, EventKind.ENGAGE, c, self.source, Reason.MATCH)
                    )
            else:
                self.counters[c] = 0
        return events

    def deadline_s(self) -> float | None:
        """The time at which a timeout fires if no frame comes first."""
        return None if self._last_t_s is None else self._last_t_s + self.timeout_s

    def check_timeout(self, now_s: float) -> list[Event]:
        """Release and reset the counters when no frame has come for longer than the timeout."""
        deadline = self.deadline_s()
        if deadline is None or now_s <= deadline:
            return []
        for c in self.counters:
            self.counters[c] = 0
        self._last_t_s = None
        return self._release(Reason.TIMEOUT, self._last_frame_id, deadline)

    def force_release(self, reason: Reason, t_s: float) -> list[Event]:
        """Release the engaged command for a reason outside the input (the robot stopped).

        The command cannot build up again until a frame that does not match it.
        """
        if self.engaged is None:
            return []
        self.inhibited = self.engaged
        self.counters[self.engaged] = 0
        return self._release(reason, self._last_frame_id, t_s)

    def emergency_stop(self, t_s: float) -> list[Event]:
        """Release at once and clear every counter."""
        return self._release_all(Reason.ESTOP, t_s)

    def end(self, t_s: float) -> list[Event]:
        """The input has ended: release what is engaged and clear every counter."""
        return self._release_all(Reason.END, t_s)

    def _release_all(self, reason: Reason, t_s: float) -> list[Event]:
        for c in self.counters:
            self.counters[c] = 0
        return self._release(reason, self._last_frame_id, t_s)
