"""Errors raised by input drivers.

`inputs/` imports nothing of the rest of the project, so its root error lives here;
`console` treats it, `sim.errors.SimError` and `console.errors.ConsoleError` as the
user-facing families (clear message, exit code 2).
"""

from __future__ import annotations

from pathlib import Path


class InputError(Exception):
    """A recording or device that cannot be read at all.

    Args:
        message: what is wrong, in words a user can act on.
        path: the file (or device) concerned.
        line: 1-based line number, when the problem is on one line.
        field: dotted field name, when one field is at fault.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | Path | None = None,
        line: int | None = None,
        field: str | None = None,
    ) -> None:
        self.reason = message
        self.path = None if path is None else str(path)
        self.line = line
        self.field = field
        super().__init__(self.describe())

    def describe(self) -> str:
        where = self.path or "<input>"
        if self.line is not None:
            where += f":{self.line}"
        if self.field:
            where += f": field '{self.field}'"
        return f"{where}: {self.reason}"


class UnknownInputKind(InputError):
    """`--input KIND` names no registered driver."""


class MissingPackage(InputError):
    """An optional hardware package is not installed."""
