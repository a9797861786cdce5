"""Recorded hand sessions (JSON Lines, format "hand-frames"): read, write, register.

The format is described in `inputs/hands/FORMAT.md`. Reading streams the file line by
line. Each line is parsed by a fast path (plain type checks on the decoded dicts, one
numpy array per hand, one finiteness test); only a line that fails it is walked again by
a thorough validator that finds the first offending field and says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from inputs.errors import InputError
from inputs.frames import Hand, HandFrame, RejectedFrame, SessionHeader
from inputs.header import decode_header
from inputs.jsonl import (
    DEFAULT_MAX_GAP_S,
    BadField,
    JsonlFileDriver,
    JsonlWriter,
    LineParse,
    LineParser,
    check_header_extra,
    check_later,
    check_max_gap_s,
    check_session_header,
    check_ts,
    json_kind,
    register_file_driver,
    ts_fine,
)

FORMAT = "hand-frames"
VERSION = 1
UNITS = "mm"
DIGIT_NAMES = ("thumb", "index", "middle", "ring", "pinky")
BONE_NAMES = ("metacarpal", "proximal", "intermediate", "distal")
# Normal and direction must be unit and perpendicular within this (writers round to 1e-4).
UNIT_TOLERANCE = 0.01
_NUM_TYPES = frozenset((int, float))
# Offsets into the flat per-hand array.
_N_HEAD = 19  # palm position, normal, direction, velocity, wrist (5 x 3), width, conf, grab, pinch
_N_JOINTS = 5 * 4 * 2 * 3


@dataclass(frozen=True)
class HandFileConfig:
    """Configuration of `HandFileDriver`.

    Attributes:
        path: the session file (JSON Lines, header format "hand-frames").
        max_gap_s: largest forward jump of `timestamp_us` after the last accepted frame
            [s]; a frame further ahead is rejected (a corrupted time would otherwise make
            the session simulate the whole gap). `math.inf` turns the check off.

    Raises:
        InputError: `max_gap_s` is not a number > 0 (field "max_gap_s").
    """

    path: Path
    max_gap_s: float = DEFAULT_MAX_GAP_S

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        check_max_gap_s(self.max_gap_s)


class _Slow(Exception):
    """The fast path met something it does not accept; run the thorough validator."""


# --- header ---------------------------------------------------------------------------


def parse_header(raw: bytes, path: Path) -> SessionHeader:
    """Check line 1 of a hand session.

    Args:
        raw: the line's bytes.
        path: the file, for error messages.

    Raises:
        InputError: with `line=1` and the field at fault, when this is not a hand session
            this reader can read.
    """
    return header_from_json(decode_header(raw, path, expected=FORMAT), path)


def header_from_json(header: dict[str, Any], path: str | Path, prefix: str = "") -> SessionHeader:
    """Check a decoded hand-frames header object (line 1, or a stream of a multi-stream file).

    Args:
        header: the decoded JSON object.
        path: the file, for error messages.
        prefix: prepended to the field names in errors (e.g. "streams.hands.").

    Raises:
        InputError: with `line=1` and the field at fault (`prefix` + key).
    """
    return check_session_header(
        header, path, fmt=FORMAT, version=VERSION, units=UNITS, keys=_HEADER_KEYS, prefix=prefix
    )


_HEADER_KEYS = ("format", "version", "units", "source")


def hands_header_json(
    source: str = "synthetic",
    header_extra: dict[str, Any] | None = None,
    path: str | Path | None = None,
) -> dict[str, Any]:
    """The header object of a hand session (what `HandSessionWriter` writes as line 1).

    Args:
        source: what produced the frames.
        header_extra: more keys (e.g. "rate_hz", "generator"), after the four fixed ones.
        path: the file, for error messages.

    Raises:
        InputError: `header_extra` sets one of the fixed keys (naming it).
    """
    extra = check_header_extra(header_extra, _HEADER_KEYS, path)
    return {"format": FORMAT, "version": VERSION, "units": UNITS, "source": source, **extra}


# --- fast path ------------------------------------------------------------------------


def _fast_hand(h: Any) -> Hand:
    palm = h["palm"]
    px, py, pz = palm["position"]
    nx, ny, nz = palm["normal"]
    dx, dy, dz = palm["direction"]
    vx, vy, vz = palm["velocity"]
    wx, wy, wz = h["wrist"]
    conf = h["confidence"]
    grab = h["grab_strength"]
    pinch = h["pinch_strength"]
    flat = [
        px,
        py,
        pz,
        nx,
        ny,
        nz,
        dx,
        dy,
        dz,
        vx,
        vy,
        vz,
        wx,
        wy,
        wz,
        palm["width"],
        conf,
        grab,
        pinch,
    ]
    digits = h["digits"]
    if type(digits) is not list or len(digits) != 5:
        raise _Slow
    widths = []
    extended = []
    for i, d in enumerate(digits):
        f = d["finger"]
        if f != DIGIT_NAMES[i] and not (type(f) is int and f == i):
            raise _Slow
        e = d["is_extended"]
        if type(e) is not bool:
            raise _Slow
        extended.append(e)
        bones = d["bones"]
        if type(bones) is not list or len(bones) != 4:
            raise _Slow
        for b in bones:
            ax, ay, az = b["prev_joint"]
            bx, by, bz = b["next_joint"]
            flat += (ax, ay, az, bx, by, bz)
            widths.append(b["width"])
    flat += widths
    if not _NUM_TYPES.issuperset(map(type, flat)):
        raise _Slow
    arr = np.array(flat, dtype=np.float64)
    if not np.isfinite(arr).all():
        raise _Slow
    hid = h["id"]
    typ = h["type"]
    if type(hid) is not int or (typ != "left" and typ != "right"):
        raise _Slow
    if not (0.0 <= conf <= 1.0 and 0.0 <= grab <= 1.0 and 0.0 <= pinch <= 1.0):
        raise _Slow
    if not (flat[15] > 0.0 and min(widths) >= 0.0):
        raise _Slow
    nn = nx * nx + ny * ny + nz * nz
    dd = dx * dx + dy * dy + dz * dz
    if abs(nn - 1.0) > UNIT_TOLERANCE or abs(dd - 1.0) > UNIT_TOLERANCE:
        raise _Slow
    if abs(nx * dx + ny * dy + nz * dz) > UNIT_TOLERANCE:
        raise _Slow
    return _hand(hid, typ, conf, grab, pinch, flat[15], arr, extended)


_FAST_ERRORS = (_Slow, KeyError, TypeError, ValueError, IndexError, AttributeError, OverflowError)


# --- optional accelerator -------------------------------------------------------------
# msgspec decodes and type-checks a line into typed structs about three times faster than
# `json.loads` gives dicts. It is only a fast path: a line it does not accept is decoded
# again with `json` and walked by the validator below, so what is accepted, and every
# rejection's field and reason, are the same with or without it.
try:
    import msgspec
except ImportError:  # pragma: no cover - depends on the environment
    msgspec = None  # type: ignore[assignment]

_V3 = tuple[float, float, float]
_frame_decoder: Any = None
if msgspec is not None:

    class _MBone(msgspec.Struct):
        prev_joint: _V3
        next_joint: _V3
        width: float

    class _MDigit(msgspec.Struct):
        finger: int | str
        is_extended: bool
        bones: tuple[_MBone, _MBone, _MBone, _MBone]

    class _MPalm(msgspec.Struct):
        position: _V3
        normal: _V3
        direction: _V3
        velocity: _V3
        width: float

    class _MHand(msgspec.Struct):
        id: int
        type: str
        confidence: float
        palm: _MPalm
        wrist: _V3
        grab_strength: float
        pinch_strength: float
        digits: tuple[_MDigit, _MDigit, _MDigit, _MDigit, _MDigit]

    class _MFrame(msgspec.Struct):
        frame_id: int
        timestamp_us: int
        hands: list[_MHand]

    _frame_decoder = msgspec.json.Decoder(_MFrame)
    # RecursionError: nesting deeper than the interpreter's limit; `json` then says so.
    _MSGSPEC_ERRORS: tuple[type[Exception], ...] = (
        msgspec.DecodeError,
        _Slow,
        ValueError,
        RecursionError,
    )
else:  # pragma: no cover
    _MSGSPEC_ERRORS = (_Slow,)

# Which engine parses lines: "msgspec" when installed, else "json". Tests switch it.
ENGINE = "msgspec" if msgspec is not None else "json"


def _struct_hand(h: Any) -> Hand:
    """`_fast_hand` for a msgspec-decoded hand (types and lengths already checked)."""
    palm = h.palm
    conf = h.confidence
    grab = h.grab_strength
    pinch = h.pinch_strength
    width = palm.width
    nx, ny, nz = n = palm.normal
    dx, dy, dz = palm.direction
    flat = [*palm.position, *n, *palm.direction, *palm.velocity, *h.wrist, width, conf, grab, pinch]
    widths = []
    extended = []
    for i, d in enumerate(h.digits):
        f = d.finger
        if f != DIGIT_NAMES[i] and f != i:
            raise _Slow
        extended.append(d.is_extended)
        for b in d.bones:
            flat += b.prev_joint
            flat += b.next_joint
            widths.append(b.width)
    flat += widths
    # The sum is NaN or infinite when any value is (or, rarely, when finite values
    # overflow: then the exact test decides).
    if not math.isfinite(sum(flat)) and not np.isfinite(np.array(flat)).all():
        raise _Slow
    arr = np.array(flat, dtype=np.float64)
    typ = h.type
    if typ != "left" and typ != "right":
        raise _Slow
    if not (0.0 <= conf <= 1.0 and 0.0 <= grab <= 1.0 and 0.0 <= pinch <= 1.0):
        raise _Slow
    if not (width > 0.0 and min(widths) >= 0.0):
        raise _Slow
    if (
        abs(nx * nx + ny * ny + nz * nz - 1.0) > UNIT_TOLERANCE
        or abs(dx * dx + dy * dy + dz * dz - 1.0) > UNIT_TOLERANCE
        or abs(nx * dx + ny * dy + nz * dz) > UNIT_TOLERANCE
    ):
        raise _Slow
    return _hand(h.id, typ, conf, grab, pinch, width, arr, extended)


def _hand(
    hid: int,
    typ: Any,
    conf: float,
    grab: float,
    pinch: float,
    width: float,
    arr: np.ndarray,
    extended: list[bool],
) -> Hand:
    arr.setflags(write=False)
    return Hand(
        id=hid,
        type=typ,
        confidence=float(conf),
        palm_position_mm=arr[0:3],
        palm_normal=arr[3:6],
        palm_direction=arr[6:9],
        palm_velocity_mm_s=arr[9:12],
        palm_width_mm=float(width),
        wrist_mm=arr[12:15],
        grab_strength=float(grab),
        pinch_strength=float(pinch),
        bones_mm=arr[_N_HEAD : _N_HEAD + _N_JOINTS].reshape(5, 4, 2, 3),
        bone_widths_mm=arr[_N_HEAD + _N_JOINTS :].reshape(5, 4),
        is_extended=tuple(extended),  # type: ignore[arg-type]
    )


def _struct_frame(
    text: str | bytes | memoryview, line: int, last_ts: int | None, max_gap_s: float
) -> HandFrame:
    fr = _frame_decoder.decode(text)
    ts = fr.timestamp_us
    raw_hands = fr.hands
    if len(raw_hands) > 2 or not ts_fine(ts, last_ts, max_gap_s):
        raise _Slow
    hands = tuple([_struct_hand(h) for h in raw_hands])
    if len(hands) == 2 and (hands[0].type == hands[1].type or hands[0].id == hands[1].id):
        raise _Slow
    return HandFrame(frame_id=fr.frame_id, timestamp_us=ts, hands=hands, line=line)


# --- thorough validator ---------------------------------------------------------------


def _get(obj: dict[str, Any], key: str, path: str) -> Any:
    field = f"{path}.{key}" if path else key
    if key not in obj:
        raise BadField(field, "missing")
    return obj[key]


def _obj(v: Any, field: str) -> dict[str, Any]:
    if type(v) is not dict:
        raise BadField(field, f"expected an object, got {json_kind(v)}")
    return v


def _number(v: Any, field: str, what: str = "") -> float:
    if type(v) not in _NUM_TYPES:
        raise BadField(field, f"expected a number{what}, got {json_kind(v)}")
    try:
        x = float(v)
    except OverflowError:
        raise BadField(field, f"number{what} out of range") from None
    if not math.isfinite(x):
        raise BadField(field, f"not finite{what}: {v!r} (NaN and infinity are not accepted)")
    return x


def _vector(v: Any, field: str) -> list[float]:
    if type(v) is not list:
        raise BadField(field, f"expected a list of 3 numbers, got {json_kind(v)}")
    if len(v) != 3:
        raise BadField(field, f"expected 3 numbers, got {len(v)}")
    return [_number(x, field, f" at component {i}") for i, x in enumerate(v)]


def _unit_interval(v: Any, field: str) -> float:
    x = _number(v, field)
    if not 0.0 <= x <= 1.0:
        raise BadField(field, f"{x!r} outside [0, 1]")
    return x


def _check_hand(h: Any, p: str) -> None:
    """Raise BadField for the first thing wrong with hand object `h` at path `p`."""
    h = _obj(h, p)
    hid = _get(h, "id", p)
    if type(hid) is not int:
        raise BadField(f"{p}.id", f"expected an integer, got {json_kind(hid)}")
    typ = _get(h, "type", p)
    if typ not in ("left", "right") or type(typ) is not str:
        raise BadField(f"{p}.type", f"{typ!r}; expected 'left' or 'right'")
    _unit_interval(_get(h, "confidence", p), f"{p}.confidence")
    palm = _obj(_get(h, "palm", p), f"{p}.palm")
    pp = f"{p}.palm"
    _vector(_get(palm, "position", pp), f"{pp}.position")
    n = _vector(_get(palm, "normal", pp), f"{pp}.normal")
    d = _vector(_get(palm, "direction", pp), f"{pp}.direction")
    _vector(_get(palm, "velocity", pp), f"{pp}.velocity")
    width = _number(_get(palm, "width", pp), f"{pp}.width")
    if not width > 0.0:
        raise BadField(f"{pp}.width", f"{width!r}; a palm width must be positive")
    for name, v in (("normal", n), ("direction", d)):
        norm2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if abs(norm2 - 1.0) > UNIT_TOLERANCE:
            raise BadField(f"{pp}.{name}", f"not a unit vector (norm {math.sqrt(norm2):.4f})")
    dot = n[0] * d[0] + n[1] * d[1] + n[2] * d[2]
    if abs(dot) > UNIT_TOLERANCE:
        raise BadField(f"{pp}.direction", f"not perpendicular to the normal (dot {dot:.4f})")
    _vector(_get(h, "wrist", p), f"{p}.wrist")
    _unit_interval(_get(h, "grab_strength", p), f"{p}.grab_strength")
    _unit_interval(_get(h, "pinch_strength", p), f"{p}.pinch_strength")
    digits = _get(h, "digits", p)
    if type(digits) is not list:
        raise BadField(f"{p}.digits", f"expected a list of 5 digits, got {json_kind(digits)}")
    if len(digits) != 5:
        raise BadField(f"{p}.digits", f"expected 5 digits (thumb..pinky), got {len(digits)}")
    for i, d_ in enumerate(digits):
        dp = f"{p}.digits[{i}]"
        d_ = _obj(d_, dp)
        f = _get(d_, "finger", dp)
        if f != DIGIT_NAMES[i] and not (type(f) is int and f == i):
            raise BadField(
                f"{dp}.finger",
                f"{f!r}; digit {i} must be {DIGIT_NAMES[i]!r} (or {i}), "
                "in the order thumb, index, middle, ring, pinky",
            )
        e = _get(d_, "is_extended", dp)
        if type(e) is not bool:
            raise BadField(f"{dp}.is_extended", f"expected true or false, got {json_kind(e)}")
        bones = _get(d_, "bones", dp)
        if type(bones) is not list or len(bones) != 4:
            got = len(bones) if type(bones) is list else json_kind(bones)
            raise BadField(f"{dp}.bones", f"expected 4 bones (metacarpal..distal), got {got}")
        for j, b in enumerate(bones):
            bp = f"{dp}.bones[{j}]"
            b = _obj(b, bp)
            _vector(_get(b, "prev_joint", bp), f"{bp}.prev_joint")
            _vector(_get(b, "next_joint", bp), f"{bp}.next_joint")
            w = _number(_get(b, "width", bp), f"{bp}.width")
            if w < 0.0:
                raise BadField(f"{bp}.width", f"{w!r}; a width cannot be negative")


# --- frames ---------------------------------------------------------------------------


def _frame_head(obj: Any, last_ts: int | None, max_gap_s: float) -> tuple[int, int, list[Any]]:
    """frame_id, timestamp_us and hands of a frame object, or BadField."""
    if type(obj) is not dict:
        raise BadField(None, f"expected a JSON object per line, got {json_kind(obj)}")
    fid = _get(obj, "frame_id", "")
    if type(fid) is not int:
        raise BadField("frame_id", f"expected an integer, got {json_kind(fid)}")
    ts = _get(obj, "timestamp_us", "")
    if type(ts) is not int:
        raise BadField("timestamp_us", f"expected an integer [us], got {json_kind(ts)}")
    check_ts(ts, last_ts, max_gap_s)
    hands = _get(obj, "hands", "")
    if type(hands) is not list:
        raise BadField("hands", f"expected a list of hands, got {json_kind(hands)}")
    if len(hands) > 2:
        raise BadField("hands", f"{len(hands)} hands; a frame has at most 2")
    return fid, ts, hands


def _check_pair(hands: tuple[Hand, ...]) -> None:
    if len(hands) == 2:
        if hands[0].type == hands[1].type:
            raise BadField("hands[1].type", f"a second {hands[1].type} hand in one frame")
        if hands[0].id == hands[1].id:
            raise BadField("hands[1].id", f"two hands with id {hands[1].id} in one frame")


def hand_from_json(obj: Any, path: str = "hand") -> Hand:
    """A `Hand` from its JSON object (as `json.loads` gives it).

    Args:
        obj: the decoded hand object.
        path: the field path of `obj`, used in error messages (e.g. "hands[1]").

    Raises:
        InputError: naming the first offending field below `path`.
    """
    try:
        return _fast_hand(obj)
    except _FAST_ERRORS:
        pass
    try:
        _check_hand(obj, path)
    except BadField as bad:
        raise InputError(bad.reason, field=bad.field) from None
    raise InputError("hand not accepted", field=path)  # pragma: no cover - validators agree


def frame_from_json(
    obj: Any,
    line: int = 0,
    last_timestamp_us: int | None = None,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> HandFrame:
    """A `HandFrame` from one decoded frame line.

    Args:
        obj: the decoded JSON object.
        line: the line number to record in the frame.
        last_timestamp_us: the last accepted frame's time; this frame must be later, by
            at most `max_gap_s`.
        max_gap_s: largest forward jump of the time after `last_timestamp_us` [s].

    Raises:
        InputError: naming the first offending field (dotted path, e.g.
            "hands[1].digits[2].bones[3].next_joint").
    """
    try:
        return _parse_frame(obj, line, last_timestamp_us, max_gap_s)
    except BadField as bad:
        raise InputError(bad.reason, line=line or None, field=bad.field) from None


def _parse_frame(obj: Any, line: int, last_ts: int | None, max_gap_s: float) -> HandFrame:
    try:
        fid = obj["frame_id"]
        ts = obj["timestamp_us"]
        raw_hands = obj["hands"]
        if type(fid) is not int or type(ts) is not int or type(raw_hands) is not list:
            raise _Slow
        if len(raw_hands) > 2 or not ts_fine(ts, last_ts, max_gap_s):
            raise _Slow
        hands = tuple([_fast_hand(h) for h in raw_hands])
    except _FAST_ERRORS:
        fid, ts, raw_hands = _frame_head(obj, last_ts, max_gap_s)
        for i, h in enumerate(raw_hands):
            _check_hand(h, f"hands[{i}]")
        # Both validators accept the same lines; reaching here means they disagree.
        raise BadField(None, "frame not accepted") from None  # pragma: no cover
    _check_pair(hands)
    return HandFrame(frame_id=fid, timestamp_us=ts, hands=hands, line=line)


class HandLineParser(LineParser[HandFrame]):
    """Parses the frame lines of one hand stream in file order, one line at a time.

    A multi-stream reader (`inputs.streams`) parses its hand lines with it exactly as
    `HandFileDriver` does. A bad line gives a `RejectedFrame` (stream "hands"), never an
    exception. Arguments and attributes: those of `LineParser`.
    """

    stream = "hands"

    def parse_text(self, text: str, line: int) -> HandFrame | RejectedFrame:
        """One line's text (a frame object) -> its frame or its rejection."""
        frame = self.parse_fast(text, line)
        if frame is not None:
            return frame
        return super().parse_text(text, line)

    def parse_fast(self, data: str | bytes | memoryview, line: int) -> HandFrame | None:
        """The msgspec fast path alone: the frame, or None when it does not accept the
        text (then `parse_obj` on the decoded object finds the field and the reason).

        `data` is the frame object's JSON text, or a slice of a line's bytes holding it.
        """
        if ENGINE != "msgspec":
            return None
        try:
            frame = _struct_frame(data, line, self.last_timestamp_us, self.max_gap_s)
        except _MSGSPEC_ERRORS:
            return None
        self.last_timestamp_us = frame.timestamp_us
        return frame

    def frame_from_obj(self, obj: Any, line: int) -> HandFrame:
        return _parse_frame(obj, line, self.last_timestamp_us, self.max_gap_s)


class HandFileDriver(JsonlFileDriver[SessionHeader]):
    """Replays a recorded hand session, streaming it line by line.

    Args:
        config: which file.

    Attributes:
        header: the session header, once `open` has run.
    """

    kind = "hands"

    def __init__(self, config: HandFileConfig) -> None:
        super().__init__(config.path)
        self.config = config
        self.header: SessionHeader | None = None

    def _parse_header(self, raw: bytes) -> SessionHeader:
        return parse_header(raw, self.config.path)

    def _set_header(self, parsed: SessionHeader) -> None:
        super()._set_header(parsed)
        self.header = parsed

    def _line_parser(self, parsed: SessionHeader) -> LineParse:
        return HandLineParser(self.config.path, self.config.max_gap_s).parse_line


# --- writing --------------------------------------------------------------------------


def _r(values: Any, decimals: int) -> Any:
    return np.round(np.asarray(values, dtype=np.float64), decimals).tolist()


def hand_to_json(hand: Hand, decimals: int = 4) -> dict[str, Any]:
    """The JSON object of one hand, floats rounded to `decimals` places (mm, mm/s).

    `hand_from_json(hand_to_json(h))` equals `h` field by field after that rounding
    (`np.round(x, decimals)`), and writing the result again gives the same text.
    """
    bones = _r(hand.bones_mm, decimals)  # (5, 4, 2, 3)
    widths = _r(hand.bone_widths_mm, decimals)
    return {
        "id": int(hand.id),
        "type": hand.type,
        "confidence": _r(hand.confidence, decimals),
        "palm": {
            "position": _r(hand.palm_position_mm, decimals),
            "normal": _r(hand.palm_normal, decimals),
            "direction": _r(hand.palm_direction, decimals),
            "velocity": _r(hand.palm_velocity_mm_s, decimals),
            "width": _r(hand.palm_width_mm, decimals),
        },
        "wrist": _r(hand.wrist_mm, decimals),
        "grab_strength": _r(hand.grab_strength, decimals),
        "pinch_strength": _r(hand.pinch_strength, decimals),
        "digits": [
            {
                "finger": DIGIT_NAMES[d],
                "is_extended": bool(hand.is_extended[d]),
                "bones": [
                    {
                        "prev_joint": bones[d][b][0],
                        "next_joint": bones[d][b][1],
                        "width": widths[d][b],
                    }
                    for b in range(4)
                ],
            }
            for d in range(5)
        ],
    }


def frame_to_json(frame: HandFrame, decimals: int = 4) -> dict[str, Any]:
    """The JSON object of one frame (see `hand_to_json`)."""
    return {
        "frame_id": int(frame.frame_id),
        "timestamp_us": int(frame.timestamp_us),
        "hands": [hand_to_json(h, decimals) for h in frame.hands],
    }


class HandSessionWriter(JsonlWriter[HandFrame]):
    """Writes a hand session: the header on entry, then one line per `write`.

    Args:
        path: the file to (over)write.
        source: the header's "source" (what produced the frames).
        header_extra: more header keys (e.g. "rate_hz", "generator").
        decimals: decimal places kept for floats (4: 0.1 um).

    Example:
        with HandSessionWriter(tmp / "s.jsonl", source="synthetic") as w:
            for frame in frames:
                w.write(frame)
    """

    def __init__(
        self,
        path: str | Path,
        *,
        source: str = "synthetic",
        header_extra: dict[str, Any] | None = None,
        decimals: int = 4,
    ) -> None:
        path = Path(path)
        super().__init__(path, hands_header_json(source, header_extra, path))
        self.decimals = decimals
        self._last_ts: int | None = None

    def write(self, frame: HandFrame) -> None:
        """Append one frame.

        Raises:
            InputError: the frame is not later than the previous one, or holds a NaN.
        """
        self.open()
        check_later(frame.timestamp_us, self._last_ts, self.path)
        self._write_line(self._encode(frame.frame_id, lambda: frame_to_json(frame, self.decimals)))
        self._last_ts = frame.timestamp_us


# --- registration ---------------------------------------------------------------------


register_file_driver(
    "hands",
    HandFileConfig,
    HandFileDriver,
    FORMAT,
    "replay a recorded hand-tracking session: --input hands:FILE.jsonl",
)
