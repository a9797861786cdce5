"""Errors of the simulation layer (robot, scene, plan)."""

from __future__ import annotations

from pathlib import Path


class SimError(Exception):
    """Root of the simulation layer's errors."""


class ConfigError(SimError):
    """A YAML file (plan, robot config, gesture table, mapping) that does not hold what it must.

    The message names the file, the line and the key, and the valid choices where
    there is a closed set.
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
        where = self.path or "<config>"
        if line is not None:
            where += f":{line}"
        if field:
            where += f": field '{field}'"
        super().__init__(f"{where}: {message}")
