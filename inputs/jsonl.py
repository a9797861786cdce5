"""What the JSON Lines recorded formats share: writing, reading a file, checking a line.

"hand-frames" (`inputs.hands.driver`), "marker-corners" (`inputs.marker.corners`) and
"contactless-session" (`inputs.streams`) are each a header line (`inputs.header`), then
one frame a line. The machinery is the same for the three, so it lives here and each
format keeps only its own keys and fields:

- `JsonlWriter`: creates the file (an `InputError` naming it when it cannot), writes
  the header line, then a line per frame; `with` opens and closes it.
- `JsonlFileDriver`: opens the file and checks line 1, then yields a frame a line;
  `frames` called again starts from the first frame.
- `LineParser`: one stream's lines in file order: UTF-8, blank lines, JSON, a bad
  line's `RejectedFrame`, and the time checks against the last accepted frame.
- `check_session_header`: the four keys every header starts with.
- `register_file_driver`: `--input KIND:FILE.jsonl`, and files whose header names the
  format.
"""

from __future__ import annotations

import abc
import json
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import IO, Any, ClassVar, Generic, TypeVar

from inputs.driver import Driver, OpenClose
from inputs.errors import InputError
from inputs.frames import Frame, RejectedFrame, SessionHeader
from inputs.header import MAX_HEADER_BYTES, open_session_file
from inputs.registry import DriverEntry, register

# Largest forward jump of `timestamp_us` after the last accepted frame [s] (default).
DEFAULT_MAX_GAP_S = 600.0
# `timestamp_us` is a signed 64-bit integer (LeapC's int64_t) [us].
TS_MIN_US = -(1 << 63)
TS_MAX_US = (1 << 63) - 1

FrameT = TypeVar("FrameT")
HeaderT = TypeVar("HeaderT")
ParsedT = TypeVar("ParsedT")
# A file driver's per-line step: (line's bytes, line number) -> frame, or None (blank).
LineParse = Callable[[bytes, int], Frame | None]


def json_kind(v: Any) -> str:
    """What a decoded JSON value is, for a message ("null", "a list of 3", ...)."""
    if v is None:
        return "null"
    if isinstance(v, bool):
        return f"a boolean ({'true' if v else 'false'})"
    if isinstance(v, str):
        return f"a string ({v[:20]!r})"
    if isinstance(v, list):
        return f"a list of {len(v)}"
    if isinstance(v, dict):
        return "an object"
    return type(v).__name__


def compact_json(obj: Any) -> str:
    """`obj` as one line of JSON, the way every session line is written: no spaces, and
    NaN or infinity refused (ValueError) rather than written as non-standard literals."""
    return json.dumps(obj, separators=(",", ":"), allow_nan=False)


def check_max_gap_s(max_gap_s: Any) -> None:
    """A reader configuration's `max_gap_s`: a number of seconds > 0 (`math.inf`: off).

    Raises:
        InputError: it is not (field "max_gap_s").
    """
    gap = max_gap_s
    if isinstance(gap, bool) or not isinstance(gap, int | float) or not gap > 0.0:
        raise InputError(
            f"max_gap_s must be a number of seconds > 0, got {gap!r}", field="max_gap_s"
        )


# --- header ---------------------------------------------------------------------------


def check_session_header(
    header: dict[str, Any],
    path: str | Path,
    *,
    fmt: str,
    version: int,
    units: str,
    keys: Sequence[str],
    prefix: str = "",
    kind: Callable[[Any], str] = json_kind,
) -> SessionHeader:
    """Check the keys every header starts with: format, version, units and source.

    Args:
        header: the decoded JSON object.
        path: the file, for error messages.
        fmt, version, units: what this format's reader reads.
        keys: the keys this format knows; the others are the result's `extra`.
        prefix: prepended to the field names in errors (e.g. "streams.hands.").
        kind: describes a wrong value in a message (default `json_kind`).

    Raises:
        InputError: with `line=1` and the field at fault (`prefix` + key).
    """

    def bad(reason: str, field: str) -> InputError:
        return InputError(reason, path=path, line=1, field=prefix + field)

    if "format" not in header:
        raise bad(f"header has no 'format'; expected {fmt!r}", "format")
    if header["format"] != fmt:
        raise bad(f"format is {header['format']!r}; this driver reads {fmt!r}", "format")
    got = header.get("version")
    if type(got) is not int or got != version:
        raise bad(f"unsupported version {got!r}; this reader supports {version}", "version")
    if header.get("units") != units:
        raise bad(f"units are {header.get('units')!r}; expected {units!r}", "units")
    source = header.get("source")
    if not isinstance(source, str):
        raise bad(f"'source' must be a string, got {kind(source)}", "source")
    extra = {k: v for k, v in header.items() if k not in keys}
    return SessionHeader(format=fmt, version=version, units=units, source=source, extra=extra)


def check_header_extra(
    header_extra: dict[str, Any] | None, keys: Sequence[str], path: str | Path | None
) -> dict[str, Any]:
    """A writer's `header_extra`, copied, once it is known to set none of `keys`.

    Raises:
        InputError: it sets one of them (naming the first, in sorted order).
    """
    extra = dict(header_extra or {})
    clash = sorted(set(extra) & set(keys))
    if clash:
        raise InputError(f"header_extra may not set {clash}", path=path, field=clash[0])
    return extra


# --- frame lines ----------------------------------------------------------------------


class BadField(Exception):
    """One field of a line is wrong (becomes a `RejectedFrame`, or an `InputError`).

    Args:
        field: the field's dotted path, or None for the whole line.
        reason: what is wrong, in words.
    """

    def __init__(self, field: str | None, reason: str) -> None:
        super().__init__(reason)
        self.field = field
        self.reason = reason


class BadLine(Exception):
    """A line is not UTF-8 text or not JSON (becomes a `RejectedFrame` of the line).

    Attributes:
        reason: what is wrong, in words.
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def line_text(raw: bytes) -> str | None:
    """A line's text, or None for a blank line.

    Raises:
        BadLine: it is not UTF-8.
    """
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise BadLine(f"not UTF-8 text ({e.reason})") from None
    if not text or text.isspace():
        return None
    return text


def loads_line(text: str) -> Any:
    """A line's JSON value.

    Raises:
        BadLine: it is not valid JSON (with the column), or nested too deeply.
    """
    try:
        return json.loads(text)
    except RecursionError:
        raise BadLine("not valid JSON: nested too deeply") from None
    except ValueError as e:
        msg = getattr(e, "msg", str(e))
        col = getattr(e, "colno", None)
        where = f" at column {col}" if col is not None else ""
        raise BadLine(f"not valid JSON: {msg}{where}") from None


def ts_fine(ts: int, last_ts: int | None, max_gap_s: float) -> bool:
    """Whether `ts` [us] is a plausible next time after `last_ts` (see `check_ts`)."""
    if not TS_MIN_US <= ts <= TS_MAX_US:
        return False
    return last_ts is None or 0 < ts - last_ts <= max_gap_s * 1e6


def check_ts(ts: int, last_ts: int | None, max_gap_s: float) -> None:
    """BadField when `ts` [us] is out of int64, not after `last_ts`, or over `max_gap_s` later."""
    if not TS_MIN_US <= ts <= TS_MAX_US:
        raise BadField("timestamp_us", "out of range; a time is a signed 64-bit integer [us]")
    if last_ts is None:
        return
    if ts <= last_ts:
        raise BadField(
            "timestamp_us",
            f"{ts} does not increase (last accepted frame was at {last_ts} us)",
        )
    gap_us = ts - last_ts
    if gap_us > max_gap_s * 1e6:
        raise BadField(
            "timestamp_us",
            f"{ts} jumps {gap_us / 1e6:.1f} s after the last accepted frame (at {last_ts} us);"
            f" the most allowed is max_gap_s = {max_gap_s:g} s",
        )


def best_time(obj: Any, last_ts: int | None, max_gap_s: float) -> tuple[int | None, int | None]:
    """(timestamp_us, frame_id) to give a rejected line: its own time only if plausible."""
    if type(obj) is not dict:
        return last_ts, None
    ts = obj.get("timestamp_us")
    fid = obj.get("frame_id")
    fid = fid if type(fid) is int else None
    if type(ts) is int and ts_fine(ts, last_ts, max_gap_s):
        return ts, fid
    return last_ts, fid


class LineParser(abc.ABC, Generic[ParsedT]):
    """Parses the frame lines of one stream in file order, one line at a time.

    It holds what a line's check needs of the lines before it (the last accepted time),
    so a multi-stream reader (`inputs.streams`) parses a stream's lines exactly as that
    stream's own file driver does. A bad line gives a `RejectedFrame` (of `stream`),
    never an exception. A subclass gives `frame_from_obj` (or overrides `parse_obj`).

    Args:
        path: the file, named in rejections.
        max_gap_s: largest forward jump of `timestamp_us` after the last accepted frame [s].
        field_prefix: prepended to the field named in a rejection (e.g. "frame." when the
            frame object sits in a wrapper); a rejection of the whole object then names
            the prefix without its dot.

    Attributes:
        last_timestamp_us: the time of the last accepted frame [us], or None.
    """

    stream: ClassVar[str]

    def __init__(
        self, path: str | Path, max_gap_s: float = DEFAULT_MAX_GAP_S, *, field_prefix: str = ""
    ) -> None:
        self.path = str(path)
        self.max_gap_s = max_gap_s
        self.field_prefix = field_prefix
        self.last_timestamp_us: int | None = None

    def reject(
        self,
        line: int,
        field: str | None,
        reason: str,
        timestamp_us: int | None,
        frame_id: int | None = None,
    ) -> RejectedFrame:
        """A `RejectedFrame` of this stream, its field under `field_prefix`."""
        prefix = self.field_prefix
        if prefix:
            field = prefix + field if field else prefix.rstrip(".")
        return RejectedFrame(self.path, line, field, reason, timestamp_us, frame_id, self.stream)

    def reject_bad(self, obj: Any, line: int, bad: BadField) -> RejectedFrame:
        """The rejection of decoded line `obj` for `bad`, at the line's own time when that
        is plausible (else at the last accepted frame's)."""
        ts, fid = best_time(obj, self.last_timestamp_us, self.max_gap_s)
        return self.reject(line, bad.field, bad.reason, ts, fid)

    def parse_line(self, raw: bytes, line: int) -> ParsedT | RejectedFrame | None:
        """One line's bytes -> its frame, its rejection, or None for a blank line."""
        try:
            text = line_text(raw)
        except BadLine as e:
            return self.reject(line, None, e.reason, self.last_timestamp_us)
        if text is None:
            return None
        return self.parse_text(text, line)

    def parse_text(self, text: str, line: int) -> ParsedT | RejectedFrame:
        """One line's text (a frame object) -> its frame or its rejection."""
        try:
            obj = loads_line(text)
        except BadLine as e:
            return self.reject(line, None, e.reason, self.last_timestamp_us)
        return self.parse_obj(obj, line)

    def parse_obj(self, obj: Any, line: int) -> ParsedT | RejectedFrame:
        """A decoded frame object -> its frame (now the last accepted one) or its rejection.

        Formats whose frames come straight from the object give `frame_from_obj`; one
        that does more (the marker's poses) overrides this instead.
        """
        try:
            frame = self.frame_from_obj(obj, line)
        except BadField as bad:
            return self.reject_bad(obj, line, bad)
        self.last_timestamp_us = frame.timestamp_us  # type: ignore[attr-defined]
        return frame

    def frame_from_obj(self, obj: Any, line: int) -> ParsedT:
        """The frame of a decoded frame object, checked against the last accepted time.

        Raises:
            BadField: naming the first offending field.
        """
        raise NotImplementedError(f"{type(self).__name__} parses no frame objects")


# --- reading a file -------------------------------------------------------------------


class JsonlFileDriver(Driver, Generic[HeaderT]):
    """Replays a recorded session, streaming it line by line: line 1 its header, then a
    frame a line.

    A subclass checks line 1 (`_parse_header`), shows what it holds (`_set_header`) and
    parses the later lines (`_line_parser`).

    Args:
        path: the session file.
    """

    def __init__(self, path: Path) -> None:
        self._path = path
        self._parsed: HeaderT | None = None
        self._file: IO[bytes] | None = None
        self._started = False

    @property
    def description(self) -> str:
        return f"{self.kind}:{self._path}"

    @property
    def path(self) -> Path:
        """The session file."""
        return self._path

    @abc.abstractmethod
    def _parse_header(self, raw: bytes) -> HeaderT:
        """Line 1's bytes, checked (InputError with `line=1` and the field at fault)."""

    def _set_header(self, parsed: HeaderT) -> None:
        """Keep line 1, checked (a subclass also copies what it shows, e.g. `header`)."""
        self._parsed = parsed

    @abc.abstractmethod
    def _line_parser(self, parsed: HeaderT) -> LineParse:
        """A fresh per-line step for one pass over the file."""

    def open(self) -> None:
        """Open the file and check its header.

        Raises:
            InputError: the file is missing, a folder, unreadable, or not a session of
                this driver's format (then with `line=1` and the header field at fault).
        """
        if self._file is not None:
            return
        f = open_session_file(self._path)  # closed in close()
        try:
            parsed = self._parse_header(f.readline(MAX_HEADER_BYTES))
        except BaseException:
            f.close()
            raise
        self._set_header(parsed)
        self._file = f
        self._started = False

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def frames(self) -> Iterator[Frame]:
        """Frames in file order; a bad line becomes a `RejectedFrame` and reading goes on.

        Calling it again starts again from the first frame.
        """
        if self._started:
            self.close()
        self.open()
        self._started = True
        f, parsed = self._file, self._parsed
        if f is None or parsed is None:  # pragma: no cover - open() sets them or raises
            return
        parse = self._line_parser(parsed)
        lineno = 1
        for raw in f:
            lineno += 1
            frame = parse(raw, lineno)
            if frame is not None:
                yield frame


def register_file_driver(
    kind: str, config_cls: type, driver_cls: type[Driver], file_format: str, help: str
) -> DriverEntry:
    """Register a recorded format's driver: `--input KIND:FILE.jsonl`, and the files
    whose header's "format" is `file_format` (`inputs.for_file`).

    Args:
        kind: the input kind.
        config_cls: the driver's configuration, built from the file's path alone.
        driver_cls: the driver, built from that configuration.
        file_format: the format its files' headers name.
        help: one line for `--help`.
    """

    def from_arg(arg: str | None) -> Any:
        if not arg:
            raise InputError(f"{kind} needs a path: --input {kind}:FILE.jsonl")
        return config_cls(Path(arg))

    return register(
        DriverEntry(
            kind=kind,
            config_cls=config_cls,
            driver_cls=driver_cls,
            from_arg=from_arg,
            file_format=file_format,
            help=help,
        )
    )


# --- writing --------------------------------------------------------------------------


def create_session_file(path: Path) -> IO[str]:
    """Create (or truncate) a session file for writing UTF-8 text with `\\n` line ends.

    Raises:
        InputError: a folder, a missing folder, no permission; naming `path`.
    """
    try:
        return open(path, "w", encoding="utf-8", newline="\n")  # noqa: SIM115 - caller closes
    except IsADirectoryError:
        raise InputError("cannot write: is a folder", path=path) from None
    except FileNotFoundError:
        raise InputError(f"cannot write: folder {path.parent} does not exist", path=path) from None
    except OSError as e:
        raise InputError(f"cannot write: {e.strerror}", path=path) from None


def check_later(timestamp_us: int, last_timestamp_us: int | None, path: Path) -> None:
    """What a writer checks of a frame's time: later than the last frame written.

    Raises:
        InputError: it is not (field "timestamp_us").
    """
    if last_timestamp_us is not None and timestamp_us <= last_timestamp_us:
        raise InputError(
            f"timestamp {timestamp_us} us is not after {last_timestamp_us} us",
            path=path,
            field="timestamp_us",
        )


class JsonlWriter(OpenClose, Generic[FrameT]):
    """Writes a session: the header line on `open` (or entering `with`), then a line per
    frame. A subclass gives `write`.

    Args:
        path: the file to (over)write.
        header: line 1, as a JSON object its reader accepts.

    Attributes:
        frames_written: the frame lines written so far.
    """

    def __init__(self, path: Path, header: dict[str, Any]) -> None:
        self.path = path
        self.header = header
        self._file: IO[str] | None = None
        self.frames_written = 0

    def open(self) -> IO[str]:
        """Create the file and write the header (once); returns the open file.

        Raises:
            InputError: the file cannot be written (a folder, a missing folder, no
                permission), naming `path`.
        """
        if self._file is None:
            f = create_session_file(self.path)
            try:
                f.write(compact_json(self.header) + "\n")
            except OSError as e:
                f.close()
                raise InputError(f"cannot write: {e.strerror}", path=self.path) from None
            self._file = f
        return self._file

    @abc.abstractmethod
    def write(self, frame: FrameT) -> None:
        """Append one frame."""

    def write_all(self, frames: Iterable[FrameT]) -> int:
        """Append every frame of `frames`; returns `frames_written`."""
        for frame in frames:
            self.write(frame)
        return self.frames_written

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _encode(self, frame_id: int, to_json: Callable[[], Any], what: str = "frame") -> str:
        """A frame's line, without its newline: `to_json()` as compact JSON.

        Raises:
            InputError: the object holds a NaN or infinity (or `to_json` raises
                ValueError), naming `what` and `frame_id`.
        """
        try:
            return compact_json(to_json())
        except ValueError as e:
            raise InputError(f"{what} {frame_id}: {e}", path=self.path) from None

    def _write_line(self, text: str) -> None:
        """Append one frame's line (`text` and a newline)."""
        self.open().write(text + "\n")
        self.frames_written += 1
