"""The lifecycle every input driver shares: open, frames, close; usable with `with`."""

from __future__ import annotations

import abc
from collections.abc import Iterator
from types import TracebackType
from typing import ClassVar, Self

from inputs.frames import Frame


class OpenClose(abc.ABC):
    """Something opened before use and closed after (a driver, a session writer);
    `with x:` opens it and closes it on the way out, even on an error."""

    @abc.abstractmethod
    def open(self) -> object:
        """Acquire what it holds (a device, a file). Idempotent."""

    @abc.abstractmethod
    def close(self) -> None:
        """Release what it holds. Idempotent."""

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


class Driver(OpenClose):
    """Base class of every input: a recording, a device, a generator.

    A driver yields typed frames in time order. A frame it cannot use is yielded as a
    `RejectedFrame` with its reason, never raised; only an input that cannot be read at
    all raises `InputError` (from `open` or from the first `frames` step).
    """

    kind: ClassVar[str]

    def open(self) -> None:  # noqa: B027 - a no-op default is the point
        """Acquire the device or file. Idempotent."""

    def close(self) -> None:  # noqa: B027
        """Release it. Idempotent."""

    @abc.abstractmethod
    def frames(self) -> Iterator[Frame]:
        """Frames in time order until the input ends."""

    @property
    def streams(self) -> tuple[str, ...]:
        """The input streams this driver yields frames of: "hands" (`HandFrame`s) and/or
        "marker" (`MarkerFrame`s), in that order, or "master" (`MasterFrame`s). The
        default is a hand input."""
        return ("hands",)

    @property
    def description(self) -> str:
        return self.kind
