"""Line 1 of a recorded session: a JSON object whose "format" names the file's kind.

Every recorded format is JSON Lines with such a header. The registry reads it to pick a
driver (`inputs.registry.for_file`); the driver checks it again, with `decode_header`,
before its own checks of the other keys, so both say the same thing about a bad line 1.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

from inputs.errors import InputError

# Longest header line read while deciding whether a file is a session at all [bytes].
MAX_HEADER_BYTES = 1 << 16


def read_header_line(path: Path) -> bytes:
    """The bytes of line 1 of `path`, at most `MAX_HEADER_BYTES` of them.

    Raises:
        InputError: the file is missing, a folder or unreadable (naming `path`).
    """
    with open_session_file(path) as f:
        return f.readline(MAX_HEADER_BYTES)


def open_session_file(path: str | Path) -> IO[bytes]:
    """Open a recorded session for reading (binary), or say plainly why it cannot be.

    Raises:
        InputError: no such file, a folder, or unreadable (naming the path).
    """
    try:
        return open(path, "rb")  # noqa: SIM115 - the caller closes it
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except IsADirectoryError:
        raise InputError("is a folder, not a session file", path=path) from None
    except OSError as e:
        raise InputError(f"cannot be read: {e.strerror}", path=path) from None


def decode_header(raw: bytes, path: Path, expected: str | None = None) -> dict[str, Any]:
    """Decode line 1 into a JSON object that has a "format" key.

    Args:
        raw: the line's bytes, as `read_header_line` (or `readline(MAX_HEADER_BYTES)`) gives.
        path: the file, for error messages.
        expected: the format the caller reads, named in the message when "format" is missing.

    Raises:
        InputError: with `line=1` and `field="format"`, when line 1 is not such an object.
    """

    def bad(reason: str) -> InputError:
        return InputError(reason, path=path, line=1, field="format")

    if not raw.strip():
        raise bad("empty first line; a recorded session starts with its header")
    if b"\x00" in raw:
        raise bad("binary data, not a recorded session")
    if len(raw) >= MAX_HEADER_BYTES and not raw.endswith(b"\n"):
        raise bad(f"line 1 is longer than {MAX_HEADER_BYTES} bytes, so it is not a session header")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise bad("not UTF-8 text, so not a recorded session") from None
    try:
        header = json.loads(text)
    except RecursionError:
        raise bad("line 1 is JSON nested too deeply, so not a recorded session") from None
    except ValueError:
        raise bad("line 1 is not a JSON header, so this is not a recorded session") from None
    if not isinstance(header, dict):
        raise bad("line 1 is not a JSON object, so this is not a recorded session")
    if "format" not in header:
        hint = f"; expected {expected!r}" if expected else ""
        raise bad(f"header has no 'format'{hint}")
    return header
