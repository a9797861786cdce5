"""Several input streams in one session: the "contactless-session" file, and `MergedDriver`.

A two-stage operation takes hand frames (gestures bring the needle near) and marker
frames (the hand-held marker fine-tunes) together. Two ways to feed both:

- `SessionStreamsDriver` reads a "contactless-session" file: one JSON Lines file holding
  every stream on one clock, each line one frame of one stream, in time order across
  streams. Use it for recordings made together (`SessionStreamsWriter` writes them).
- `MergedDriver` interleaves separate drivers (`--input hands:FILE --input marker:0,...`)
  by time, each rebased to start at 0 us, since separate sources share no clock.

The format is described in `inputs/STREAMS.md`.
"""

from __future__ import annotations

import dataclasses
import heapq
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from inputs.driver import Driver
from inputs.errors import InputError
from inputs.frames import Frame, HandFrame, MarkerFrame, RejectedFrame, SessionHeader
from inputs.hands.driver import HandLineParser, frame_to_json, header_from_json
from inputs.header import decode_header, read_header_line
from inputs.jsonl import (
    DEFAULT_MAX_GAP_S,
    BadLine,
    JsonlFileDriver,
    JsonlWriter,
    LineParse,
    check_header_extra,
    check_later,
    check_max_gap_s,
    check_session_header,
    json_kind,
    line_text,
    loads_line,
    register_file_driver,
)
from inputs.marker.camera import CameraModel
from inputs.marker.corners import (
    CornersFrame,
    CornersHeader,
    CornersLineParser,
    CornersObserver,
    check_marker_frame,
    check_marker_id,
    corners_frame_to_json,
    corners_header_from_json,
)
from inputs.marker.pose import PoseTracker

FORMAT = "contactless-session"
VERSION = 1
UNITS = "mixed"
HANDS = "hands"
MARKER = "marker"
# Every stream a session may hold, in the order `streams` lists them.
STREAM_NAMES: tuple[str, ...] = (HANDS, MARKER)
_HEADER_KEYS = ("format", "version", "units", "source", "streams")
# What the writer puts before a hand frame's JSON (and "}" after it). The reader hands
# the text between them straight to the hands fast path, without decoding the wrapper.
HANDS_LINE_PREFIX = '{"stream":"hands","frame":'
_HANDS_PREFIX_B = HANDS_LINE_PREFIX.encode()
_N_PREFIX = len(_HANDS_PREFIX_B)


# --- header ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StreamsHeader:
    """Line 1 of a contactless-session file, checked.

    Attributes:
        header: format, version, units, source; `extra` holds the top-level keys this
            format does not know (e.g. "target", "plan", "generator").
        stream_headers: each stream's own header, by stream name.
        marker: the marker stream's header (camera, marker size), when there is one.
    """

    header: SessionHeader
    stream_headers: dict[str, SessionHeader]
    marker: CornersHeader | None = None

    @property
    def streams(self) -> tuple[str, ...]:
        """The stream names, in `STREAM_NAMES` order."""
        return tuple(s for s in STREAM_NAMES if s in self.stream_headers)


def _kind(v: Any) -> str:
    # This format's messages name a boolean or a string by its type alone.
    return type(v).__name__ if isinstance(v, bool | str) else json_kind(v)


def streams_header_from_json(header: dict[str, Any], path: str | Path) -> StreamsHeader:
    """Check a decoded contactless-session header; each stream's by that stream's own check.

    Raises:
        InputError: with `line=1` and the field at fault (e.g. "streams.marker.camera").
    """

    def bad(reason: str, field: str) -> InputError:
        return InputError(reason, path=path, line=1, field=field)

    session = check_session_header(
        header, path, fmt=FORMAT, version=VERSION, units=UNITS, keys=_HEADER_KEYS, kind=_kind
    )
    streams = header.get("streams")
    if type(streams) is not dict or not streams:
        raise bad(
            "expected an object of one or more streams, each with its header: "
            f"{{{', '.join(STREAM_NAMES)}}}; got {_kind(streams)}",
            "streams",
        )
    stream_headers: dict[str, SessionHeader] = {}
    marker: CornersHeader | None = None
    for name, sub in streams.items():
        if name not in STREAM_NAMES:
            raise bad(
                f"unknown stream. Known streams: {', '.join(STREAM_NAMES)}", f"streams.{name}"
            )
        if type(sub) is not dict:
            raise bad(f"expected the stream's header object, got {_kind(sub)}", f"streams.{name}")
    for name in STREAM_NAMES:
        if name not in streams:
            continue
        prefix = f"streams.{name}."
        if name == HANDS:
            stream_headers[name] = header_from_json(streams[name], path, prefix)
        else:
            marker = corners_header_from_json(streams[name], path, prefix)
            stream_headers[name] = marker.header
    return StreamsHeader(session, stream_headers, marker)


def parse_streams_header(raw: bytes, path: Path) -> StreamsHeader:
    """Check line 1 of a contactless-session file (its bytes).

    Raises:
        InputError: with `line=1` and the field at fault.
    """
    return streams_header_from_json(decode_header(raw, path, expected=FORMAT), path)


# --- the reader -----------------------------------------------------------------------


@dataclass(frozen=True)
class SessionStreamsConfig:
    """Configuration of `SessionStreamsDriver`.

    Attributes:
        path: the file (JSON Lines, header format "contactless-session").
        max_gap_s: largest forward jump of a stream's `timestamp_us` after that stream's
            last accepted frame [s]; `math.inf` turns the check off.
        marker_id: report only this marker; None reports all.

    Raises:
        InputError: a value out of range, naming the field.
    """

    path: Path
    max_gap_s: float = DEFAULT_MAX_GAP_S
    marker_id: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        check_max_gap_s(self.max_gap_s)
        check_marker_id(self.marker_id)


class SessionStreamsDriver(JsonlFileDriver[StreamsHeader]):
    """Replays a contactless-session file: the frames of all its streams, in file order.

    Each line is parsed by its stream's own line parser (`HandLineParser`,
    `CornersLineParser`: the same checks, rejections and pose tracking as the
    single-stream drivers) with the file's own line number, fields under "frame." (e.g.
    "frame.hands[0].palm.normal"). A line must also not be earlier than the last
    accepted frame of any stream (field "frame.timestamp_us"). A bad line becomes a
    `RejectedFrame` (its `stream` the line's stream, or "" when the line names none) and
    reading goes on.

    Args:
        config: which file.
        tracker: the marker stream's pose tracker (default: a new one per `frames` call).

    Attributes:
        header: the session header, once `open` has run (`extra` has the top-level extra
            keys, e.g. "target").
        stream_headers: each stream's own header, by name, once `open` has run.
        camera: the marker stream's camera model (None without a marker stream).
        marker_length_m: the marker stream's marker size [m] (None without one).
        dictionary: the marker stream's dictionary name (None without one).
    """

    kind = "session"

    def __init__(self, config: SessionStreamsConfig, *, tracker: PoseTracker | None = None) -> None:
        super().__init__(config.path)
        self.config = config
        self._tracker = tracker
        self.header: SessionHeader | None = None
        self.stream_headers: dict[str, SessionHeader] = {}
        self.camera: CameraModel | None = None
        self.marker_length_m: float | None = None
        self.dictionary: str | None = None

    @property
    def streams(self) -> tuple[str, ...]:
        """The file's streams, "hands" before "marker" (reads line 1 if not yet open).

        Raises:
            InputError: the file cannot be read or its header is bad.
        """
        parsed = self._parsed
        if parsed is None:
            parsed = self._parse_header(read_header_line(self.config.path))
            self._set_header(parsed)
        return parsed.streams

    def _parse_header(self, raw: bytes) -> StreamsHeader:
        return parse_streams_header(raw, self.config.path)

    def _set_header(self, parsed: StreamsHeader) -> None:
        super()._set_header(parsed)
        self.header = parsed.header
        self.stream_headers = dict(parsed.stream_headers)
        if parsed.marker is not None:
            self.camera = parsed.marker.camera
            self.marker_length_m = parsed.marker.marker_length_m
            self.dictionary = parsed.marker.dictionary

    def _line_parser(self, parsed: StreamsHeader) -> LineParse:
        return _LineReader(self.config, parsed, self._tracker).read


class _LineReader:
    """The per-line state of one pass over a contactless-session file."""

    def __init__(
        self, config: SessionStreamsConfig, parsed: StreamsHeader, tracker: PoseTracker | None
    ) -> None:
        self.path = str(config.path)
        self.streams = parsed.streams
        self.hands: HandLineParser | None = None
        self.marker: CornersLineParser | None = None
        if HANDS in self.streams:
            self.hands = HandLineParser(self.path, config.max_gap_s, field_prefix="frame.")
        if parsed.marker is not None:
            observer = CornersObserver(
                parsed.marker.camera,
                parsed.marker.marker_length_m,
                config.marker_id,
                tracker if tracker is not None else PoseTracker(),
            )
            self.marker = CornersLineParser(
                self.path, observer, config.max_gap_s, field_prefix="frame."
            )
        # The last accepted frame of any stream: (timestamp_us, stream).
        self.last_ts: int | None = None
        self.last_stream = ""

    def read(self, raw: bytes, line: int) -> Frame | None:
        hands = self.hands
        if hands is not None and raw.startswith(_HANDS_PREFIX_B):
            # The writer's own wrapper: parse the frame's text without decoding the wrapper.
            end = -2 if raw.endswith(b"}\n") else -1 if raw.endswith(b"}") else 0
            if end:
                prev = hands.last_timestamp_us
                frame = hands.parse_fast(memoryview(raw)[_N_PREFIX:end], line)
                if frame is not None:
                    return self._accept(frame, HANDS, prev)
        try:
            text = line_text(raw)
            if text is None:
                return None
            obj = loads_line(text)
        except BadLine as e:
            return self._reject(line, None, e.reason)
        if type(obj) is not dict:
            return self._reject(
                line, None, f"expected a JSON object {{stream, frame}} per line, got {_kind(obj)}"
            )
        if "stream" not in obj:
            return self._reject(line, "stream", "missing")
        name = obj["stream"]
        if name not in self.streams or type(name) is not str:
            return self._reject(
                line,
                "stream",
                f"{name!r} is not a stream of this session. Its streams: {', '.join(self.streams)}",
            )
        if "frame" not in obj:
            return self._reject(line, "frame", "missing", name)
        if name == HANDS and hands is not None:
            prev = hands.last_timestamp_us
            result = hands.parse_obj(obj["frame"], line)
            return self._accept(result, HANDS, prev)
        marker = self.marker
        if marker is None:  # pragma: no cover - a stream of the header has its parser
            return self._reject(line, "stream", f"no parser for stream {name!r}", name)
        checked = marker.read_obj(obj["frame"], line)
        if isinstance(checked, CornersFrame):
            if self.last_ts is not None and checked.timestamp_us < self.last_ts:
                return self._too_early(line, checked.timestamp_us, checked.frame_id, MARKER)
            return self._accept(marker.observe(checked), MARKER, None)
        return self._accept(checked, MARKER, None)

    def _accept(self, frame: Frame, stream: str, prev_ts: int | None) -> Frame:
        """A stream parser's result, checked against the other streams' times."""
        if isinstance(frame, RejectedFrame):
            ts = frame.timestamp_us
            if self.last_ts is not None and (ts is None or ts < self.last_ts):
                return dataclasses.replace(frame, timestamp_us=self.last_ts)
            return frame
        ts = frame.timestamp_us
        if self.last_ts is not None and ts < self.last_ts:
            # Only hand frames get here (marker frames are checked before their pose);
            # undo the hands parser's step, as for any rejected line.
            if self.hands is not None and stream == HANDS:
                self.hands.last_timestamp_us = prev_ts
            line = frame.line if isinstance(frame, HandFrame) else 0
            return self._too_early(line, ts, frame.frame_id, stream)
        self.last_ts = ts
        self.last_stream = stream
        return frame

    def _too_early(self, line: int, ts: int, frame_id: int, stream: str) -> RejectedFrame:
        return RejectedFrame(
            self.path,
            line,
            "frame.timestamp_us",
            f"{ts} is before the last accepted frame of this session (at {self.last_ts} us,"
            f" stream {self.last_stream!r}); lines are in time order across streams",
            self.last_ts,
            frame_id,
            stream,
        )

    def _reject(self, line: int, field: str | None, reason: str, stream: str = "") -> RejectedFrame:
        return RejectedFrame(self.path, line, field, reason, self.last_ts, None, stream)


# --- the writer -----------------------------------------------------------------------


class SessionStreamsWriter(JsonlWriter[HandFrame | MarkerFrame]):
    """Writes a contactless-session file: the header on entry, then one line per frame.

    A hand frame's line is `{"stream":"hands","frame":` + the frame's hand-frames JSON
    (`inputs.hands.driver.frame_to_json`, compact) + `}`; a marker frame's the same with
    "marker" and `corners_frame_to_json`. The same frames give the same bytes.

    Args:
        path: the file to (over)write.
        source: the header's "source" (what produced the session).
        streams: stream name -> that stream's full header object (as
            `inputs.hands.driver.hands_header_json` and
            `inputs.marker.corners.corners_header_json` give them).
        header_extra: more top-level header keys (e.g. "target", "plan", "generator").

    Raises:
        InputError: an unknown stream, a stream header its reader would refuse, or
            `header_extra` setting a key of the format (naming the field).
    """

    def __init__(
        self,
        path: str | Path,
        source: str,
        streams: dict[str, dict[str, Any]],
        header_extra: dict[str, Any] | None = None,
    ) -> None:
        path = Path(path)
        extra = check_header_extra(header_extra, _HEADER_KEYS, path)
        unknown = sorted(set(streams) - set(STREAM_NAMES))
        if unknown:
            raise InputError(
                f"unknown stream. Known streams: {', '.join(STREAM_NAMES)}",
                path=path,
                field=f"streams.{unknown[0]}",
            )
        header: dict[str, Any] = {
            "format": FORMAT,
            "version": VERSION,
            "units": UNITS,
            "source": source,
            "streams": {name: streams[name] for name in STREAM_NAMES if name in streams},
            **extra,
        }
        super().__init__(path, header)
        self.streams = streams_header_from_json(header, path).streams
        self._last_ts: dict[str, int] = {}
        self._last_any: int | None = None

    def _check(self, stream: str, timestamp_us: int) -> None:
        if stream not in self.streams:
            raise InputError(
                f"this session has no {stream!r} stream (its streams: {', '.join(self.streams)})",
                path=self.path,
                field="stream",
            )
        if self._last_any is not None and timestamp_us < self._last_any:
            raise InputError(
                f"{stream} frame at {timestamp_us} us is before the last frame written "
                f"({self._last_any} us); frames are written in time order across streams",
                path=self.path,
                field="timestamp_us",
            )

    def _line(self, stream: str, timestamp_us: int, frame_json: str) -> None:
        self._write_line(f'{{"stream":"{stream}","frame":{frame_json}}}')
        self._last_ts[stream] = timestamp_us
        self._last_any = timestamp_us

    def write_hands(self, frame: HandFrame) -> None:
        """Append one hand frame.

        Raises:
            InputError: no hands stream, the frame is not later than the previous hand
                frame or earlier than the previous frame of any stream, or holds a NaN.
        """
        self._check(HANDS, frame.timestamp_us)
        check_later(frame.timestamp_us, self._last_ts.get(HANDS), self.path)
        text = self._encode(frame.frame_id, lambda: frame_to_json(frame), "hand frame")
        self._line(HANDS, frame.timestamp_us, text)

    def write_marker(self, frame: MarkerFrame) -> None:
        """Append one marker frame (its markers' ids and corners).

        Raises:
            InputError: no marker stream, the frame is not later than the previous marker
                frame or earlier than the previous frame of any stream, two markers share
                an id, or a corner is not finite.
        """
        self._check(MARKER, frame.timestamp_us)
        check_marker_frame(frame, self.path, self._last_ts.get(MARKER))
        text = self._encode(frame.frame_id, lambda: corners_frame_to_json(frame), "marker frame")
        self._line(MARKER, frame.timestamp_us, text)

    def write(self, frame: HandFrame | MarkerFrame) -> None:
        """Append a frame of either stream (by its type)."""
        if isinstance(frame, HandFrame):
            self.write_hands(frame)
        else:
            self.write_marker(frame)


# --- merging separate drivers ---------------------------------------------------------


class MergedDriver(Driver):
    """The frames of several drivers, interleaved by time.

    Separate inputs share no clock, so each driver's times are rebased: its first frame
    with a time is at 0 us, and every later time shifted by as much. Frames are then
    merged by rebased time (heap merge; equal times keep the drivers' order). A
    `RejectedFrame` without a time keeps its place after its driver's previous frame.

    For streams recorded together, use a "contactless-session" file
    (`SessionStreamsDriver`) instead: it keeps their shared clock.

    Each driver is read one frame ahead, so live devices wait on each other; it is
    meant for recordings, or one live device beside recordings.

    Args:
        drivers: at least one driver.

    Raises:
        InputError: no drivers.
    """

    kind = "merged"

    def __init__(self, drivers: Sequence[Driver]) -> None:
        if not drivers:
            raise InputError("merged input needs at least one driver", field="drivers")
        self.drivers = tuple(drivers)

    @property
    def streams(self) -> tuple[str, ...]:
        out: list[str] = []
        for d in self.drivers:
            out += [s for s in d.streams if s not in out]
        return tuple(out)

    @property
    def description(self) -> str:
        return " + ".join(d.description for d in self.drivers)

    @property
    def header(self) -> SessionHeader | None:
        """The first driver's header (None when it has none)."""
        return getattr(self.drivers[0], "header", None)

    def open(self) -> None:
        """Open every driver; if one fails, close those opened and raise its error."""
        opened: list[Driver] = []
        try:
            for d in self.drivers:
                d.open()
                opened.append(d)
        except BaseException:
            for d in reversed(opened):
                d.close()
            raise

    def close(self) -> None:
        for d in reversed(self.drivers):
            d.close()

    def frames(self) -> Iterator[Frame]:
        """Frames of all drivers in rebased time order."""
        iters = [d.frames() for d in self.drivers]
        t0: list[int | None] = [None] * len(iters)
        last_key = [0] * len(iters)
        heap: list[tuple[int, int, Frame]] = []

        def push(i: int) -> None:
            frame = next(iters[i], None)
            if frame is None:
                return
            ts = frame.timestamp_us
            if ts is None:
                key = last_key[i]
            else:
                base = t0[i]
                if base is None:
                    base = t0[i] = ts
                if base:
                    frame = dataclasses.replace(frame, timestamp_us=ts - base)
                key = max(ts - base, last_key[i])
            last_key[i] = key
            heapq.heappush(heap, (key, i, frame))

        try:
            for i in range(len(iters)):
                push(i)
            while heap:
                _key, i, frame = heapq.heappop(heap)
                yield frame
                push(i)
        finally:
            for it in iters:
                close = getattr(it, "close", None)
                if close is not None:
                    close()


# --- registration ---------------------------------------------------------------------


register_file_driver(
    "session",
    SessionStreamsConfig,
    SessionStreamsDriver,
    FORMAT,
    "replay a multi-stream session (hands and marker on one clock): --input session:FILE.jsonl",
)
