"""One registry: input kind -> (config dataclass, driver class).

`--input KIND[:ARG]` on the command line names a kind and one argument (a path, a camera
index); a recorded session file picks its driver by the `format` of its header line.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inputs.driver import Driver
from inputs.errors import InputError, UnknownInputKind
from inputs.header import decode_header, read_header_line


@dataclass(frozen=True)
class DriverEntry:
    kind: str
    config_cls: type
    driver_cls: Callable[[Any], Driver]
    from_arg: Callable[[str | None], Any]
    file_format: str | None = None
    help: str = ""


_REGISTRY: dict[str, DriverEntry] = {}


def register(entry: DriverEntry) -> DriverEntry:
    """Register a driver kind; a second registration of a kind replaces the first."""
    _REGISTRY[entry.kind] = entry
    return entry


def kinds() -> list[str]:
    _load_builtin()
    return sorted(_REGISTRY)


def entry(kind: str) -> DriverEntry:
    _load_builtin()
    try:
        return _REGISTRY[kind]
    except KeyError:
        raise UnknownInputKind(
            f"unknown input kind '{kind}'. Available kinds: {', '.join(sorted(_REGISTRY))}"
        ) from None


def parse_spec(spec: str) -> tuple[str, str | None]:
    kind, sep, arg = spec.partition(":")
    return kind.strip(), (arg if sep else None)


def create(spec: str, **overrides: Any) -> Driver:
    """Build a driver from `KIND[:ARG]`; `overrides` set fields of its config."""
    kind, arg = parse_spec(spec)
    e = entry(kind)
    config = e.from_arg(arg)
    if overrides:
        config = type(config)(**{**config.__dict__, **overrides})
    return e.driver_cls(config)


def read_header(path: Path) -> dict[str, Any]:
    """Line 1 of a JSON Lines session (at most `MAX_HEADER_BYTES` of it).

    Raises:
        InputError: naming the file (and line 1, field "format") when it cannot be read
            or its line 1 is not a JSON object with a "format".
    """
    return decode_header(read_header_line(path), path)


def for_file(path: str | Path, **overrides: Any) -> Driver:
    """The driver for a recorded session file, chosen by its header's `format`."""
    _load_builtin()
    p = Path(path)
    header = read_header(p)
    fmt = header["format"]
    for e in _REGISTRY.values():
        if e.file_format is not None and e.file_format == fmt:
            return create(f"{e.kind}:{p}", **overrides)
    known = sorted(e.file_format for e in _REGISTRY.values() if e.file_format)
    raise InputError(
        f"unknown session format {fmt!r}. Known formats: {', '.join(known)}",
        path=p,
        line=1,
        field="format",
    )


_loaded = False


def _load_builtin() -> None:
    # Imported here, not at module top, so that a driver needing an optional package
    # costs nothing until it is chosen.
    global _loaded
    if _loaded:
        return
    _loaded = True
    import inputs.hands.driver  # noqa: F401  (registers "hands")
    import inputs.marker.corners  # noqa: F401  (registers "marker-corners")
    import inputs.marker.driver  # noqa: F401  (registers "marker")
    import inputs.master.driver  # noqa: F401  (registers "master")
    import inputs.streams  # noqa: F401  (registers "session")
